"""Simulated capture: hits lie on the meshes, ranges and field of view hold, noise follows k z^2."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from matplotlib.path import Path as MplPath

from afford_jax.scene import (
    build_scene_mesh,
    capture,
    capture_views,
    extract_primitives,
    load_scenario,
    look_view,
    parse_scenario,
    scenario_views,
    voxel_down_sample,
)


@pytest.fixture(scope="module")
def sc():
    return load_scenario("scenario_1a")


def _wall_scene():
    """A hallway whose left wall stands 2 m from a sensor looking straight at it."""
    return parse_scenario(
        {
            "name": "wall",
            "start": [0.0, 0.0],
            "hallway": {"center": [0.0, 0.0], "length": 6.0, "width": 4.0, "wall_height": 3.0},
            "sensor": {"width": 80, "height": 60},
        }
    )


def test_noise_free_hits_lie_on_the_mesh(sc):
    s = sc.sensor.model_copy(
        update={"noise_k": 0.0, "dropout_base": 0.0, "width": 40, "height": 30}
    )
    views = scenario_views(sc, s)
    clouds = capture_views(sc, views, seed=0, sensor=s)
    mesh = build_scene_mesh(sc)
    pts = np.concatenate(clouds)
    sample = pts[np.random.default_rng(0).choice(len(pts), 2000, replace=False)]
    # trimesh's closest-point query is the reference for "on the surface".
    _, dist, _ = trimesh.proximity.closest_point(mesh, sample)
    assert dist.max() < 1e-4  # open3d casts in float32: ~1e-6 relative error at <= 10 m
    for v, c in zip(views, clouds, strict=True):
        if len(c) == 0:
            continue
        cam = (c - v.origin) @ v.rotation  # camera frame: x right, y down, z forward
        z = cam[:, 2]
        assert z.min() >= s.min_range - 1e-5 and z.max() <= s.max_range + 1e-5  # float32 rays
        half_h, half_v = np.radians(s.fov_deg[0]) / 2, np.radians(s.fov_deg[1]) / 2
        assert np.all(np.abs(cam[:, 0] / z) <= np.tan(half_h) + 1e-5)  # float32 rays
        assert np.all(np.abs(cam[:, 1] / z) <= np.tan(half_v) + 1e-5)  # float32 rays


def test_depth_noise_grows_with_square_of_distance():
    sc = _wall_scene()
    s = sc.sensor.model_copy(update={"noise_k": 2.85e-3, "dropout_base": 0.0})
    view = look_view([0.0, 0.0, 1.5], 90.0, 0.0)  # faces the left wall (inner face at y = 2)
    pts = capture_views(sc, [view], seed=3, sensor=s)[0]
    z = pts[:, 1]  # depth equals y for this view
    centre = np.abs(pts[:, 2] - 1.5) < 0.3
    sigma = np.std(z[centre] - 2.0)
    expect = 2.85e-3 * 2.0**2
    # ~1k samples: the sample std is within ~5 % of sigma; 15 % allows for the off-axis pixels.
    assert abs(sigma - expect) / expect < 0.15


def test_grazing_rays_drop_out():
    sc = _wall_scene()
    s = sc.sensor.model_copy(
        update={"noise_k": 0.0, "dropout_base": 0.0, "width": 120, "height": 90}
    )
    # Looking along the hallway, low and pitched down: the floor is seen from 13 to 90 deg incidence.
    view = look_view([0.0, 0.0, 0.8], 0.0, 30.0)
    s_all = s.model_copy(update={"grazing_start_deg": 89.9, "grazing_end_deg": 90.0})

    def floor_incidence(pts):
        pts = pts[np.abs(pts[:, 2]) < 1e-4]
        d = pts - view.origin
        return np.degrees(np.arccos(np.abs(d[:, 2]) / np.linalg.norm(d, axis=1)))

    kept = floor_incidence(capture_views(sc, [view], seed=0, sensor=s)[0])
    every = floor_incidence(capture_views(sc, [view], seed=0, sensor=s_all)[0])
    normal = (every < s.grazing_start_deg).sum()
    assert (kept < s.grazing_start_deg).sum() == normal  # no dropout before grazing starts
    lo, hi = (s.grazing_start_deg + s.grazing_end_deg) / 2, s.grazing_end_deg
    n_all = ((every >= lo) & (every < hi)).sum()
    n_kept = ((kept >= lo) & (kept < hi)).sum()
    # Past mid-ramp the drop probability is >= 25 %: expect clearly fewer hits (bounded away from 1).
    assert n_all > 100 and n_kept < 0.85 * n_all


def test_same_seed_same_cloud_and_size(sc):
    a = capture(sc, seed=5)
    b = capture(sc, seed=5)
    c = capture(sc, seed=6)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    # About 300k points before down-sampling (the benchmark's operating point).
    assert 150_000 < len(a) < 600_000


def test_voxel_down_sample_against_reference(sc):
    pts = capture(sc, seed=0)[:20000]
    v = 0.05
    got = voxel_down_sample(pts, v)
    # Reference: group by voxel key with a dict, mean per voxel.
    keys = np.floor((pts - pts.min(0)) / v).astype(int)
    groups: dict[tuple, list] = {}
    for k, p in zip(map(tuple, keys), pts, strict=True):
        groups.setdefault(k, []).append(p)
    ref = np.array([np.mean(groups[k], axis=0) for k in sorted(groups)])
    np.testing.assert_allclose(got, ref, atol=1e-12)  # same sums, different order of adds
    with pytest.raises(ValueError, match="voxel"):
        voxel_down_sample(pts, 0.0)


def test_bad_sensor_settings_raise():
    sc = _wall_scene()
    with pytest.raises(ValueError, match="min_range"):
        capture(sc, sensor=sc.sensor.model_copy(update={"min_range": 4.0}))
    with pytest.raises(ValueError, match="grazing"):
        capture(
            sc,
            sensor=sc.sensor.model_copy(
                update={"grazing_start_deg": 88.0, "grazing_end_deg": 80.0}
            ),
        )


def test_stations_stay_inside_a_closed_hallway():
    # A 3.5 m room with end walls, turned by 15 degrees, the start 0.5 m from the wall behind it:
    # the station just behind the start moves inside the room (it would stand in the wall) and
    # stations past the far wall are left out; the floor seen from inside covers the start.
    c, s = np.cos(np.radians(15.0)), np.sin(np.radians(15.0))
    sc = parse_scenario(
        {
            "name": "room",
            "start": [0.5, 0.0],
            "heading_deg": 15.0,
            "distances": [5.0],
            "hallway": {"center": [0.5 + 1.25 * c, 1.25 * s], "length": 3.5, "width": 2.8,
                        "yaw_deg": 15.0, "end_walls": True},
        }
    )  # fmt: skip
    d = sc.direction[:2]
    axis = np.array([c, s])
    centre = np.asarray(sc.hallway.center)
    for v in scenario_views(sc):
        along = (v.origin[:2] - centre) @ axis
        assert abs(along) <= 1.75 - 0.1 + 1e-9  # inside both end walls
    first = min((v.origin[:2] - sc.start_point[:2]) @ d for v in scenario_views(sc))
    assert first == pytest.approx(-0.4)
    floors = [p for p in extract_primitives(capture(sc, seed=0), seed=0) if p.normal[2] > 0.99]
    floor = min(floors, key=lambda p: abs(p.centroid[2]))
    outline = MplPath(floor.boundary_world()[:, :2])
    for ahead in (0.0, 0.1):  # both feet (0.1 m apart) stand on it
        assert outline.contains_point(sc.start_point[:2] + ahead * d)


def test_long_captures_show_progress(capsys):
    # A capture of more views than the shipped scenarios use reports its progress (on stderr);
    # a short one stays quiet.
    from afford_jax.scene import capture_views, load_scenario, scenario_views
    from afford_jax.scene._capture import _PROGRESS_VIEWS

    sc = load_scenario("scenario_1b")
    sensor = sc.sensor.model_copy(update={"width": 16, "height": 12})
    views = scenario_views(sc)
    capture_views(sc, views[:2], seed=0, sensor=sensor)
    assert "capture scenario_1b" not in capsys.readouterr().err
    many = (views * (_PROGRESS_VIEWS // len(views) + 1))[: _PROGRESS_VIEWS + 1]
    clouds = capture_views(sc, many, seed=0, sensor=sensor)
    assert len(clouds) == len(many)
    assert "capture scenario_1b" in capsys.readouterr().err


def test_views_of_a_turning_path_follow_it():
    # Stations along the path's arc length (not along its first leg's line), each looking along
    # the path's tangent there; the corner's second leg is seen from within the corridor.
    sc = load_scenario("scenario_corner")
    course = sc.course()
    pitch = math.sin(math.radians(sc.sensor.pitch_deg))
    forward = [v for v in scenario_views(sc) if abs(v.rotation[2, 2] + pitch) < 1e-9]
    assert len(forward) >= int(course.length / sc.sensor.station_spacing)
    for v in forward:
        s = course.project(v.origin[None, :2], step=0.005)
        xy, h = course.frame(s)
        assert np.linalg.norm(xy[0] - v.origin[:2]) < 0.01
        look = v.rotation[:, 2]  # the optical axis
        assert abs(np.angle(np.exp(1j * (math.atan2(look[1], look[0]) - h[0])))) < 1e-6
    second_leg = [v for v in forward if v.origin[1] > 1.0]
    assert second_leg  # stations round the corner
