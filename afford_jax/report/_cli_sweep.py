"""``afford-jax sweep``: grids over planner parameters x scenarios x distances (resumable)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from afford_jax._errors import BadInput
from afford_jax.report._sweep import LOG_NAME, TABLE_NAME, heatmaps, sweep

# Flag -> (PlannerParams field, type).
_GRID = {
    "prune_thresh": ("prune_thresh", float),
    "prune_period": ("prune_period", int),
    "frontier": ("frontier", int),
    "max_cand_dist": ("max_cand_dist", float),
    "lam": ("lam", float),
}


def _values(args: argparse.Namespace, flag: str, typ, what: str = "values") -> list:
    """A comma-separated flag as a list of ``typ``; errors name the flag."""
    name = f"--{flag.replace('_', '-')}"
    text = getattr(args, flag)
    out = []
    for v in text.split(","):
        v = v.strip()
        if not v:
            continue
        try:
            out.append(typ(v))
        except ValueError:
            raise BadInput(f"{name}: {v!r} is not a valid {typ.__name__}") from None
        if typ is float and not math.isfinite(out[-1]):
            raise BadInput(f"{name}: {v!r} is not a finite number")
    if not out:
        raise BadInput(f"{name}: no {what} given ({text!r})")
    return list(dict.fromkeys(out))  # 2 and 2.0 are one value


def main(args: argparse.Namespace) -> int:
    grid = {field: _values(args, flag, typ) for flag, (field, typ) in _GRID.items()}
    scenarios = _values(args, "scenarios", str, "scenario names")
    distances = _values(args, "distances", float)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {args.out!r} is a file; sweep writes a folder (sweep.csv, heatmaps)")
    if not out.parent.is_dir():
        raise BadInput(f"--out {args.out!r}: the folder {str(out.parent)!r} does not exist")
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise BadInput("--backend ray needs Ray: pip install 'afford-jax[ray]'") from None
    from afford_jax.planner import PlannerParams, check_robot

    base = PlannerParams(robot=args.robot)
    check_robot(base.robot)  # before any scene is perceived
    report: dict = {}
    rows = sweep(
        grid,
        scenarios,
        distances,
        out_dir=out,
        seed=args.seed,
        progress=True,
        backend=args.backend,
        address=args.address,
        workers=args.workers,
        wait=args.wait,
        report=report,
        base=base,
    )
    found = sum(str(r["found"]) == "True" for r in rows)
    print(
        f"{len(rows)} cells, {found} found; {report['reused']} reused from {out / LOG_NAME}, "
        f"{report['planned']} planned; wrote {out / TABLE_NAME}"
    )
    for p in heatmaps(rows, "prune_period", "prune_thresh", out):
        print(f"wrote {p}")
    return 0
