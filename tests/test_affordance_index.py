"""Grid index radius queries against scipy's cKDTree.query_ball_point."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_jax.affordance import build_index, radius_query, radius_query_jit
from afford_jax.bench.baselines import radius_query_ckdtree

M = 16


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(0)
    # a floor and a table top, as support clouds are: points on horizontal planes, plus some 3D scatter
    floor = np.c_[rng.uniform(0, 4, (6000, 2)), np.zeros(6000)]
    table = np.c_[rng.uniform([1, 1], [2.5, 1.7], (3000, 2)), np.full(3000, 0.75)]
    scatter = rng.uniform([0, 0, 0], [4, 2, 1.5], (1000, 3))
    pts = np.vstack([floor, table, scatter]).astype(np.float32)
    e = rng.uniform(0, 1, len(pts)).astype(np.float32)
    q = np.vstack([pts[rng.choice(len(pts), 200)] + rng.normal(0, 0.05, (200, 3)),
                   rng.uniform([-0.5, -0.5, -0.3], [4.5, 2.5, 1.8], (200, 3))]).astype(np.float32)  # fmt: skip
    return pts, e, q


def _check_against_ckdtree(pts, e, q, radius, res):
    tree = cKDTree(pts.astype(np.float64))
    lists = tree.query_ball_point(q.astype(np.float64), radius)
    idx, dist = np.asarray(res.idx), np.asarray(res.dist)
    count, mask = np.asarray(res.count), np.asarray(res.mask)
    for i, nb in enumerate(lists):
        nb = np.asarray(nb, np.int64)
        d = np.linalg.norm(pts[nb].astype(np.float64) - q[i], axis=1)
        # float32 distances: points within 1e-5 m of the sphere may fall either side
        assert abs(count[i] - len(nb)) <= np.sum(np.abs(d - radius) < 1e-5)
        order = np.lexsort((nb, d))
        k = min(len(nb), M)
        assert mask[i].sum() == min(count[i], M)
        assert np.all(idx[i, mask[i].sum() :] == -1)
        if not np.any(np.abs(d - radius) < 1e-5):
            np.testing.assert_array_equal(idx[i, :k], nb[order][:k])
            # float32 coordinates of a few metres
            np.testing.assert_allclose(dist[i, :k], d[order][:k], atol=2e-6)
            np.testing.assert_array_equal(np.asarray(res.expectation)[i, :k], e[nb[order][:k]])


@pytest.mark.parametrize("radius", [0.1, 0.25])
def test_matches_ckdtree(cloud, radius):
    pts, e, q = cloud
    index = build_index(pts, e, cell_size=0.25)
    assert index.stats["dropped"] == 0
    res = radius_query_jit(index, q, radius, max_candidates=M)
    _check_against_ckdtree(pts, e, q, radius, res)
    counts = np.asarray(res.count)
    assert counts.max() > M and (counts == 0).any()  # past capacity and empty both exercised


def test_scipy_path_agrees(cloud):
    pts, e, q = cloud
    index = build_index(pts, e, cell_size=0.25)
    a = radius_query_jit(index, q, 0.2, max_candidates=M)
    b = radius_query_ckdtree(pts, e, q, 0.2, max_candidates=M)
    np.testing.assert_array_equal(np.asarray(a.idx), b.idx)
    np.testing.assert_array_equal(np.asarray(a.count), b.count)


def test_ties_by_point_index():
    # a lattice: many points at exactly equal distances from a lattice query
    g = np.arange(-3, 4, dtype=np.float32) * 0.05
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    rng = np.random.default_rng(1)
    perm = rng.permutation(len(pts))
    pts = pts[perm]
    q = np.array([[0, 0, 0], [0.05, 0, 0], [0.025, 0.025, 0.0]], np.float32)
    index = build_index(pts, None, cell_size=0.1)
    res = radius_query_jit(index, q, 0.08, max_candidates=10)
    ref = radius_query_ckdtree(pts, None, q, 0.08, max_candidates=10)
    np.testing.assert_array_equal(np.asarray(res.idx), ref.idx)
    np.testing.assert_array_equal(np.asarray(res.count), ref.count)


@pytest.mark.parametrize("m", [1, 3, 5, 16])
def test_many_equal_distances_at_the_capacity(m):
    # more points share the M-th distance than the selection keeps (8 cube corners around a
    # cell-centred query, 6 faces around a lattice point, ...): the rest go by point index
    # (a lattice of 1/16 m and queries on a 1/32 m lattice: float32 distances are exact, the ties real)
    g = np.arange(-4, 5, dtype=np.float32) / 16
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pts = pts[np.random.default_rng(2).permutation(len(pts))]
    base = np.array([[0, 0, 0], [1, 1, 1], [2, 1, 0], [1, 0, 0]], np.float32) / 32
    # 300 queries: past one chunk, so both a chunk with ties and the batch's tail are answered
    q = np.vstack([base, np.tile(base, (74, 1)) + np.float32(1 / 16)])
    index = build_index(pts, None, cell_size=0.25)
    res = radius_query_jit(index, q, 0.2, max_candidates=m)
    ref = radius_query_ckdtree(pts, None, q, 0.2, max_candidates=m)
    assert np.max(ref.count) > 2 * m + 1
    np.testing.assert_array_equal(np.asarray(res.idx), ref.idx)
    np.testing.assert_array_equal(np.asarray(res.count), ref.count)
    np.testing.assert_allclose(np.asarray(res.dist), ref.dist, atol=2e-6)


def test_traced_inside_another_jit_and_radius_sweep_no_recompile(cloud):
    pts, e, q = cloud
    index = build_index(pts, e, cell_size=0.25)
    traces = []

    @jax.jit
    def planner_like(index, q, r):
        traces.append(1)
        res = radius_query(index, q, r, max_candidates=8)
        return jnp.where(res.mask, res.expectation + 1.0 - res.dist / r, -jnp.inf).max(
            -1
        ), res.count

    for r in (0.1, 0.15, 0.2):
        _, count = planner_like(index, jnp.asarray(q), jnp.float32(r))
        ref = cKDTree(pts).query_ball_point(q, r, return_length=True)
        # float32 vs float64 at the sphere
        assert np.abs(np.asarray(count) - ref).max() <= 1
    assert len(traces) == 1

    # a Python-float radius with a traced index: accepted (clamped in the kernel, not checked)
    count = jax.jit(lambda index, q: radius_query(index, q, 0.2, max_candidates=4).count)(index, q)
    ref = cKDTree(pts).query_ball_point(q, 0.2, return_length=True)
    assert np.abs(np.asarray(count) - ref).max() <= 1  # float32 vs float64 at the sphere


def test_jit_entry_runs_nested_in_a_callers_jit(cloud):
    # radius_query_jit carries XLA options at the top level; inside a caller's jit it traces
    # the plain query into the caller's kernel, with the same answers
    pts, e, q = cloud
    index = build_index(pts, e, cell_size=0.25)
    top = radius_query_jit(index, q, 0.2, max_candidates=M)
    inner = jax.jit(lambda i, x: radius_query_jit(i, x, 0.2, max_candidates=M))(index, q)
    for a, b in zip(jax.tree.leaves(top), jax.tree.leaves(inner), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_capped_cell_capacity_counts_dropped(cloud):
    pts, e, _ = cloud
    full = build_index(pts, e, cell_size=0.25)
    capped = build_index(pts, e, cell_size=0.25, cell_capacity=8)
    occupancy = np.diff(np.asarray(full.cell_start))
    assert int(capped.dropped) == int(np.maximum(occupancy - 8, 0).sum()) > 0
    # the capped index answers over the points it kept
    kept = np.asarray(capped.sorted_index)[: len(pts) - int(capped.dropped)]
    assert len(np.unique(kept)) == len(kept) and np.all(np.diff(np.asarray(capped.cell_start)) <= 8)


def test_dense_cloud_selection_matches_ckdtree():
    # the bench's density (uniform, ~84 points per ball of radius 0.2, M = 16): the selection past
    # the capacity decides every query
    rng = np.random.default_rng(3)
    pts = rng.uniform([0, 0, 0], [4, 4, 1], (40_000, 3)).astype(np.float32)
    e = rng.uniform(0, 1, len(pts)).astype(np.float32)
    q = np.vstack([rng.uniform([0, 0, 0], [4, 4, 1], (600, 3)),
                   rng.uniform([-0.3, -0.3, -0.3], [4.3, 4.3, 1.3], (100, 3))]).astype(np.float32)  # fmt: skip
    index = build_index(pts, e, cell_size=0.2)
    res = radius_query_jit(index, q, 0.2, max_candidates=M)
    ref = radius_query_ckdtree(pts, e, q, 0.2, max_candidates=M)
    assert np.median(ref.count) > 4 * M
    np.testing.assert_array_equal(np.asarray(res.count), ref.count)
    np.testing.assert_array_equal(np.asarray(res.idx), ref.idx)
    np.testing.assert_allclose(np.asarray(res.dist), ref.dist, atol=2e-6)
    np.testing.assert_array_equal(np.asarray(res.expectation), ref.expectation)
    _check_against_ckdtree(pts, e, q, 0.2, res)
    # a smaller traced radius over the same index: rows and x-cells the sphere cannot meet are skipped
    res = jax.jit(lambda i, q, r: radius_query(i, q, r, max_candidates=M))(
        index, q, jnp.float32(0.13)
    )
    ref = radius_query_ckdtree(pts, e, q, 0.13, max_candidates=M)
    np.testing.assert_array_equal(np.asarray(res.idx), ref.idx)
    np.testing.assert_array_equal(np.asarray(res.count), ref.count)


def test_bad_input_and_nan_queries(cloud):
    pts, e, q = cloud
    index = build_index(pts, e, cell_size=0.25)
    with pytest.raises(ValueError, match="reach"):
        radius_query(index, q, 0.5)
    with pytest.raises(ValueError, match="reach"):  # the jitted entry checks on the host too
        radius_query_jit(index, q, jnp.float32(0.5))
    with pytest.raises(ValueError, match="radius"):
        radius_query(index, q, float("nan"))
    with pytest.raises(ValueError, match="shape"):
        build_index(pts[:, :2])
    with pytest.raises(ValueError, match="non-finite"):
        build_index(np.array([[0, 0, np.nan]]))
    with pytest.raises(ValueError, match="cell_size"):
        build_index(pts, e, cell_size=0.0)
    with pytest.raises(ValueError, match="expectation"):
        build_index(pts, e[:5])
    bad = np.array([[np.nan, 0, 0], [1e30, 0, 0], [np.inf, 1, 1]], np.float32)
    res = radius_query_jit(index, bad, 0.2, max_candidates=4)
    assert np.all(np.asarray(res.count) == 0) and not np.asarray(res.mask).any()
    empty = build_index(np.zeros((0, 3)), None, cell_size=0.25)
    res = radius_query_jit(empty, q[:3], 0.2, max_candidates=4)
    assert np.all(np.asarray(res.idx) == -1)


def _ranked_reference(pts, e, q, radius, m):
    """Algorithm 3's ranking from cKDTree neighbour lists: (score desc, index asc), float64."""
    tree = cKDTree(pts.astype(np.float64))
    out, ambiguous = [], []
    for i, nb in enumerate(tree.query_ball_point(q.astype(np.float64), radius)):
        nb = np.asarray(nb, np.int64)
        d = np.linalg.norm(pts[nb].astype(np.float64) - q[i], axis=1)
        score = e[nb].astype(np.float64) + (1.0 - d / radius)
        order = np.lexsort((nb, -score))
        out.append(nb[order][:m])
        # float32 kernels: a point within 1e-5 m of the sphere, or two scores within 1e-5 of
        # each other around the cut, may rank either way
        s = np.sort(score)[::-1]
        near_tie = len(s) > 1 and np.min(np.abs(np.diff(s[: m + 1]))) < 1e-5
        ambiguous.append(bool(np.any(np.abs(d - radius) < 1e-5) or near_tie))
    return out, np.array(ambiguous)


@pytest.mark.slow
@pytest.mark.parametrize("m", [1, 8])
def test_ranked_query_matches_sorted_scores(cloud, m):
    from afford_jax.affordance import ranked_query

    pts, e, q = cloud
    q = np.vstack([q, np.full((2, 3), np.nan, np.float32)])
    index = build_index(pts, e, cell_size=0.25)
    res = jax.jit(lambda i, q, r: ranked_query(i, q, r, max_candidates=m))(
        index, q, jnp.float32(0.25)
    )
    want, ambiguous = _ranked_reference(pts, e, q[:-2], 0.25, m)
    idx, mask, score = np.asarray(res.idx), np.asarray(res.mask), np.asarray(res.score)
    checked = 0
    for i, w in enumerate(want):
        assert mask[i].sum() == len(w)
        if ambiguous[i]:
            continue
        checked += 1
        np.testing.assert_array_equal(idx[i, : len(w)], w)
        d = np.linalg.norm(pts[w].astype(np.float64) - q[i], axis=1)
        np.testing.assert_allclose(score[i, : len(w)], e[w] + 1.0 - d / 0.25, atol=1e-5)
        np.testing.assert_array_equal(np.asarray(res.expectation)[i, : len(w)], e[w])
    assert checked > 300
    assert not mask[-2:].any() and np.all(idx[-2:] == -1)  # NaN queries: no candidates
    if m > 1:  # the reduction of m = 1 picks the head of the full ranking
        best = ranked_query(index, jnp.asarray(q), 0.25, max_candidates=1)
        np.testing.assert_array_equal(np.asarray(best.idx)[:, 0], idx[:, 0])


@pytest.mark.slow
def test_bucketed_index_has_power_of_four_shapes_and_the_same_answers(cloud):
    from afford_jax.affordance import ranked_query

    pts, e, q = cloud
    plain = build_index(pts, e, cell_size=0.25)
    padded = build_index(pts, e, cell_size=0.25, bucket=True)
    for a in (padded.points, padded.sorted_points, padded.cell_start):
        n = a.shape[-1] if a.ndim == 1 or a is padded.sorted_points else a.shape[0]
        assert n & (n - 1) == 0 and n.bit_length() % 2 == 1  # 4^k
    assert padded.stats["n_points"] == plain.stats["n_points"] == len(pts)
    # a smaller cloud of a similar size buckets to the same shapes
    other = build_index(pts[:-300], e[:-300], cell_size=0.25, bucket=True)
    assert jax.tree.map(jnp.shape, other) == jax.tree.map(jnp.shape, padded)
    for fn in (radius_query, ranked_query):
        a = jax.jit(lambda i, q, fn=fn: fn(i, q, 0.25, max_candidates=M))(plain, q)
        b = jax.jit(lambda i, q, fn=fn: fn(i, q, 0.25, max_candidates=M))(padded, q)
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.slow
def test_planar_cloud_reads_only_its_filled_rows_and_matches_ckdtree():
    """Points on horizontal planes fill one z-layer of rows: a query reads R = 3 of the 3 x 3."""
    from afford_jax.affordance import ranked_query

    rng = np.random.default_rng(3)
    floor = np.c_[rng.uniform(0, 4, (8000, 2)), rng.normal(0.0, 0.003, 8000)]
    table = np.c_[rng.uniform([1, 1], [2.5, 1.7], (3000, 2)), np.full(3000, 0.75)]
    pts = np.vstack([floor, table]).astype(np.float32)
    e = rng.uniform(0, 1, len(pts)).astype(np.float32)
    q = np.vstack([pts[rng.choice(len(pts), 300)] + rng.normal(0, 0.08, (300, 3)),
                   rng.uniform([-0.5, -0.5, -0.4], [4.5, 4.5, 1.2], (300, 3))]).astype(np.float32)  # fmt: skip
    index = build_index(pts, e, cell_size=0.25)
    assert index.n_rows == 3 and index.stats["rows_per_query"] == 3
    res = radius_query_jit(index, q, 0.25, max_candidates=M)
    _check_against_ckdtree(pts, e, q, 0.25, res)
    assert np.asarray(res.count).max() > M and (np.asarray(res.count) == 0).any()
    # A volume of scattered points fills every row: all 9 are read.
    assert build_index(rng.uniform(0, 2, (4000, 3)), cell_size=0.25).n_rows == 9
    for m in (1, 8):
        got = ranked_query(index, jnp.asarray(q), 0.25, max_candidates=m)
        want, ambiguous = _ranked_reference(pts, e, q, 0.25, m)
        idx, mask = np.asarray(got.idx), np.asarray(got.mask)
        for i, w in enumerate(want):
            assert mask[i].sum() == len(w)
            if not ambiguous[i]:
                np.testing.assert_array_equal(idx[i, : len(w)], w)


def test_layers_shift_so_that_close_planes_share_one():
    """Tables at 0.70 and 0.78 m straddle the layer boundary at 0.75 m above the floor; the
    index starts its layers lower, so each query still reads one layer of rows."""
    rng = np.random.default_rng(4)
    floor = np.c_[rng.uniform(0, 3, (4000, 2)), np.zeros(4000)]
    low = np.c_[rng.uniform([0.5, 0.5], [1.5, 1.0], (1500, 2)), np.full(1500, 0.70)]
    high = np.c_[rng.uniform([1.4, 0.5], [2.5, 1.0], (1500, 2)), np.full(1500, 0.78)]
    pts = np.vstack([floor, low, high]).astype(np.float32)
    assert len({int(z / 0.25) for z in (0.70, 0.78)}) == 2
    index = build_index(pts, cell_size=0.25)
    assert index.n_rows == 3 and float(index.origin[2]) < 0.0
    q = (pts[rng.choice(len(pts), 300)] + rng.normal(0, 0.1, (300, 3))).astype(np.float32)
    res = radius_query_jit(index, q, 0.25, max_candidates=M)
    _check_against_ckdtree(pts, np.ones(len(pts), np.float32), q, 0.25, res)
