"""The notebooks in notebooks/: committed without outputs, written as tutorials, and run top to bottom.

Every notebook is executed once per test session (a fresh kernel each, through the function that
``make notebooks`` calls), and the executions are shared by the tests below.
"""

import importlib.util
import re
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
IDS = [p.stem for p in NOTEBOOKS]

_spec = importlib.util.spec_from_file_location("notebook_render", ROOT / "notebooks" / "render.py")
render = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(render)

FIGURE_TYPES = ("image/png", "image/svg+xml", "application/vnd.plotly.v1+json")


def _code(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_every_notebook_exists():
    assert [p.name[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06", "07"]
    assert [Path(p).name for p in render.NOTEBOOKS] == [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_committed_notebook_has_no_outputs(path):
    nb = nbformat.read(path, as_version=4)
    dirty = [
        i
        for i, c in enumerate(_code(nb))
        if c.get("outputs") or c.get("execution_count") is not None
    ]
    assert not dirty, (
        f"{path.name}: code cells {dirty} keep outputs or execution counts; clear them"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_forces_no_backend(path):
    # The environment picks the backend (MPLBACKEND); `%matplotlib inline` only asks for figures under cells.
    nb = nbformat.read(path, as_version=4)
    for c in _code(nb):
        assert not re.search(r"matplotlib\.use\(|switch_backend\(", c.source), c.source
        for magic in re.findall(r"^%matplotlib\s*(\S*)", c.source, re.M):
            assert magic == "inline", c.source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_has_prose(path):
    nb = nbformat.read(path, as_version=4)
    n_md = sum(c.cell_type == "markdown" and c.source.strip() != "" for c in nb.cells)
    n_code = len(_code(nb))
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# ")
    assert 2 * n_md >= n_code, f"{path.name}: {n_md} markdown cells for {n_code} code cells"


@pytest.fixture(scope="session")
def rendered(tmp_path_factory):
    """``make notebooks``' function on a temporary folder: every notebook executed once, into HTML."""
    out = tmp_path_factory.mktemp("notebooks_html")
    return out, {r["name"]: r for r in render.render(out)}


@pytest.mark.slow
@pytest.mark.parametrize("name", IDS)
def test_notebook_runs_and_draws(rendered, name):
    nb = rendered[1][name]["nb"]
    outputs = [o for c in _code(nb) for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    figures = [o for o in outputs if any(k in o.get("data", {}) for k in FIGURE_TYPES)]
    assert figures, f"{name} draws no figure"


@pytest.mark.slow
def test_make_notebooks_writes_one_html_per_notebook(rendered):
    out, results = rendered
    assert sorted(p.stem for p in out.glob("*.html")) == IDS
    for name in IDS:
        html = (out / f"{name}.html").read_text(encoding="utf-8")
        assert "<html" in html and ("data:image/png;base64" in html or "Plotly.newPlot" in html)
    assert (out / "timings.json").exists()
    assert "notebooks/render.py" in (ROOT / "Makefile").read_text()


def test_kernel_imports_this_checkout(tmp_path):
    # The notebooks run in scratch folders; their kernel must import the afford_jax next to them,
    # not one installed from another checkout of the repository.
    nb = nbformat.v4.new_notebook(
        cells=[nbformat.v4.new_code_cell("import afford_jax\nprint(afford_jax.__file__)")]
    )
    path = tmp_path / "which.ipynb"
    nbformat.write(nb, path)
    out, _ = render.execute(path, tmp_path)
    printed = "".join(o.get("text", "") for o in out.cells[0].outputs).strip()
    assert Path(printed).resolve().is_relative_to(ROOT.resolve()), printed
