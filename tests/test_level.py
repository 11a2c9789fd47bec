"""Gravity and levelling: the up estimate of tilted clouds, the levelling rotation, tilted captures."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from afford_jax.scene import (
    Levelling,
    Primitive,
    UpEstimate,
    capture,
    estimate_up,
    extract_primitives,
    levelling,
    load_scenario,
    parse_scenario,
)

Z = np.array([0.0, 0.0, 1.0])
TOL_DEG = 0.3


def _angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = np.cross(a, b)
    return math.degrees(math.atan2(np.linalg.norm(c), float(a @ b)))


def _random_tilt(rng, max_deg=10.0) -> Rotation:
    """A rotation by 0..max_deg about a random horizontal axis."""
    phi = rng.uniform(0.0, 2.0 * math.pi)
    theta = math.radians(rng.uniform(0.0, max_deg))
    return Rotation.from_rotvec(theta * np.array([math.cos(phi), math.sin(phi), 0.0]))


def _plane(rng, origin, u, v, size, spacing=0.03, noise=0.003) -> np.ndarray:
    """Jittered grid points on the rectangle origin + [0, size] along unit u and v, with noise
    along the normal. Shape: (K, 3)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    n = np.cross(u, v)
    a, b = np.meshgrid(np.arange(0.0, size[0], spacing), np.arange(0.0, size[1], spacing))
    a = a.ravel() + rng.uniform(0, spacing, a.size)
    b = b.ravel() + rng.uniform(0, spacing, b.size)
    h = rng.normal(0.0, noise, a.size)
    return np.asarray(origin, float) + a[:, None] * u + b[:, None] * v + h[:, None] * n


def _synthetic_hallway(rng, floor_slope_deg: float = 0.0, table: bool = True) -> np.ndarray:
    """A level floor of random size (or one sloped about y), a table top and two walls."""
    length, width = rng.uniform(3.0, 6.0), rng.uniform(2.0, 3.5)
    s = math.radians(floor_slope_deg)
    along = np.array([math.cos(s), 0.0, math.sin(s)])
    parts = [_plane(rng, (0.0, -width / 2, 0.0), along, (0, 1, 0), (length, width))]
    tl, td, th = rng.uniform(0.8, 1.5), rng.uniform(0.5, 0.8), rng.uniform(0.6, 0.9)
    tx = rng.uniform(0.5, length - tl - 0.2)
    if table:
        parts.append(_plane(rng, (tx, width / 2 - td - 0.05, th), (1, 0, 0), (0, 1, 0), (tl, td)))
    for y in (-width / 2, width / 2):
        parts.append(_plane(rng, (0.0, y, 0.0), (1, 0, 0), (0, 0, 1), (length, 2.0)))
    return np.concatenate(parts)


def _tilted(rng, pts, rot: Rotation):
    """``pts`` rotated by ``rot`` about a random pivot near the start; the pivot and the true up."""
    pivot = np.array([rng.uniform(0.0, 1.0), rng.uniform(-0.5, 0.5), 0.0])
    return rot.apply(pts - pivot) + pivot, pivot, rot.apply(Z)


# ---------------------------------------------------------------- the estimate (synthetic scenes)


@pytest.mark.parametrize("seed", range(5))
def test_estimate_up_of_tilted_synthetic_scenes(seed):
    rng = np.random.default_rng(1000 + seed)
    rot = _random_tilt(rng)
    pts, pivot, true_up = _tilted(rng, _synthetic_hallway(rng), rot)
    prims = extract_primitives(pts, seed=seed)
    est = estimate_up(prims)
    assert isinstance(est, UpEstimate)
    assert _angle_deg(est.up, true_up) < TOL_DEG
    assert abs(est.tilt_deg - _angle_deg(true_up, Z)) < TOL_DEG
    assert est.planes >= 1 and est.area > 1.0
    assert set(est.to_dict()) == {"up", "tilt_deg", "planes", "area"}

    # Levelled, the floor primitive is horizontal, faces up, and its points lie at the pivot's height.
    lev = levelling(est, pivot)
    floor = max(prims, key=lambda p: p.area)
    flat = lev.level_primitive(floor)
    assert type(flat) is Primitive
    assert _angle_deg(flat.normal, Z) < TOL_DEG
    np.testing.assert_array_equal(flat.boundary, floor.boundary)
    assert (flat.area, flat.n_inliers) == (floor.area, floor.n_inliers)
    np.testing.assert_allclose(
        flat.boundary_world(), lev.level_points(floor.boundary_world()), atol=1e-9
    )
    assert np.allclose(np.cross(flat.basis[0], flat.basis[1]), flat.normal, atol=1e-9)
    z = lev.level_points(pts[floor.inliers])[:, 2]
    assert abs(np.median(z)) < 0.01


def test_no_plane_within_the_tolerance_raises():
    rng = np.random.default_rng(7)
    pts = _synthetic_hallway(rng, floor_slope_deg=25.0, table=False)
    prims = extract_primitives(pts, seed=0)
    assert prims and all(_angle_deg(np.abs(p.normal), Z) > 15.0 for p in prims)
    with pytest.raises(ValueError) as e:
        estimate_up(prims)
    msg = str(e.value)
    assert f"none of the {len(prims)} primitives" in msg
    assert "15 deg" in msg and "--up X Y Z" in msg and "up=" in msg
    # A wider tolerance finds the sloped floor.
    assert _angle_deg(estimate_up(prims, max_tilt_deg=30.0).up, Z) == pytest.approx(25.0, abs=0.5)
    with pytest.raises(ValueError, match="none of the 0 primitives"):
        estimate_up([])
    with pytest.raises(ValueError, match="max_tilt_deg"):
        estimate_up(prims, max_tilt_deg=90.0)


def _prim(normal, area, centroid=(0.0, 0.0, 0.0)) -> Primitive:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    basis = np.stack([a, np.cross(n, a)])
    half = math.sqrt(area) / 2
    boundary = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return Primitive(
        normal=n,
        centroid=np.asarray(centroid, float),
        basis=basis,
        extents=np.array([2 * half, 2 * half]),
        boundary=boundary,
        n_inliers=100,
        area=float(area),
    )


def test_the_estimate_averages_the_planes_near_the_largest_by_area():
    up = np.array([0.03, 0.0, 1.0]) / np.linalg.norm([0.03, 0.0, 1.0])
    near = np.array([0.03, 0.02, 1.0]) / np.linalg.norm([0.03, 0.02, 1.0])  # 1.1 deg from up
    prims = [
        _prim(-up, 10.0),  # the floor, normal pointing down: flipped
        _prim(near, 2.0),
        _prim([0.2, 0.0, 1.0], 5.0),  # a ramp 8 deg from up: not averaged
        _prim([1.0, 0.0, 0.05], 20.0),  # a wall: not a candidate
    ]
    est = estimate_up(prims)
    want = 10.0 * up + 2.0 * near
    assert est.planes == 2 and est.area == pytest.approx(12.0)
    np.testing.assert_allclose(est.up, want / np.linalg.norm(want), atol=1e-12)
    assert estimate_up(prims, cluster_deg=0.5).planes == 1


def test_estimate_and_levelling_are_fast():
    rng = np.random.default_rng(3)
    prims = [
        _prim(
            rng.normal(size=3) * [1, 1, 3] + [0, 0, 1], rng.uniform(0.1, 10.0), rng.normal(size=3)
        )
        for _ in range(100)
    ]
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        lev = levelling(estimate_up(prims, max_tilt_deg=60.0), (1.0, 0.0, 0.0))
        [lev.level_primitive(p) for p in prims]
        best = min(best, time.perf_counter() - t0)
    assert best < 0.1, best


# ---------------------------------------------------------------- the levelling rotation


def test_levelling_rotation_is_the_smallest_one_taking_up_to_z():
    rng = np.random.default_rng(11)
    for _ in range(20):
        up = _random_tilt(rng, 60.0).apply(Z) * rng.uniform(0.1, 10.0)
        lev = levelling(up, rng.normal(size=3))
        R = lev.R
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ (up / np.linalg.norm(up)), Z, atol=1e-12)
        axis = np.cross(up, Z)
        np.testing.assert_allclose(R @ axis, axis, atol=1e-12)  # about the horizontal axis
        assert Rotation.from_matrix(R).magnitude() == pytest.approx(math.radians(lev.tilt_deg))
        ref = Rotation.from_quat(np.roll(lev.quat, -1))  # scipy's quaternions are (x, y, z, w)
        np.testing.assert_allclose(ref.as_matrix(), R, atol=1e-12)
        np.testing.assert_allclose(lev.level_points(lev.pivot), lev.pivot, atol=1e-12)
    flat = levelling([0.0, 0.0, 2.0])
    np.testing.assert_array_equal(flat.R, np.eye(3))
    assert flat.tilt_deg == 0.0
    assert set(flat.to_dict()) == {"up", "tilt_deg", "R", "pivot"}


@pytest.mark.parametrize("seed", range(3))
def test_points_and_root_poses_round_trip(seed):
    rng = np.random.default_rng(seed)
    up = _random_tilt(rng).apply(Z)
    lev = levelling(up, rng.uniform(-5, 5, 3))
    p = rng.uniform(-10, 10, (4, 50, 3))
    np.testing.assert_allclose(lev.unlevel_points(lev.level_points(p)), p, atol=1e-12)
    np.testing.assert_allclose(
        lev.level_points(p), (p - lev.pivot) @ lev.R.T + lev.pivot, atol=1e-12
    )

    rots = Rotation.random(30, random_state=seed)
    xyzw = rots.as_quat()
    x = np.concatenate([rng.uniform(-5, 5, (30, 3)), np.roll(xyzw, 1, axis=1)], axis=1)
    back = lev.unlevel_pose7(lev.level_pose7(x))
    np.testing.assert_allclose(back[:, :3], x[:, :3], atol=1e-12)
    assert np.allclose(np.abs(np.sum(back[:, 3:] * x[:, 3:], axis=1)), 1.0, atol=1e-12)

    # Against scipy: a levelled pose's orientation is R^T times it in the input frame.
    y = lev.unlevel_pose7(x)
    np.testing.assert_allclose(y[:, :3], lev.unlevel_points(x[:, :3]), atol=1e-12)
    want = (Rotation.from_matrix(lev.R.T) * rots).as_matrix()
    got = Rotation.from_quat(np.roll(y[:, 3:], -1, axis=1)).as_matrix()
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(y[:, 3:], axis=1), 1.0, atol=1e-12)
    assert lev.unlevel_pose7(x[0]).shape == (7,)
    with pytest.raises(ValueError, match=r"\(\.\.\., 7\)"):
        lev.unlevel_pose7(np.zeros((3, 6)))


def test_level_direction_is_a_horizontal_unit_heading():
    rng = np.random.default_rng(5)
    sc = parse_scenario(_scene_dict(rng, roll=3.0, pitch=-4.0))
    lev = levelling(sc.capture_rotation() @ Z, sc.start_point)
    d = lev.level_direction(sc.capture_rotation() @ sc.direction)
    assert d[2] == 0.0 and np.linalg.norm(d) == pytest.approx(1.0)
    assert _angle_deg(d, sc.direction) < 0.3  # only a second-order yaw remains
    with pytest.raises(ValueError, match="heading"):
        lev.level_direction(lev.up)


def test_level_primitive_turns_a_downward_horizontal_normal_up():
    tilt = Rotation.from_rotvec([math.radians(12.0), 0.0, 0.0])
    prim = _prim(-tilt.apply(Z), 2.0, (1.0, 2.0, 0.7))  # a table top 12 deg off, normal down
    lev = levelling(tilt.apply(Z), (0.0, 0.0, 0.0))
    flat = lev.level_primitive(prim)
    np.testing.assert_allclose(flat.normal, Z, atol=1e-12)
    np.testing.assert_allclose(np.cross(flat.basis[0], flat.basis[1]), flat.normal, atol=1e-12)
    x, y = flat.boundary[:, 0], flat.boundary[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(prim.area)
    got = {tuple(np.round(q, 9)) for q in flat.boundary_world()}
    assert got == {tuple(np.round(q, 9)) for q in lev.level_points(prim.boundary_world())}
    assert type(flat) is Primitive


@pytest.mark.parametrize(
    "up",
    [
        (0.0, 0.0, 0.0),
        (np.nan, 0.0, 1.0),
        (np.inf, 0.0, 1.0),
        (1.0, 0.0, 0.0),
        (0.1, 0.0, -1.0),
        (0.0, 1.0),
        (0.0, 0.0, 1.0, 0.0),
        "up",
        None,
    ],
)
def test_bad_up_values_raise(up):
    with pytest.raises(ValueError, match="up"):
        levelling(up)


def test_bad_pivot_raises():
    with pytest.raises(ValueError, match="pivot"):
        levelling((0.0, 0.0, 1.0), (0.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="pivot"):
        levelling((0.0, 0.0, 1.0), (0.0, 0.0))
    assert isinstance(levelling((0.0, 0.0, 1.0)), Levelling)


# ---------------------------------------------------------------- tilted captures


def _scene_dict(rng, roll=0.0, pitch=0.0, width=64, height=48) -> dict:
    """A random hallway with one table beside the path, a small sensor, one 2 m path."""
    length, hw_width = rng.uniform(4.0, 7.0), rng.uniform(2.2, 3.2)
    heading = rng.uniform(-180.0, 180.0)
    h = math.radians(heading)
    d, left = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    start = rng.uniform(-2.0, 2.0, 2)
    centre = start + d * (length / 2 - 0.6)
    side = rng.choice([-1.0, 1.0])
    table = start + d * rng.uniform(1.2, 2.2) + left * side * (hw_width / 2 - 0.45)
    return {
        "name": "random_hallway",
        "floor_z": float(rng.uniform(-0.5, 0.5)),
        "start": start.tolist(),
        "heading_deg": heading,
        "distances": [2.0],
        "capture_tilt_deg": [roll, pitch],
        "hallway": {
            "center": centre.tolist(),
            "length": length,
            "width": hw_width,
            "yaw_deg": heading,
        },
        "tables": [
            {
                "name": "t",
                "center": table.tolist(),
                "size": [float(rng.uniform(0.9, 1.4)), 0.6],
                "height": float(rng.uniform(0.65, 0.85)),
                "yaw_deg": heading,
            }
        ],
        "sensor": {"width": width, "height": height},
    }


def _random_roll_pitch(rng, max_deg=10.0) -> tuple[float, float]:
    """Roll and pitch of a tilt of 0..max_deg about a random horizontal axis."""
    tilt, phi = rng.uniform(0.0, max_deg), rng.uniform(0.0, 2.0 * math.pi)
    return tilt * math.cos(phi), tilt * math.sin(phi)


@pytest.mark.parametrize("seed", range(4))
def test_estimate_up_of_random_tilted_captures(seed):
    rng = np.random.default_rng(2000 + seed)
    sc = parse_scenario(_scene_dict(rng, *_random_roll_pitch(rng)))
    pts = capture(sc, seed=seed)
    true_up = sc.capture_rotation() @ Z
    prims = extract_primitives(pts, seed=0)
    est = estimate_up(prims)
    assert _angle_deg(est.up, true_up) < TOL_DEG, (sc.capture_tilt_deg, est)

    lev = levelling(est, sc.start_point)
    floor = max(prims, key=lambda p: p.area)
    assert _angle_deg(lev.level_primitive(floor).normal, Z) < TOL_DEG
    z = lev.level_points(pts[floor.inliers])[:, 2]
    assert abs(np.median(z) - sc.floor_z) < 0.01
    # The levelled start stays where it is, and the path heading comes back within a hair.
    np.testing.assert_allclose(lev.level_points(sc.start_point), sc.start_point, atol=1e-12)
    d = lev.level_direction(sc.capture_rotation() @ sc.direction)
    assert _angle_deg(d, sc.direction) < TOL_DEG


def test_a_capture_tilted_past_the_extractors_horizontal_tolerance():
    # Beyond extract_primitives' horizontal_deg (10 deg) a floor or table top may come out facing
    # the cloud's centroid, i.e. down; the estimate flips it, and levelling turns it up again.
    rng = np.random.default_rng(7003)
    phi, tilt = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(12.0, 14.5)
    sc = parse_scenario(_scene_dict(rng, tilt * math.cos(phi), tilt * math.sin(phi)))
    prims = extract_primitives(capture(sc, seed=0), seed=0)
    true_up = sc.capture_rotation() @ Z
    est = estimate_up(prims)
    assert _angle_deg(est.up, true_up) < TOL_DEG
    lev = levelling(est, sc.start_point)
    flat = [lev.level_primitive(p) for p in prims]
    horizontal = [f for f in flat if abs(f.normal[2]) > math.cos(math.radians(5.0))]
    assert len(horizontal) >= 2 and all(f.normal[2] > 0 for f in horizontal)
    with pytest.raises(ValueError, match="10 deg"):
        estimate_up(prims, max_tilt_deg=10.0)


@pytest.mark.parametrize("seed", range(3))
def test_a_tilted_capture_is_the_level_capture_rotated_about_the_start(seed):
    rng = np.random.default_rng(3000 + seed)
    roll, pitch = rng.uniform(-15.0, 15.0, 2)
    data = _scene_dict(rng, roll, pitch, width=48, height=36)
    tilted = parse_scenario(data)
    level = parse_scenario({**data, "capture_tilt_deg": [0.0, 0.0]})
    R, start = tilted.capture_rotation(), tilted.start_point
    for voxel in (None, 0.05):
        a = capture(level, seed=seed, voxel=voxel)
        b = capture(tilted, seed=seed, voxel=voxel)
        assert a.shape == b.shape
        np.testing.assert_allclose(b, (a - start) @ R.T + start, atol=1e-9)
    np.testing.assert_array_equal(level.capture_rotation(), np.eye(3))
    axis = np.cross(Z, R @ Z)
    # One tilt about a horizontal axis by hypot(roll, pitch); it turns nothing about the vertical.
    assert _angle_deg(R @ Z, Z) == pytest.approx(math.hypot(roll, pitch), abs=1e-9)
    assert (R @ axis) == pytest.approx(axis, abs=1e-12)
    assert abs(axis[2]) < 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_a_tilted_captures_start_and_heading_level_to_the_scenarios(seed):
    # The planner reads a start and a heading in the input frame's plan view (x, y): the start
    # on the captured floor under it, the path along the floor under (cos h, sin h). With the
    # true up, levelling them must give the scenario's own start and heading, not only a
    # heading within a second-order yaw.
    from afford_jax.planner._api import _level_task

    rng = np.random.default_rng(4000 + seed)
    sc = parse_scenario(_scene_dict(rng, *_random_roll_pitch(rng, 15.0)))
    lev = levelling(sc.capture_rotation() @ Z, sc.start_point)
    start_xy, heading = _level_task(lev, sc.floor_z, np.asarray(sc.start), sc.capture_heading())
    np.testing.assert_allclose(start_xy, sc.start, atol=1e-9)
    turn = math.remainder(heading - math.radians(sc.heading_deg), 2.0 * math.pi)
    assert abs(turn) < 1e-9, math.degrees(turn)


def test_a_zero_tilt_leaves_the_capture_and_the_records_unchanged():
    sc = load_scenario("scenario_4")
    assert sc.capture_tilt_deg == (0.0, 0.0)
    small = {
        "sensor": sc.sensor.model_copy(update={"width": 48, "height": 36}),
        "distances": (2.0,),
    }
    a = sc.model_copy(update=small)
    b = parse_scenario({**a.model_dump(mode="json"), "capture_tilt_deg": [0.0, 0.0]})
    assert a == b
    np.testing.assert_array_equal(capture(a, seed=1), capture(b, seed=1))
    assert "capture_tilt_deg" not in sc.model_dump(mode="json")  # plan records, scenario hashes


def test_shipped_tilted_scenario_is_scenario_4_tilted():
    base, tilted = load_scenario("scenario_4"), load_scenario("scenario_4_tilted")
    assert tilted.name == "scenario_4_tilted" and tilted.capture_tilt_deg == (2.0, 2.0)
    same = base.model_copy(
        update={
            "name": tilted.name,
            "description": tilted.description,
            "capture_tilt_deg": tilted.capture_tilt_deg,
        }
    )
    assert same == tilted
    assert parse_scenario(tilted.model_dump(mode="json")) == tilted
    assert _angle_deg(tilted.capture_rotation() @ Z, Z) == pytest.approx(2.83, abs=0.01)


@pytest.mark.parametrize("tilt", [[16.0, 0.0], [0.0, -15.5], [1.0], [1.0, 2.0, 3.0], [np.nan, 0.0]])
def test_capture_tilt_is_validated(tilt):
    data = _scene_dict(np.random.default_rng(0))
    data["capture_tilt_deg"] = tilt
    with pytest.raises(ValueError, match="capture_tilt_deg"):
        parse_scenario(data)
