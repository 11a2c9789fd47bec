"""Scene meshes (trimesh): floor slab, walls, tables with top, front apron and legs, ramps, boxes."""

from __future__ import annotations

import math
from typing import cast

import numpy as np
import trimesh

from afford_jax.scene._scenario import Box, Hallway, Ramp, Scenario, Stairs, Table


def _concatenate(meshes) -> trimesh.Trimesh:
    """``trimesh.util.concatenate`` of triangle meshes, typed as the triangle mesh it returns."""
    return cast(trimesh.Trimesh, trimesh.util.concatenate(meshes))


def _box(size, center, yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> trimesh.Trimesh:
    """A box of ``size`` rotated by pitch about its local y, then yaw about z, centred at ``center``."""
    m = trimesh.creation.box(extents=np.asarray(size, dtype=float))
    tf = trimesh.transformations.rotation_matrix(math.radians(yaw_deg), [0, 0, 1])
    tf = tf @ trimesh.transformations.rotation_matrix(-math.radians(pitch_deg), [0, 1, 0])
    tf[:3, 3] = center
    m.apply_transform(tf)
    return m


def _hallway_parts(h: Hallway, floor_z: float) -> dict[str, trimesh.Trimesh]:
    a = math.radians(h.yaw_deg)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    v = np.array([-u[1], u[0], 0.0])
    c = np.array([h.center[0], h.center[1], floor_z])
    t = h.wall_thickness
    full = h.length + 2 * t
    parts = {
        # Floor slab below z = floor_z, reaching under the walls so that no ray escapes through a seam.
        "floor": _box((full, h.width + 2 * t, t), c - [0, 0, t / 2], h.yaw_deg),
        "wall_left": _box(
            (full, t, h.wall_height),
            c + v * (h.width / 2 + t / 2) + [0, 0, h.wall_height / 2],
            h.yaw_deg,
        ),
        "wall_right": _box(
            (full, t, h.wall_height),
            c - v * (h.width / 2 + t / 2) + [0, 0, h.wall_height / 2],
            h.yaw_deg,
        ),
    }
    if h.end_walls:
        for name, s in (("wall_back", -1.0), ("wall_front", 1.0)):
            parts[name] = _box(
                (t, h.width, h.wall_height),
                c + s * u * (h.length / 2 + t / 2) + [0, 0, h.wall_height / 2],
                h.yaw_deg,
            )
    return parts


def _table_parts(
    t: Table, floor_z: float, path_start: np.ndarray, path_dir: np.ndarray, course=None
) -> list[trimesh.Trimesh]:
    a = math.radians(t.yaw_deg)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    v = np.array([-u[1], u[0], 0.0])
    c = np.array([t.center[0], t.center[1], floor_z])
    length, depth = t.size
    top_z = floor_z + t.height
    parts = [
        _box(
            (length, depth, t.top_thickness), c + [0, 0, t.height - t.top_thickness / 2], t.yaw_deg
        )
    ]
    under = t.height - t.top_thickness  # height of the underside of the top above the floor
    if t.apron_height > 0:
        # The apron hangs below the long edge that is nearer to the path (the "front"): the
        # straight path's line, or a turning path (``course``, an afford_jax.path.Path).
        edges = [c + s * v * depth / 2 for s in (-1.0, 1.0)]
        if course is None:
            left = np.array([-path_dir[1], path_dir[0], 0.0])
            lat = [abs((e - path_start) @ left) for e in edges]
        else:
            xy, _ = course.frame(np.arange(0.0, course.length + 0.01, 0.01))
            lat = [float(np.min(np.linalg.norm(xy - e[:2], axis=1))) for e in edges]
        s = -1.0 if lat[0] <= lat[1] else 1.0
        thick = 0.02
        h_ap = min(t.apron_height, under)
        centre = c + s * v * (depth / 2 - thick / 2) + [0, 0, under - h_ap / 2]
        parts.append(_box((length, thick, h_ap), centre, t.yaw_deg))
    ls, li = t.leg_size, t.leg_inset
    for su in (-1.0, 1.0):
        for sv in (-1.0, 1.0):
            pos = c + su * u * (length / 2 - li - ls / 2) + sv * v * (depth / 2 - li - ls / 2)
            parts.append(_box((ls, ls, under), pos + [0, 0, under / 2], t.yaw_deg))
    assert top_z > floor_z
    return parts


def _ramp_part(r: Ramp) -> trimesh.Trimesh:
    length, width, thick = r.size
    s = math.radians(r.slope_deg)
    a = math.radians(r.yaw_deg)
    # Offset from the top surface's centre to the slab's centre: half a thickness along the inward normal.
    n = np.array([-math.sin(s) * math.cos(a), -math.sin(s) * math.sin(a), math.cos(s)])
    centre = np.asarray(r.center, dtype=float) - n * thick / 2
    return _box((length, width, thick), centre, r.yaw_deg, r.slope_deg)


def _stairs_part(st: Stairs, floor_z: float) -> trimesh.Trimesh:
    """Solid blocks from the floor up to each step's tread and to the landing."""
    a = math.radians(st.yaw_deg)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    start = np.array([st.start[0], st.start[1], floor_z])
    blocks = []
    for lo, hi, top in st.blocks():
        if top <= 0:
            continue
        centre = start + u * (lo + hi) / 2 + [0.0, 0.0, top / 2]
        blocks.append(_box((hi - lo, st.width, top), centre, st.yaw_deg))
    return _concatenate(blocks)


def _box_part(b: Box) -> trimesh.Trimesh:
    return _box(b.size, b.center, b.yaw_deg)


def scene_parts(scenario: Scenario) -> dict[str, trimesh.Trimesh]:
    """Named meshes of the scene: ``floor``, ``wall_*``, ``table:<name>``, ``ramp:<i>``, ``box:<i>``."""
    parts = _hallway_parts(scenario.hallway, scenario.floor_z)
    for t in scenario.tables:
        parts[f"table:{t.name}"] = _concatenate(
            _table_parts(
                t,
                scenario.table_base(t),
                scenario.start_point,
                scenario.direction,
                scenario.course() if scenario.path else None,
            )
        )
    for i, r in enumerate(scenario.ramps):
        parts[f"ramp:{i}"] = _ramp_part(r)
    for i, b in enumerate(scenario.boxes):
        parts[f"box:{i}"] = _box_part(b)
    for i, st in enumerate(scenario.stairs):
        parts[f"stairs:{i}"] = _stairs_part(st, scenario.floor_z)
    return parts


def build_scene_mesh(scenario: Scenario) -> trimesh.Trimesh:
    """The whole scene as one triangle mesh (world frame, z up)."""
    return _concatenate(list(scene_parts(scenario).values()))
