"""The translation model: centre-of-mass displacement along the path per pose transition.

Learned from the demonstrations as in the paper (Section III-B, step 4). The
centre of mass is approximated by the root link (pelvis) position; the
displacement of a transition ``prev -> next`` is the root's advance along the
motion's walking direction between the representative (mid-phase) frames of
the two phases; its vertical displacement is the change of the ground the poses
stand on (a tread up or down; ``Motion.ground``). Estimates back off when data are
scarce: the mean of the transition where it was seen at least ``min_count`` times, else
the mean of all transitions into ``next`` (with at least ``min_count`` samples), else the
global mean of all transitions (both displacements alike).

The planner advances a pose by ``table`` along its path and takes heights from the scene's
terrain (``afford_jax.terrain``), not from ``rise``: ``rise`` says what the demonstrations
did (how often and how far a transition climbed), for analysis and for a check of a plan
against them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afford_jax.posemodel._vocabulary import DATA_DIR


@dataclass(frozen=True)
class TranslationModel:
    """CoM (root) displacement along the path for each transition, vocabulary order."""

    names: np.ndarray  # pose names, the order of both axes. Shape: (P,)
    table: np.ndarray  # backed-off displacement prev -> next (m), float32. Shape: (P, P)
    counts: np.ndarray  # observed transitions prev -> next. Shape: (P, P)
    per_pose: (
        np.ndarray
    )  # mean displacement into each pose (m), global mean where unseen. Shape: (P,)
    global_mean: float  # mean displacement over all transitions (m)
    min_count: int  # samples needed before a transition (or pose) estimate is used
    source: np.ndarray  # 2 = transition mean, 1 = per-pose back-off, 0 = global. Shape: (P, P)
    # Backed-off change of the ground height prev -> next (m), float32, same back-off as
    # ``table``; zeros for models learned on flat ground. Shape: (P, P)
    rise: np.ndarray | None = None

    def displacement(self, prev: str, nxt: str) -> float:
        i, j = (self._index(n) for n in (prev, nxt))
        return float(self.table[i, j])

    def vertical(self, prev: str, nxt: str) -> float:
        """Mean change of the ground height over the transition ``prev -> next`` (m)."""
        i, j = (self._index(n) for n in (prev, nxt))
        return 0.0 if self.rise is None else float(self.rise[i, j])

    def _index(self, name: str) -> int:
        hits = np.flatnonzero(self.names == name)
        if len(hits) == 0:
            raise ValueError(f"unknown pose {name!r}; available: {list(self.names)}")
        return int(hits[0])

    def save(self, path: str | Path) -> None:
        np.savez_compressed(
            Path(path).with_suffix(".npz"),
            names=self.names.astype(str),
            table=self.table.astype(np.float32),
            counts=self.counts.astype(np.int32),
            per_pose=self.per_pose.astype(np.float32),
            global_mean=np.float64(self.global_mean),
            min_count=np.int64(self.min_count),
            source=self.source.astype(np.int8),
            rise=(np.zeros_like(self.table) if self.rise is None else self.rise).astype(np.float32),
        )

    @classmethod
    def load(cls, path: str | Path) -> TranslationModel:
        with np.load(Path(path).with_suffix(".npz")) as z:
            return cls(
                names=z["names"].astype(str),
                table=z["table"].astype(np.float32),
                counts=z["counts"].astype(np.int64),
                per_pose=z["per_pose"].astype(np.float32),
                global_mean=float(z["global_mean"]),
                min_count=int(z["min_count"]),
                source=z["source"].astype(np.int64),
                rise=z["rise"].astype(np.float32) if "rise" in z.files else None,
            )


def learn_translation(names, transitions: list[tuple], min_count: int = 3) -> TranslationModel:
    """Fit the model from observed ``(prev, next, displacement[, rise])`` tuples (rise 0
    where not given)."""
    names = np.asarray(names).astype(str)
    if min_count < 1:
        raise ValueError(f"min_count must be >= 1, got {min_count}")
    index = {n: i for i, n in enumerate(names)}
    unknown = sorted({n for t in transitions for n in t[:2] if n not in index})
    if unknown:
        raise ValueError(f"transitions name poses not in the vocabulary: {unknown}")
    d = np.array([float(t[2]) for t in transitions], dtype=np.float64)
    dz = np.array([float(t[3]) if len(t) > 3 else 0.0 for t in transitions], dtype=np.float64)
    if not (np.isfinite(d).all() and np.isfinite(dz).all()):
        raise ValueError("transition displacements must be finite")
    P = len(names)
    total = np.zeros((P, P))
    counts = np.zeros((P, P), dtype=np.int64)
    total_z = np.zeros((P, P))
    for t, x, z in zip(transitions, d, dz, strict=True):
        total[index[t[0]], index[t[1]]] += x
        total_z[index[t[0]], index[t[1]]] += z
        counts[index[t[0]], index[t[1]]] += 1
    into = counts.sum(axis=0)
    source = np.where(counts >= min_count, 2, np.where(into[None, :] >= min_count, 1, 0))

    def backed_off(total, values):
        mean = float(values.mean()) if len(values) else 0.0
        per_pose = np.where(into >= min_count, total.sum(axis=0) / np.maximum(into, 1), mean)
        per_trans = total / np.maximum(counts, 1)
        table = np.where(source == 2, per_trans, np.where(source == 1, per_pose[None, :], mean))
        return table, per_pose, mean

    table, per_pose, global_mean = backed_off(total, d)
    rise = backed_off(total_z, dz)[0]
    return TranslationModel(
        names=names,
        table=table.astype(np.float32),
        counts=counts,
        per_pose=per_pose.astype(np.float32),
        global_mean=global_mean,
        min_count=int(min_count),
        source=source,
        rise=rise.astype(np.float32),
    )


def path_direction(root_xy: np.ndarray) -> np.ndarray:
    """Unit walking direction ``(2,)`` of a motion: from its first to its last root position."""
    delta = np.asarray(root_xy[-1, :2] - root_xy[0, :2], dtype=np.float64)
    n = float(np.linalg.norm(delta))
    return delta / n if n > 1e-6 else np.array([1.0, 0.0])


def translation_path(robot: str = "armar4") -> Path:
    return DATA_DIR / f"{robot}_translation"


def load_translation_model(robot: str = "armar4") -> TranslationModel:
    """The shipped translation model of a robot profile (same pose order as its vocabulary)."""
    path = translation_path(robot).with_suffix(".npz")
    if not path.exists():
        have = sorted(
            p.stem.removesuffix("_translation") for p in DATA_DIR.glob("*_translation.npz")
        )
        raise ValueError(
            f"no translation model for robot {robot!r} (available: {have}); build it with "
            f"`afford-jax poses --robot {robot}`"
        )
    return TranslationModel.load(path)
