"""Support-pose segmentation: contacts from end-effector speed and surface distance.

As in the paper (Section III-B, step 2): an end effector supports the body
while it is (nearly) at rest and close to a supporting surface (the floor, a
table top, a rail). Speeds are one-sided finite differences, the smaller of the
backward and forward one, so the frame where a foot lands or lifts off counts
as at rest. A small hysteresis keeps a contact on while the end effector stays
a bit slower and closer than the looser "off" thresholds, and runs shorter
than ``min_frames`` are dropped. Consecutive frames with equal contact sets
form the support phases of a motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_jax.posemodel._hallway import surface_distance
from afford_jax.posemodel._support import support_name


@dataclass(frozen=True)
class SegmentParams:
    """Thresholds of the contact detector (m/s, m, frames)."""

    speed_on: float = 0.15
    speed_off: float = 0.25
    dist_on: float = 0.03
    dist_off: float = 0.05
    min_frames: int = 2


@dataclass(frozen=True)
class Phase:
    """One support phase: frames ``start`` .. ``stop - 1`` share the support pose ``support``."""

    start: int
    stop: int
    support: str

    @property
    def mid(self) -> int:
        """The representative (mid-phase) frame."""
        return (self.start + self.stop - 1) // 2


def detect_contacts(
    ee_world: np.ndarray,
    dt: float,
    boxes: np.ndarray,
    params: SegmentParams | None = None,
    contact_height: np.ndarray | None = None,
) -> np.ndarray:
    """Contact states ``(T, 4)`` bool from contact points ``(T, 4, 3)`` sampled every ``dt`` s.

    ``boxes`` are the motion's support surfaces as rows ``(x0, x1, y0, y1, z)``; the
    floor (z = 0) is always a support surface. ``contact_height (4,)`` is the height of
    each contact point above the surface it rests on (e.g. an ankle-frame foot contact
    sits above the sole); default zeros.
    """
    p = params or SegmentParams()
    ee_world = np.asarray(ee_world, dtype=np.float64)
    if ee_world.ndim != 3 or ee_world.shape[1:] != (4, 3):
        raise ValueError(f"ee_world must have shape (T, 4, 3), got {ee_world.shape}")
    if not np.isfinite(ee_world).all():
        raise ValueError("ee_world contains non-finite values")
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    T = ee_world.shape[0]
    if T < 2:
        raise ValueError(f"need at least 2 frames to estimate speeds, got {T}")
    step = np.linalg.norm(np.diff(ee_world, axis=0), axis=-1) / dt  # (T-1, 4)
    back = np.concatenate([step[:1], step], axis=0)
    fwd = np.concatenate([step, step[-1:]], axis=0)
    speed = np.minimum(back, fwd)
    lowered = ee_world.copy()
    if contact_height is not None:
        lowered[..., 2] -= np.asarray(contact_height, dtype=np.float64).reshape(4)
    dist = surface_distance(lowered, boxes)
    strict = (speed < p.speed_on) & (dist < p.dist_on)
    loose = (speed < p.speed_off) & (dist < p.dist_off)
    out = np.zeros((T, 4), dtype=bool)
    for e in range(4):
        on = False
        for t in range(T):
            on = bool(loose[t, e]) if on else bool(strict[t, e])
            out[t, e] = on
        out[:, e] = _drop_short_runs(out[:, e], p.min_frames)
    return out


def _drop_short_runs(x: np.ndarray, min_frames: int) -> np.ndarray:
    """Flip runs (of either value) shorter than ``min_frames`` to their neighbours' value."""
    x = x.copy()
    if min_frames <= 1:
        return x
    edges = np.flatnonzero(np.diff(x.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [len(x)]])
    for a, b in zip(bounds[:-1], bounds[1:], strict=False):
        if b - a < min_frames and a > 0 and b < len(x):
            x[a:b] = x[a - 1]
    return x


def support_phases(contacts: np.ndarray) -> list[Phase]:
    """Split ``(T, 4)`` contact states into support phases; frames with no foot down join
    the phase before them (a flight phase is not a support pose)."""
    names = [support_name(c) for c in np.asarray(contacts, dtype=bool)]
    phases: list[Phase] = []
    for t, name in enumerate(names):
        if name == "none":
            name = phases[-1].support if phases else "LFRF"
        if phases and phases[-1].support == name:
            phases[-1] = Phase(phases[-1].start, t + 1, name)
        else:
            phases.append(Phase(t, t + 1, name))
    return phases
