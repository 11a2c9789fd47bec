"""Frontier-mode planning with and without the collision test, side by side in one process.

    python benchmarks/collision_overhead.py [BEAM] [--quick]

For each Table I configuration: warm plans (kernels compiled first), the median of three
runs with ``collision_margin`` at its default and at -1 (the kernel compiled without the
test), in alternating order; prints planning time, iterations, validations and hand contacts
of both, and the overhead (time with over time without, minus one). The plans differ where the
test refuses poses, so the overhead includes a longer search as well as the test itself.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import afford_jax
from afford_jax.planner import PlannerParams, plan_in, scenario_environment
from afford_jax.scene import SCENARIO_NAMES, load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("beam", nargs="?", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="the 2 m configurations only")
    args = ap.parse_args()
    on = PlannerParams(frontier=args.beam)
    off = on.replace(collision_margin=-1.0)
    ratios = []
    for name in SCENARIO_NAMES:
        sc = load_scenario(name)
        env = scenario_environment(name, 0, on.lam)
        h = math.radians(sc.heading_deg)
        for d in sc.distances[:1] if args.quick else sc.distances:
            runs: dict[str, list] = {"on": [], "off": []}
            for params in (on, off):
                plan_in(env, sc.start, h, d, params)  # compiles
            for _ in range(3):
                for key, params in (("on", on), ("off", off)):
                    runs[key].append(plan_in(env, sc.start, h, d, params))
            med = {k: sorted(v, key=lambda p: p.stats["planning_s"])[1] for k, v in runs.items()}
            a, b = med["on"], med["off"]
            ratio = a.stats["planning_s"] / b.stats["planning_s"]
            ratios.append(ratio)
            print(
                f"{name} {d:g} m: with {a.stats['planning_s']:.3f} s ({a.stats['iterations']} it, "
                f"{a.stats['validations']} val, {a.hand_contacts} hands, found {a.found}), "
                f"without {b.stats['planning_s']:.3f} s ({b.stats['iterations']} it, "
                f"{b.stats['validations']} val, {b.hand_contacts} hands, found {b.found}): "
                f"+{100 * (ratio - 1):.0f} %",
                flush=True,
            )
    r = np.array(ratios)
    print(
        f"overhead over {len(r)} configurations: median +{100 * (np.median(r) - 1):.0f} %, "
        f"range +{100 * (r.min() - 1):.0f} to +{100 * (r.max() - 1):.0f} %"
    )


if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    main()
