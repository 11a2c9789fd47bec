"""Which table heights each robot leans on: one table beside a straight hallway walk.

    python benchmarks/table_heights.py [--robots armar4,g1] [--heights 0.45,0.55,...]
                                       [--edge 0.32] [--distance 3]

For each robot and height: scenario_g1's hallway with a single table on the left (top 1.8 x
0.6 m, its near edge ``--edge`` m from the path, 0.8 m along it), planned ``--distance`` m in
exact mode; prints whether a plan was found, its hand contacts (poses with a hand on the table)
and the reason of a failure, shortened.
"""

from __future__ import annotations

import argparse

import afford_jax
from afford_jax.planner import PlannerParams, plan_scenario
from afford_jax.scene import load_scenario, parse_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="armar4,g1")
    ap.add_argument("--heights", default="0.45,0.55,0.65,0.75,0.85,0.95")
    ap.add_argument("--edge", type=float, default=0.32)
    ap.add_argument("--distance", type=float, default=3.0)
    args = ap.parse_args()
    base = load_scenario("scenario_g1").model_dump()
    print("robot   height  found  hand_contacts  iterations  reason")
    for robot in args.robots.split(","):
        for h in (float(v) for v in args.heights.split(",")):
            table = dict(name="table", center=[2.2, args.edge + 0.3], size=[1.8, 0.6], height=h)
            sc = parse_scenario(dict(base, name=f"table_{h:.2f}", tables=[table]))
            plan = plan_scenario(sc, args.distance, PlannerParams(robot=robot))
            reason = (plan.reason or "")[:90]
            print(
                f"{robot:7s} {h:6.2f}  {plan.found!s:5s}  {plan.hand_contacts:13d}  "
                f"{plan.stats.get('iterations')!s:10s}  {reason}",
                flush=True,
            )


if __name__ == "__main__":
    afford_jax.configure()
    main()
