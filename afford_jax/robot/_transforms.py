"""Small rigid-transform helpers for the kinematics kernels, in batch-last layout.

Kernels keep the matrix axes first and the batch axes last: a rotation is
``(3, 3, *batch)``, a vector ``(3, *batch)``. XLA on CPU vectorises along the
minor-most axis, so a batch-last layout turns every 3x3 product into
element-wise work over the batch (a batch-first ``(B, 3, 3)`` layout
vectorises over an axis of length 3 and runs much slower; docs/measurements.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import cast

import jax
import jax.numpy as jnp
import numpy as np

from afford_jax import _quat


def _total(terms: Iterable[jax.Array]) -> jax.Array:
    """``sum(terms)`` (from 0, as the kernels were traced), typed as an array."""
    return cast(jax.Array, sum(terms))


def matmul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Matrix product ``(n, k, *batch) x (k, m, *batch) -> (n, m, *batch)``."""
    # Unrolled over k: XLA CPU (jaxlib 0.10.2) miscompiles sum(a[:, :, None] * b[None], 1)
    # once the batch exceeds ~10k elements (wrong values, no error).
    return _total(a[:, j, None] * b[None, j] for j in range(a.shape[1]))


def matvec(a: jax.Array, v: jax.Array) -> jax.Array:
    """Matrix-vector product ``(n, k, *batch) x (k, *batch) -> (n, *batch)``."""
    return _total(a[:, k] * v[k : k + 1] for k in range(a.shape[1]))


def matvec_transposed(a: jax.Array, v: jax.Array) -> jax.Array:
    """Transposed matrix-vector product ``aᵀ v``: ``(k, n, *batch) x (k, *batch) -> (n, *batch)``."""
    return _total(a[k] * v[k : k + 1] for k in range(a.shape[0]))


def compose(ra, ta, rb, tb):
    """(R, t) of the transform a ∘ b."""
    return matmul(ra, rb), ta + matvec(ra, tb)


# Cody-Waite split of pi/2 (the first two parts exact in float32, with trailing zero bits) and
# Cephes' minimax polynomials of sin and cos on [-pi/4, pi/4] (single precision).
_PIO2_PARTS = (1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8)
_SIN_COEF = (-1.6666654611e-1, 8.3321608736e-3, -1.9515295891e-4)
_COS_COEF = (4.166664568298827e-2, -1.388731625493765e-3, 2.443315711809948e-5)
# k * _PIO2_PARTS[0] and k * _PIO2_PARTS[1] are exact for k < 2^13 (|x| up to ~12868); the
# clamp keeps a margin.
_REDUCE_MAX = 8192.0


@jax.custom_jvp
def sincos(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(sin x, cos x)``; in float32 from polynomials that XLA CPU vectorises.

    XLA CPU (jaxlib 0.10.2) lowers ``sin`` and ``cos`` to scalar libm calls; the
    polynomials vectorise, run much faster (docs/measurements.md) and stay within
    1e-7 (absolute; under one ulp of 1.0) of the exact values for |x| < 1e3 (joint
    angles are far inside that). Beyond |x| = 8192, ``x`` is clamped to +-8192: the
    phase is lost (and the derivative is that of the clamped argument's sin/cos), but
    the pair stays on the unit circle. Other dtypes use ``jnp.sin`` and ``jnp.cos``.
    NaN or infinite ``x`` gives NaN, as libm does.
    """
    if x.dtype != jnp.float32:
        return jnp.sin(x), jnp.cos(x)
    f = np.float32
    # x * 0 keeps NaN and turns +-inf into NaN.
    x = jnp.where(jnp.abs(x) <= _REDUCE_MAX, x, x * 0.0 + jnp.copysign(f(_REDUCE_MAX), x))
    k = jnp.round(x * f(2 / np.pi))
    r = x
    for part in _PIO2_PARTS:
        r = r - k * f(part)
    z = r * r
    s = r + r * z * (f(_SIN_COEF[0]) + z * (f(_SIN_COEF[1]) + z * f(_SIN_COEF[2])))
    c = 1.0 - 0.5 * z + z * z * (f(_COS_COEF[0]) + z * (f(_COS_COEF[1]) + z * f(_COS_COEF[2])))
    n = jnp.where(jnp.isfinite(k), k, 0.0).astype(jnp.int32) & 3  # quadrant
    odd = (n & 1) == 1
    sin = jnp.where(odd, c, s)
    cos = jnp.where(odd, s, c)
    return jnp.where(n >= 2, -sin, sin), jnp.where((n == 1) | (n == 2), -cos, cos)


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def cross(a: jax.Array, b: jax.Array) -> jax.Array:
    """Cross product of ``(3, *batch)`` vectors."""
    return jnp.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rotation_about(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rodrigues: rotation by ``angle (*batch)`` about the unit ``axis (3, *batch)``. Shape: (3, 3, *batch)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    v = 1.0 - c
    return jnp.stack(
        [
            jnp.stack([c + x * x * v, x * y * v - z * s, x * z * v + y * s]),
            jnp.stack([x * y * v + z * s, c + y * y * v, y * z * v - x * s]),
            jnp.stack([x * z * v - y * s, y * z * v + x * s, c + z * z * v]),
        ]
    )


def joint_motion(jtype: jax.Array, axis: jax.Array, value: jax.Array):
    """(R, t) of a joint's motion: rotation (type 1) or translation (type 2) by ``value``; identity for 0."""
    angle = jnp.where(jtype == 1, value, 0.0)
    shift = jnp.where(jtype == 2, value, 0.0)
    return rotation_about(axis, angle), axis * shift[None]


def pose_to_rt(pose_batch_last: jax.Array):
    """(R (3, 3, *batch), t (3, *batch)) of batch-last poses ``(7, *batch)`` = (x, y, z, qw, qx, qy, qz)."""
    return _quat.to_matrix_bl(pose_batch_last[3:7]), pose_batch_last[:3]


def safe_norm(v: jax.Array) -> jax.Array:
    """Euclidean norm over the first axis with a finite gradient at 0."""
    n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    pos = n2 > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, n2, 1.0)), 0.0)
