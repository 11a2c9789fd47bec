"""ranked_query: exact ties of the best score go to the lowest point index, whatever the slot order."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_jax.affordance import build_index, ranked_query

H = 1.0 / 32.0  # grid spacing: coordinates and half-spacing offsets are exact in float32


def _grid(perm_seed: int):
    """A 24 x 24 floor grid with uniform E, its points in a shuffled order (so slot order != index order)."""
    xy = np.stack(np.meshgrid(np.arange(24) * H, np.arange(24) * H, indexing="ij"), -1).reshape(
        -1, 2
    )
    pts = np.concatenate([xy, np.zeros((len(xy), 1))], 1).astype(np.float32)
    order = np.random.default_rng(perm_seed).permutation(len(pts))
    return pts[order], np.full(len(pts), 0.75, np.float32)


def _brute_best(pts, e, q, radius):
    """The lowest index among the points of highest float64 score (exact ties are exact here)."""
    d = np.linalg.norm(pts.astype(np.float64) - q, axis=1)
    score = np.where(d <= radius, e + 1.0 - d / radius, -np.inf)
    best = score.max()
    return int(np.flatnonzero(score == best).min()) if best > -np.inf else -1, best


@pytest.mark.parametrize("perm_seed", [0, 1, 2])
def test_best_candidate_breaks_exact_ties_by_point_index(perm_seed):
    pts, e = _grid(perm_seed)
    index = build_index(pts, e, cell_size=0.25)
    rng = np.random.default_rng(perm_seed)
    base = pts[rng.integers(0, len(pts), 40)].astype(np.float64)
    # Midpoints between two grid points (two tied best) or four (four tied best), and grid points
    # themselves (a unique best at distance 0), in one batch: the tie branch runs for all of them.
    offsets = [(H / 2, 0.0, 0.0), (0.0, H / 2, 0.0), (H / 2, H / 2, 0.0), (0.0, 0.0, 0.0)]
    q = np.concatenate([base + np.array(o) for o in offsets]).astype(np.float32)
    res = jax.jit(lambda i, x: ranked_query(i, x, 0.25, max_candidates=1))(index, q)
    idx, score = np.asarray(res.idx)[:, 0], np.asarray(res.score)[:, 0]
    for i in range(len(q)):
        want, best = _brute_best(pts, e, q[i].astype(np.float64), 0.25)
        assert idx[i] == want, (i, q[i])
        assert score[i] == pytest.approx(best, abs=1e-6)
    # The head of the full ranking is the same candidate.
    full = jax.jit(lambda i, x: ranked_query(i, x, 0.25, max_candidates=4))(index, q)
    np.testing.assert_array_equal(np.asarray(full.idx)[:, 0], idx)


def test_best_candidate_without_ties_matches_ckdtree_ranking():
    rng = np.random.default_rng(5)
    pts = rng.uniform([0, 0, 0], [2, 2, 0.3], (20_000, 3)).astype(np.float32)
    e = rng.uniform(0.5, 1.0, len(pts)).astype(np.float32)
    index = build_index(pts, e, cell_size=0.25)
    q = np.concatenate(
        [rng.uniform([-0.1, -0.1, -0.1], [2.1, 2.1, 0.4], (300, 3)), np.full((1, 3), np.inf)]
    ).astype(np.float32)
    res = jax.jit(lambda i, x: ranked_query(i, x, 0.2, max_candidates=1))(index, q)
    idx, e_out = np.asarray(res.idx)[:, 0], np.asarray(res.expectation)[:, 0]
    tree = cKDTree(pts.astype(np.float64))
    checked = 0
    for i, nb in enumerate(tree.query_ball_point(q[:-1].astype(np.float64), 0.2)):
        if not nb:
            assert idx[i] == -1 and e_out[i] == 0.0
            continue
        nb = np.asarray(nb)
        d = np.linalg.norm(pts[nb].astype(np.float64) - q[i], axis=1)
        s = e[nb] + 1.0 - d / 0.2
        top = np.sort(s)[::-1]
        if (len(top) > 1 and top[0] - top[1] < 1e-5) or np.any(np.abs(d - 0.2) < 1e-5):
            continue  # float32 may rank a near tie either way
        checked += 1
        assert idx[i] == nb[np.argmax(s)]
        assert e_out[i] == e[idx[i]]
    assert checked > 200
    assert idx[-1] == -1  # a non-finite query has no candidate


@pytest.mark.slow
def test_empty_index_has_no_candidates():
    index = build_index(np.zeros((0, 3), np.float32), None, cell_size=0.25)
    q = jnp.zeros((3, 3), jnp.float32)
    for m in (1, 3):
        res = ranked_query(index, q, 0.25, max_candidates=m)
        assert np.all(np.asarray(res.idx) == -1) and not np.asarray(res.mask).any()
        assert np.all(np.asarray(res.expectation) == 0.0)


def test_bad_arguments_raise():
    index = build_index(np.zeros((4, 3), np.float32), None, cell_size=0.25)
    with pytest.raises(ValueError, match="max_candidates"):
        ranked_query(index, jnp.zeros((2, 3)), 0.25, max_candidates=0)
    with pytest.raises(ValueError, match="shape"):
        ranked_query(index, jnp.zeros((2, 2)), 0.25)
