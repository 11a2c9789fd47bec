"""Scene distance field against scipy's cKDTree: exact node values, interpolation bounds, outliers, shapes."""

from __future__ import annotations

import math
import tracemalloc

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from afford_jax.collision._field import (
    LOOKUP_CHUNK,
    build_distance_field,
    empty_field,
    field_distance,
    isolated_points,
)
from afford_jax.scene import capture, parse_scenario

lookup = jax.jit(field_distance)
Q = 4096  # query batch of most tests: one compiled shape per field bucket
# float32 world coordinates of a few metres and float32 distances: ~1e-6 m rounding.
F32 = 1e-5


def _exact(points, x, trunc):
    """Reference: distance from ``x`` to the nearest of ``points``, truncated (float64)."""
    if len(points) == 0:
        return np.full(len(x), trunc)
    d, _ = cKDTree(points).query(x)
    return np.minimum(d, trunc)


def _box_surface(rng, n, size, centre, rot):
    """``n`` points uniform on the surface of a box of ``size`` (rotated, then moved to ``centre``)."""
    size = np.asarray(size, float)
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]])
    axis = rng.choice(3, n, p=areas / areas.sum())
    local = rng.uniform(-0.5, 0.5, (n, 3)) * size
    side = rng.choice([-0.5, 0.5], n)
    local[np.arange(n), axis] = side * size[axis]
    return local @ rot.T + centre


def _plane(rng, n, size, centre, rot):
    local = np.c_[rng.uniform(-0.5, 0.5, (n, 2)) * size, np.zeros(n)]
    return local @ rot.T + centre


def _random_cloud(seed):
    """2-4 boxes and planes of random sizes, orientations and positions in a 3 m cube, 2 mm noise."""
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(rng.integers(2, 5)):
        rot = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        centre = rng.uniform(0.5, 2.5, 3)
        if rng.random() < 0.5:
            size = rng.uniform(0.2, 1.2, 3)
            parts.append(_box_surface(rng, 4000, size, centre, rot))
        else:
            parts.append(_plane(rng, 3000, rng.uniform(0.3, 2.0, 2), centre, rot))
    pts = np.vstack(parts)
    return pts + rng.normal(0.0, 0.002, pts.shape), [len(p) for p in parts]


def _node_xyz(field, ijk):
    """World positions of nodes ``ijk (K, 3)``, as the build computes them (float64)."""
    cell = 1.0 / float(np.float32(field.inv_cell))
    return np.asarray(field.origin, np.float64) + ijk * cell


def _rows(field, ijk):
    _, ny, nz = np.asarray(field.dims)
    return (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]


def _grid_box(field):
    dims = np.asarray(field.dims)
    lo = np.asarray(field.origin, np.float64)
    return lo, lo + (dims - 1) / float(field.inv_cell)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nodes_exact_and_lookup_bound(seed):
    pts, _ = _random_cloud(seed)
    trunc = 0.25
    field, stats = build_distance_field(pts, cell=0.03, trunc=trunc, outliers=False)
    assert stats["points_kept"] == len(pts) and stats["outliers_dropped"] == 0
    rng = np.random.default_rng(100 + seed)
    dims = np.asarray(field.dims)
    # Every stored node value is the exact truncated distance (float32 storage of <= 0.25 m).
    ijk = rng.integers(0, dims, (20000, 3))
    stored = np.asarray(field.values)[_rows(field, ijk), 0]
    np.testing.assert_allclose(stored, _exact(pts, _node_xyz(field, ijk), trunc), atol=1e-7)
    # Interpolation error <= cell * sqrt(3) / 2: the lookup is a convex combination of the corner
    # values, each within |x - corner| of the (1-Lipschitz, truncated) distance at x, and the
    # weighted mean of |x - corner| is at most sqrt(sum_a f_a (1 - f_a)) * cell <= sqrt(3)/2 * cell.
    lo, hi = _grid_box(field)
    near = pts[rng.integers(0, len(pts), Q // 2)] + rng.normal(0.0, 0.05, (Q // 2, 3))
    x = np.vstack([rng.uniform(lo, hi, (Q // 2, 3)), near]).astype(np.float32)
    got = np.asarray(lookup(field, x))[:, 0]
    err = np.abs(got - _exact(pts, x.astype(np.float64), trunc))
    bound = stats["cell"] * math.sqrt(3) / 2
    assert err.max() <= bound + F32
    assert np.median(err) < 0.1 * bound  # most points are not at a kink: far below the bound


@pytest.mark.slow
def test_tight_near_a_plane():
    # A 2 m x 2 m plane sampled on a 5 mm lattice, at a random pose, no noise.
    rng = np.random.default_rng(7)
    rot = Rotation.random(random_state=3).as_matrix()
    centre = np.array([1.3, 1.1, 0.9])
    s = 0.005
    g = np.arange(-1.0, 1.0 + s / 2, s)
    uv = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    pts = np.c_[uv, np.zeros(len(uv))] @ rot.T + centre
    cell, trunc = 0.03, 0.25
    field, _ = build_distance_field(pts, cell=cell, trunc=trunc, outliers=False)
    # Points over the plane's inner 1 m x 1 m at |h| in [3 cell, trunc - 2 cell]: the 8 corners
    # (within cell * sqrt(3) of x) lie on one side of the plane, 3.8-24.2 cm from it, below
    # trunc: there the distance to the plane is linear and trilinear interpolation reproduces
    # it. The nearest lattice point is <= s / sqrt(2) sideways, adding <= s^2 / (4 |h|) = 0.16 mm
    # at the corners: 1 mm holds with room for float32 (measured: 0.06 mm).
    n = Q
    h_min = 3 * cell
    h = rng.uniform(h_min, trunc - 2 * cell, n) * rng.choice([-1.0, 1.0], n)
    local = np.c_[rng.uniform(-0.5, 0.5, (n, 2)), h]
    x = (local @ rot.T + centre).astype(np.float32)
    got = np.asarray(lookup(field, x))[:, 0]
    exact = _exact(pts, x.astype(np.float64), trunc)
    np.testing.assert_allclose(exact, np.abs(h), atol=s**2 / (4 * h_min) + F32)
    assert np.abs(got - exact).max() < 1e-3


def test_truncation_and_outside():
    pts, _ = _random_cloud(3)
    trunc = 0.15
    field, _ = build_distance_field(pts, cell=0.04, trunc=trunc, outliers=False)
    values = np.asarray(field.values)
    assert values.max() <= np.float32(trunc) and values.min() >= 0.0
    lo, hi = _grid_box(field)
    rng = np.random.default_rng(0)
    x = rng.uniform(lo, hi, (Q, 3))
    exact = _exact(pts, x, trunc)
    got = np.asarray(lookup(field, x.astype(np.float32)))[:, 0]
    # Beyond trunc + cell * sqrt(3) every corner is at trunc: the lookup reads trunc exactly.
    far = _exact(pts, x, np.inf) > trunc + 0.04 * math.sqrt(3)
    assert far.sum() > 100 and np.all(got[far] == np.float32(trunc))
    assert np.abs(got - exact).max() <= 0.04 * math.sqrt(3) / 2 + F32
    # Outside the grid (by a millimetre or by kilometres) and non-finite points read trunc.
    out = np.array(
        [lo - 1e-3, hi + 1e-3, [lo[0] - 1e-3, *((lo + hi) / 2)[1:]], [1e9, 0, 0], [-1e30, 0, 0]]
    )
    bad = np.array([[np.nan, 1.0, 1.0], [1.0, np.inf, 1.0], [-np.inf, -np.inf, np.nan]])
    x2 = np.zeros((Q, 3), np.float32)
    x2[: len(out) + len(bad)] = np.vstack([out, bad])
    got2 = np.asarray(lookup(field, x2))[: len(out) + len(bad), 0]
    np.testing.assert_array_equal(got2, np.float32(trunc))
    # Their gradient is zero, and finite everywhere.
    grad = jax.jit(jax.grad(lambda p: field_distance(field, p).sum()))(jnp.asarray(x2))
    grad = np.asarray(grad)
    assert np.all(np.isfinite(grad)) and np.all(grad[: len(out) + len(bad)] == 0.0)
    # The last node of each axis is inside (the box is closed).
    corner = hi.astype(np.float32) - 1e-6
    d_corner = float(np.asarray(lookup(field, np.tile(corner, (Q, 1))))[0, 0])
    assert abs(d_corner - _exact(pts, corner[None].astype(np.float64), trunc)[0]) <= 0.02


@pytest.mark.slow
def test_channels_match_per_subset_ckdtree():
    pts, sizes = _random_cloud(4)
    rng = np.random.default_rng(1)
    part = np.repeat(np.arange(len(sizes)), sizes)
    masks = [
        np.ones(len(pts), bool),
        part == 0,
        rng.random(len(pts)) < 0.3,
        np.zeros(len(pts), bool),
    ]
    trunc = 0.25
    field, stats = build_distance_field(pts, trunc=trunc, subsets=masks, outliers=False)
    assert field.values.shape[1] == 4 and stats["channels"] == 4
    dims = np.asarray(field.dims)
    ijk = rng.integers(0, dims, (20000, 3))
    stored = np.asarray(field.values)[_rows(field, ijk)]
    lo, hi = _grid_box(field)
    x = np.vstack([rng.uniform(lo, hi, (Q // 2, 3)), pts[rng.integers(0, len(pts), Q // 2)]])
    x = (x + rng.normal(0, 0.02, x.shape)).astype(np.float32)
    got = np.asarray(lookup(field, x))
    bound = stats["cell"] * math.sqrt(3) / 2
    for c, m in enumerate(masks):
        # Nodes exact per channel, lookups within the interpolation bound (as for one channel).
        np.testing.assert_allclose(
            stored[:, c], _exact(pts[m], _node_xyz(field, ijk), trunc), atol=1e-7
        )
        assert np.abs(got[:, c] - _exact(pts[m], x.astype(np.float64), trunc)).max() <= bound + F32
    assert np.all(stored[:, 3] == np.float32(trunc))  # an empty subset is free space


@pytest.fixture(scope="module")
def board_scene():
    """A hallway with a 4 cm board standing across the path, seen from the front by a simulated capture."""
    sc = parse_scenario(
        {
            "name": "board",
            "start": [0.5, 0.0],
            "distances": [1.0],
            "hallway": {"center": [2.0, 0.0], "length": 4.0, "width": 2.4, "wall_height": 2.4},
            "boxes": [{"center": [2.6, 0.0, 0.8], "size": [0.04, 1.0, 1.2]}],
        }
    )
    return capture(sc, seed=0)


def test_thin_board_is_detected(board_scene):
    pts = board_scene
    field, stats = build_distance_field(pts, z_range=(-0.2, 2.4))
    on_board = (np.abs(pts[:, 0] - 2.6) < 0.06) & (np.abs(pts[:, 1]) < 0.5) & (pts[:, 2] > 0.2)
    assert on_board.sum() > 5000
    kept = ~isolated_points(pts)
    assert kept[on_board].mean() > 0.999  # the board's points survive the outlier filter
    # Only the front face (x = 2.58) is seen, with ~1 cm depth noise. A sphere centred inside the
    # board (2 cm behind the face) reads < 3.5 cm (measured 2.7), one 1 cm behind the board (5 cm
    # behind the face) < 6 cm (measured 4.9): any sphere of radius >= 6 cm there collides.
    rng = np.random.default_rng(2)
    yz = np.c_[rng.uniform(-0.45, 0.45, Q), rng.uniform(0.25, 1.35, Q)]
    inside = np.c_[np.full(Q, 2.6), yz].astype(np.float32)
    behind = np.c_[np.full(Q, 2.63), yz].astype(np.float32)
    assert np.asarray(lookup(field, inside)).max() < 0.035
    assert np.asarray(lookup(field, behind)).max() < 0.06


def test_scattered_outliers_dropped_surfaces_kept(board_scene):
    clean = board_scene
    rng = np.random.default_rng(5)
    lo, hi = clean.min(axis=0), clean.max(axis=0)
    n_out = int(0.03 * len(clean))  # a cheap sensor: 3 % of the points anywhere in the room
    stray = rng.uniform(lo, hi, (n_out, 3))
    pts = np.vstack([clean, stray])
    field, stats = build_distance_field(pts, z_range=(-0.2, 2.4))
    kept = ~isolated_points(pts)
    assert stats["outliers_dropped"] == int((~kept).sum())
    assert stats["points_kept"] == int(kept.sum())
    # Surface points stay: the whole clean cloud but a handful (sparse grazing returns).
    assert kept[: len(clean)].mean() > 0.999
    # The walls' open ends (x = -0.1 and 4.1) and the board's outline keep their points too.
    ends = np.abs(clean[:, 0] - 2.0) > 2.07
    outline = (np.abs(clean[:, 0] - 2.6) < 0.06) & (
        (np.abs(np.abs(clean[:, 1]) - 0.5) < 0.03) | (np.abs(clean[:, 2] - 1.4) < 0.03)
    )
    assert ends.sum() > 100 and kept[: len(clean)][ends].mean() > 0.99
    assert outline.sum() > 100 and kept[: len(clean)][outline].mean() > 0.99
    # Strays more than 10 cm from every surface point are dropped: at this density (~230 per m^3)
    # a stray has ~0.45 others in its 12.5 cm voxel window, 5 or more with probability ~1e-4.
    d_clean, _ = cKDTree(clean).query(stray)
    isolated = d_clean > 0.10
    assert isolated.sum() > 0.5 * n_out
    assert kept[len(clean) :][isolated].mean() < 0.005
    # No phantom obstacles: at the dropped strays' own positions (>= 10 cm from any surface) the
    # field reads >= 5 cm (a kept stray there would read <= cell * sqrt(3) / 2 = 2.6 cm).
    x = stray[isolated][:Q]
    x = np.vstack([x, np.zeros((Q - len(x), 3))]).astype(np.float32)
    got = np.asarray(lookup(field, x))[: isolated.sum(), 0]
    assert (got < 0.05).mean() < 0.005


def test_outlier_counts_dense_and_sparse_agree(board_scene, monkeypatch):
    import afford_jax.collision._field as field_module

    rng = np.random.default_rng(6)
    pts = np.vstack([board_scene, rng.uniform(-0.2, 4.2, (3000, 3))])
    dense = isolated_points(pts)
    monkeypatch.setattr(field_module, "_OUTLIER_DENSE_MAX", 0)  # the path of very large boxes
    np.testing.assert_array_equal(isolated_points(pts), dense)
    assert 2500 < dense.sum() < 3100


def _room(length, width, height, seed):
    """Floor, walls and ceiling of a box room, 20k points, 3 mm noise."""
    rng = np.random.default_rng(seed)
    pts = _box_surface(rng, 20000, (length, width, height), np.array([0, 0, height / 2]), np.eye(3))
    return pts + rng.normal(0, 0.003, pts.shape)


@pytest.mark.slow
def test_similar_scenes_share_a_shape_and_a_compilation():
    traces = []

    @jax.jit
    def f(field, x):
        traces.append(1)  # runs once per trace
        return field_distance(field, x)

    a, sa = build_distance_field(_room(4.0, 2.5, 2.4, 0))
    b, sb = build_distance_field(_room(4.3, 2.6, 2.3, 1))
    assert sa["shape"] != sb["shape"]
    assert a.values.shape == b.values.shape
    x = np.zeros((Q, 3), np.float32)
    f(a, x)
    f(b, x)
    # A scene without points, padded to the same rows, shares the compilation too.
    f(empty_field(1, rows=a.values.shape[0]), x)
    assert len(traces) == 1  # origin, cell, dims and trunc are traced: no retrace


def test_cell_budget_coarsens():
    pts = _room(4.0, 3.0, 2.4, 2)
    field, stats = build_distance_field(pts, max_cells=2**16, outliers=False)
    assert field.values.shape[0] <= 2**16
    assert 0.03 < stats["cell"] <= 0.1
    assert math.isclose(1.0 / float(field.inv_cell), stats["cell"], rel_tol=1e-6)
    rng = np.random.default_rng(0)
    lo, hi = _grid_box(field)
    x = rng.uniform(lo, hi, (Q, 3)).astype(np.float32)
    err = np.abs(np.asarray(lookup(field, x))[:, 0] - _exact(pts, x.astype(np.float64), 0.25))
    assert err.max() <= stats["cell"] * math.sqrt(3) / 2 + F32  # the bound of the cell used


def test_centimetre_cloud_refused():
    pts = _room(4.0, 3.0, 2.4, 3) * 100.0  # the same room in centimetres
    tracemalloc.start()
    with pytest.raises(ValueError, match="centimetres"):
        build_distance_field(pts)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20 * 2**20  # refused before anything scales with the box (the cloud is 0.5 MB)
    with pytest.raises(ValueError, match="max_cells"):
        build_distance_field(pts[:10], bounds=((0, 0, 0), (400, 300, 240)))
    # A few far-away stray points do not count: the box that matters is the bulk's.
    far = np.vstack([_room(4.0, 3.0, 2.4, 3), [[500.0, 0, 0], [0, -800.0, 3.0]]])
    field, stats = build_distance_field(far)
    assert stats["outliers_dropped"] >= 2 and stats["cell"] == 0.03


@pytest.mark.slow
@pytest.mark.parametrize("shape", [(), (0,), (5,), (3, 1, 2), (LOOKUP_CHUNK + 5,)])
def test_batch_shapes_and_chunks(shape):
    pts, _ = _random_cloud(5)
    field, _ = build_distance_field(
        pts, subsets=[np.ones(len(pts), bool), np.arange(len(pts)) % 2 == 0]
    )
    lo, hi = _grid_box(field)
    rng = np.random.default_rng(3)
    x = rng.uniform(lo - 0.1, hi + 0.1, (*shape, 3)).astype(np.float32)
    got = np.asarray(jax.jit(field_distance)(field, x))
    assert got.shape == (*shape, 2)
    flat, got = x.reshape(-1, 3), got.reshape(-1, 2)
    if not len(flat):
        return
    # The same points looked up Q at a time (below LOOKUP_CHUNK: no lax.map) give the same values,
    # and both channels are within the interpolation bound of cKDTree.
    ref = np.concatenate(
        [np.asarray(lookup(field, np.resize(flat[i : i + Q], (Q, 3))))[: len(flat[i : i + Q])]
         for i in range(0, len(flat), Q)]
    )  # fmt: skip
    np.testing.assert_allclose(got, ref, atol=1e-6)
    bound = 0.03 * math.sqrt(3) / 2 + F32
    assert np.abs(got[:, 0] - _exact(pts, flat.astype(np.float64), 0.25)).max() <= bound
    assert np.abs(got[:, 1] - _exact(pts[::2], flat.astype(np.float64), 0.25)).max() <= bound


def test_empty_scenes():
    x = np.random.default_rng(0).uniform(-1, 1, (Q, 3)).astype(np.float32)
    e = empty_field(2, trunc=0.3)
    assert e.values.shape == (4096, 2)
    np.testing.assert_array_equal(np.asarray(lookup(e, x)), np.float32(0.3))
    field, stats = build_distance_field(np.zeros((0, 3)), trunc=0.3)
    assert stats["points_kept"] == 0
    np.testing.assert_array_equal(np.asarray(lookup(field, x)), np.float32(0.3))
    # Nothing but isolated points: all dropped, the scene is free space.
    stray = np.random.default_rng(1).uniform(0, 5, (200, 3))
    field, stats = build_distance_field(stray, trunc=0.3)
    assert stats["outliers_dropped"] == 200
    np.testing.assert_array_equal(np.asarray(lookup(field, x)), np.float32(0.3))


def test_z_range_clips_the_grid_but_not_the_points():
    pts = _room(4.0, 3.0, 2.6, 4)  # ceiling at 2.6, above the band
    trunc = 0.25
    field, stats = build_distance_field(pts, trunc=trunc, z_range=(-0.2, 2.4), outliers=False)
    lo, hi = _grid_box(field)
    assert lo[2] >= -0.2 - 1e-6 and hi[2] <= 2.4 + stats["cell"]
    rng = np.random.default_rng(0)
    x = np.c_[rng.uniform(-1.5, 1.5, (Q, 2)), rng.uniform(2.2, hi[2], Q)].astype(np.float32)
    got = np.asarray(lookup(field, x))[:, 0]
    # The ceiling, outside the grid, still counts at the band's top (2.6 - z < trunc there).
    np.testing.assert_allclose(
        got, _exact(pts, x.astype(np.float64), trunc), atol=stats["cell"] * math.sqrt(3) / 2
    )
    assert got.min() < 0.25
    above = np.asarray(lookup(field, np.tile([[0.0, 0.0, 2.5]], (Q, 1)).astype(np.float32)))
    assert np.all(above == np.float32(trunc))  # above the band: outside the grid, free


def test_bad_inputs():
    pts = _room(2.0, 2.0, 2.0, 5)
    for kw in ({"cell": 0}, {"trunc": -1}, {"cell": float("nan")}, {"max_cells": 10},
               {"bounds": ((0, 0, 0), (1, 1))}, {"bounds": ((0, 0, 0), (0, 1, 1))},
               {"z_range": (1.0, 0.5)}, {"subsets": []},
               {"subsets": [np.ones(len(pts))]}, {"subsets": [np.ones(3, bool)]}):  # fmt: skip
        with pytest.raises(ValueError):
            build_distance_field(pts, **kw)
    with pytest.raises(ValueError):
        build_distance_field(pts[:, :2])
    field, _ = build_distance_field(pts)
    for x in (np.zeros(3)[0], np.zeros((4, 2))):
        with pytest.raises(ValueError, match="shape"):
            field_distance(field, x)
    # Non-finite points are dropped and counted, not propagated.
    bad = np.vstack([pts, [[np.nan, 0, 0], [0, np.inf, 0]]])
    field, stats = build_distance_field(bad)
    assert stats["nonfinite_dropped"] == 2 and np.all(np.isfinite(np.asarray(field.values)))
