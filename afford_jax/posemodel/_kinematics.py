"""The robot side of the pose pipeline: batched limb IK and FK in fixed-size chunks.

Everything here works on any robot loaded with ``Robot.load``: targets are the
profile's contact points, joint vectors are in ``robot.joint_names`` order.
Batches are cut into chunks of a fixed size (the last one padded) so that the
jitted kernels compile once per chunk size, whatever the motion lengths.
"""

from __future__ import annotations

import numpy as np

from afford_jax.posemodel._gait import BodyModel
from afford_jax.posemodel._support import EE_NAMES

IK_CHUNK = 1024
FK_CHUNK = 1024
IK_TOL = 1e-3  # m; the robot stage's default convergence tolerance
IK_ITERS = 96
# The solver settings the shipped vocabulary, corpus and models (posemodel/data) were built
# with: the plain clamped step at 0.3 rad. robot.solve_ik's defaults (0.5 rad, active-set step)
# reach more of HandReach's hand lattice (docs/measurements.md), which changes the
# demonstrations and every shipped file; with these settings `afford-jax poses` reproduces
# posemodel/data (the joints of the configuration poses to within 0.3 mrad).
IK_MAX_STEP = 0.3
IK_ACTIVE_SET = False


def root_poses(robot, positions: np.ndarray, heading: float = 0.0) -> np.ndarray:
    """World root poses ``(T, 7)`` for root link origins ``(T, 3)`` facing ``heading``."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    quat = np.asarray(robot.root_pose(np.zeros(3), heading), dtype=np.float64)[3:]
    return np.concatenate([positions, np.broadcast_to(quat, (len(positions), 4))], axis=1)


def _chunks(n: int, size: int):
    for a in range(0, n, size):
        yield a, min(a + size, n)


def _pad(x: np.ndarray, size: int) -> np.ndarray:
    if len(x) == size:
        return x
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)], axis=0)


def contact_points_np(robot, q: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """FK contact points ``(T, 4, 3)`` (EE_NAMES order) of joint vectors ``(T, n_q)``."""
    from afford_jax.robot import contact_points

    q = np.asarray(q, dtype=np.float32)
    roots = np.asarray(roots, dtype=np.float32)
    out = np.zeros((len(q), 4, 3))
    for a, b in _chunks(len(q), FK_CHUNK):
        pts = contact_points(robot.arrays, _pad(q[a:b], FK_CHUNK), _pad(roots[a:b], FK_CHUNK))
        out[a:b] = np.asarray(pts)[: b - a]
    return out


def solve_ee(robot, q0: np.ndarray, ee: np.ndarray, targets: np.ndarray, roots: np.ndarray):
    """IK of single end effectors: ``(B,)`` int indices, targets ``(B, 3)``; returns ``q, err``."""
    from afford_jax.robot import solve_ik

    n = len(ee)
    q = np.zeros((n, len(robot.joint_names)))
    err = np.zeros(n)
    args = [np.asarray(a, dtype=np.float32) for a in (q0, targets, roots)]
    ee = np.asarray(ee, dtype=np.int32)
    for a, b in _chunks(n, IK_CHUNK):
        res = solve_ik(
            robot.arrays,
            _pad(args[0][a:b], IK_CHUNK),
            _pad(ee[a:b], IK_CHUNK),
            _pad(args[1][a:b], IK_CHUNK),
            _pad(args[2][a:b], IK_CHUNK),
            IK_TOL,
            max_step=IK_MAX_STEP,
            active_set=IK_ACTIVE_SET,
            max_iters=IK_ITERS,
        )
        q[a:b] = np.asarray(res.q)[: b - a]
        err[a:b] = np.asarray(res.err)[: b - a]
    return q, err


def solve_limbs(robot, targets: np.ndarray, roots: np.ndarray, q0: np.ndarray | None = None):
    """Whole-body joint vectors reaching contact-point targets ``(T, 4, 3)`` from roots ``(T, 7)``.

    Each limb is solved on its own chain from ``q0`` (default: the neutral pose) and the
    chains are assembled into one joint vector per frame. Returns ``q (T, n_q)`` and the
    remaining position error per end effector ``err (T, 4)`` (m).
    """
    targets = np.asarray(targets, dtype=np.float64)
    T = len(targets)
    n_q = len(robot.joint_names)
    q0 = np.broadcast_to(robot.neutral if q0 is None else q0, (T, n_q))
    ee = np.repeat(np.arange(4, dtype=np.int32)[None], T, axis=0).reshape(-1)
    q_all, err = solve_ee(
        robot,
        np.repeat(q0, 4, axis=0),
        ee,
        targets.reshape(-1, 3),
        np.repeat(roots, 4, axis=0),
    )
    q_all = q_all.reshape(T, 4, n_q)
    q = np.array(q0, dtype=np.float64)
    for e, name in enumerate(EE_NAMES):
        idx = np.asarray(robot.limb_joints[name])
        q[:, idx] = q_all[:, e, idx]
    return q, err.reshape(T, 4)


def reached_from_neutral(robot, ee: int, points: np.ndarray, tol: float) -> np.ndarray:
    """Whether end effector ``ee`` reaches each point ``(N, 3)`` (relative to a root at the
    origin, heading-aligned) by IK from the neutral pose, within ``tol`` m. Shape: (N,)."""
    n = len(points)
    root = root_poses(robot, np.zeros((1, 3)))[0]
    _, err = solve_ee(
        robot,
        np.broadcast_to(robot.neutral, (n, len(robot.joint_names))),
        np.full(n, ee, dtype=np.int32),
        points,
        np.broadcast_to(root, (n, 7)),
    )
    return err < tol


def neutral_ee_rel(robot) -> np.ndarray:
    """Contact points ``(4, 3)`` of the neutral pose in the heading-aligned frame below the root."""
    root = root_poses(robot, np.array([[0.0, 0.0, robot.neutral_root_height]]))
    return contact_points_np(robot, robot.neutral[None], root)[0]


class HandReach:
    """Whether the hands reach points given relative to the root link (heading-aligned axes).

    Decided by the robot's own IK from the neutral pose (the solve that later produces
    the demonstrations) on a lattice of ``spacing`` m over the hand's own side; a point
    counts as reachable when all eight corners of its lattice cell are (conservative).
    """

    LOW = np.array([-0.4, 0.0, -0.5])
    HIGH = np.array([0.6, 0.8, 0.2])

    def __init__(self, robot, spacing: float = 0.04, tol: float = 2e-3):
        self.spacing = spacing
        axes = [
            np.arange(lo, hi + 1e-9, spacing) for lo, hi in zip(self.LOW, self.HIGH, strict=False)
        ]
        self.shape = tuple(len(a) for a in axes)
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        self.ok = [
            reached_from_neutral(robot, hand, grid * [1.0, side, 1.0], tol).reshape(self.shape)
            for hand, side in ((0, 1.0), (1, -1.0))
        ]

    def __call__(self, hand: int, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3).copy()
        if hand == 1:
            points[:, 1] *= -1.0
        cell = np.floor((points - self.LOW) / self.spacing).astype(int)
        inside = np.all((cell >= 0) & (cell < np.array(self.shape) - 1), axis=1)
        cell = np.clip(cell, 0, np.array(self.shape) - 2)
        out = inside.copy()
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    out &= self.ok[hand][cell[:, 0] + dx, cell[:, 1] + dy, cell[:, 2] + dz]
        return out


class FootReach:
    """How high the root link may stand above a foot's contact point, by the foot's offset.

    Decided by the robot's own IK from the neutral pose (left leg, its neutral lateral
    offset, mirrored for the right) on ``dx`` (the contact point's offset along the walking
    direction from the root) every 5 cm and depths every ``spacing``: ``__call__(dx)``
    returns the least and the greatest height of the root above the contact point the leg
    reaches (interpolated between lattice columns, each shrunk by ``spacing``).
    """

    DX = np.arange(-0.45, 0.451, 0.05)

    def __init__(self, robot, spacing: float = 0.005, tol: float = 2e-3):
        h0 = float(robot.neutral_root_height)
        n0 = neutral_ee_rel(robot)
        lf = EE_NAMES.index("LF")
        depth = np.arange(0.4 * h0, 1.15 * h0, spacing)
        dx, d = np.meshgrid(self.DX, depth, indexing="ij")
        pts = np.stack([dx.ravel(), np.full(dx.size, n0[lf, 1]), n0[lf, 2] - d.ravel()], axis=1)
        ok = reached_from_neutral(robot, lf, pts, tol).reshape(dx.shape)
        lo = np.where(ok.any(axis=1), np.where(ok, d, np.inf).min(axis=1) + spacing, np.nan)
        hi = np.where(ok.any(axis=1), np.where(ok, d, -np.inf).max(axis=1) - spacing, np.nan)
        self.lo, self.hi = lo, hi

    def __call__(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx = np.asarray(dx, dtype=np.float64)
        return np.interp(dx, self.DX, self.lo), np.interp(dx, self.DX, self.hi)


def body_model(robot) -> BodyModel:
    """The demonstrator's body taken from the robot: neutral contacts, root height, hand and
    foot reach."""
    return BodyModel(
        neutral_ee_rel=neutral_ee_rel(robot),
        neutral_root_height=float(robot.neutral_root_height),
        reachable=HandReach(robot),
        foot_reach=FootReach(robot),
        scale=float(robot.profile.demo_scale),
    )
