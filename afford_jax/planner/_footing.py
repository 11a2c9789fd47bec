"""Foot support that the foot fits on with the path's heading, per task.

The support cloud keeps a point where a foot fits in its best orientation (the paper's
E = max over yaw), but a walking robot sets its feet down along the path. On a tread only a
little deeper than the foot, most of those points put the toe into the next riser or the
heel into the one below; IK reaches them and the body check refuses the pose, so the search
starves. With the collision test on, a task keeps only the foot support points where the
foot's own collision spheres, as they sit around the contact point in the start pose
(``LFRF_1``, both feet), turned to the heading, keep the collision margin (less half the ground's
noise) from the scene's points off the support surfaces (the distance field's second channel):
the contact foot's rule in afford_jax.collision, for the foot set flat on the point. A point must not hover
either: where the scene points around it (within :data:`_AROUND` horizontally, 5 cm up or
down) lie lower by more than :data:`HOVER` (or half the ground's noise) in the median, it lies
on a plane's boundary carried over a lower neighbouring surface (a platform's edge over the
top of a ramp, whose points fall within the platform's inlier distance). Ground nobody saw
(under the start, in a sensor's blind spot) is kept. The kernel and the reference planner rank
the same points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from afford_jax._identity_cache import derived
from afford_jax.affordance import GridIndex, build_index

HOVER = 0.01
"""A foot support point whose surrounding scene points lie this much lower hovers, metres."""
_AROUND = 0.03
_NEIGHBOURS = 8


@dataclass(frozen=True)
class Footing:
    """The foot support points of one task (heading, margin) and their grid index."""

    points: np.ndarray = field(repr=False)
    """Shape: (M, 3)."""
    expectation: np.ndarray = field(repr=False)
    """Shape: (M,)."""
    index: GridIndex = field(repr=False)
    kept: int
    dropped: int


def foot_probe(model) -> tuple[np.ndarray, np.ndarray]:
    """The feet's collision spheres relative to their contact points in the start pose,
    heading +x: offsets (K, 3) and radii (K,) of both feet's spheres (cached per model)."""

    def build():
        from afford_jax.collision import sphere_centers_np
        from afford_jax.planner._search import pose_spheres

        robot, vocab = model.robot, model.vocab
        spheres = pose_spheres(model)
        i = model.start_id
        root = robot.root_pose(np.array([0.0, 0.0, float(vocab.root_height[i])]), 0.0)
        q = np.asarray(vocab.q[i], np.float32)
        centres = sphere_centers_np(robot, spheres, q, root)
        ee = robot.contact_points(q[None], root[None])[0]
        distal = np.asarray(spheres.distal)
        radius = np.asarray(spheres.radius, np.float64)
        offs, rads = [], []
        for k in (2, 3):  # LF, RF (EE_NAMES order)
            offs.append(centres[distal[:, k]] - ee[k])
            rads.append(radius[distal[:, k]])
        return np.concatenate(offs), np.concatenate(rads)

    return derived(model, "foot_probe", build)


def foot_clear(
    env, offsets: np.ndarray, radius: np.ndarray, heading: float | np.ndarray, margin: float
) -> np.ndarray:
    """Which foot support points the feet's spheres (``offsets`` turned to ``heading``: one
    for all points, or one per point (N,)) clear the off-support points at by ``margin``.
    Shape: (N,)."""
    from afford_jax.collision import field_distances

    pts = np.asarray(env.foot.points, np.float64)
    if len(pts) == 0:
        return np.zeros(0, bool)
    if np.ndim(heading) == 0:
        c, s = math.cos(float(heading)), math.sin(float(heading))  # type: ignore[arg-type]
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        offs = (offsets @ turn.T)[:, None, :]  # (K, 1, 3): one offset for all points
    else:  # (K, N, 3): each point's own heading
        each = np.asarray(heading, float)
        cos, sin = np.cos(each)[None], np.sin(each)[None]
        x, y = offsets[:, :1], offsets[:, 1:2]
        z = np.broadcast_to(offsets[:, 2:3], (len(offsets), len(each)))
        offs = np.stack([cos * x - sin * y, sin * x + cos * y, z], axis=-1)
    dist = derived(env, "field_np", lambda: field_distances(env.distance))
    # Seen ground: exact distances to the kept scene points (the field reads high right on a
    # surface, by up to about half a cell).
    ok = ~_hovering(env, pts)
    for k in range(len(offs)):  # one sphere at a time: memory stays (N, 3)
        d = dist(pts + offs[k])[:, 1]
        ok &= d - radius[k] >= margin
    return ok


def _hovering(env, pts: np.ndarray) -> np.ndarray:
    """Support points above the median height of the scene points around them (module
    docstring); points with fewer than 3 scene points around are not hovering. Shape: (N,)."""
    from scipy.spatial import cKDTree

    cloud = env.field_points
    tree = derived(env, "field_tree_xy", lambda: cKDTree(cloud[:, :2]))
    _, idx = tree.query(pts[:, :2], k=_NEIGHBOURS, distance_upper_bound=_AROUND, workers=-1)
    found = idx < len(cloud)
    dz = np.where(found, cloud[np.minimum(idx, len(cloud) - 1), 2] - pts[:, 2:3], np.nan)
    dz = np.where(np.abs(dz) <= 0.05, dz, np.nan)
    enough = np.sum(np.isfinite(dz), axis=1) >= 3
    with np.errstate(all="ignore"):
        median = np.nanmedian(np.where(enough[:, None], dz, 0.0), axis=1)
    return enough & (median < -max(HOVER, 0.5 * float(env.ground_noise)))


def task_footing(env, model, course, margin: float) -> Footing:
    """The foot support of a task: every point (``margin < 0``: no collision test) or those the
    feet fit on along its path ``course`` (afford_jax.path.Path; module docstring), turned
    to the heading of the path point nearest to each. Cached per scene, model, path, margin."""

    def build() -> Footing:
        if margin < 0:
            n = len(env.foot.points)
            return Footing(env.foot.points, env.foot.expectation, env.foot_index, n, 0)
        offsets, radius = foot_probe(model)
        # The margin less half the ground's noise (1.25 sigma): on a noisy floor the sensor's
        # scatter is what the margin would meet first; the kernel still tests every pose with
        # the full margin.
        probe_margin = max(0.0, margin - 0.5 * float(env.ground_noise))
        if course.is_straight:
            heading: float | np.ndarray = float(course.heading0[0])
        else:  # each point turned to the heading of the path point nearest to it
            heading = course.frame(course.project(env.foot.points))[1]
        keep = foot_clear(env, offsets, radius, heading, probe_margin)
        pts, e = env.foot.points[keep], env.foot.expectation[keep]
        index = build_index(pts, e, cell_size=float(env.foot_index.cell_size), bucket=True)
        return Footing(pts, e, index, int(keep.sum()), int((~keep).sum()))

    if course.is_straight:
        key: tuple = (float(course.heading0[0]),)
    else:
        key = (course.waypoints.tobytes(), course.corner_radius)
    return derived(env, ("footing", id(model), *key, float(margin)), build)
