"""``afford-jax table1``: the paper's Table I for every scenario and distance, ours beside it."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from afford_jax._errors import BadInput
from afford_jax.planner import PlannerParams, check_robot
from afford_jax.report._table1 import table1, to_markdown, write_table1
from afford_jax.scene import PATH_SCENARIOS, ROBOT_SCENARIOS, SCENARIO_NAMES, UNEVEN_SCENARIOS


def main(args: argparse.Namespace) -> int:
    groups = {"paper": SCENARIO_NAMES, "uneven": UNEVEN_SCENARIOS, "paths": PATH_SCENARIOS}
    groups["all"] = SCENARIO_NAMES + UNEVEN_SCENARIOS + PATH_SCENARIOS
    sized = tuple(s for names in ROBOT_SCENARIOS.values() for s in names)
    groups["robots"] = sized  # the scenarios sized for other robots than ARMAR-4
    groups["all"] += sized
    # The default: the paper's five for ARMAR-4, the robot's own scenarios for another robot.
    default = ROBOT_SCENARIOS.get(args.robot, SCENARIO_NAMES)
    names = ",".join(default) if args.scenarios is None else args.scenarios
    names = ",".join(",".join(groups.get(n.strip(), (n.strip(),))) for n in names.split(","))
    scenarios = list(dict.fromkeys(s.strip() for s in names.split(",") if s.strip()))
    if not scenarios:
        raise BadInput(f"--scenarios: no scenario names given ({args.scenarios!r})")
    distances = []
    for d in args.distances.split(","):
        if not d.strip():
            continue
        try:
            distances.append(float(d))
        except ValueError:
            raise BadInput(f"--distances: {d.strip()!r} is not a number") from None
        if not (math.isfinite(distances[-1]) and distances[-1] > 0):
            raise BadInput(f"--distances: {d.strip()!r} is not a positive number of metres")
    unique = list(dict.fromkeys(distances)) or None
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise BadInput(
            f"--out {args.out!r} is a file; table1 writes a folder (table1.md, table1.csv)"
        )
    params = PlannerParams(frontier=args.frontier, robot=args.robot)
    check_robot(params.robot)  # before any scene is perceived
    rows = table1(scenarios, unique, params, seed=args.seed, progress=True)
    print(to_markdown(rows))
    if args.out:
        md, cs = write_table1(rows, args.out)
        print(f"wrote {md} and {cs}")
    return 0 if all(r["found"] for r in rows) else 1
