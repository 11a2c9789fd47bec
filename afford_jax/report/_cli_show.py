"""``afford-jax show plan.json``: the plan as a PNG like the paper's Fig. 5, optionally an HTML 3D view."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="plan JSON written by afford-jax plan --out")
    p.add_argument("--out", default="plan.png", help="PNG to write (default plan.png)")
    p.add_argument("--every", type=int, default=3, help="draw every k-th pose (and the last)")
    p.add_argument("--html", help="also write an interactive 3D view as HTML")


def main(args: argparse.Namespace) -> int:
    from afford_jax.report._show import interactive_plan, plot_plan

    plot_plan(args.plan, args.out, every=args.every)
    print(f"wrote {args.out}")
    if args.html:
        interactive_plan(args.plan, every=args.every).write_html(args.html)
        print(f"wrote {args.html}")
    return 0
