"""Support affordances on hand-made primitives: expected semantics, references, degenerate input."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from afford_jax.affordance import (
    AffordanceParams,
    expectation,
    make_grid,
    pack_primitives,
    sample_beliefs,
    support_affordances,
    support_belief,
    yaw_angles,
)
from afford_jax.affordance._geometry import polygon_signed_distance, polygon_signed_distance_by_id
from afford_jax.bench.baselines import sample_beliefs_numpy
from afford_jax.scene import Primitive


def plane(center, normal, u, boundary):
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    u = np.asarray(u, float)
    u -= n * (u @ n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    b = np.asarray(boundary, float)
    ext = b.max(0) - b.min(0) if len(b) else np.zeros(2)
    return Primitive(
        normal=n, centroid=np.asarray(center, float), basis=np.stack([u, v]), extents=ext,
        boundary=b, n_inliers=100, area=float(ext[0] * ext[1]),
    )  # fmt: skip


def rect(center, normal, u, lu, lv):
    b = [[-lu / 2, -lv / 2], [lu / 2, -lv / 2], [lu / 2, lv / 2], [-lu / 2, lv / 2]]
    return plane(center, normal, u, b)


tilt = math.radians(30)
SCENE = {
    "floor": rect([4.5, 0, 0], [0, 0, 1], [1, 0, 0], 9.5, 2.8),
    "table": rect([2.5, 0.75, 0.75], [0, 0, 1], [1, 0, 0], 1.6, 0.7),
    "wall": rect([4.5, 1.4, 1.0], [0, -1, 0], [1, 0, 0], 9.5, 2.0),
    "apron": rect([2.5, 0.4, 0.65], [0, -1, 0], [1, 0, 0], 1.6, 0.12),
    "ramp": rect([7.0, -0.6, 0.25], [0, -math.sin(tilt), math.cos(tilt)], [1, 0, 0], 1.5, 1.0),
}
NAMES = list(SCENE)


@pytest.fixture(scope="module")
def clouds():
    prims = list(SCENE.values())
    return {eff: support_affordances(prims, eff) for eff in ("hand", "foot")}


def _per_primitive(cloud):
    return {name: cloud.expectation[cloud.primitive == i] for i, name in enumerate(NAMES)}


def test_hand_on_table_tops_foot_on_floor(clouds):
    hand, foot = _per_primitive(clouds["hand"]), _per_primitive(clouds["foot"])
    assert len(hand["table"]) > 0 and hand["table"].max() > 0.75
    assert len(hand["floor"]) == 0  # the hand's working height excludes the floor
    assert len(foot["floor"]) > 0.9 * len(clouds["foot"].points)
    assert foot["floor"].max() > 0.75
    for eff in (hand, foot):
        for name in ("wall", "apron", "ramp"):
            assert len(eff[name]) == 0, name


def test_stats_are_table_i_columns(clouds):
    st = clouds["hand"].stats
    assert {"affordance_s", "sampling_size", "point_cloud_s"} <= set(st)
    assert st["sampling_size"] == st["n_positions"] * AffordanceParams.load().n_yaw
    assert st["n_points"] == len(clouds["hand"].points)


def _flat_rotations(prim_arrays, pid, yaw):
    basis = np.asarray(prim_arrays.basis)[pid]
    n = np.asarray(prim_arrays.normal)[pid]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    xe = c * basis[:, 0] + s * basis[:, 1]
    ye = -s * basis[:, 0] + c * basis[:, 1]
    return np.stack([xe, ye, n], axis=-1).astype(np.float32)


def _e_at(prims, effector, pid, pos, yaw=None):
    ap = AffordanceParams.load()
    pa = pack_primitives(prims)
    pid = np.asarray(pid, np.int32)
    yaw = np.zeros(len(pid)) if yaw is None else yaw
    rot = _flat_rotations(pa, pid, yaw)
    m = support_belief(
        pa,
        jnp.asarray(pid),
        jnp.asarray(pos, jnp.float32),
        jnp.asarray(rot),
        ap.belief_params(effector),
    )
    return np.asarray(expectation(m))


@pytest.mark.slow
def test_walls_fronts_ramp_low_and_edge_below_centre():
    prims = list(SCENE.values())
    k = {n: i for i, n in enumerate(NAMES)}
    centres = np.array([p.centroid for p in prims], np.float32)
    for eff in ("hand", "foot"):
        e = _e_at(prims, eff, list(range(len(prims))), centres)
        assert e[k["wall"]] < 0.2 and e[k["apron"]] < 0.2 and e[k["ramp"]] < 0.2
    t = SCENE["table"]
    near_edge = t.centroid + np.array([0.0, 0.35 - 0.06, 0.0])  # 6 cm from the long edge
    e = _e_at(prims, "hand", [k["table"]] * 2, np.stack([t.centroid, near_edge]))
    assert e[1] < e[0] - 0.2


@pytest.mark.slow
def test_kernel_equals_general_belief_and_numpy_reference():
    prims = [
        SCENE["table"],
        SCENE["apron"],
        plane(
            [0, 0, 0.8], [0, 0, 1], [1, 0, 0], [[0, 0], [0.6, 0], [0.6, 0.3], [0.3, 0.1], [0, 0.3]]
        ),
    ]
    ap = AffordanceParams.load()
    bp = ap.belief_params("hand")
    pa = pack_primitives(prims)
    grid, n = make_grid(pa, len(prims), 0.02)
    yaws = jnp.asarray(yaw_angles(ap.n_yaw))
    out = sample_beliefs(pa, grid, yaws, bp, capacity=4096)
    e_k = np.asarray(out.expectation)[:n]
    pos_np, e_np, sample_np = sample_beliefs_numpy(pa, grid, np.asarray(yaws), bp)
    # Grid positions exactly on an edge may fall either side in float32; all others must agree.
    differ = np.asarray(out.sample)[:n] != sample_np
    on_edge = np.zeros(n, bool)
    for i, p in enumerate(prims):
        mine = np.asarray(out.primitive)[:n] == i
        shp = Polygon(np.asarray(pa.vertices)[i, : int(np.asarray(pa.edge_mask)[i].sum())])
        uv = (pos_np[mine] - p.centroid) @ np.asarray(pa.basis)[i].T
        on_edge[mine] = [shp.exterior.distance(Point(q)) < 1e-5 for q in uv]
    assert not np.any(differ & ~on_edge)
    # float32 kernel vs float64 numpy on geometry of metres: E is linear in the clearance (slope 1/0.03 m)
    np.testing.assert_allclose(e_k[~differ], e_np[~differ], atol=2e-4)
    np.testing.assert_allclose(np.asarray(out.position)[:n], pos_np, atol=1e-5)
    # the sampling kernel's E equals the general belief function at the best yaw of each sample
    sel = np.nonzero(np.asarray(out.sample)[:n])[0]
    pid = np.asarray(out.primitive)[sel]
    yaw = np.asarray(yaws)[np.asarray(out.best_yaw)[sel]]
    e_g = _e_at(prims, "hand", pid, np.asarray(out.position)[sel], yaw)
    # Equidistant to two edges (a corner's bisector), the nearest edge is a float32 tie: skip those.
    tie = np.zeros(len(sel), bool)
    for j, (i, q) in enumerate(zip(pid, np.asarray(out.position)[sel], strict=True)):
        verts = np.asarray(pa.vertices)[i, : int(np.asarray(pa.edge_mask)[i].sum())]
        uv = Point((q - prims[i].centroid) @ np.asarray(pa.basis)[i].T)
        ring = np.vstack([verts, verts[:1]])
        d = sorted(LineString(ring[k : k + 2]).distance(uv) for k in range(len(verts)))
        tie[j] = d[1] - d[0] < 1e-4
    # same float32 formulas, evaluated from world coordinates instead of plane coordinates
    np.testing.assert_allclose(e_g[~tie], e_k[sel][~tie], atol=2e-4)


@pytest.mark.slow
def test_polygon_signed_distance_matches_shapely():
    poly = np.array([[0, 0], [1.0, 0], [1.0, 0.6], [0.5, 0.2], [0.0, 0.6]])
    pa = pack_primitives([plane([0, 0, 0], [0, 0, 1], [1, 0, 0], poly)])
    rng = np.random.default_rng(0)
    uv = rng.uniform([-0.2, -0.2], [1.2, 0.8], (500, 2)).astype(np.float32)
    sd, _ = polygon_signed_distance(
        jnp.asarray(uv), jnp.repeat(pa.vertices[:1], 500, 0), jnp.repeat(pa.edge_mask[:1], 500, 0)
    )
    shp = Polygon(poly)
    ref = np.array(
        [(1 if shp.contains(Point(p)) else -1) * shp.exterior.distance(Point(p)) for p in uv]
    )
    # float32 coordinates of order 1 m
    np.testing.assert_allclose(np.asarray(sd), ref, atol=1e-5)
    sd2, _ = polygon_signed_distance_by_id(
        jnp.asarray(uv), jnp.zeros(500, jnp.int32), pa.vertices, pa.edge_mask
    )
    np.testing.assert_allclose(np.asarray(sd2), ref, atol=1e-5)  # same float32 tolerance


def test_sampling_size_matches_shapely_count():
    tri = plane([0, 0, 0], [0, 0, 1], [1, 0, 0], [[0, 0], [1.0, 0.013], [0.31, 0.77]])
    ap = AffordanceParams.load()
    pa = pack_primitives([tri])
    grid, n = make_grid(pa, 1, ap.spacing)
    out = sample_beliefs(
        pa, grid, jnp.asarray(yaw_angles(ap.n_yaw)), ap.belief_params("hand"), capacity=4096
    )
    uv = np.asarray(out.position)[:n, :2]
    ref = sum(Polygon(np.asarray(tri.boundary)).covers(Point(p)) for p in uv)
    assert int(np.asarray(out.sample).sum()) == ref


DEGENERATE = [
    plane([1, 1, 0.5], [0, 0, 1], [1, 0, 0], [[0.1, 0.1]] * 4),  # zero area
    plane([1, 1, 0.5], [0, 0, 1], [1, 0, 0], [[0, 0], [0.5, 0], [1.0, 0]]),  # collinear boundary
    Primitive(
        normal=np.array([np.nan, 0, 1.0]),
        centroid=np.zeros(3),
        basis=np.eye(3)[:2],
        extents=np.ones(2),
        boundary=np.array([[0, 0], [1, 0], [0, 1.0]]),
        n_inliers=3,
    ),  # fmt: skip
    plane([0, 0, 0], [0, 0, 1], [1, 0, 0], np.zeros((0, 2))),  # empty boundary
]


@pytest.mark.slow
def test_degenerate_primitives_well_defined():
    prims = [*DEGENERATE, SCENE["table"]]
    for eff in ("hand", "foot"):
        cloud = support_affordances(prims, eff)
        assert np.all(np.isfinite(cloud.expectation)) and np.all(
            (cloud.expectation >= 0) & (cloud.expectation <= 1)
        )
        assert np.all(cloud.primitive == len(DEGENERATE))  # only the table carries support
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 2, (8, 3)).astype(np.float32)
    pos[0] = np.nan
    pa = pack_primitives(prims)
    bp = AffordanceParams.load().belief_params("hand")
    rot = jnp.asarray(np.repeat(np.eye(3, dtype=np.float32)[None], 8, 0))
    for k in range(len(prims)):
        pid = jnp.full((8,), k, jnp.int32)
        e = np.asarray(expectation(support_belief(pa, pid, jnp.asarray(pos), rot, bp)))
        assert np.all(np.isfinite(e)) and np.all((e >= 0) & (e <= 1))
        grad = jax.grad(lambda p, pid=pid: expectation(support_belief(pa, pid, p, rot, bp)).sum())(
            jnp.asarray(pos)
        )
        assert np.all(np.isfinite(np.asarray(grad)))


def test_empty_and_bad_input():
    empty = support_affordances([], "foot")
    assert empty.points.shape == (0, 3) and empty.stats["sampling_size"] == 0
    with pytest.raises(ValueError, match="hand"):
        support_affordances([SCENE["table"]], "head")
    with pytest.raises(ValueError, match="lam"):
        support_affordances([SCENE["table"]], "hand", lam=float("nan"))
    with pytest.raises(ValueError, match="Primitive"):
        support_affordances([SCENE["table"], "floor"], "hand")
    with pytest.raises(ValueError, match="does not exist"):
        support_affordances([SCENE["table"]], "hand", params="/nonexistent/params.yaml")


def test_deterministic_and_lambda_monotone(clouds):
    prims = list(SCENE.values())
    again = support_affordances(prims, "hand")
    np.testing.assert_array_equal(again.points, clouds["hand"].points)
    np.testing.assert_array_equal(again.expectation, clouds["hand"].expectation)
    lam = float(np.median(again.expectation))
    strict = support_affordances(prims, "hand", lam=lam)
    assert len(strict.points) < len(again.points) and np.all(strict.expectation > lam)
