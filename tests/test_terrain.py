"""The terrain model on planes built in the test: which surfaces join, what a task stands on,
what blocks a path, and the kernel's lookup against a plain numpy one."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from afford_jax.path import Path
from afford_jax.scene import Primitive
from afford_jax.terrain import (
    blockage,
    build_terrain,
    ground_below,
    task_terrain,
    terrain_height,
    terrain_height_np,
)

_STRAIGHT = Path.straight((0.0, 0.0), 0.0, 1.0)  # along +x from the origin


def _rect(x0, x1, y0, y1, z, slope_deg=0.0):
    """A rectangle from x0 to x1 (its run), rising along x by ``slope_deg`` from height z."""
    s = math.radians(slope_deg)
    u = np.array([math.cos(s), 0.0, math.sin(s)])
    v = np.array([0.0, 1.0, 0.0])
    length = (x1 - x0) / math.cos(s)
    c = np.array([x0, (y0 + y1) / 2, z]) + u * length / 2
    half = np.array([length / 2, (y1 - y0) / 2])
    boundary = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    return Primitive(
        normal=np.cross(u, v),
        centroid=c,
        basis=np.stack([u, v]),
        extents=2 * half,
        boundary=boundary,
        n_inliers=100,
        area=float(4 * half[0] * half[1]),
    )


@pytest.mark.parametrize("seed", range(4))
def test_steps_join_up_to_max_rise(seed):
    rng = np.random.default_rng(seed)
    rise = float(rng.uniform(0.05, 0.35))
    x = float(rng.uniform(1.0, 2.0))
    prims = [_rect(-1.0, x, -1.2, 1.2, 0.0), _rect(x, x + 2.0, -1.2, 1.2, rise)]
    layers = build_terrain(prims, max_rise=0.2)
    tt = task_terrain(layers, np.array([0.0, 0.0]))
    upper = float(tt.at(np.array([x + 1.0, 0.0])))
    if rise <= 0.2:
        assert upper == pytest.approx(rise, abs=1e-4)
        assert blockage(tt, _STRAIGHT, x + 1.5) is None
    else:
        assert math.isnan(upper)
        s, kind, reason = blockage(tt, _STRAIGHT, x + 1.5)
        assert kind == "rise" and abs(s - x) <= 0.1 and f"{rise:.3f} m" in reason


@pytest.mark.parametrize("slope", [6.0, 11.0, 14.0, 25.0])
def test_ramps_walkable_up_to_max_incline(slope):
    ramp = _rect(1.0, 3.0, -1.0, 1.0, 0.0, slope)
    prims = [_rect(-1.0, 1.0, -1.0, 1.0, 0.0), ramp]
    layers = build_terrain(prims, max_incline_deg=12.0)
    tt = task_terrain(layers, np.array([0.0, 0.0]))
    h = float(tt.at(np.array([2.0, 0.0])))
    if slope <= 12.0:
        # The nearest cell's plane height: within cell / sqrt(2) * tan(slope) of the truth.
        assert h == pytest.approx(math.tan(math.radians(slope)), abs=0.05 / math.sqrt(2) * 0.25)
        assert blockage(tt, _STRAIGHT, 2.8) is None
    else:
        assert math.isnan(h)
        _, kind, reason = blockage(tt, _STRAIGHT, 2.8)
        assert kind == "slope" and "max_incline_deg=12" in reason


def test_a_task_stands_on_the_top_of_its_region_not_a_table():
    floor = _rect(-1.0, 6.0, -1.5, 1.5, 0.0)
    platform = _rect(2.0, 6.0, -1.5, 1.5, 0.15)  # the floor's patch runs on under it
    table = _rect(3.0, 4.5, 0.4, 1.1, 0.9)
    layers = build_terrain([floor, platform, table])
    tt = task_terrain(layers, np.array([0.0, 0.0]))
    assert float(tt.at(np.array([3.0, 0.0]))) == pytest.approx(0.15, abs=1e-4)  # the top
    assert float(tt.at(np.array([3.5, 0.8]))) == pytest.approx(0.15, abs=1e-4)  # not the table
    # The table's hands count from the platform it stands on.
    assert ground_below(layers, [floor, platform, table], 0.0)[2] == pytest.approx(0.15, abs=1e-4)
    # A start with no walkable ground within 0.3 m has no region.
    far = task_terrain(layers, np.array([20.0, 0.0]))
    assert far.component == -1 and math.isnan(far.start_z)


def test_kernel_lookup_equals_numpy():
    rng = np.random.default_rng(0)
    prims = [_rect(-1.0, 2.0, -1.0, 1.0, 0.0), _rect(2.0, 4.0, -1.0, 1.0, 0.12, 8.0)]
    tt = task_terrain(build_terrain(prims), np.array([0.0, 0.0]))
    xy = rng.uniform([-1.5, -1.5], [4.5, 1.5], size=(4096, 2)).astype(np.float32)
    got = jax.jit(terrain_height, static_argnames="channel")(tt.map, jnp.asarray(xy), channel=0)
    want = terrain_height_np(tt.map, xy, 0)
    np.testing.assert_array_equal(np.isnan(np.asarray(got)), np.isnan(want))
    np.testing.assert_allclose(np.asarray(got), want, equal_nan=True)
    # Channel 1 (a swing foot's clearance) is never below the ground under the point.
    swing = terrain_height_np(tt.map, xy, 1)
    ok = np.isfinite(want)
    assert np.all(swing[ok] >= want[ok] - 1e-6)


@pytest.mark.parametrize(
    "kwargs", [{"cell": 0.0}, {"cell": math.nan}, {"max_rise": -0.1}, {"max_incline_deg": 40.0}]
)
def test_bad_parameters_are_clear_errors(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs)).split("_deg")[0]):
        build_terrain([_rect(0, 1, 0, 1, 0)], **kwargs)


def test_up_is_the_normal_with_the_most_area_not_the_largest_plane():
    from afford_jax.scene import estimate_up

    rng = np.random.default_rng(1)
    slope = float(rng.uniform(5.0, 12.0))
    floor = _rect(-1.0, 1.5, -1.2, 1.2, 0.0)  # 6 m^2
    ramp = _rect(1.5, 4.5, -1.2, 1.2, 0.0, slope)  # the largest plane, about 7.2 m^2
    landing = _rect(4.5, 7.0, -1.2, 1.2, 3.0 * math.tan(math.radians(slope)))  # 6 m^2
    est = estimate_up([ramp, floor, landing])
    assert est.tilt_deg == pytest.approx(0.0, abs=1e-6) and est.planes == 2
