"""``afford-jax show plan.json``: the plan as a PNG like the paper's Fig. 5, optionally an HTML 3D view.

The figure is written to exactly the path given (``--out fig`` writes ``fig``, as PNG); its
format follows the suffix (any matplotlib writes: .png .pdf .svg .jpg ...). The scene is the
one recorded in the plan (``scene_source``): a note says when its file changed since planning.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from afford_jax._errors import BadInput
from afford_jax._paths import check_output_file


def _figure_format(out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    fmt = out.suffix.lower().lstrip(".") or "png"
    if fmt not in formats:
        raise BadInput(
            f"--out {str(out)!r}: unknown figure format {fmt!r}; "
            f"supported: {', '.join(sorted(formats))}"
        )
    return fmt


def main(args: argparse.Namespace) -> int:
    from afford_jax.planner._plan import load_plan
    from afford_jax.report._scene_source import check_scene
    from afford_jax.report._show import interactive_plan, plot_plan

    if args.every < 1:
        raise BadInput(f"--every must be >= 1, got {args.every}")
    plan_path = Path(args.plan)
    if plan_path.is_dir():
        raise BadInput(f"plan {args.plan!r} is a folder, not a plan JSON file")
    if not plan_path.is_file():
        raise BadInput(f"plan {args.plan!r} does not exist")
    out = check_output_file(args.out, "--out", inputs=(args.plan,))
    fmt = _figure_format(out)
    html = None
    if args.html:
        html = check_output_file(args.html, "--html", inputs=(args.plan, args.out))
    data = load_plan(plan_path)
    for note in check_scene(data, plan_path):
        print(f"afford-jax show: note: {note}", file=sys.stderr)
    fig = plot_plan(data, None, every=args.every, spheres=args.spheres)
    import matplotlib.pyplot as plt

    tmp = out.with_name(f".{out.name}.tmp")
    try:
        fig.savefig(tmp, dpi=120, format=fmt)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    print(f"wrote {out}")
    if html is not None:
        interactive_plan(data, every=args.every, spheres=args.spheres).write_html(str(html))
        print(f"wrote {html}")
    return 0
