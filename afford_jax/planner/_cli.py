"""``afford-jax plan``: plan a scenario, or any point cloud, and write the plan JSON."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from afford_jax._errors import BadInput
from afford_jax._paths import check_output_file
from afford_jax.path._polyline import check_waypoints
from afford_jax.planner._api import (
    DEFAULT_SCENARIO,
    plan_cloud,
    plan_scenario,
    plan_scenario_path,
)
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._problem import check_robot

EXIT_OK, EXIT_NOT_FOUND = 0, 1  # the command line's policy: afford_jax.cli


def _check_inputs(args: argparse.Namespace) -> None:
    """Flags and paths checked before any work (a plan takes seconds to minutes)."""
    if args.waypoints is not None:
        if args.goal is not None:
            raise BadInput("give either --waypoints or --goal, not both")
        if args.start is not None:
            raise BadInput("--waypoints start at their first point: leave out --start")
        w = args.waypoints
        if len(w) % 2 or len(w) < 4:
            raise BadInput(
                f"--waypoints needs at least two points as X1 Y1 X2 Y2 ..., got {len(w)} numbers"
            )
        try:
            check_waypoints(w)
        except ValueError as e:
            raise BadInput(f"--waypoints: {e}") from None
    if args.goal is not None:
        if not all(math.isfinite(v) for v in args.goal):
            raise BadInput(f"--goal must be two finite numbers X Y, got {args.goal}")
        if args.distance is not None:
            raise BadInput("--goal plans the whole route: leave out --distance")
    if args.cloud:
        if args.scenario:
            raise BadInput("give either a scenario or --cloud, not both")
        if args.waypoints is None and args.start is None:
            raise BadInput("--cloud needs --start X Y (or --waypoints)")
        if args.waypoints is None and args.goal is None and args.distance is None:
            raise BadInput("--cloud needs --distance D, --goal X Y or --waypoints")
        cloud = Path(args.cloud)
        if cloud.is_dir():
            raise BadInput(f"--cloud {args.cloud!r} is a folder, not a point-cloud file")
        if not cloud.is_file():
            raise BadInput(f"--cloud {args.cloud!r} does not exist")
    if args.distance is not None and not (math.isfinite(args.distance) and args.distance > 0):
        raise BadInput(f"--distance must be a positive number of metres, got {args.distance}")
    if args.start is not None and not all(math.isfinite(v) for v in args.start):
        raise BadInput(f"--start must be two finite numbers X Y, got {args.start}")
    if args.up is not None:
        if not args.cloud:
            raise BadInput(
                "--up applies to --cloud (a scenario's capture is levelled from its floor)"
            )
        if not all(math.isfinite(v) for v in args.up) or args.up[2] <= 0:
            raise BadInput(f"--up must be three finite numbers X Y Z with Z > 0, got {args.up}")
    if not math.isfinite(args.heading):
        raise BadInput(f"--heading must be a finite number of degrees, got {args.heading}")
    if args.out is not None:
        scenario_file = args.scenario if args.scenario and Path(args.scenario).exists() else None
        check_output_file(args.out, "--out", inputs=(args.cloud, scenario_file))


def main(args: argparse.Namespace) -> int:
    _check_inputs(args)
    given = {
        "frontier": args.frontier,
        "threads": args.threads,
        "prune_thresh": args.prune_thresh,
        "prune_period": args.prune_period,
        "max_cand_dist": args.max_cand_dist,
        "max_rise": args.max_rise,
        "max_incline_deg": args.max_incline,
        "lam": args.lam,
        "corner_radius": args.corner_radius,
        "max_turn_deg": args.max_turn,
        "max_iterations": args.max_iterations,
        "max_time_s": args.max_time,
        "robot": args.robot,
    }  # a flag left out (None) keeps PlannerParams' default
    params = PlannerParams(**{k: v for k, v in given.items() if v is not None})
    check_robot(params.robot)  # a bad name or a missing pose model, before any perception
    waypoints = None if args.waypoints is None else check_waypoints(args.waypoints)
    if args.cloud:
        plan = plan_cloud(
            args.cloud,
            args.start,
            args.distance,
            heading_deg=args.heading,
            params=params,
            seed=args.seed,
            up=args.up,
            waypoints=waypoints,
            goal=args.goal,
        )
    elif waypoints is not None or args.goal is not None:
        plan = plan_scenario_path(
            args.scenario or DEFAULT_SCENARIO,
            waypoints=waypoints,
            goal=args.goal,
            distance=args.distance,
            params=params,
            seed=args.seed,
        )
    else:
        plan = plan_scenario(
            args.scenario or DEFAULT_SCENARIO, args.distance, params=params, seed=args.seed
        )
    s = plan.stats
    print(
        f"scene {plan.env_name}: distance {plan.task.distance:g} m, heading {math.degrees(plan.task.heading):g} deg"
    )
    if plan.task.path is not None:
        w = plan.task.path.waypoints
        print(f"  path through {len(w)} waypoints, {plan.task.path.length:.2f} m")
    if plan.found:
        print(f"plan found: {len(plan.poses)} poses, log10 P = {plan.log10_prob:.3f}")
        print("  " + " ".join(plan.names))
        print(f"  hand contacts: {plan.hand_contacts}")
    else:
        print(f"no plan: {plan.reason}")
    print(
        f"iterations {s.get('iterations')}, validations {s.get('validations')}, "
        f"expansion {s.get('expansion_ms_mean', 0):.2f} ms, planning {s.get('planning_s', 0):.2f} s "
        f"(compile {s.get('compile_s', 0):.1f} s)"
    )
    if args.out:
        plan.save(args.out)
        print(f"wrote {args.out}")
    return EXIT_OK if plan.found else EXIT_NOT_FOUND
