"""The pose vocabulary: configuration poses per support pose, clustered from demonstrations.

As in the paper (Section III-B, step 3), each support phase of the demonstrations
is represented by its mid-phase frame: the four contact points in the
heading-aligned frame below the root link (origin on the floor under the root,
x forward, y left, z up). Per support pose these are clustered by k-means; the
centroids are the configuration poses and are placed on the robot by limb IK
with the root at the cluster's mean height. Left/right symmetry is built in:
a support pose and its mirror (``LFLH`` / ``RFRH``) are clustered together
(the mirror's samples mirrored), and the mirrored centroid gets the same index;
a self-mirror support pose (``LFRF``, ``LFRFLHRH``) is clustered in a canonical
form (left foot ahead) and each centroid appears with its mirror image. ``LFRF_1``
is the robot's neutral pose.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.cluster.vq import kmeans2

from afford_jax.posemodel._support import (
    EE_NAMES,
    NEUTRAL_POSE,
    SUPPORT_POSES,
    is_self_mirror,
    mirror_points,
    mirror_support,
    support_mask,
)

DATA_DIR = Path(__file__).resolve().parent / "data"
LF, RF = EE_NAMES.index("LF"), EE_NAMES.index("RF")

# Configuration poses per support pose: 9 for each side of a mirror pair, 11 for LFRF
# (neutral + 5 mirror pairs), 10 for LFRFLHRH (5 pairs): 10 * 9 + 11 + 10 = 111 as in the paper.
DEFAULT_COUNTS: dict[str, int] = {
    s: (11 if s == "LFRF" else 10 if s == "LFRFLHRH" else 9) for s in SUPPORT_POSES
}
# Stair poses, learned from the phases on a change of level (a foot on the tread below the
# other, a swing over a tread edge) apart from the level ones and numbered after them: 2 for
# each side of a mirror pair, one mirror pair for LFRF (3 less the neutral) and LFRFLHRH.
STAIR_COUNTS: dict[str, int] = {s: (3 if s == "LFRF" else 2) for s in SUPPORT_POSES}


@dataclass(frozen=True)
class PoseVocabulary:
    """Configuration poses of one robot (numpy arrays, vocabulary order)."""

    robot: str  # robot profile name
    joint_names: tuple[str, ...]  # joint order of ``q``
    names: np.ndarray  # pose names ``<support>_<k>``. Shape: (P,)
    support: np.ndarray  # contact set, EE_NAMES order. Shape: (P, 4)
    q: np.ndarray  # joint vectors. Shape: (P, n_q)
    root_height: np.ndarray  # root link height above the floor. Shape: (P,)
    ee_rel: np.ndarray  # contact points, heading-aligned frame below the root. Shape: (P, 4, 3)
    mirror: np.ndarray  # index of each pose's left/right mirror. Shape: (P,)
    ik_err: np.ndarray  # IK position error of each contact point (m). Shape: (P, 4)
    max_contact_run: dict[str, int] = field(default_factory=dict)  # ee -> longest run of poses
    # Poses learned on a change of level (STAIR_COUNTS); None: none. Shape: (P,)
    stairs: np.ndarray | None = None

    def index(self, name: str) -> int:
        hits = np.flatnonzero(self.names == name)
        if len(hits) == 0:
            raise ValueError(f"unknown configuration pose {name!r}; available: {list(self.names)}")
        return int(hits[0])

    def of_support(self, support: str) -> np.ndarray:
        """Indices of the configuration poses of one support pose."""
        return np.flatnonzero(np.char.partition(self.names.astype(str), "_")[:, 0] == support)

    def save(self, path: str | Path) -> None:
        """Write ``<path>.npz`` (arrays) and ``<path>.json`` (robot, joint names, metadata)."""
        path = Path(path)
        np.savez_compressed(
            path.with_suffix(".npz"),
            names=self.names.astype(str),
            support=self.support,
            q=self.q.astype(np.float32),
            root_height=self.root_height.astype(np.float32),
            ee_rel=self.ee_rel.astype(np.float32),
            mirror=self.mirror.astype(np.int32),
            ik_err=self.ik_err.astype(np.float32),
            stairs=self.stair_mask(),
        )
        meta = {
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "ee_names": list(EE_NAMES),
            "max_contact_run": self.max_contact_run,
            "frame": "ee_rel: heading-aligned frame, origin on the floor below the root link, "
            "x forward, y left, z up (m)",
            "counts": {s: int(len(self.of_support(s))) for s in SUPPORT_POSES},
        }
        path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> PoseVocabulary:
        path = Path(path)
        meta = json.loads(path.with_suffix(".json").read_text())
        with np.load(path.with_suffix(".npz")) as z:
            arrays = {k: z[k] for k in z.files}
        return cls(
            robot=meta["robot"],
            joint_names=tuple(meta["joint_names"]),
            names=arrays["names"].astype(str),
            support=arrays["support"].astype(bool),
            q=arrays["q"].astype(np.float64),
            root_height=arrays["root_height"].astype(np.float64),
            ee_rel=arrays["ee_rel"].astype(np.float64),
            mirror=arrays["mirror"].astype(np.int64),
            ik_err=arrays["ik_err"].astype(np.float64),
            max_contact_run={k: int(v) for k, v in meta["max_contact_run"].items()},
            stairs=arrays["stairs"].astype(bool) if "stairs" in arrays else None,
        )

    def stair_mask(self) -> np.ndarray:
        """Which poses were learned on a change of level. Shape: (P,) bool."""
        if self.stairs is None:
            return np.zeros(len(self.names), dtype=bool)
        return np.asarray(self.stairs, dtype=bool)


def vocabulary_path(robot_name: str) -> Path:
    return DATA_DIR / f"{robot_name}_vocabulary"


def load_vocabulary(robot: str = "armar4", robot_model=None) -> PoseVocabulary:
    """The shipped vocabulary of a robot profile; its joint names must match the profile's.

    ``robot_model`` (an already loaded ``Robot``) saves loading the profile again.
    """
    path = vocabulary_path(robot)
    if not path.with_suffix(".npz").exists():
        have = sorted(p.stem.removesuffix("_vocabulary") for p in DATA_DIR.glob("*_vocabulary.npz"))
        raise ValueError(
            f"no pose model for robot {robot!r} (available: {have}); build it with "
            f"`afford-jax poses --robot {robot}`"
        )
    vocab = PoseVocabulary.load(path)
    if robot_model is None:
        from afford_jax.robot import Robot

        robot_model = Robot.load(robot)
    if tuple(robot_model.joint_names) != vocab.joint_names:
        raise ValueError(
            f"pose vocabulary {path.name} was built for joints {list(vocab.joint_names)[:4]}... "
            f"({len(vocab.joint_names)}), robot {robot!r} has {list(robot_model.joint_names)[:4]}... "
            f"({len(robot_model.joint_names)}); regenerate it with `afford-jax poses`"
        )
    return vocab


def _kmeans(data: np.ndarray, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """k-means with k-means++ seeding; clusters ordered by size (largest first), then centroid."""
    uniq = np.unique(np.round(data, 6), axis=0)
    k = min(k, len(uniq))
    if k == 0:
        return np.zeros((0, data.shape[1])), np.zeros(len(data), dtype=int)
    if k == len(uniq):
        centroids = uniq
    else:
        centroids, _ = kmeans2(data, k, iter=50, minit="++", seed=np.random.default_rng(seed))
    labels = np.argmin(((data[:, None] - centroids[None]) ** 2).sum(-1), axis=1)
    keep = [c for c in range(len(centroids)) if (labels == c).any()]
    centroids = np.stack([data[labels == c].mean(axis=0) for c in keep])
    sizes = np.array([(labels == c).sum() for c in keep])
    order = np.lexsort((*centroids.T[::-1], -sizes))
    centroids = centroids[order]
    labels = np.argmin(((data[:, None] - centroids[None]) ** 2).sum(-1), axis=1)
    return centroids, labels


@dataclass(frozen=True)
class VocabularyGeometry:
    """Configuration poses before IK: names, supports, contact points, root heights, mirrors."""

    names: np.ndarray  # Shape: (P,)
    support: np.ndarray  # Shape: (P, 4)
    ee_rel: np.ndarray  # Shape: (P, 4, 3)
    root_height: np.ndarray  # Shape: (P,)
    mirror: np.ndarray  # Shape: (P,)
    stairs: np.ndarray | None = None  # learned on a change of level. Shape: (P,)


def _name_key(n: str) -> tuple[int, int]:
    s, _, k = n.partition("_")
    return SUPPORT_POSES.index(s), int(k)


def _mirror_indices(names: list[str]) -> list[int]:
    """Index of each pose's mirror: a self-mirror support pairs ``k`` with its neighbour
    (``LFRF_2``/``LFRF_3``, ``LFRFLHRH_1``/``LFRFLHRH_2``), the others the mirror support's
    pose of the same index (``LFLH_3``/``RFRH_3``)."""
    index = {n: i for i, n in enumerate(names)}
    out = []
    for n in names:
        s, _, k = n.partition("_")
        if is_self_mirror(s) and n != NEUTRAL_POSE:
            first = 2 if s == "LFRF" else 1
            k_m = int(k) + (1 if (int(k) - first) % 2 == 0 else -1)
            out.append(index[f"{s}_{k_m}"])
        else:
            out.append(index[mirror_support(n)])
    return out


def merge_stair_poses(level: VocabularyGeometry, stairs: VocabularyGeometry) -> VocabularyGeometry:
    """The level poses, then the stair poses numbered after them (``LF_10`` after ``LF_9``);
    the stairs' own ``LFRF_1`` (the neutral stance) is dropped."""
    names = [str(n) for n in level.names]
    top: dict[str, int] = {}
    for n in names:
        s, _, k = n.partition("_")
        top[s] = max(top.get(s, 0), int(k))
    rows = {n: (level, i) for i, n in enumerate(names)}
    for i, n in enumerate(stairs.names):
        n = str(n)
        if n == NEUTRAL_POSE:
            continue
        s, _, k = n.partition("_")
        first = 2 if s == "LFRF" else 1
        # Keeps a self-mirror support's pairs on the (k - first) even/odd rule.
        shift = top.get(s, first - 1) - (first - 1)
        if is_self_mirror(s) and shift % 2:
            shift += 1
        rows[f"{s}_{int(k) + shift}"] = (stairs, i)
    order = sorted(rows, key=_name_key)
    pick = lambda attr: np.stack([getattr(g, attr)[i] for g, i in (rows[n] for n in order)])  # noqa: E731
    return VocabularyGeometry(
        names=np.array(order),
        support=pick("support"),
        ee_rel=pick("ee_rel"),
        root_height=pick("root_height"),
        mirror=np.array(_mirror_indices(order)),
        stairs=np.array([rows[n][0] is stairs for n in order]),
    )


def cluster_poses(
    samples: dict[str, tuple[np.ndarray, np.ndarray]],
    neutral_ee_rel: np.ndarray,
    neutral_root_height: float,
    counts: dict[str, int] | None = None,
    seed: int = 0,
) -> VocabularyGeometry:
    """Cluster per-support samples ``{support: (ee_rel (N, 4, 3), root_height (N,))}``.

    ``neutral_ee_rel`` gives ``LFRF_1`` and the height of a resting foot contact point
    above the floor (contact feet of every pose are put exactly at that height).
    """
    counts = dict(DEFAULT_COUNTS if counts is None else counts)
    bad = [s for s in counts if s not in SUPPORT_POSES]
    if bad:
        raise ValueError(f"unknown support poses {bad} in counts; available: {list(SUPPORT_POSES)}")
    foot_z = neutral_ee_rel[[LF, RF], 2]
    empty = (np.zeros((0, 4, 3)), np.zeros(0))
    entries: dict[str, tuple[np.ndarray, float]] = {
        NEUTRAL_POSE: (np.asarray(neutral_ee_rel, float), float(neutral_root_height))
    }
    done: set[str] = set()
    for s_i, support in enumerate(SUPPORT_POSES):
        if support in done:
            continue
        mirror = mirror_support(support)
        done |= {support, mirror}
        ee, rh = samples.get(support, empty)
        if mirror != support:
            ee_m, rh_m = samples.get(mirror, empty)
            ee = np.concatenate([ee, mirror_points(ee_m)])
            rh = np.concatenate([rh, rh_m])
            k = counts.get(support, 0)
        else:
            # Canonical form: left foot ahead of (or level with) the right one.
            flip = ee[:, LF, 0] < ee[:, RF, 0]
            ee = np.where(flip[:, None, None], mirror_points(ee), ee)
            k = (counts.get(support, 0) - (1 if support == "LFRF" else 0)) // 2
        if len(ee) == 0 or k <= 0:
            continue
        centroids, labels = _kmeans(ee.reshape(len(ee), 12), k, seed + s_i)
        mask = support_mask(support)
        first = 2 if support == "LFRF" else 1
        for c, cen in enumerate(centroids):
            pts = cen.reshape(4, 3).copy()
            pts[[LF, RF], 2] = np.where(mask[[LF, RF]], foot_z, pts[[LF, RF], 2])
            height = float(rh[labels == c].mean())
            if mirror != support:
                entries[f"{support}_{c + 1}"] = (pts, height)
                entries[f"{mirror}_{c + 1}"] = (mirror_points(pts), height)
            else:
                entries[f"{support}_{first + 2 * c}"] = (pts, height)
                entries[f"{support}_{first + 2 * c + 1}"] = (mirror_points(pts), height)

    # Vocabulary order: support poses in SUPPORT_POSES order, then by index.
    names = sorted(entries, key=_name_key)
    mirror_idx = _mirror_indices(names)
    return VocabularyGeometry(
        names=np.array(names),
        support=np.stack([support_mask(n) for n in names]),
        ee_rel=np.stack([entries[n][0] for n in names]),
        root_height=np.array([entries[n][1] for n in names]),
        mirror=np.array(mirror_idx),
    )


def place_on_robot(
    robot, geom: VocabularyGeometry, max_contact_run: dict[str, int]
) -> PoseVocabulary:
    """Joint vectors of the configuration poses by limb IK (``LFRF_1`` is the neutral pose)."""
    from afford_jax.posemodel._kinematics import contact_points_np, root_poses, solve_limbs

    roots = root_poses(robot, np.c_[np.zeros((len(geom.names), 2)), geom.root_height])
    q, err = solve_limbs(robot, geom.ee_rel, roots)
    neutral = np.flatnonzero(geom.names == NEUTRAL_POSE)
    q[neutral] = robot.neutral
    err[neutral] = 0.0
    # Store the contact points the joints really produce (FK-consistent by construction).
    ee_rel = contact_points_np(robot, q, roots)
    ee_rel[..., :2] -= roots[:, None, :2]
    return PoseVocabulary(
        robot=robot.name,
        joint_names=tuple(robot.joint_names),
        names=geom.names,
        support=geom.support,
        q=q,
        root_height=geom.root_height,
        ee_rel=ee_rel,
        mirror=geom.mirror,
        ik_err=err,
        max_contact_run=dict(max_contact_run),
        stairs=None if geom.stairs is None else np.asarray(geom.stairs, dtype=bool),
    )
