"""Unit quaternions (w, x, y, z): the one home of the package's quaternion helpers.

Each function works on numpy arrays on the host and on JAX arrays (traced or not) in
kernels, with the same operations in the same order: the reference planner rotates the
contact points with the kernel's :func:`rotate` in float32 numpy (XLA may fuse multiply-adds,
so the two agree to float32 rounding, not bit for bit).

Layouts: :func:`conjugate`, :func:`multiply`, :func:`rotate` and :func:`to_matrix` take the
quaternion on the last axis (``(..., 4)``, rows); :func:`to_matrix_bl` takes it on the first
(``(4, *batch)``, the batch-last layout of the kinematics kernels, ``robot/_transforms.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def _xp(*arrays):
    """jax.numpy if any argument is a JAX array (or tracer), numpy otherwise."""
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


def conjugate(quat):
    """The inverse rotation of unit quaternions ``(..., 4)``: the vector part negated."""
    xp = _xp(quat)
    return quat * xp.asarray([1.0, -1.0, -1.0, -1.0], dtype=quat.dtype)


def multiply(a, b):
    """Hamilton product ``a * b`` of quaternions (rotation ``b`` first), broadcasting. Shape: (..., 4)."""
    xp = _xp(a, b)
    aw, ax, ay, az = xp.moveaxis(a, -1, 0)
    bw, bx, by, bz = xp.moveaxis(b, -1, 0)
    return xp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotate(quat, v):
    """Vectors ``v (..., 3)`` rotated by unit quaternions ``quat (..., 4)`` (one ``(4,)`` for
    all, or one per vector, broadcasting). Shape: (..., 3).

    ``v + 2w (u x v) + u x (2 u x v)`` with ``u`` the vector part: two cross products, no matrix.
    """
    xp = _xp(quat, v)
    w, xyz = quat[..., :1], quat[..., 1:]
    u = xp.broadcast_to(xyz, v.shape)
    t = 2.0 * xp.cross(u, v)
    return v + w * t + xp.cross(u, t)


def _matrix_rows(w, x, y, z, xp):
    return [
        xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
        xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
        xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
    ]


def to_matrix_bl(quat):
    """Rotations of quaternions ``(4, *batch)``, normalised first. Shape: (3, 3, *batch).

    A zero quaternion reads as the identity, with finite gradients (a double ``where``).
    """
    xp = _xp(quat)
    n2 = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
    ok = n2 > 0
    inv = xp.where(ok, 1.0 / xp.sqrt(xp.where(ok, n2, 1.0)), 0.0)
    w = xp.where(ok, quat[0] * inv, 1.0)
    x, y, z = quat[1] * inv, quat[2] * inv, quat[3] * inv
    return xp.stack(_matrix_rows(w, x, y, z, xp))


def to_matrix(quat):
    """Rotations of quaternions ``(..., 4)``, normalised first. Shape: (..., 3, 3)."""
    xp = _xp(quat)
    r = to_matrix_bl(xp.moveaxis(xp.asarray(quat), -1, 0))  # (3, 3, ...)
    return xp.moveaxis(r, (0, 1), (-2, -1))


def from_matrix(r) -> np.ndarray:
    """Host: the unit quaternion (w, x, y, z), ``w >= 0``, of a rotation matrix ``(3, 3)`` (Shepperd's method)."""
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
    unit = np.array(q) / np.linalg.norm(q)
    return unit if unit[0] >= 0 else -unit
