"""``Robot``: a URDF plus a profile, with host-side (numpy, names) wrappers of the kernels."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from afford_jax import _quat
from afford_jax.robot._arrays import RobotArrays, build_arrays
from afford_jax.robot._fk import contact_points, fk_links
from afford_jax.robot._ik import IK_DAMPING, IK_MAX_STEP, IKResult, solve_ik
from afford_jax.robot._profile import EE_NAMES, RobotProfile, load_profile
from afford_jax.robot._urdf import parse_urdf


@dataclasses.dataclass(frozen=True, eq=False)
class Robot:
    """A humanoid ready for planning: names, limits, neutral pose and the kernel arrays."""

    name: str
    urdf_path: Path
    root_link: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    neutral: np.ndarray
    ee_link: dict[str, str]
    ee_offset: dict[str, np.ndarray]
    limb_joints: dict[str, np.ndarray]
    neutral_root_height: float
    arrays: RobotArrays
    profile: RobotProfile
    # root-link frame -> "planning body" frame (x forward, z up); applied by root_pose.
    _body_rot: np.ndarray = dataclasses.field(repr=False)

    @property
    def n_q(self) -> int:
        return len(self.joint_names)

    @classmethod
    def load(cls, name_or_path: str | Path = "armar4") -> Robot:
        """Load a shipped profile by name (``"armar4"``, ``"talos"``) or a profile YAML by path."""
        profile = load_profile(name_or_path)
        tree = parse_urdf(profile.urdf_path)
        arrays, joint_names, limb_joints = build_arrays(tree, profile)
        qpos = {n: i for i, n in enumerate(joint_names)}
        lower = np.asarray(arrays.lower, np.float64)
        upper = np.asarray(arrays.upper, np.float64)
        neutral = np.zeros(len(joint_names))
        for jn, val in profile.neutral.items():
            neutral[qpos[jn]] = val
        outside = [joint_names[i] for i in np.flatnonzero((neutral < lower) | (neutral > upper))]
        if outside:
            raise ValueError(
                f"profile {profile.source}: neutral angles outside the joint limits for {outside}"
            )
        # Body frame axes expressed in the root-link frame: x = forward, z = up, y = z × x.
        fwd, up = profile.forward, profile.up
        body_in_root = np.stack([fwd, np.cross(up, fwd), up], axis=1)
        robot = cls(
            name=profile.name,
            urdf_path=profile.urdf_path,
            root_link=profile.root_link,
            joint_names=joint_names,
            link_names=tree.links,
            lower=lower,
            upper=upper,
            neutral=neutral,
            ee_link={ee: profile.end_effectors[ee].link for ee in EE_NAMES},
            ee_offset={ee: profile.end_effectors[ee].offset.copy() for ee in EE_NAMES},
            limb_joints=limb_joints,
            neutral_root_height=0.0,
            arrays=arrays,
            profile=profile,
            _body_rot=body_in_root.T,
        )
        # Root height above the soles (mean of the feet contact points) in the neutral pose.
        pts = robot.contact_points(neutral[None], robot.root_pose(np.zeros(3), 0.0)[None])[0]
        height = -float(np.mean(pts[2:, 2]))
        object.__setattr__(robot, "neutral_root_height", height)
        return robot

    # ----- frames -----
    def root_pose(self, position, heading: float) -> np.ndarray:
        """World pose (7,) of the root link at ``position`` with the robot facing (cos h, sin h, 0)."""
        position = np.asarray(position, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)) or not np.isfinite(heading):
            raise ValueError(
                f"root_pose: position must be 3 finite numbers and heading finite, got {position}, {heading}"
            )
        yaw = np.array(
            [
                [np.cos(heading), -np.sin(heading), 0.0],
                [np.sin(heading), np.cos(heading), 0.0],
                [0.0, 0.0, 1.0],
            ]
        )
        world_r_root = yaw @ self._body_rot  # world <- body <- root
        return np.concatenate([position, _quat.from_matrix(world_r_root)])

    # ----- host wrappers -----
    def _check_batch(self, q, root, what: str):
        q = np.asarray(q, dtype=np.float64)
        root = np.asarray(root, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.n_q:
            raise ValueError(f"{what}: q must have shape (B, {self.n_q}), got {q.shape}")
        if root.shape != (q.shape[0], 7):
            raise ValueError(f"{what}: root must have shape ({q.shape[0]}, 7), got {root.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(root))):
            raise ValueError(f"{what}: q and root must be finite")
        if np.any(np.linalg.norm(root[:, 3:], axis=1) < 1e-9):
            raise ValueError(f"{what}: root quaternions must be non-zero")
        return q, root

    def fk(self, q, root) -> np.ndarray:
        """Host FK: world transforms of all links. Shape: (B, n_links, 4, 4)."""
        q, root = self._check_batch(q, root, "fk")
        if q.shape[0] == 0:
            return np.zeros((0, len(self.link_names), 4, 4))
        return np.asarray(fk_links(self.arrays, q, root), np.float64)

    def contact_points(self, q, root) -> np.ndarray:
        """Host: world contact points (B, 4, 3) in EE_NAMES order."""
        q, root = self._check_batch(q, root, "contact_points")
        if q.shape[0] == 0:
            return np.zeros((0, 4, 3))
        return np.asarray(contact_points(self.arrays, q, root), np.float64)

    def ee_index(self, ee_names) -> np.ndarray:
        """EE names -> indices (B,) int32; raises ``ValueError`` naming unknown names."""
        names = [ee_names] if isinstance(ee_names, str) else list(ee_names)
        bad = sorted({str(n) for n in names if n not in EE_NAMES})
        if bad:
            raise ValueError(f"unknown end effector(s) {bad}; available: {list(EE_NAMES)}")
        return np.array([EE_NAMES.index(n) for n in names], np.int32)

    def ik(
        self,
        q0,
        ee_names,
        targets,
        roots,
        tol: float = 1e-3,
        damping: float = IK_DAMPING,
        max_step: float = IK_MAX_STEP,
        max_iters: int = 64,
        restarts: int = 0,
        pace: float = 0.0,
        active_set: bool = True,
    ) -> IKResult:
        """Host IK: numpy in, names in, :class:`IKResult` of numpy arrays out.

        ``q0 (B, n_q)``, ``ee_names`` (B names from EE_NAMES), ``targets (B, 3)``
        world positions (non-finite ones come back not converged, err = inf),
        ``roots (B, 7)``. A batch of size zero returns empty arrays. ``restarts``,
        ``pace`` and ``active_set``: see :func:`afford_jax.robot.solve_ik`.
        """
        q0, roots = self._check_batch(q0, roots, "ik")
        b = q0.shape[0]
        ee = (
            self.ee_index(ee_names)
            if not (isinstance(ee_names, (list, tuple)) and len(ee_names) == 0)
            else np.zeros(0, np.int32)
        )
        targets = np.asarray(targets, dtype=np.float64)
        if ee.shape != (b,) or targets.shape != (b, 3):
            raise ValueError(
                f"ik: need {b} end-effector names and targets of shape ({b}, 3), got {ee.shape[0]} and {targets.shape}"
            )
        if not (
            tol > 0
            and damping >= 0
            and max_step > 0
            and int(max_iters) >= 1
            and restarts >= 0
            and pace >= 0
        ):
            raise ValueError(
                "ik: need tol > 0, damping >= 0, max_step > 0, max_iters >= 1, restarts >= 0, "
                f"pace >= 0; got {tol}, {damping}, {max_step}, {max_iters}, {restarts}, {pace}"
            )
        if b == 0:
            return IKResult(q=np.zeros((0, self.n_q)), err=np.zeros(0), converged=np.zeros(0, bool))
        res = solve_ik(
            self.arrays,
            q0,
            ee,
            targets,
            roots,
            tol,
            damping,
            max_step,
            pace,
            bool(active_set),
            max_iters=int(max_iters),
            restarts=int(restarts),
        )
        return IKResult(
            q=np.asarray(res.q, np.float64),
            err=np.asarray(res.err, np.float64),
            converged=np.asarray(res.converged),
        )
