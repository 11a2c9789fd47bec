"""Simulated depth capture: an Xtion-like sensor ray-casts the scene from several viewpoints.

Each view is a pinhole depth camera (open3d ``RaycastingScene``); a hit is kept
when its depth lies in the valid range and it survives a dropout that grows at
grazing incidence; the depth then gets Gaussian noise with sigma = k * z^2
along the ray. All views are expressed in the world frame (a registered cloud).
Same scenario, sensor and seed give the same cloud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from afford_jax.scene._mesh import build_scene_mesh
from afford_jax.scene._scenario import Scenario, SensorConfig
from afford_jax.scene._voxels import voxel_down_sample


@dataclass(frozen=True)
class View:
    """One sensor pose: optical centre and a camera-to-world rotation (x right, y down, z forward)."""

    origin: np.ndarray
    """Optical centre in the world frame. Shape: (3,)."""
    rotation: np.ndarray
    """Columns are the camera x (right), y (down) and z (forward) axes in the world frame. Shape: (3, 3)."""


_PROGRESS_VIEWS = 60
"""Captures of more views than this show a progress bar (the shipped scenarios have 17-21)."""


def look_view(origin, yaw_deg: float, pitch_down_deg: float) -> View:
    """A view at ``origin`` looking along ``yaw_deg`` (from +x), pitched down by ``pitch_down_deg``."""
    y, p = math.radians(yaw_deg), math.radians(pitch_down_deg)
    fwd = np.array([math.cos(p) * math.cos(y), math.cos(p) * math.sin(y), -math.sin(p)])
    right = np.array([math.sin(y), -math.cos(y), 0.0])
    down = np.cross(fwd, right)
    return View(np.asarray(origin, dtype=float), np.stack([right, down, fwd], axis=1))


def scenario_views(scenario: Scenario, sensor: SensorConfig | None = None) -> list[View]:
    """Viewpoints along the path: stations every ``station_spacing`` from just behind the start to
    past the longest distance, each with a forward view and a left and right side view at eye height;
    plus one raised overview per table looking steeply down on its top from the path line.

    Stations stay inside the hallway: one that would stand in or beyond an end wall (a start
    close to the wall behind it) moves forward along the path to 0.1 m inside the wall, and
    stations past the far end wall are left out, so every station sees the hallway from within."""
    s = sensor or scenario.sensor
    d = scenario.direction
    h = scenario.heading_deg
    start = scenario.start_point
    z_eye = scenario.floor_z + s.eye_height
    views = []
    longest = max(scenario.distances) if scenario.distances else 0.0
    n_st = int(math.floor((longest + 0.5) / s.station_spacing)) + 1
    inside = _hallway_span(scenario, margin=0.1)
    if scenario.path:  # a path that turns: stations along it, looking along its tangent
        views += _path_station_views(scenario, s)
        n_st = 0
    for i in range(n_st):
        along = -0.5 + i * s.station_spacing
        if inside is not None:
            lo, hi = inside
            if along > hi or (along < lo and lo > 0.0):
                continue
            along = max(along, lo)
        p = start + d * along
        # The sensor is carried at eye height over the ground under the station (stairs, ramps).
        p = np.array([p[0], p[1], z_eye + float(scenario.ground_height(p[:2])) - scenario.floor_z])
        views.append(look_view(p, h, s.pitch_deg))
        views.append(look_view(p, h + s.side_yaw_deg, s.side_pitch_deg))
        views.append(look_view(p, h - s.side_yaw_deg, s.side_pitch_deg))
    left = np.array([-d[1], d[0], 0.0])
    course = scenario.course() if scenario.path else None
    for t in scenario.tables:
        # One raised view per ~0.9 m of table length, from the path line, looking across and down.
        a = math.radians(t.yaw_deg)
        axis = np.array([math.cos(a), math.sin(a), 0.0])
        n_ov = max(1, math.ceil(t.size[0] / 0.9))
        for k in range(n_ov):
            base = scenario.table_base(t)
            c = np.array([t.center[0], t.center[1], base])
            c = c + axis * t.size[0] * ((k + 0.5) / n_ov - 0.5)
            if course is None:
                along = (c - start) @ d
                lat = (c - start) @ left
                foot = start + d * along  # the point's foot on the path line
                yaw_path = h
            else:  # the point's foot on the path, and the path's heading there
                xy, hp = course.frame(course.project(c[None, :2]))
                foot, hp = np.array([xy[0, 0], xy[0, 1], 0.0]), float(hp[0])
                lat = float((c[:2] - foot[:2]) @ np.array([-math.sin(hp), math.cos(hp)]))
                yaw_path = math.degrees(hp)
            eye = np.array([foot[0], foot[1], base + max(s.overview_height, t.height + 0.6)])
            yaw = yaw_path + (90.0 if lat >= 0 else -90.0)
            dz = eye[2] - (base + t.height)
            pitch = math.degrees(math.atan2(dz, max(abs(lat), 1e-3)))
            views.append(look_view(eye, yaw, min(pitch, 80.0)))
    return views


def _path_station_views(scenario: Scenario, s: SensorConfig) -> list[View]:
    """Stations every ``station_spacing`` along a turning path, from just behind the start to
    just past its end, each with a forward and two side views along the path's tangent; a
    station less than 0.1 m inside the hallway's outline is left out."""
    course = scenario.course()
    hw = scenario.hallway
    a = math.radians(hw.yaw_deg)
    u, v = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    n_st = int(math.floor((course.length + 1.0) / s.station_spacing)) + 1
    views = []
    for i in range(n_st):
        (p,), (hd,) = course.frame(np.array([-0.5 + i * s.station_spacing]))
        rel = p - np.asarray(hw.center, float)
        if abs(rel @ v) > hw.width / 2 - 0.1 or (
            hw.end_walls and abs(rel @ u) > hw.length / 2 - 0.1
        ):
            continue
        z = scenario.floor_z + s.eye_height + float(scenario.ground_height(p)) - scenario.floor_z
        eye, yaw = np.array([p[0], p[1], z]), math.degrees(hd)
        views.append(look_view(eye, yaw, s.pitch_deg))
        views.append(look_view(eye, yaw + s.side_yaw_deg, s.side_pitch_deg))
        views.append(look_view(eye, yaw - s.side_yaw_deg, s.side_pitch_deg))
    return views


def _hallway_span(scenario: Scenario, margin: float) -> tuple[float, float] | None:
    """Path offsets ``[lo, hi]`` (from the start, along the heading) that lie inside the hallway.

    Inside means at least ``margin`` from the hallway's walls (the side walls, and the end walls
    when it has them); None when the path line does not run inside it at all.
    """
    hw = scenario.hallway
    a = math.radians(hw.yaw_deg)
    u, v = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    rel = scenario.start_point[:2] - np.asarray(hw.center, dtype=float)
    d = scenario.direction[:2]
    lo, hi = -np.inf, np.inf
    bounds = [(v, hw.width / 2 - margin)] + ([(u, hw.length / 2 - margin)] if hw.end_walls else [])
    for axis, half in bounds:
        p0, rate = float(rel @ axis), float(d @ axis)  # coordinate along the axis: p0 + rate * s
        if abs(rate) < 1e-12:
            if abs(p0) > half:
                return None
            continue
        s1, s2 = (-half - p0) / rate, (half - p0) / rate
        lo, hi = max(lo, min(s1, s2)), min(hi, max(s1, s2))
    return (lo, hi) if lo <= hi else None


def _rays(view: View, s: SensorConfig) -> np.ndarray:
    """Unit ray directions of one view in the world frame, row-major pixels. Shape: (H*W, 3)."""
    fx = (s.width / 2) / math.tan(math.radians(s.fov_deg[0]) / 2)
    fy = (s.height / 2) / math.tan(math.radians(s.fov_deg[1]) / 2)
    uu, vv = np.meshgrid(np.arange(s.width) + 0.5, np.arange(s.height) + 0.5)
    cam = np.stack(
        [(uu - s.width / 2) / fx, (vv - s.height / 2) / fy, np.ones_like(uu)], -1
    ).reshape(-1, 3)
    d = cam @ view.rotation.T
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _raycasting_scene(scenario: Scenario) -> o3d.t.geometry.RaycastingScene:
    mesh = build_scene_mesh(scenario)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        # open3d's stubs list no numpy overload of Tensor(); it takes numpy arrays.
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),  # type: ignore[call-overload]
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),  # type: ignore[call-overload]
    )
    return scene


def capture_views(
    scenario: Scenario, views: list[View], seed: int = 0, sensor: SensorConfig | None = None
) -> list[np.ndarray]:
    """Ray-cast each view; returns one world-frame cloud per view, each shape (N_v, 3)."""
    s = sensor or scenario.sensor
    if s.min_range >= s.max_range:
        raise ValueError(f"sensor min_range {s.min_range} must be below max_range {s.max_range}")
    if s.grazing_start_deg >= s.grazing_end_deg:
        raise ValueError("sensor grazing_start_deg must be below grazing_end_deg")
    scene = _raycasting_scene(scenario)
    rng = np.random.default_rng(seed)
    clouds = []
    if len(views) > _PROGRESS_VIEWS:  # a long capture shows its progress
        from tqdm import tqdm

        views = tqdm(views, desc=f"capture {scenario.name}", unit="view", leave=False)
    for view in views:
        dirs = _rays(view, s)
        # Depth z is measured along the optical axis, range t along the ray: z = t * cos(off-axis angle).
        cos_axis = dirs @ view.rotation[:, 2]
        rays = np.concatenate([np.broadcast_to(view.origin, dirs.shape), dirs], 1).astype(
            np.float32
        )
        ans = scene.cast_rays(o3d.core.Tensor(rays))  # type: ignore[call-overload]
        t = ans["t_hit"].numpy().astype(np.float64)
        n = ans["primitive_normals"].numpy().astype(np.float64)
        # Draw all random numbers for every pixel so the stream does not depend on hits.
        u_drop = rng.random(t.shape[0])
        g_noise = rng.standard_normal(t.shape[0])
        hit = np.isfinite(t)
        t = np.where(hit, t, 0.0)
        z = t * cos_axis
        valid = hit & (z >= s.min_range) & (z <= s.max_range)
        cos_inc = np.abs(np.sum(n * dirs, axis=1))
        inc = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
        ramp = np.clip(
            (inc - s.grazing_start_deg) / (s.grazing_end_deg - s.grazing_start_deg), 0.0, 1.0
        )
        p_drop = s.dropout_base + (1.0 - s.dropout_base) * ramp**2
        valid &= u_drop >= p_drop
        z_noisy = z + s.noise_k * z**2 * g_noise
        t_noisy = z_noisy / cos_axis
        pts = view.origin + dirs * t_noisy[:, None]
        clouds.append(pts[valid])
    return clouds


def capture(
    scenario: Scenario,
    seed: int = 0,
    *,
    sensor: SensorConfig | None = None,
    voxel: float | None = None,
) -> np.ndarray:
    """Registered world-frame cloud of the scenario seen from :func:`scenario_views`.

    ``voxel`` (metres) optionally down-samples the merged cloud. A scenario with a
    ``capture_tilt_deg`` gets its cloud rotated last (after the noise and the down-sampling) about
    its ``start_point`` by ``scenario.capture_rotation()``, so a tilted capture is the level
    capture of the same seed rotated; a level scenario's cloud is returned untouched.
    :func:`capture_views` always gives the level per-view clouds. Returns shape (N, 3), float64.
    """
    s = sensor or scenario.sensor
    clouds = capture_views(scenario, scenario_views(scenario, s), seed=seed, sensor=s)
    pts = np.concatenate(clouds, axis=0) if clouds else np.zeros((0, 3))
    if voxel is not None and pts.shape[0]:
        pts = voxel_down_sample(pts, voxel)
    if tuple(scenario.capture_tilt_deg) != (0.0, 0.0):
        start = scenario.start_point
        pts = (pts - start) @ scenario.capture_rotation().T + start
    return pts
