"""Synthetic walking demonstrations retargeted to the robot (joint trajectories by IK).

SYNTHETIC DATA: see ``_gait`` for what the demonstrator assumes. Motions come
in left/right mirror pairs: for ``n_motions`` sentences, ``ceil(n/2)`` walks are
generated and the mirror images of the first ``floor(n/2)`` are added (137 =
69 walks + 68 mirrors), so the corpus is symmetric up to one motion. All
frames of all motions are solved in one batched IK call per limb (chunked to a
fixed kernel size).
"""

from __future__ import annotations

import numpy as np

from afford_jax.posemodel._gait import BodyModel, DemoTargets, generate_walk
from afford_jax.posemodel._hallway import random_hallway
from afford_jax.posemodel._motion import Motion


def demonstration_targets(
    body: BodyModel,
    n_motions: int = 137,
    seed: int = 0,
    rate_hz: float = 30.0,
    length: float | None = None,
) -> list[DemoTargets]:
    """End-effector targets of ``n_motions`` demonstrations (originals, then mirrors)."""
    if n_motions < 1:
        raise ValueError(f"n_motions must be >= 1, got {n_motions}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    rng = np.random.default_rng(seed)
    n_base = (n_motions + 1) // 2
    base = [
        generate_walk(rng, random_hallway(rng, length), body, f"synthetic_{i:03d}", rate_hz)
        for i in range(n_base)
    ]
    mirrors = [d.mirrored(f"{d.name}_mirror") for d in base[: n_motions - n_base]]
    return base + mirrors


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
        out.append(Motion(d.name, d.t, roots[a:b], q[a:b], d.hallway.boxes(), d.contact))
        a = b
    return out


def synthetic_motions(
    robot, n_motions: int = 137, seed: int = 0, rate_hz: float = 30.0, length: float | None = None
) -> list[Motion]:
    """``n_motions`` synthetic demonstrations of ``robot`` (see the module docstring)."""
    from afford_jax.posemodel._kinematics import body_model

    return retarget(
        robot, demonstration_targets(body_model(robot), n_motions, seed, rate_hz, length)
    )
