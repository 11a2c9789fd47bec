"""Foot support that a sole fits on with the path's heading, per task.

The support cloud keeps a point where a foot fits in its best orientation (the paper's
E = max over yaw), but a walking robot sets its feet down along the path. On a tread only a
little deeper than the sole, most of those points put the toe into the next riser or the
heel into the one below; IK reaches them and the body check refuses the pose, so the search
starves. With the collision test on, a task keeps only the foot support points whose sole,
laid along the heading, clears the scene's points off the support surfaces by the collision
margin: the sole is a capsule of radius :data:`SOLE_RADIUS` from heel to toe at that height
above the point, tested at :data:`SOLE_SAMPLES` points against the distance field's second
channel. The kernel and the reference planner rank the same points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from afford_jax._identity_cache import derived
from afford_jax.affordance import GridIndex, build_index

SOLE_RADIUS = 0.04
"""Radius of the sole's capsule, metres (about the sole's half width and its height)."""
SOLE_SAMPLES = 5
"""Points tested along the capsule's axis."""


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


def sole_clear(env, heading: float, margin: float, half_length: float) -> np.ndarray:
    """Which foot support points a sole of ``half_length`` laid along ``heading`` clears the
    off-support points at by ``margin``. Shape: (N,)."""
    from afford_jax.collision import field_distances

    pts = np.asarray(env.foot.points, np.float64)
    if len(pts) == 0:
        return np.zeros(0, bool)
    d = np.array([math.cos(heading), math.sin(heading), 0.0])
    reach = max(half_length - SOLE_RADIUS, 0.0)
    offs = np.linspace(-reach, reach, SOLE_SAMPLES)
    probe = pts[:, None, :] + offs[None, :, None] * d + np.array([0.0, 0.0, SOLE_RADIUS])
    dist = derived(env, "field_np", lambda: field_distances(env.distance))
    off = dist(probe.reshape(-1, 3))[:, 1].reshape(len(pts), SOLE_SAMPLES)
    return off.min(axis=1) >= SOLE_RADIUS + margin


def task_footing(env, heading: float, margin: float) -> Footing:
    """The foot support of a task: every point (``margin < 0``: no collision test) or those a
    sole along ``heading`` fits on (module docstring). Cached per scene, heading and margin."""

    def build() -> Footing:
        from afford_jax.affordance import AffordanceParams

        if margin < 0:
            n = len(env.foot.points)
            return Footing(env.foot.points, env.foot.expectation, env.foot_index, n, 0)
        keep = sole_clear(env, heading, margin, float(AffordanceParams.load().half_size("foot")[0]))
        pts, e = env.foot.points[keep], env.foot.expectation[keep]
        cell = float(env.foot_index.cell_size)
        index = build_index(pts, e, cell_size=cell, bucket=True)
        return Footing(pts, e, index, int(keep.sum()), int((~keep).sum()))

    return derived(env, ("footing", float(heading), float(margin)), build)
