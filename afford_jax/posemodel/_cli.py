"""``afford-jax poses``: regenerate the pose vocabulary, corpus and models in posemodel/data."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(args: argparse.Namespace) -> int:
    from afford_jax.posemodel._pipeline import regenerate

    if args.motions < 1:
        raise ValueError(f"--motions must be >= 1, got {args.motions}")
    if args.stairs < 0:
        raise ValueError(f"--stairs must be >= 0, got {args.stairs}")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise ValueError(f"--out {args.out!r} is a file; poses writes a folder")
    report = regenerate(args.robot, args.motions, args.seed, args.out, n_stairs=args.stairs)
    print(json.dumps(report, indent=1))
    return 0
