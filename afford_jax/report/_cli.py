"""``afford-jax table1``: the paper's Table I for every scenario and distance, ours beside it."""

from __future__ import annotations

import argparse

from afford_jax.planner import PlannerParams
from afford_jax.report._table1 import table1, to_markdown, write_table1
from afford_jax.scene import SCENARIO_NAMES


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios", default=",".join(SCENARIO_NAMES), help="comma-separated scenario names"
    )
    p.add_argument(
        "--distances",
        default="",
        help="comma-separated distances in metres (default: each scenario's)",
    )
    p.add_argument("--frontier", type=int, default=1, help="paths per kernel call (1 = exact mode)")
    p.add_argument("--out", help="folder for table1.md and table1.csv")
    p.add_argument("--seed", type=int, default=0)


def main(args: argparse.Namespace) -> int:
    scenarios = [s for s in args.scenarios.split(",") if s]
    distances = [float(d) for d in args.distances.split(",") if d] or None
    rows = table1(
        scenarios, distances, PlannerParams(frontier=args.frontier), seed=args.seed, progress=True
    )
    print(to_markdown(rows))
    if args.out:
        md, cs = write_table1(rows, args.out)
        print(f"wrote {md} and {cs}")
    return 0 if all(r["found"] for r in rows) else 1
