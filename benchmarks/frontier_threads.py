"""Frontier mode with and without shards: ``python benchmarks/frontier_threads.py [BEAM] [--runs N]``.

Plans every Table I configuration in frontier mode (default beam 64) with
``threads=1`` (one kernel call per frontier) and ``threads=0`` (the frontier
split over the CPU cores), alternating, after one untimed plan of each, and
prints the median planning time of each and validations per second of planning
time (host search included, as ``afford-jax bench`` reports them). Both give
the same plan; the script checks it.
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
    ap.add_argument("beam", nargs="?", type=int, default=64)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for name in SCENARIO_NAMES:
        sc = load_scenario(name)
        env = scenario_environment(name, 0, PlannerParams().lam)
        heading = math.radians(sc.heading_deg)
        for d in sc.distances:
            params = {t: PlannerParams(frontier=args.beam, threads=t) for t in (1, 0)}
            first = {t: plan_in(env, sc.start, heading, d, p) for t, p in params.items()}
            if first[1].names != first[0].names or first[1].log10_prob != first[0].log10_prob:
                raise SystemExit(f"{name} {d:g} m: the shards changed the plan")
            times = {t: [] for t in params}
            for _ in range(args.runs):
                for t, p in params.items():
                    times[t].append(plan_in(env, sc.start, heading, d, p).stats["planning_s"])
            n = first[1].stats["validations"]
            one, split = (float(np.median(times[t])) for t in (1, 0))
            rows.append((n, one, split))
            print(
                f"{name} {d:g} m: {n} validations; one call {one:.3f} s ({n / one:,.0f}/s), "
                f"shards ({first[0].stats['shards']}) {split:.3f} s ({n / split:,.0f}/s): "
                f"{one / split:.2f}x",
                flush=True,
            )
    a = np.array(rows)
    print(
        f"beam {args.beam}: one call {np.min(a[:, 0] / a[:, 1]):,.0f}-{np.max(a[:, 0] / a[:, 1]):,.0f}"
        f" validations/s, shards {np.min(a[:, 0] / a[:, 2]):,.0f}-{np.max(a[:, 0] / a[:, 2]):,.0f};"
        f" all fifteen {a[:, 0].sum() / a[:, 1].sum():,.0f} against "
        f"{a[:, 0].sum() / a[:, 2].sum():,.0f}/s ({a[:, 1].sum() / a[:, 2].sum():.2f}x; per "
        f"configuration {np.min(a[:, 1] / a[:, 2]):.2f}-{np.max(a[:, 1] / a[:, 2]):.2f}x)"
    )


if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    main()
