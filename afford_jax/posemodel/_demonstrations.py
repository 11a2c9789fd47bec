"""Synthetic walking demonstrations retargeted to the robot (joint trajectories by IK).

SYNTHETIC DATA: see ``_gait`` for what the demonstrator assumes. Motions come
in left/right mirror pairs: for ``n_motions`` sentences, ``ceil(n/2)`` walks are
generated and the mirror images of the first ``floor(n/2)`` are added (137 =
69 walks + 68 mirrors), so the corpus is symmetric up to one motion. All
frames of all motions are solved in one batched IK call per limb (chunked to a
fixed kernel size). Each walk's hallway is redrawn until the demonstrator's hands reach
its tables and rails from the first steps (``_fits``), as in the paper's recordings where
the support is used throughout.

Walks over uneven ground (``n_stairs``: a step or a flight of stairs up or down, with or
without a table or ledge beside it, ``_hallway.random_stair_hallway``) follow the hallway
walks in the same mirror-pair scheme, from their own random stream, so adding them leaves
the hallway walks as they are.
"""

from __future__ import annotations

import numpy as np

from afford_jax.posemodel._gait import BodyModel, DemoTargets, generate_walk, sole_clearance
from afford_jax.posemodel._hallway import NO_SUPPORT, random_hallway, random_stair_hallway
from afford_jax.posemodel._motion import Motion


def demonstration_targets(
    body: BodyModel,
    n_motions: int = 137,
    seed: int = 0,
    rate_hz: float = 30.0,
    length: float | None = None,
    n_stairs: int = 0,
) -> list[DemoTargets]:
    """End-effector targets of ``n_motions`` hallway walks and ``n_stairs`` walks over a step
    or stairs (each: originals, then mirrors)."""
    if n_motions < 1:
        raise ValueError(f"n_motions must be >= 1, got {n_motions}")
    if n_stairs < 0:
        raise ValueError(f"n_stairs must be >= 0, got {n_stairs}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    rng = np.random.default_rng(seed)
    n_base = (n_motions + 1) // 2
    base = [
        _supported_walk(rng, body, f"synthetic_{i:03d}", rate_hz, length) for i in range(n_base)
    ]
    mirrors = [d.mirrored(f"{d.name}_mirror") for d in base[: n_motions - n_base]]
    out = base + mirrors
    if n_stairs:
        rng = np.random.default_rng([seed, 1])
        n_base = (n_stairs + 1) // 2
        base = [_stair_walk(rng, body, f"stairs_{i:03d}", rate_hz, length) for i in range(n_base)]
        out += base + [d.mirrored(f"{d.name}_mirror") for d in base[: n_stairs - n_base]]
    return out


# A sole may sink this far into a tread's edge in one frame (the IK's own error).
SOLE_TOLERANCE = 0.005


def _stair_walk(rng, body, name, rate_hz, length) -> DemoTargets:
    """One walk over a step or a flight of stairs (see ``random_stair_hallway``).

    The demonstrator climbs what its body can: a riser too high for the legs to lift a
    sole over it (``sole_clearance`` below ``-SOLE_TOLERANCE``, which ARMAR-4 meets from
    about 17 cm) is redrawn; as for the hallway walks, support the hands do not reach
    from the first steps (``_fits``) is redrawn beside the same ground, up to
    ``MAX_HALLWAY_DRAWS`` draws in all (then the climbable draw with the most hand frames
    is kept).
    """
    foot_z = body.neutral_ee_rel[2:, 2]
    style_seed = int(rng.integers(2**62))
    support = bool(rng.uniform() >= NO_SUPPORT)
    best, best_frames = None, -1
    kept = None  # a climbable ground: only the support is redrawn
    for _ in range(MAX_HALLWAY_DRAWS):
        hallway = random_stair_hallway(rng, length, support, kept, body.scale)
        d = generate_walk(np.random.default_rng(style_seed), hallway, body, name, rate_hz)
        if sole_clearance(d, foot_z, body.scale) < -SOLE_TOLERANCE:
            kept = None
            continue
        kept = hallway
        if not hallway.surfaces or _fits(d):
            return d
        frames = int(d.contact[:, :2].any(axis=1).sum())
        if frames > best_frames:
            best, best_frames = d, frames
    assert d is not None  # MAX_HALLWAY_DRAWS >= 1
    return d if best is None else best


# A hallway is redrawn (up to this many times) until its surfaces fit the demonstrator.
MAX_HALLWAY_DRAWS = 40
# The hands are on a surface from this many foot landings after the support comes up ...
FIRST_GRASP_LANDING = 2
# ... and at most this many landings after that (the last few aside) find no hand on one.
FREE_LANDINGS = 2


def _landings(d: DemoTargets) -> np.ndarray:
    feet = d.contact[:, 2:]
    return np.flatnonzero((feet[1:] & ~feet[:-1]).any(axis=1)) + 1


def _fits(d: DemoTargets) -> bool:
    """The hands lean on the support from the first steps along it to the last ones.

    Every side with a surface gets its hand on it within ``FIRST_GRASP_LANDING`` landings
    of the pelvis coming up to the surface's start (0.3 m before it) and, from the first
    grasp to the last three landings, at most ``FREE_LANDINGS`` landings find neither hand
    on a surface (a gap between two tables, a re-grasp).
    """
    lands = _landings(d)
    first = len(lands)
    for i, side in ((0, 1), (1, -1)):
        x0 = [s.x0 for s in d.hallway.surfaces if s.side == side]
        if not x0:
            continue
        held = d.contact[:, i]
        if not held.any():
            return False
        before = int((d.root_pos[lands, 0] < min(x0) - 0.3).sum())
        k = int((lands <= np.argmax(held)).sum())
        if k > before + FIRST_GRASP_LANDING:
            return False
        first = min(first, k)
    held_late = d.contact[lands[first:-3], :2].any(axis=1)
    return first < len(lands) and int((~held_late).sum()) <= FREE_LANDINGS


def _supported_walk(rng, body, name, rate_hz, length) -> DemoTargets:
    """One walk whose tables and rails lie where the demonstrator's hands reach them.

    As in the paper's recordings the demonstrator leans on the support from the first
    steps on. The demonstrator's style (stride, timing, crouch, ...) is drawn once; the
    hallway's surfaces (height, distance from the path, extent) are redrawn until the hands
    reach them from the first steps along them (``BodyModel.reachable`` through
    ``generate_walk``, see ``_fits``), or
    the best of ``MAX_HALLWAY_DRAWS`` draws (most hand frames) is kept.
    """
    style_seed = int(rng.integers(2**62))
    best, best_frames = None, -1
    for _ in range(MAX_HALLWAY_DRAWS):
        hallway = random_hallway(rng, length, body.scale)
        d = generate_walk(np.random.default_rng(style_seed), hallway, body, name, rate_hz)
        if _fits(d):
            return d
        frames = int(d.contact[:, :2].any(axis=1).sum())
        if frames > best_frames:
            best, best_frames = d, frames
    assert best is not None  # MAX_HALLWAY_DRAWS >= 1
    return best


def retarget(robot, demos: list[DemoTargets]) -> list[Motion]:
    """Joint trajectories for the demonstrations: one batched limb IK over all frames."""
    from afford_jax.posemodel._kinematics import root_poses, solve_limbs

    if not demos:
        return []
    targets = np.concatenate([d.ee for d in demos])
    roots = root_poses(robot, np.concatenate([d.root_pos for d in demos]))
    q, _ = solve_limbs(robot, targets, roots)
    out, a = [], 0
    for d in demos:
        b = a + len(d.t)
        out.append(Motion(d.name, d.t, roots[a:b], q[a:b], d.hallway.boxes(), d.contact, d.ground))
        a = b
    return out


def synthetic_motions(
    robot,
    n_motions: int = 137,
    seed: int = 0,
    rate_hz: float = 30.0,
    length: float | None = None,
    n_stairs: int = 0,
) -> list[Motion]:
    """``n_motions`` hallway and ``n_stairs`` stair demonstrations of ``robot`` (module doc)."""
    from afford_jax.posemodel._kinematics import body_model

    demos = demonstration_targets(body_model(robot), n_motions, seed, rate_hz, length, n_stairs)
    return retarget(robot, demos)
