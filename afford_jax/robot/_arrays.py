"""The kinematic tree as padded arrays: the only robot data kernels see.

Links are kept in topological order (parents first). Each link carries the
joint that attaches it to its parent: origin transform, type, axis and the
index of its coordinate in ``q`` (``n_q`` for links without one; kernels
append a zero column to ``q`` so that index reads 0). Mimic joints read
``mul * q[src] + off``.

For IK every end effector gets its limb as a padded serial path of static
length ``P`` (links from the base to the contact link) and a padded chain of
static length ``L`` (the limb joints). Padded slots point at link -1 / joint
``n_q`` and are masked in the kernels.
"""

from __future__ import annotations

from typing import Any

import jax_dataclasses as jdc
import numpy as np

from afford_jax.robot._profile import EE_NAMES, RobotProfile
from afford_jax.robot._urdf import FIXED, UrdfTree


@jdc.pytree_dataclass
class RobotArrays:
    """Kinematic tree, limits and end-effector chains of one robot, as arrays."""

    parent: jdc.Static[tuple[int, ...]]
    """Parent link index of each link (-1 for the URDF base). Length: n_links."""
    levels: jdc.Static[tuple[tuple[int, ...], ...]]
    """Link indices grouped by depth (depth 1, 2, ...); FK composes a level at a time."""
    paths: jdc.Static[tuple[tuple[tuple[int, int, int, int], ...], ...]]
    """Per end effector, its path from the base: (link, chain slot or -1, joint type, q index) per link."""
    origin: np.ndarray
    """Parent-link -> joint-frame transform of each link's joint. Shape: (n_links, 4, 4)."""
    jtype: np.ndarray
    """Joint type of each link's joint (0 fixed, 1 revolute, 2 prismatic). Shape: (n_links,)."""
    axis: np.ndarray
    """Unit joint axis in the joint frame. Shape: (n_links, 3)."""
    qidx: np.ndarray
    """Index into q of each link's joint coordinate (n_q: none). Shape: (n_links,)."""
    qmul: np.ndarray
    """Multiplier applied to q[qidx] (1, or a mimic multiplier). Shape: (n_links,)."""
    qoff: np.ndarray
    """Offset added to mul * q[qidx] (0, or a mimic offset). Shape: (n_links,)."""
    root_from_base: np.ndarray
    """Constant transform root_link <- URDF base (fixed joints only). Shape: (4, 4)."""
    lower: np.ndarray
    """Lower joint limit of each coordinate of q. Shape: (n_q,)."""
    upper: np.ndarray
    """Upper joint limit of each coordinate of q. Shape: (n_q,)."""
    ee_link: np.ndarray
    """Contact link of each end effector, EE_NAMES order. Shape: (4,)."""
    ee_offset: np.ndarray
    """Contact point in its link's frame. Shape: (4, 3)."""
    path_link: np.ndarray
    """Links from the base (exclusive) to the contact link, -1 padded. Shape: (4, P)."""
    path_slot: np.ndarray
    """Chain slot of a path link whose joint is a limb joint, else -1. Shape: (4, P)."""
    tail_slot: np.ndarray
    """Number of limb joints of each end effector (slot of its tail transform). Shape: (4,)."""
    chain_q: np.ndarray
    """Index into q of each limb joint, n_q padded. Shape: (4, L)."""
    chain_type: np.ndarray
    """Joint type of each limb joint (0 for padding). Shape: (4, L)."""
    chain_axis: np.ndarray
    """Joint axis of each limb joint in its joint frame. Shape: (4, L, 3)."""
    chain_lower: np.ndarray
    """Lower limit of each limb joint (0 for padding). Shape: (4, L)."""
    chain_upper: np.ndarray
    """Upper limit of each limb joint (0 for padding). Shape: (4, L)."""

    @property
    def n_q(self) -> int:
        return int(self.lower.shape[0])

    @property
    def n_links(self) -> int:
        return len(self.parent)

    def astype(self, dtype) -> RobotArrays:
        """The same arrays with floating fields cast to ``dtype`` (float32 or float64)."""
        cast: dict[str, Any] = {
            f: np.asarray(getattr(self, f), dtype=dtype)
            for f in (
                "origin",
                "axis",
                "qmul",
                "qoff",
                "root_from_base",
                "lower",
                "upper",
                "ee_offset",
            )
            + ("chain_axis", "chain_lower", "chain_upper")
        }
        return jdc.replace(self, **cast)


def _names_error(kind: str, bad: list[str], available: list[str]) -> ValueError:
    return ValueError(f"unknown {kind} {bad}; available: {available}")


def build_arrays(tree: UrdfTree, profile: RobotProfile, dtype=np.float32):
    """Build :class:`RobotArrays` and the actuated joint names from a parsed URDF and a profile.

    Returns ``(arrays, joint_names, limb_joints)`` with ``limb_joints[ee]`` the
    q indices of each limb, from the body outwards.
    """
    links = list(tree.links)
    index = {n: i for i, n in enumerate(links)}
    # Actuated coordinates: non-fixed, non-mimic joints in tree order.
    joints = [j for j in tree.parent_joint if j is not None]
    joint_names = [j.name for j in joints if j.type != FIXED and j.mimic is None]
    qpos = {n: i for i, n in enumerate(joint_names)}
    n_q, n_links = len(joint_names), len(links)

    all_links = sorted(links)
    bad_links = [
        n
        for n in [profile.root_link, *(e.link for e in profile.end_effectors.values())]
        if n not in index
    ]
    if bad_links:
        raise _names_error("link(s) in profile", bad_links, all_links)
    chain_joints = [j for e in profile.end_effectors.values() for j in e.chain]
    bad_joints = [n for n in [*chain_joints, *profile.neutral] if n not in qpos]
    if bad_joints:
        raise _names_error("actuated joint(s) in profile", sorted(set(bad_joints)), joint_names)

    parent = [-1] * n_links
    origin = np.tile(np.eye(4), (n_links, 1, 1))
    jtype = np.zeros(n_links, np.int32)
    axis = np.tile(np.array([0.0, 0.0, 1.0]), (n_links, 1))
    qidx = np.full(n_links, n_q, np.int32)
    qmul = np.ones(n_links)
    qoff = np.zeros(n_links)
    lower = np.zeros(n_q)
    upper = np.zeros(n_q)
    depth = [0] * n_links
    for i, j in enumerate(tree.parent_joint):
        if j is None:
            continue
        parent[i] = index[j.parent]
        depth[i] = depth[parent[i]] + 1
        origin[i] = j.origin
        jtype[i] = j.type
        axis[i] = j.axis if j.type != FIXED else axis[i]
        if j.type != FIXED:
            src = j.name if j.mimic is None else j.mimic[0]
            if src not in qpos:
                raise ValueError(f"URDF: joint {j.name!r} mimics {src!r}, which is not actuated")
            qidx[i] = qpos[src]
            if j.mimic is not None:
                qmul[i], qoff[i] = j.mimic[1], j.mimic[2]
            else:
                lo, hi = j.lower, j.upper
                # Continuous joints: keep a finite box so clamping and sampling stay defined.
                lower[qpos[src]] = lo if np.isfinite(lo) else -np.pi
                upper[qpos[src]] = hi if np.isfinite(hi) else np.pi
    levels = tuple(
        tuple(i for i in range(n_links) if depth[i] == d) for d in range(1, max(depth) + 1)
    )

    def ancestors(i: int) -> list[int]:  # i and its ancestors, base last
        out = []
        while i >= 0:
            out.append(i)
            i = parent[i]
        return out

    # root_link must hang from the base by fixed joints so that root <- base is a constant.
    root_i = index[profile.root_link]
    base_T_root = np.eye(4)
    for i in reversed(ancestors(root_i)[:-1]):
        if jtype[i] != FIXED:
            raise ValueError(
                f"profile root_link {profile.root_link!r} is below movable joint of link {links[i]!r}; "
                "choose a link attached to the URDF base by fixed joints"
            )
        base_T_root = base_T_root @ origin[i]
    root_from_base = np.linalg.inv(base_T_root)

    paths, slots, limb_joints = [], [], {}
    for ee in EE_NAMES:
        spec = profile.end_effectors[ee]
        path = list(reversed(ancestors(index[spec.link])[:-1]))
        on_path = {links[i]: i for i in path if jtype[i] != FIXED and qidx[i] < n_q}
        by_joint = {j.name: i for i in on_path.values() if (j := tree.parent_joint[i]) is not None}
        off = [n for n in spec.chain if n not in by_joint]
        if off:
            raise ValueError(
                f"profile end effector {ee}: joints {off} do not move link {spec.link!r}; "
                f"joints between the base and it: {list(by_joint)}"
            )
        chain_links = sorted((by_joint[n] for n in spec.chain), key=path.index)
        slot = {li: k for k, li in enumerate(chain_links)}
        paths.append(path)
        slots.append([slot.get(i, -1) for i in path])
        limb_joints[ee] = np.array([qidx[i] for i in chain_links], np.int64)
    P = max(len(p) for p in paths)
    L = max(len(v) for v in limb_joints.values())
    n_ee = len(EE_NAMES)
    path_link = np.full((n_ee, P), -1, np.int32)
    path_slot = np.full((n_ee, P), -1, np.int32)
    chain_q = np.full((n_ee, L), n_q, np.int32)
    chain_type = np.zeros((n_ee, L), np.int32)
    chain_axis = np.tile(np.array([0.0, 0.0, 1.0]), (n_ee, L, 1))
    chain_lower = np.zeros((n_ee, L))
    chain_upper = np.zeros((n_ee, L))
    for e in range(n_ee):
        path_link[e, : len(paths[e])] = paths[e]
        path_slot[e, : len(paths[e])] = slots[e]
        for k, li in enumerate(li for li, s in zip(paths[e], slots[e], strict=False) if s >= 0):
            chain_q[e, k] = qidx[li]
            chain_type[e, k] = jtype[li]
            chain_axis[e, k] = axis[li]
            chain_lower[e, k] = lower[qidx[li]]
            chain_upper[e, k] = upper[qidx[li]]
    static_paths = tuple(
        tuple(
            (int(li), int(sl), int(jtype[li]), int(qidx[li]))
            for li, sl in zip(paths[e], slots[e], strict=True)
        )
        for e in range(n_ee)
    )
    arrays = RobotArrays(
        parent=tuple(parent),
        paths=static_paths,
        levels=levels,
        origin=origin,
        jtype=jtype,
        axis=axis,
        qidx=qidx,
        qmul=qmul,
        qoff=qoff,
        root_from_base=root_from_base,
        lower=lower,
        upper=upper,
        ee_link=np.array([index[profile.end_effectors[ee].link] for ee in EE_NAMES], np.int32),
        ee_offset=np.stack([profile.end_effectors[ee].offset for ee in EE_NAMES]),
        path_link=path_link,
        path_slot=path_slot,
        tail_slot=np.array([len(limb_joints[ee]) for ee in EE_NAMES], np.int32),
        chain_q=chain_q,
        chain_type=chain_type,
        chain_axis=chain_axis,
        chain_lower=chain_lower,
        chain_upper=chain_upper,
    ).astype(dtype)
    return arrays, tuple(joint_names), limb_joints
