"""Small rigid-transform helpers for the kinematics kernels (jnp, any batch shape).

Products of 3x3 matrices are written as broadcast-and-sum rather than
``matmul`` so that XLA on CPU fuses them into the surrounding element-wise
loops (a batched dot of 3x3 blocks is far slower there).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


def mm(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Matrix product of the last two axes, ``(..., n, k) x (..., k, m)``, fusable."""
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def mv(a: jnp.ndarray, v: jnp.ndarray) -> jnp.ndarray:
    """Matrix-vector product ``(..., n, k) x (..., k)``, fusable."""
    return jnp.sum(a * v[..., None, :], axis=-1)


def compose(ra, ta, rb, tb):
    """(R, t) of the transform a ∘ b."""
    return mm(ra, rb), ta + mv(ra, tb)


def rotation_about(axis: jnp.ndarray, angle: jnp.ndarray) -> jnp.ndarray:
    """Rodrigues: rotation by ``angle (...)`` about the unit ``axis (..., 3)``. Shape: (..., 3, 3)."""
    c, s = jnp.cos(angle)[..., None, None], jnp.sin(angle)[..., None, None]
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = jnp.zeros_like(x)
    k = jnp.stack(
        [jnp.stack([zero, -z, y], -1), jnp.stack([z, zero, -x], -1), jnp.stack([-y, x, zero], -1)],
        -2,
    )
    outer = axis[..., :, None] * axis[..., None, :]
    eye = jnp.eye(3, dtype=axis.dtype)
    return c * eye + s * k + (1.0 - c) * outer


def joint_motion(jtype: jnp.ndarray, axis: jnp.ndarray, value: jnp.ndarray):
    """(R, t) of a joint's motion: rotation (type 1) or translation (type 2) by ``value``; identity for 0."""
    angle = jnp.where(jtype == 1, value, 0.0)
    shift = jnp.where(jtype == 2, value, 0.0)
    return rotation_about(axis, angle), axis * shift[..., None]


def quat_to_matrix(quat: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrix of a quaternion ``(..., 4)`` = (w, x, y, z); normalised first. Shape: (..., 3, 3)."""
    n2 = jnp.sum(quat * quat, axis=-1, keepdims=True)
    # Double where: a zero quaternion reads as identity and keeps gradients finite.
    safe = jnp.where(n2 > 0, n2, 1.0)
    q = jnp.where(n2 > 0, quat / jnp.sqrt(safe), jnp.array([1.0, 0.0, 0.0, 0.0], quat.dtype))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def pose_to_rt(pose: jnp.ndarray):
    """(R, t) of a 7-vector pose (x, y, z, qw, qx, qy, qz)."""
    return quat_to_matrix(pose[..., 3:7]), pose[..., :3]


def safe_norm(v: jnp.ndarray) -> jnp.ndarray:
    """Euclidean norm over the last axis with a finite gradient at 0."""
    n2 = jnp.sum(v * v, axis=-1)
    pos = n2 > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, n2, 1.0)), 0.0)


def matrix_to_quat_np(r: np.ndarray) -> np.ndarray:
    """Host: unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    m = np.asarray(r, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q
