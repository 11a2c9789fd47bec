"""``afford-jax sweep``: grids over planner parameters x scenarios x distances (resumable)."""

from __future__ import annotations

import argparse

from afford_jax.report._sweep import heatmaps, sweep

# Flag -> (PlannerParams field, type).
_GRID = {
    "prune_thresh": ("prune_thresh", float),
    "prune_period": ("prune_period", int),
    "frontier": ("frontier", int),
    "max_cand_dist": ("max_cand_dist", float),
    "lam": ("lam", float),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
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
        "--out", required=True, help="folder for sweep.csv (resumed if present) and heatmaps"
    )
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="where cells run: here, or as Ray tasks (pip install afford-jax[ray])",
    )
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    p.add_argument(
        "--workers",
        type=int,
        help="local backend: cells planned at a time, in threads (default: two per CPU core)",
    )
    p.add_argument("--seed", type=int, default=0)


def main(args: argparse.Namespace) -> int:
    grid = {}
    for flag, (field, typ) in _GRID.items():
        try:
            grid[field] = [typ(v) for v in getattr(args, flag).split(",") if v]
        except ValueError as exc:
            raise ValueError(f"--{flag.replace('_', '-')}: {exc}") from None
    scenarios = [s for s in args.scenarios.split(",") if s]
    distances = [float(d) for d in args.distances.split(",") if d]
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--backend ray needs Ray: pip install 'afford-jax[ray]'") from None
    rows = sweep(
        grid,
        scenarios,
        distances,
        out_dir=args.out,
        seed=args.seed,
        progress=True,
        backend=args.backend,
        address=args.address,
        workers=args.workers,
    )
    found = sum(str(r["found"]) == "True" for r in rows)
    print(f"{len(rows)} cells, {found} found; wrote {args.out}/sweep.csv")
    for p in heatmaps(rows, "prune_period", "prune_thresh", args.out):
        print(f"wrote {p}")
    return 0
