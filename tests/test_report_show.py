"""``afford-jax show``: a plan JSON becomes a PNG and an interactive HTML view."""

import json
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from afford_jax.cli import main
from afford_jax.report import _show

EVERY = 3


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    plan = tmp_path_factory.mktemp("show") / "plan.json"
    assert main(["plan", "scenario_1b", "--distance", "1", "--out", str(plan)]) == 0
    return plan


@pytest.fixture
def plan(plan_file):
    """A fresh copy of the plan's JSON, to edit."""
    return json.loads(plan_file.read_text())


@pytest.fixture
def small_scene(monkeypatch):
    """A tiny stand-in for the plan's scene: these tests are about the robot, not the cloud."""
    rng = np.random.default_rng(0)
    cloud = rng.uniform([-1, -1, 0], [3, 1, 1.5], (500, 3))
    monkeypatch.setattr(_show, "_scene", lambda data, seed: (cloud, cloud[:50]))


def _n_drawn(data) -> int:
    return len(_show._selected(data["poses"], EVERY))


def _ink(png) -> int:
    """Pixels that are not white."""
    img = plt.imread(png)[..., :3]
    return int(np.count_nonzero(img.min(-1) < 0.95))


@pytest.mark.slow
def test_show_writes_png_and_html(plan_file, tmp_path):
    png, html = tmp_path / "plan.png", tmp_path / "plan.html"
    assert main(["show", str(plan_file), "--out", str(png), "--html", str(html)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    text = html.read_text()
    assert "plotly" in text[:5000].lower()
    # One Mesh3d per drawn pose (its legend group), none for spheres without --spheres.
    data = json.loads(plan_file.read_text())
    assert text.count('"legendgroup":"pose ') == _n_drawn(data) > 1
    assert text.count('"name":"pose ') == _n_drawn(data)
    # The meshes are decimated: a few MB beside plotly.js itself (about 5 MB).
    assert html.stat().st_size < 5e6 + 1.5e6 * _n_drawn(data)


@pytest.mark.slow
def test_show_spheres_draws_them_in_png_and_html(plan_file, tmp_path):
    bare, png, html = tmp_path / "bare.png", tmp_path / "spheres.png", tmp_path / "s.html"
    assert main(["show", str(plan_file), "--out", str(bare)]) == 0
    assert main(["show", str(plan_file), "--out", str(png), "--html", str(html), "--spheres"]) == 0
    assert png.stat().st_size > 10_000
    # The sphere outlines add ink around every drawn body (a few thousand pixels at least).
    assert _ink(png) > _ink(bare) + 2_000
    n = _n_drawn(json.loads(plan_file.read_text()))
    text = html.read_text()
    assert text.count('"legendgroup":"pose ') == 2 * n  # body and spheres per pose
    assert text.count('"name":"pose ') == 2 * n


@pytest.mark.slow
def test_sphere_placement_matches_the_kernel(plan):
    """The figures' host placement of the spheres against the jitted ``sphere_centers``."""
    from afford_jax.collision._spheres import robot_spheres, sphere_centers

    drawn = _show._Drawn(plan, EVERY)
    centres, radii = drawn.spheres()
    spheres = robot_spheres(drawn.robot)
    q = np.asarray([p["joints"] for p in drawn.poses])
    root = np.asarray([p["root"] for p in drawn.poses])
    ref = np.asarray(sphere_centers(drawn.robot.arrays, spheres, q, root))
    # float32 sphere centres in the kernel: a few micrometres at a 2 m reach.
    np.testing.assert_allclose(centres, ref, atol=1e-5)
    np.testing.assert_array_equal(radii, np.asarray(spheres.radius))


def _fake_clearances(data, values):
    for p, c in zip(data["poses"], values, strict=False):
        p["clearance"] = c
        p["clearance_link"] = None if c is None else "arml_wri2"


@pytest.mark.slow
def test_poses_are_coloured_by_clearance_and_null_is_grey(plan, small_scene):
    n = len(plan["poses"])
    values = [0.3] * n
    # Two low poses (pose 1, the least clear, is drawn although not a k-th), one without the record.
    values[0], values[1], values[EVERY] = 0.04, 0.01, None
    _fake_clearances(plan, values)
    fig = _show.plot_plan(plan, spheres=True)
    try:
        assert len(fig.axes) == 3  # top view, side view, colour bar
        top = fig.axes[0]
        colours = {matplotlib.colors.to_hex(line.get_color()) for line in top.lines}
        assert {"#d62728", "#808080", "#1f77b4"} <= colours  # low, not recorded, clear
        low = [
            line for line in top.lines if matplotlib.colors.to_hex(line.get_color()) == "#d62728"
        ]
        assert low and all(line.get_linewidth() > 1.0 for line in low)  # the low pose stands out
        assert len(top.collections) >= 2 + _n_drawn(plan)  # cloud, support, spheres per pose
        legend = [t.get_text() for t in top.get_legend().get_texts()]
        assert "clearance not recorded" in legend
        title = fig._suptitle.get_text()
        assert "min clearance 0.010 m at pose 1" in title and "(arml_wri2)" in title
        assert f"2 of {n} poses below 0.05 m" in title
        assert "1 not recorded" in title
    finally:
        plt.close(fig)
    fig = _show.interactive_plan(plan)
    bodies = [t for t in fig.data if t.type == "mesh3d"]
    drawn = sorted(set(range(0, n, EVERY)) | {1, n - 1})
    assert (
        [int(t.name.split()[1]) for t in bodies] == drawn == _show._selected(plan["poses"], EVERY)
    )
    assert bodies[0].color == bodies[1].color == "#d62728"
    assert (
        bodies[1].name.startswith("pose 1 ") and "clearance 0.010 m (arml_wri2)" in bodies[1].name
    )
    assert bodies[2].color == "#808080" and "clearance not recorded" in bodies[2].name
    assert all(len(t.i) > 1000 and len(t.x) > 500 for t in bodies)  # a whole body each


@pytest.mark.slow
@pytest.mark.parametrize("older", [True, False], ids=["fields absent", "fields null"])
def test_plan_without_clearance_draws(plan, small_scene, older):
    for p in plan["poses"]:
        if older:
            p.pop("clearance", None)
            p.pop("clearance_link", None)
        else:
            p["clearance"] = p["clearance_link"] = None
    fig = _show.plot_plan(plan, spheres=True)
    try:
        assert len(fig.axes) == 2  # no colour bar without any clearance
        assert fig._suptitle.get_text() == "clearance not recorded"
        assert all(
            matplotlib.colors.to_hex(ln.get_color()) == "#808080" for ln in fig.axes[0].lines
        )
    finally:
        plt.close(fig)
    fig = _show.interactive_plan(plan, spheres=True, max_faces=50)
    meshes = [t for t in fig.data if t.type == "mesh3d"]
    assert len(meshes) == 2 * _n_drawn(plan)
    assert "clearance not recorded" in fig.layout.title.text


@pytest.mark.slow
def test_plan_without_poses_draws(plan, small_scene):
    plan["poses"], plan["found"] = [], False
    plt.close(_show.plot_plan(plan, spheres=True))
    fig = _show.interactive_plan(plan, spheres=True)
    assert not [t for t in fig.data if t.type == "mesh3d"]


def test_clearance_colour_bins():
    assert _show.clearance_colour(-0.01) == "#000000"
    assert _show.clearance_colour(0.0) == _show.clearance_colour(0.049) == "#d62728"
    assert _show.clearance_colour(0.05) == "#ff7f0e"
    assert _show.clearance_colour(5.0) == "#1f77b4"
    assert _show.clearance_colour(math.nan) == "#808080"
    assert _show._clearance({"clearance": "x"}) == (pytest.approx(math.nan, nan_ok=True), None)


def test_show_rejects_a_file_that_is_no_plan(tmp_path, capsys):
    bad = tmp_path / "x.json"
    bad.write_text('{"schema": "something/else"}')
    assert main(["show", str(bad), "--out", str(tmp_path / "p.png")]) == 2
    assert "not an afford_jax plan" in capsys.readouterr().err
