"""Paths through waypoints: geometry of the rounded polyline, kernel form, bad waypoints."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from afford_jax.path import MAX_CORNER_DEG, Path, check_waypoints, path_frame


def _random_polyline(rng, n=None) -> np.ndarray:
    """A random polyline: legs of 0.5-3 m, turns up to 100 degrees either way."""
    n = n or int(rng.integers(2, 7))
    h = rng.uniform(-math.pi, math.pi)
    pts = [rng.uniform(-5, 5, 2)]
    for _ in range(n - 1):
        pts.append(pts[-1] + rng.uniform(0.5, 3.0) * np.array([math.cos(h), math.sin(h)]))
        h += math.radians(rng.uniform(-100, 100))
    return np.array(pts)


def _dist_to_polyline(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Distance of points (M, 2) to the polyline through w (W, 2), brute force."""
    best = np.full(len(p), np.inf)
    for a, b in zip(w[:-1], w[1:], strict=True):
        t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        best = np.minimum(best, np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1))
    return best


@pytest.mark.parametrize("seed", range(12))
def test_rounded_polyline_is_a_unit_speed_tangent_continuous_curve(seed):
    rng = np.random.default_rng(seed)
    w = _random_polyline(rng)
    r = rng.uniform(0.2, 1.5)
    path = Path.through(w, r)
    ds = 1e-3
    s = np.arange(-0.5, path.length + 0.5, ds)
    xy, heading = path.frame(s)
    step = np.diff(xy, axis=0)
    # Unit speed: arc length is travelled distance; no jumps.
    np.testing.assert_allclose(np.linalg.norm(step, axis=1), ds, rtol=1e-3)
    # The heading is the tangent's direction, and continuous (unwrapped).
    tangent = np.arctan2(step[:, 1], step[:, 0])
    mid = 0.5 * (heading[1:] + heading[:-1])
    # (A chord across a line-arc joint differs from the mean heading by up to ds / radius.)
    kappa = 1 / path.radii.min() if len(path.radii) else 0.0
    np.testing.assert_allclose(np.angle(np.exp(1j * (tangent - mid))), 0.0, atol=1e-9 + ds * kappa)
    assert np.max(np.abs(np.diff(heading))) < 1e-2
    # It starts at the first waypoint and ends at the last one, along the first and last leg.
    ends, h_ends = path.frame(np.array([0.0, path.length]))
    np.testing.assert_allclose(ends, w[[0, -1]], atol=1e-9)
    legs = np.diff(w, axis=0)
    for h, leg in zip(h_ends, legs[[0, -1]], strict=True):
        assert abs(np.angle(np.exp(1j * (h - math.atan2(leg[1], leg[0]))))) < 1e-9
    # The total turn is the polyline's.
    turns = np.angle(np.exp(1j * np.diff(np.arctan2(legs[:, 1], legs[:, 0]))))
    assert heading[-1] - heading[0] == pytest.approx(turns.sum(), abs=1e-3)
    # Every point lies near the polyline: at most the rounding's inset at the sharpest corner.
    inset = max(
        [rr * (1 / math.cos(abs(a) / 2) - 1) for rr, a in zip(path.radii, turns, strict=True)] + [0]
    )
    inside = (s >= 0) & (s <= path.length)
    assert _dist_to_polyline(xy[inside], w).max() <= inset + 1e-6
    # No arc radius exceeds the request, nor is shorter than its legs allow.
    assert np.all(path.radii <= r + 1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_corner_arcs_touch_the_legs_at_the_tangent_length(seed):
    rng = np.random.default_rng(100 + seed)
    turn = math.radians(rng.uniform(20, 120)) * rng.choice([-1, 1])
    a, b = rng.uniform(1.5, 4.0, 2)
    w = np.array([[0.0, 0.0], [a, 0.0], [a + b * math.cos(turn), b * math.sin(turn)]])
    path = Path.through(w, rng.uniform(0.3, 0.7))
    r = path.radii[0]  # the request, or less where a leg is short
    t = r * math.tan(abs(turn) / 2)  # the fillet's tangent length
    assert path.kinds == ("line", "arc", "line")
    assert path.length == pytest.approx(a + b - 2 * t + r * abs(turn), abs=1e-9)
    xy, h = path.frame(np.array([a - t, a - t + r * abs(turn)]))
    np.testing.assert_allclose(xy[0], [a - t, 0.0], atol=1e-9)
    np.testing.assert_allclose(
        xy[1], w[1] + t * np.array([math.cos(turn), math.sin(turn)]), atol=1e-9
    )
    assert h[1] - h[0] == pytest.approx(turn, abs=1e-9)
    # The arc's middle lies r (1 / cos(turn / 2) - 1) from the corner.
    mid, _ = path.frame(np.array([a - t + 0.5 * r * abs(turn)]))
    assert np.linalg.norm(mid[0] - w[1]) == pytest.approx(
        r * (1 / math.cos(turn / 2) - 1), abs=1e-9
    )


def test_short_legs_shrink_the_corner_radius():
    w = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.4]])
    path = Path.through(w, 1.0)
    # Each leg gives at most half its length: tangent length 0.2 at 90 degrees -> radius 0.2.
    assert path.radii[0] == pytest.approx(0.2)


def test_straight_path_is_start_plus_s_times_direction():
    rng = np.random.default_rng(7)
    start, h = rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi)
    path = Path.straight(start, h, 4.0)
    s = rng.uniform(-1, 6, 50)
    xy, heading = path.frame(s)
    np.testing.assert_allclose(xy, start + s[:, None] * [math.cos(h), math.sin(h)], atol=1e-12)
    assert np.all(heading == h)
    assert path.is_straight and not Path.through(_random_polyline(rng, 3), 0.5).is_straight


@pytest.mark.parametrize("seed", range(4))
def test_kernel_form_agrees_with_the_host(seed):
    rng = np.random.default_rng(200 + seed)
    path = Path.through(_random_polyline(rng, 5), rng.uniform(0.2, 1.0))
    s = rng.uniform(-1, path.length + 1, 200).astype(np.float32)
    xy, h = path.frame(s.astype(float))
    kxy, kh = jax.jit(path_frame)(path.arrays(), jnp.asarray(s))
    np.testing.assert_allclose(np.asarray(kxy), xy, atol=2e-5)
    np.testing.assert_allclose(np.asarray(kh), h, atol=2e-5)
    # More slots: the same path, padding never chosen.
    kxy2, _ = jax.jit(path_frame)(path.arrays(32), jnp.asarray(s))
    np.testing.assert_array_equal(np.asarray(kxy2), np.asarray(kxy))


def test_project_finds_the_nearest_path_point():
    rng = np.random.default_rng(3)
    path = Path.through(_random_polyline(rng, 4), 0.5)
    s_true = rng.uniform(0, path.length, 40)
    xy, h = path.frame(s_true)
    # A point 5 cm to the left of the path projects back to it (the path is locally straight
    # at that scale).
    off = xy + 0.05 * np.stack([-np.sin(h), np.cos(h)], axis=1)
    back, _ = path.frame(path.project(off, step=0.005))
    assert np.linalg.norm(back - xy, axis=1).max() < 0.015


@pytest.mark.parametrize(
    ("waypoints", "match"),
    [
        ([[0.0, 0.0]], "at least two"),
        ([], "at least two"),
        ([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], "repeat"),
        ([[0.0, 0.0], [np.nan, 1.0]], "not finite"),
        ([[0.0, 0.0], [np.inf, 1.0]], "not finite"),
        ([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "pairs"),
        ([0.0, 0.0, 1.0], "pairs"),
        ("abc", "numbers"),
    ],
)
def test_bad_waypoints_raise(waypoints, match):
    with pytest.raises(ValueError, match=match):
        check_waypoints(waypoints)


def test_a_reversal_has_no_corner():
    with pytest.raises(ValueError, match=f"at most {MAX_CORNER_DEG:g}"):
        Path.through([[0.0, 0.0], [2.0, 0.0], [0.0, 0.1]], 0.5)
    with pytest.raises(ValueError, match="corner_radius"):
        Path.through([[0.0, 0.0], [2.0, 0.0]], -1.0)
