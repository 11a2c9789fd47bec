"""Execute the notebooks into HTML (``make notebooks``): ``python notebooks/render.py [OUT_DIR]``.

Each notebook runs top to bottom in a fresh kernel, in a scratch folder of its own, with a headless
matplotlib backend unless ``MPLBACKEND`` says otherwise, and imports this checkout's ``afford_jax``
(the repository root goes first on the kernel's ``PYTHONPATH``). The rendered HTML (and the
executed notebook, for inspection) goes to OUT_DIR (default ``build/notebooks``, not committed),
with ``timings.json``: seconds per notebook. The committed notebooks keep no outputs.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
NOTEBOOKS = sorted(HERE.glob("[0-9][0-9]_*.ipynb"))


def execute(path: Path, workdir: Path, timeout: int = 600):
    """Run notebook ``path`` in ``workdir``; returns the executed notebook and its wall time (s)."""
    nb = nbformat.read(path, as_version=4)
    os.environ.setdefault("MPLBACKEND", "Agg")  # the kernel inherits it; figures still show inline
    # The kernel starts in a scratch folder: it imports this checkout's afford_jax, not whichever
    # one the environment has installed (a venv shared by several checkouts).
    paths = os.environ.get("PYTHONPATH", "").split(os.pathsep)
    if str(ROOT) not in paths:
        os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, paths)])
    t0 = time.perf_counter()
    NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
    ).execute()
    return nb, time.perf_counter() - t0


def render(out_dir: str | Path, notebooks=None) -> list[dict]:
    """Execute ``notebooks`` (default: all) and write ``<name>.html`` and ``<name>.ipynb`` to ``out_dir``."""
    from nbconvert import HTMLExporter

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for path in notebooks or NOTEBOOKS:
        path = Path(path)
        with tempfile.TemporaryDirectory(prefix=path.stem) as work:
            nb, seconds = execute(path, Path(work))
        html, _ = HTMLExporter().from_notebook_node(nb)
        (out / f"{path.stem}.html").write_text(html, encoding="utf-8")
        nbformat.write(nb, out / f"{path.stem}.ipynb")
        results.append({"name": path.stem, "seconds": seconds, "html": out / f"{path.stem}.html", "nb": nb})
        print(f"{path.stem}: {seconds:.1f} s -> {out / (path.stem + '.html')}", flush=True)
    timings = {r["name"]: round(r["seconds"], 1) for r in results}
    (out / "timings.json").write_text(json.dumps(timings, indent=1) + "\n")
    return results


if __name__ == "__main__":
    render(sys.argv[1] if len(sys.argv) > 1 else "build/notebooks")
