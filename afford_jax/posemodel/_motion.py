"""Motions as joint trajectories with root poses, and their analysis into support phases.

A :class:`Motion` is what a demonstration is after retargeting to the robot
(and what an MMM file holds): frame times, the root link's world pose and the
joint vector per frame, plus the supporting surfaces of its scene. The
analysis runs forward kinematics (``afford_jax.robot.contact_points``),
detects contacts (``_segment``), and expresses the contact points in the
heading-aligned frame below the root, with the heading of the motion's overall
walking direction; heights count from the ground the pose stands on (``Motion.ground``:
a tread, a platform; the floor when it is not given).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_jax.posemodel._segment import Phase, SegmentParams, detect_contacts, support_phases
from afford_jax.posemodel._translation import path_direction


@dataclass(frozen=True)
class Motion:
    """A whole-body motion of the robot."""

    name: str
    t: np.ndarray  # frame times (s). Shape: (T,)
    root: np.ndarray  # root link world pose (x, y, z, qw, qx, qy, qz). Shape: (T, 7)
    q: np.ndarray  # joint vectors in the robot's joint order. Shape: (T, n_q)
    boxes: np.ndarray  # support surfaces (x0, x1, y0, y1, z) besides the floor. Shape: (S, 5)
    contact: np.ndarray | None = None  # ground-truth contacts when known (synthetic). Shape: (T, 4)
    # Height of the ground each frame's pose stands on (the highest ground under its feet);
    # None: the floor, z = 0. Shape: (T,)
    ground: np.ndarray | None = None

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.0


@dataclass(frozen=True)
class MotionAnalysis:
    """Contacts, phases and relative contact points of one motion."""

    contact: np.ndarray  # detected contacts. Shape: (T, 4)
    phases: list[Phase]
    ee_world: np.ndarray  # FK contact points. Shape: (T, 4, 3)
    ee_rel: np.ndarray  # contact points, heading-aligned frame below the root. Shape: (T, 4, 3)
    advance: np.ndarray  # root advance along the walking direction (m). Shape: (T,)
    ground: np.ndarray  # height of the ground each pose stands on (m). Shape: (T,)


def to_heading_frame(points: np.ndarray, root_xy: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Points ``(T, 4, 3)`` into the frame on the floor below each root, x along ``direction``."""
    c, s = float(direction[0]), float(direction[1])
    rel = np.asarray(points, dtype=np.float64).copy()
    rel[..., :2] -= np.asarray(root_xy)[:, None, :2]
    x, y = rel[..., 0].copy(), rel[..., 1].copy()
    rel[..., 0] = c * x + s * y
    rel[..., 1] = -s * x + c * y
    return rel


def analyse_motion(
    robot,
    motion: Motion,
    params: SegmentParams | None = None,
    contact_height: np.ndarray | None = None,
) -> MotionAnalysis:
    """FK, contact detection and support phases of a motion.

    ``contact_height (4,)``: height of each resting contact point above its surface
    (default: that of the robot's neutral stance, i.e. an ankle-frame foot contact sits
    at ankle height; hands rest with their contact point on the surface).
    """
    from afford_jax.posemodel._kinematics import contact_points_np, neutral_ee_rel

    if motion.q.shape != (len(motion.t), len(robot.joint_names)):
        raise ValueError(
            f"motion {motion.name!r}: q has shape {motion.q.shape}, expected "
            f"({len(motion.t)}, {len(robot.joint_names)}) for robot {robot.name!r}"
        )
    if contact_height is None:
        contact_height = np.zeros(4)
        contact_height[2:] = neutral_ee_rel(robot)[2:, 2]
    ee_world = contact_points_np(robot, motion.q, motion.root)
    contact = detect_contacts(ee_world, motion.dt, motion.boxes, params, contact_height)
    direction = path_direction(motion.root[:, :2])
    ground = np.zeros(len(motion.t)) if motion.ground is None else np.asarray(motion.ground, float)
    if ground.shape != (len(motion.t),):
        raise ValueError(
            f"motion {motion.name!r}: ground has shape {ground.shape}, expected ({len(motion.t)},)"
        )
    ee_rel = to_heading_frame(ee_world, motion.root[:, :2], direction)
    ee_rel[..., 2] -= ground[:, None]
    return MotionAnalysis(
        contact=contact,
        phases=support_phases(contact),
        ee_world=ee_world,
        ee_rel=ee_rel,
        advance=(motion.root[:, :2] - motion.root[:1, :2]) @ direction,
        ground=ground,
    )
