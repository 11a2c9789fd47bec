"""``afford-jax`` command line: one verb per job.

Each verb lives in the module of its stage, which provides
``add_arguments(parser)`` and ``main(args) -> int``; this file only routes.
Exit status: 0 success, 1 ran but found nothing (e.g. no plan), 2 bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# verb -> (module, one-line help). Modules are imported only when their verb runs.
VERBS: dict[str, tuple[str, str]] = {
    "plan": ("afford_jax.planner._cli", "plan a pose sequence for a scenario or any point cloud"),
    "show": (
        "afford_jax.report._cli_show",
        "a plan as a figure: poses, contacts (red), support (green), scene (grey)",
    ),
    "sweep": (
        "afford_jax.report._cli_sweep",
        "parameter grids x scenarios x distances as a tidy, resumable table",
    ),
    "table1": (
        "afford_jax.report._cli",
        "the paper's Table I: every scenario and distance, ours beside the paper's",
    ),
    "bench": ("afford_jax.bench", "throughput benchmarks, side by side with baselines"),
    "poses": (
        "afford_jax.posemodel._cli",
        "regenerate the pose vocabulary, demonstration corpus and models shipped in posemodel/data",
    ),
    "train": ("afford_jax.ngram._cli", "train an n-gram pose-transition model (ARPA)"),
    "robot": ("afford_jax.robot._cli", "kinematics demo: load a robot, FK and batched IK"),
}

EXIT_OK, EXIT_NOT_FOUND, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(ValueError):
    """Input that the user must fix; reported without a traceback, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="afford-jax", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for verb, (module, help_) in VERBS.items():
        p = sub.add_parser(verb, help=help_, description=help_)
        p.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.verb is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(importlib.import_module(args._module).main(args) or 0)
    except (BadInput, FileNotFoundError, ValueError) as exc:
        print(f"afford-jax {args.verb}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
