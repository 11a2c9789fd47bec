"""Support poses: which end effectors touch the environment, named as in the paper.

A support pose is a set of contacts among ``EE_NAMES = ("LH", "RH", "LF", "RF")``
with at least one foot down. Its name lists feet first, then hands, in the
order LF, RF, LH, RH (``LFRF``, ``LFRFLH``, ``LFLH``, ``RFLHRH``, ...): 3 foot
sets times 4 hand sets give 12 support poses. Configuration poses are named
``<support>_<k>`` with k from 1; ``LFRF_1`` is the neutral double-foot stance.

Mirroring (left <-> right) swaps LH/RH and LF/RF and negates the lateral (y)
axis of the heading-aligned frame (x forward, y left, z up).
"""

from __future__ import annotations

import numpy as np

try:  # the robot stage owns the canonical order; fall back to the documented one
    from afford_jax.robot import EE_NAMES
except ImportError:  # pragma: no cover - only while the robot stage is absent
    EE_NAMES = ("LH", "RH", "LF", "RF")

# Name order of the paper: feet first, then hands.
_NAME_ORDER = ("LF", "RF", "LH", "RH")
# Index of each EE's mirror partner in EE_NAMES order.
MIRROR_EE = np.array([EE_NAMES.index(n) for n in ("RH", "LH", "RF", "LF")])

_FOOT_SETS = (("LF",), ("RF",), ("LF", "RF"))
_HAND_SETS = ((), ("LH",), ("RH",), ("LH", "RH"))

SUPPORT_POSES: tuple[str, ...] = tuple(
    "".join(feet + hands) for feet in _FOOT_SETS for hands in _HAND_SETS
)
NEUTRAL_POSE = "LFRF_1"


def support_name(mask: np.ndarray) -> str:
    """Name of the support pose of a contact mask ``(4,)`` bool in EE_NAMES order.

    Returns ``"none"`` when no foot is down (not a support pose of the vocabulary).
    """
    mask = np.asarray(mask, dtype=bool).reshape(4)
    on = {ee for ee, m in zip(EE_NAMES, mask, strict=False) if m}
    if not on & {"LF", "RF"}:
        return "none"
    return "".join(ee for ee in _NAME_ORDER if ee in on)


def support_mask(name: str) -> np.ndarray:
    """Contact mask ``(4,)`` bool (EE_NAMES order) of a support or configuration pose name."""
    base = name.split("_", 1)[0]
    if base not in SUPPORT_POSES:
        raise ValueError(f"unknown support pose {name!r}; available: {list(SUPPORT_POSES)}")
    parts = [base[i : i + 2] for i in range(0, len(base), 2)]
    return np.array([ee in parts for ee in EE_NAMES], dtype=bool)


def mirror_support(name: str) -> str:
    """Left/right mirror of a support pose name (``LFLH`` -> ``RFRH``); keeps any ``_k`` suffix."""
    base, _, suffix = name.partition("_")
    mirrored = support_name(support_mask(base)[MIRROR_EE])
    return f"{mirrored}_{suffix}" if suffix else mirrored


def mirror_points(ee_rel: np.ndarray) -> np.ndarray:
    """Mirror EE points ``(..., 4, 3)`` of the heading-aligned frame: swap sides, negate y."""
    out = np.asarray(ee_rel)[..., MIRROR_EE, :].copy()
    out[..., 1] *= -1.0
    return out


def mirror_masks(masks: np.ndarray) -> np.ndarray:
    """Mirror contact masks ``(..., 4)`` (swap left and right)."""
    return np.asarray(masks)[..., MIRROR_EE]


def is_self_mirror(name: str) -> bool:
    """Whether a support pose is its own mirror (``LFRF``, ``LFRFLHRH``)."""
    return mirror_support(name) == name
