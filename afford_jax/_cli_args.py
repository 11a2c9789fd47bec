"""The flags of every ``afford-jax`` verb, importable without jax, open3d or the planner.

``afford-jax --help`` and ``afford-jax VERB --help`` build the whole parser, so this module
imports the standard library only; each verb's ``main(args)`` (in the module of its stage, see
:data:`afford_jax.cli.VERBS`) imports what the work needs. A default that belongs to a
heavy module is either left as ``None`` here and filled in by the verb (the planner's
parameters: :class:`~afford_jax.planner.PlannerParams`; the scenario list) or written out
and checked against its source by a test (``DEFAULT_SCENARIO``, ``NGRAM_VARIANTS``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

# Checked against afford_jax.planner.DEFAULT_SCENARIO and afford_jax.ngram.VARIANTS by the tests.
DEFAULT_SCENARIO = "scenario_1a"
_ROBOT_HELP = (
    "the robot that plans: a profile (armar4, g1, talos) or profile YAML with a pose model "
    "(afford-jax poses --robot NAME builds one; default armar4)"
)
NGRAM_VARIANTS = ("interpolated", "backoff")


def plan(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", nargs="?", help=f"scenario name or YAML (default {DEFAULT_SCENARIO})"
    )
    p.add_argument(
        "--distance", type=float, help="goal distance in metres (default: the scenario's first)"
    )
    p.add_argument(
        "--cloud", help="plan in this point cloud (.ply .pcd .xyz .npy) instead of a scenario"
    )
    p.add_argument(
        "--start", type=float, nargs=2, metavar=("X", "Y"), help="start on the floor (with --cloud)"
    )
    p.add_argument(
        "--heading", type=float, default=0.0, help="path heading in degrees (with --cloud)"
    )
    p.add_argument(
        "--waypoints",
        type=float,
        nargs="+",
        metavar="X Y",
        help="walk the path through these points (X1 Y1 X2 Y2 ..., the first the start; "
        "default distance: the whole path)",
    )
    p.add_argument(
        "--goal",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        help="walk from the start to this point, routed round what blocks the straight line",
    )
    p.add_argument(
        "--up",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="the cloud's up direction (with --cloud; default: estimated from its floor)",
    )
    p.add_argument("--out", help="write the plan JSON here")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated capture and RANSAC")
    # The planner's parameters: left out, PlannerParams' defaults apply.
    p.add_argument("--frontier", type=int, help="paths per kernel call (1 = exact mode)")
    p.add_argument(
        "--threads",
        type=int,
        help="frontier mode: split each frontier into up to this many calls at once (0 = per core)",
    )
    p.add_argument("--prune-thresh", type=float)
    p.add_argument("--prune-period", type=int)
    p.add_argument("--max-cand-dist", type=float)
    p.add_argument("--max-rise", type=float, help="highest step up or down, metres (0.2)")
    p.add_argument("--max-incline", type=float, help="steepest walkable slope, degrees (12)")
    p.add_argument(
        "--corner-radius", type=float, help="radius of a path's rounded corners, metres (0.75)"
    )
    p.add_argument(
        "--max-turn", type=float, help="largest turn from one pose to the next, degrees (30)"
    )
    p.add_argument("--lambda", dest="lam", type=float)
    p.add_argument("--robot", help=_ROBOT_HELP)
    p.add_argument("--max-iterations", type=int)
    p.add_argument("--max-time", type=float, help="wall-time cap in seconds")


def show(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="plan JSON written by afford-jax plan --out")
    p.add_argument("--out", default="plan.png", help="figure to write (default plan.png)")
    p.add_argument("--every", type=int, default=3, help="draw every k-th pose (and the last)")
    p.add_argument("--html", help="also write an interactive 3D view as HTML")
    p.add_argument(
        "--spheres",
        action="store_true",
        help="also draw the robot's collision spheres (PNG and HTML)",
    )


def sweep(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenarios", default="scenario_1a", help="comma-separated scenario names")
    p.add_argument("--distances", default="2", help="comma-separated distances in metres")
    p.add_argument(
        "--prune-thresh", dest="prune_thresh", default="0.3", help="values, comma-separated"
    )
    p.add_argument(
        "--prune-period", dest="prune_period", default="10", help="values, comma-separated"
    )
    p.add_argument("--frontier", default="1", help="values, comma-separated (1 = exact mode)")
    p.add_argument(
        "--max-cand-dist", dest="max_cand_dist", default="0.25", help="values, comma-separated"
    )
    p.add_argument("--lambda", dest="lam", default="0.5", help="values, comma-separated")
    p.add_argument(
        "--out",
        required=True,
        help="folder for sweep.csv, the cells' log cells.jsonl (resumed if present) and heatmaps",
    )
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="where cells run: here, or as Ray tasks (pip install afford-jax[ray])",
    )
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--robot", default="armar4", help=_ROBOT_HELP)
    p.add_argument(
        "--workers",
        type=int,
        help="local backend: cells planned at a time, in threads (default: two per CPU core)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--no-wait",
        dest="wait",
        action="store_false",
        help="refuse, instead of waiting, when another sweep is writing into --out",
    )


def table1(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios",
        help="comma-separated scenario names, or the groups paper (the default: the paper's five),"
        " uneven (step, stairs, ramp, tilted capture), paths (the L corridor), robots (sized for"
        " other robots: scenario_g1; the default with --robot g1) and all",
    )
    p.add_argument(
        "--distances",
        default="",
        help="comma-separated distances in metres (default: each scenario's)",
    )
    p.add_argument("--frontier", type=int, default=1, help="paths per kernel call (1 = exact mode)")
    p.add_argument("--robot", default="armar4", help=_ROBOT_HELP)
    p.add_argument("--out", help="folder for table1.md and table1.csv")
    p.add_argument("--seed", type=int, default=0)


def bench(p: argparse.ArgumentParser) -> None:
    from afford_jax.bench import SUITES  # a light module: the suites import their work on run

    p.add_argument(
        "--only", default="", help=f"comma-separated suites (default: all of {sorted(SUITES)})"
    )
    p.add_argument("--quick", action="store_true", help="small batches, for a smoke run")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--markdown", metavar="FILE", help="write the report as Markdown tables")
    p.add_argument(
        "--robot",
        default="armar4",
        help="the robot of the kinematics, collision and planner suites (default armar4; "
        "another robot plans its own scenarios, e.g. scenario_g1)",
    )


def poses(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="armar4", help="robot profile (default: armar4)")
    p.add_argument(
        "--motions", type=int, default=137, help="synthetic hallway walks (default: 137)"
    )
    p.add_argument(
        "--stairs",
        type=int,
        default=40,
        help="synthetic walks over a step or stairs, up or down (default: 40)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument(
        "--out", default=None, help="output folder (default: the package's posemodel/data)"
    )


def train(p: argparse.ArgumentParser) -> None:
    p.add_argument("corpus", nargs="?", help="text corpus file, or a folder of MMM XML files")
    p.add_argument(
        "--synthetic", action="store_true", help="use the synthetic demonstration corpus"
    )
    p.add_argument("--order", type=int, default=5, help="n-gram order n (default 5)")
    p.add_argument(
        "--variant", choices=NGRAM_VARIANTS, default="interpolated", help="Witten-Bell variant"
    )
    p.add_argument("--out", required=True, help="ARPA file to write")
    p.add_argument(
        "--vocab",
        help="extra vocabulary: a file with one token per line, or robot:NAME (its configuration poses)",
    )


def robot(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        default="armar4",
        metavar="NAME_OR_PROFILE",
        help="shipped profile name or a profile YAML path (default: armar4)",
    )
    p.add_argument(
        "--batch", type=int, default=4096, help="IK problems in the demo batch (default 4096)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the IK targets")
    p.add_argument(
        "--restarts",
        type=int,
        default=3,
        help="restarts of unconverged IK lanes from spread-out limb poses (default 3)",
    )


# verb -> the function that adds its flags (the same verbs as afford_jax.cli.VERBS).
ARGUMENTS: dict[str, Callable[[argparse.ArgumentParser], None]] = {
    "plan": plan,
    "show": show,
    "sweep": sweep,
    "table1": table1,
    "bench": bench,
    "poses": poses,
    "train": train,
    "robot": robot,
}
