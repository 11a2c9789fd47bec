"""Integration: support affordances and index on a real scenario (simulated capture, open3d primitives)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_jax.affordance import build_index, radius_query_jit, support_affordances
from afford_jax.report import plot_support


@pytest.fixture(scope="module")
def scene(shipped):
    return shipped["scenario_1a"]


def test_scenario_support_hand_on_tables_foot_on_floor(scene):
    sc, points, prims = scene
    hand = support_affordances(prims, "hand")
    foot = support_affordances(prims, "foot")
    # the paper's sampling sizes are 660k-934k at the default spacing
    assert 4e5 < hand.stats["sampling_size"] < 1.5e6
    heights = np.array([t.height for t in sc.tables])
    # every hand point sits on a table top (within the capture noise of a few cm)
    assert len(hand.points) > 0
    assert np.all(np.min(np.abs(hand.points[:, 2:3] - heights[None]), axis=1) < 0.05)
    floor = np.abs(foot.points[:, 2]) < 0.05
    assert floor.mean() > 0.8
    for cloud in (hand, foot):
        assert np.all(np.isfinite(cloud.expectation))
        assert np.all((cloud.expectation > cloud.lam) & (cloud.expectation <= 1))


def test_scenario_index_matches_ckdtree(scene):
    _, _, prims = scene
    hand = support_affordances(prims, "hand")
    index = build_index(hand.points, hand.expectation, cell_size=0.3)
    rng = np.random.default_rng(0)
    q = (hand.points[rng.choice(len(hand.points), 64)] + rng.normal(0, 0.1, (64, 3))).astype(
        np.float32
    )
    res = radius_query_jit(index, q, 0.3, max_candidates=16)
    ref = cKDTree(hand.points).query_ball_point(q, 0.3, return_length=True)
    # float32 distances vs float64 at the sphere: at most one point either side
    assert np.abs(np.asarray(res.count) - ref).max() <= 1
    assert index.stats["index_s"] >= 0 and index.stats["dropped"] == 0


@pytest.mark.slow
def test_plot_support_writes_png(scene, tmp_path):
    _, points, prims = scene
    hand = support_affordances(prims, "hand")
    out = tmp_path / "support.png"
    fig = plot_support(
        hand.points, points, out, expectation=hand.expectation, max_scene_points=20_000
    )
    assert out.stat().st_size > 10_000
    import matplotlib.pyplot as plt

    plt.close(fig)
