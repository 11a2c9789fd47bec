"""Primitive extraction against the scenarios' ground truth and against reference fits."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from afford_jax.scene import (
    SCENARIO_NAMES,
    Primitive,
    capture,
    cloud_spacing,
    extract_primitives,
    find_floor,
    load_scenario,
    parse_scenario,
    surface_noise,
    voxel_down_sample,
)


@pytest.fixture(scope="module")
def extracted(shipped):
    """``extracted[name]``: (scenario, points, primitives), captured once per session (conftest)."""
    return shipped


def _tops_matching(prims: list[Primitive], top: dict) -> list[Primitive]:
    """Horizontal primitives whose centroid lies over the ground-truth top, near its height."""
    c = top["center"]
    half = max(top["size"]) / 2
    return [
        p
        for p in prims
        if p.normal[2] > 0.95
        and np.linalg.norm(p.centroid[:2] - c[:2]) < half
        and abs(p.centroid[2] - c[2]) < 0.1
    ]


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_table_tops_match_ground_truth(extracted, name):
    sc, _, prims = extracted[name]
    for top in sc.ground_truth_tops():
        match = _tops_matching(prims, top)
        assert len(match) == 1, (name, top["name"], len(match))  # exactly one primitive per top
        p = match[0]
        assert abs(p.centroid[2] - top["z"]) < 0.02  # the brief's 2 cm
        assert abs(p.area - top["area"]) / top["area"] < 0.15  # the brief's 15 %
        # basis[0] runs along the longer side, extents are (long, short).
        assert p.extents[0] >= p.extents[1]
        yaw = np.radians(top["yaw_deg"])
        assert abs(p.basis[0] @ [np.cos(yaw), np.sin(yaw), 0.0]) > 0.99  # within ~8 deg
    floor = find_floor(prims)
    assert abs(floor.centroid[2] - sc.floor_z) < 0.02  # same 2 cm as for tops
    assert floor.normal[2] > 0.999


@pytest.mark.slow
@pytest.mark.parametrize("name", ["scenario_2", "scenario_4"])
def test_same_seed_same_primitives(extracted, name):
    sc, pts, prims = extracted[name]
    again = extract_primitives(capture(sc, seed=0), seed=0)
    assert len(again) == len(prims)
    for a, b in zip(prims, again, strict=True):
        np.testing.assert_array_equal(a.centroid, b.centroid)
        np.testing.assert_array_equal(a.boundary, b.boundary)
        np.testing.assert_array_equal(a.inliers, b.inliers)


def test_primitive_contract_against_references(extracted):
    _, pts, prims = extracted["scenario_3"]
    for p in prims:
        assert abs(np.linalg.norm(p.normal) - 1) < 1e-9  # unit vectors, float64 rounding
        np.testing.assert_allclose(p.basis @ p.basis.T, np.eye(2), atol=1e-9)  # orthonormal rows
        np.testing.assert_allclose(
            np.cross(p.basis[0], p.basis[1]), p.normal, atol=1e-9
        )  # n = u x v
        # The convex boundary turns left at every vertex (counter-clockwise), and its area is the
        # area of scipy's hull of the same vertices.
        e = np.roll(p.boundary, -1, axis=0) - p.boundary
        assert np.all(e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1) > 0)
        assert abs(ConvexHull(p.boundary).volume - p.area) < 1e-9  # float64 rounding
        assert p.n_inliers == len(p.inliers) and np.all(np.diff(p.inliers) > 0)
    # Reference plane fit: least squares z = a x + b y + c (scipy) on a table top's inliers.
    top = next(p for p in prims if p.normal[2] > 0.95 and p.centroid[2] > 0.5)
    q = pts[top.inliers]
    coef = scipy.linalg.lstsq(np.c_[q[:, :2], np.ones(len(q))], q[:, 2])[0]
    n_ref = np.array([-coef[0], -coef[1], 1.0]) / np.linalg.norm([-coef[0], -coef[1], 1.0])
    assert np.degrees(np.arccos(min(1.0, n_ref @ top.normal))) < 1.0  # voxel means vs raw points
    z_ref = coef[0] * top.centroid[0] + coef[1] * top.centroid[1] + coef[2]
    assert (
        abs(z_ref - top.centroid[2]) < 0.005
    )  # raw-point vs voxel-mean fit: noise ~ 3 mm at 1.5 m
    # Reference hull area: scipy's convex hull of the raw inliers projected into the plane.
    uv = (q - top.centroid) @ top.basis.T
    hull_ref = ConvexHull(uv).volume
    assert (
        top.area <= hull_ref + 1e-9 and top.area > 0.9 * hull_ref
    )  # voxel means sit inside the raw hull


def test_rotated_shifted_user_cloud(extracted):
    # Any heading and a floor not at z = 0: rotate scenario 3 about z by 37 deg and lift it by 0.4 m.
    sc, pts, prims = extracted["scenario_3"]
    rot = Rotation.from_euler("z", 37, degrees=True)
    moved = rot.apply(pts) + [1.0, -2.0, 0.4]
    got = extract_primitives(moved, seed=0)
    floor = find_floor(got)
    assert abs(floor.centroid[2] - 0.4) < 0.02  # 2 cm, as for the scenarios
    for top in sc.ground_truth_tops():
        t = dict(top, center=rot.apply(top["center"]) + [1.0, -2.0, 0.4])
        t["z"] = t["center"][2]
        match = _tops_matching(got, t)
        assert len(match) == 1
        assert abs(match[0].area - top["area"]) / top["area"] < 0.15  # the brief's 15 %


def test_two_coplanar_patches_and_a_ramp():
    # Synthetic cloud: two 1 x 0.6 m rectangles at z = 0.8, 0.1 m apart, plus a 30 deg ramp.
    rng = np.random.default_rng(0)
    a = np.c_[rng.uniform(0, 1, (6000, 2)) * [1.0, 0.6], np.full(6000, 0.8)]
    b = a + [1.1, 0, 0]
    s = np.radians(30)
    uv = rng.uniform(0, 1, (8000, 2)) * [1.5, 1.0]
    ramp = np.c_[uv[:, 0] * np.cos(s), uv[:, 1] + 2.0, uv[:, 0] * np.sin(s)]
    pts = np.vstack([a, b, ramp]) + rng.normal(0, 0.002, (20000, 3))
    prims = extract_primitives(pts, seed=1)
    flat = sorted((p for p in prims if p.normal[2] > 0.99), key=lambda p: p.centroid[0])
    assert len(flat) == 2
    for p, x0 in zip(flat, (0.5, 1.6), strict=True):
        assert (
            abs(p.centroid[0] - x0) < 0.02 and abs(p.area - 0.6) / 0.6 < 0.1
        )  # voxel edge loss < 10 %
    tilted = [p for p in prims if 0.5 < p.normal[2] < 0.99]
    assert len(tilted) == 1
    n_ref = np.array([-np.sin(s), 0.0, np.cos(s)])
    assert np.degrees(np.arccos(tilted[0].normal @ n_ref)) < 1.0  # 2 mm noise over 1.5 m: << 1 deg


def test_ramp_scenario_is_found():
    d = {
        "name": "ramp",
        "start": [0.0, 0.0],
        "distances": [3.0],
        "hallway": {"center": [2.0, 0.0], "length": 6.0, "width": 2.8},
        "ramps": [{"center": [2.5, 0.0, 0.45], "size": [1.8, 1.0, 0.1], "slope_deg": 30.0}],
    }
    sc = parse_scenario(d)
    prims = extract_primitives(capture(sc, seed=0), seed=0)
    s = np.radians(30)
    n_ref = np.array([-np.sin(s), 0.0, np.cos(s)])
    best = max(prims, key=lambda p: p.normal @ n_ref)
    assert np.degrees(np.arccos(min(1.0, best.normal @ n_ref))) < 2.0  # depth noise, partial view


def _voxel_z_spread(pts: np.ndarray, voxel: float, z0: float) -> float:
    """Robust std of the voxel means' heights about the true plane z = z0 (what surface_noise estimates)."""
    _, inv = np.unique(np.floor(pts / voxel).astype(np.int64), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    z = np.bincount(inv, pts[:, 2]) / np.bincount(inv) - z0
    return float(np.sqrt(np.median(z**2) / 0.4549))  # the median of chi2(1) is 0.4549


@pytest.mark.parametrize("sigma", [0.002, 0.005])
def test_surface_noise_matches_known_plane_noise(sigma):
    # A 6 x 4 m plane in the middle of one voxel layer, about one point per 3 cm voxel, with
    # Gaussian height noise: the estimate (spread of voxel neighbourhoods along their normals)
    # against the voxel means' true spread about the plane.
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 1, (30_000, 2)) * [6.0, 4.0]
    pts = np.c_[xy, 0.015 + rng.normal(0, sigma, len(xy))]
    truth = _voxel_z_spread(pts, 0.03, 0.015)
    assert truth > 0.7 * sigma  # few voxels average more than one point
    assert abs(surface_noise(pts) - truth) / truth < 0.25


@pytest.mark.slow
def test_noisy_sensor_floor_still_covers_the_start(extracted):
    # Four times the default depth noise: with a fixed 2 cm inlier distance the floor breaks into
    # fragments, none of which reaches the start; the noise-scaled default keeps it whole.
    sc = load_scenario("scenario_2")
    noisy = parse_scenario(
        dict(sc.model_dump(), sensor=dict(sc.sensor.model_dump(), noise_k=6e-3, dropout_base=0.15))
    )
    pts = capture(noisy, seed=0)
    assert surface_noise(pts) > 2.5 * surface_noise(extracted["scenario_2"][1])

    def covers_start(prims):
        for p in prims:
            if p.normal[2] < 0.99 or abs(p.centroid[2] - noisy.floor_z) > 0.05:
                continue
            if MplPath(p.boundary_world()[:, :2]).contains_point(noisy.start):
                return True
        return False

    assert covers_start(extract_primitives(pts, seed=0))
    assert not covers_start(extract_primitives(pts, seed=0, distance=0.02))


def test_default_noise_keeps_the_two_centimetre_inlier_distance(extracted):
    # At the simulated Xtion's noise the scaled distance stays at its 2 cm floor: same primitives.
    _, pts, prims = extracted["scenario_1a"]
    fixed = extract_primitives(pts, seed=0, distance=0.02)
    assert len(prims) == len(fixed)
    assert all(np.array_equal(a.inliers, b.inliers) for a, b in zip(prims, fixed, strict=True))


@pytest.mark.parametrize("step", [0.05, 0.08])
def test_cloud_spacing_of_a_lattice(step):
    # Points on a square lattice of known step (coarser than the 3 cm voxels): the spacing is the step.
    g = np.arange(0.0, 3.0, step)
    pts = np.stack(np.meshgrid(g, g, [0.5]), -1).reshape(-1, 3) + 0.001  # off the voxel edges
    assert cloud_spacing(pts) == pytest.approx(step, rel=1e-6)


def test_sparse_cloud_gets_coarser_voxels(extracted):
    # Scenario 4 down-sampled to 5 cm: 3 cm voxels would not touch (no connected surface, no floor);
    # the default voxel follows the cloud's spacing and finds the floor and both table tops.
    sc, pts, _ = extracted["scenario_4"]
    sparse = voxel_down_sample(pts, 0.05)
    assert cloud_spacing(sparse) > 0.04 > 0.03 > cloud_spacing(pts)
    with pytest.raises(ValueError, match="no floor"):
        find_floor(extract_primitives(sparse, seed=0, voxel=0.03))
    prims = extract_primitives(sparse, seed=0)
    assert abs(find_floor(prims).centroid[2] - sc.floor_z) < 0.02
    for top in sc.ground_truth_tops():
        match = _tops_matching(prims, top)
        assert len(match) == 1
        assert abs(match[0].area - top["area"]) / top["area"] < 0.25  # a 6 cm voxel's edge loss


def test_bad_input_raises():
    with pytest.raises(ValueError, match="empty"):
        extract_primitives(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        extract_primitives(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        extract_primitives(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        extract_primitives(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="voxel"):
        extract_primitives(np.random.default_rng(0).random((100, 3)), voxel=-1.0)
    with pytest.raises(ValueError, match="hull"):
        extract_primitives(np.random.default_rng(0).random((100, 3)), hull="alpha")
    # Points that span no plane give a well-defined empty result, not NaN.
    line = np.c_[np.linspace(0, 1, 500), np.zeros(500), np.zeros(500)]
    assert extract_primitives(line) == []
    with pytest.raises(ValueError, match="no floor"):
        find_floor([])


@pytest.mark.slow
def test_concave_hull_option(extracted):
    shapely = pytest.importorskip("shapely")  # the concave hull needs shapely
    _, pts, prims = extracted["scenario_1a"]
    con = extract_primitives(pts, seed=0, hull="concave")
    assert len(con) == len(prims)
    for a, b in zip(prims, con, strict=True):
        assert b.area <= a.area + 1e-9  # a concave hull lies inside the convex hull
        assert shapely.LinearRing(b.boundary).is_ccw


def test_vertical_normals_face_the_viewer_side(extracted):
    sc, pts, prims = extracted["scenario_1a"]
    half = sc.hallway.width / 2
    walls = [p for p in prims if abs(p.normal[2]) < 0.1 and abs(abs(p.centroid[1]) - half) < 0.05]
    assert len(walls) >= 2
    for w in walls:
        # Walls face the hallway's inside, where the sensor was (analytic inward normal -sign(y) y).
        assert w.normal @ [0.0, -np.sign(w.centroid[1]), 0.0] > 0.99
    # An explicit viewpoint behind the left wall flips that wall's normal.
    left = max(walls, key=lambda p: p.centroid[1])
    flipped = extract_primitives(pts, seed=0, viewpoint=[left.centroid[0], half + 5.0, 1.0])
    same = min(flipped, key=lambda p: np.linalg.norm(p.centroid - left.centroid))
    assert same.normal[1] > 0.99
