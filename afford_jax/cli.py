"""``afford-jax`` command line: one verb per job.

Each verb's flags are in :mod:`afford_jax._cli_args`, which imports the standard library only,
so that ``afford-jax --help`` and ``afford-jax VERB --help`` answer without importing jax; the
verb itself is ``main(args) -> int`` in the module of its stage, imported when the verb runs,
after :func:`afford_jax.configure` has applied the planner's JAX settings. This file only
routes and applies one exit-status policy to every verb:

- 0: success (``plan``: a plan was found);
- 1: the command ran but found nothing (``plan``: no plan; ``table1``: some configuration
  without a plan); the results are still written;
- 2: bad input: a message names the file, field or flag to fix (argparse's usage errors too);
- 3: internal error: one line naming the exception; the traceback with ``--debug`` or
  ``AFFORD_JAX_DEBUG=1``;
- 130: interrupted (Ctrl-C), one line.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from afford_jax._cli_args import ARGUMENTS
from afford_jax._errors import BadInput, is_bad_input
from afford_jax._jax_setup import configure

# verb -> (module with main(args), one-line help). Modules are imported only when their verb runs.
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
    "train": ("afford_jax._cli_train", "train an n-gram pose-transition model (ARPA)"),
    "robot": ("afford_jax.robot._cli", "kinematics demo: load a robot, FK and batched IK"),
}

EXIT_OK, EXIT_NOT_FOUND, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED = 130

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_NOT_FOUND",
    "EXIT_OK",
    "BadInput",
    "build_parser",
    "main",
]

_DEBUG_HELP = "print the traceback of an internal error (or set AFFORD_JAX_DEBUG=1)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="afford-jax", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for verb, (module, help_) in VERBS.items():
        p = sub.add_parser(verb, help=help_, description=help_)
        p.set_defaults(_module=module)
        # Also accepted after the verb; SUPPRESS keeps a --debug given before it.
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=_DEBUG_HELP)
        ARGUMENTS[verb](p)
    return parser


def _debug_from_env() -> bool:
    return os.environ.get("AFFORD_JAX_DEBUG", "").strip().lower() not in ("", "0", "false", "no")


def main(argv: list[str] | None = None) -> int:
    verb = "afford-jax"
    debug = _debug_from_env()
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help (0) or a usage error (2), already printed
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
        debug = debug or bool(getattr(args, "debug", False))
        if args.verb is None:
            parser.print_help()
            return EXIT_BAD_INPUT
        verb = f"afford-jax {args.verb}"
        configure()  # before any JAX work: inline CPU dispatch, the compilation cache
        return int(importlib.import_module(args._module).main(args) or 0)
    except KeyboardInterrupt:
        print(f"{verb}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if is_bad_input(exc):
            if debug:
                traceback.print_exc()
            print(f"{verb}: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if debug:
            traceback.print_exc()
        print(
            f"{verb}: internal error: {type(exc).__name__}: {exc}"
            + ("" if debug else " (run with --debug or AFFORD_JAX_DEBUG=1 for the traceback)"),
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
