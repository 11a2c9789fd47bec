"""Batched position IK on limb chains: damped least squares with clamped steps.

For each lane (configuration ``q0``, end effector ``ee``, world target, root
pose) only the joints of ``ee``'s limb move; the root stays fixed. Each
iteration takes a damped least-squares step ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``,
limits its largest component to ``max_step`` rad, and clamps the result to the
joint limits, so limits hold at every iteration. A lane stops changing once its
error is within ``tol`` (per-lane convergence mask). ``max_iters`` is static;
``tol``, ``damping`` and ``max_step`` are traced.

Non-finite targets (NaN or inf) are masked: the lane keeps ``q0`` and returns
``converged=False`` with ``err=inf``. Unreachable targets end at the closest
point the iteration budget reaches and return ``converged=False`` with their
finite residual.

Explicit leading batch axis ``B``.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc

from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._chain import chain_forward, chain_segments, chain_state
from afford_jax.robot._fk import padded_q
from afford_jax.robot._transforms import mtv, pose_to_rt, safe_norm


@jdc.pytree_dataclass
class IKResult:
    """Solutions of a batch of IK problems."""

    q: jnp.ndarray
    """Full configuration: q0 with the limb joints replaced by the solution. Shape: (B, n_q)."""
    err: jnp.ndarray
    """Final contact-point position error in metres (inf for non-finite targets). Shape: (B,)."""
    converged: jnp.ndarray
    """Whether err <= tol. Shape: (B,)."""


def _solve3(a: jnp.ndarray, e: jnp.ndarray) -> jnp.ndarray:
    """Solve ``a x = e`` for symmetric positive-definite ``a (3, 3, B)`` by the adjugate; ``x (3, B)``."""
    a00, a01, a02, a11, a12, a22 = a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    # Damping keeps det > 0; the guard only protects degenerate lanes (double where).
    ok = det > 0
    inv_det = jnp.where(ok, 1.0 / jnp.where(ok, det, 1.0), 0.0)
    e0, e1, e2 = e[0], e[1], e[2]
    return (
        jnp.stack(
            [
                c00 * e0 + c01 * e1 + c02 * e2,
                c01 * e0 + c11 * e1 + c12 * e2,
                c02 * e0 + c12 * e1 + c22 * e2,
            ]
        )
        * inv_det
    )


@partial(jax.jit, static_argnames=("max_iters", "early_exit"))
def _solve_ik(
    arrays: RobotArrays,
    q0: jnp.ndarray,
    ee: jnp.ndarray,
    target: jnp.ndarray,
    root: jnp.ndarray,
    tol,
    damping,
    max_step,
    *,
    max_iters: int,
    early_exit: bool,
) -> IKResult:
    dt = arrays.origin.dtype
    q0_bl = q0.T
    rr, rt = pose_to_rt(root.T)
    # Work in the root-link frame: the root is fixed, so the chain segments are constants.
    local = mtv(rr, target.T - rt)  # (3, B)
    finite = jnp.all(jnp.isfinite(local), axis=0)
    g_r, g_t = chain_segments(arrays, q0_bl, ee)
    qc0, axis, jtype, lo, hi = chain_state(arrays, q0_bl, ee)
    p0, _ = chain_forward(g_r, g_t, axis, jtype, qc0)
    goal = jnp.where(finite, local, p0)  # masked lanes aim at where they already are
    lam2 = jnp.asarray(damping, dt) ** 2
    eye = jnp.eye(3, dtype=dt)[..., None]

    def step(qc, done):
        p, jac = chain_forward(g_r, g_t, axis, jtype, qc)
        e = goal - p
        done = done | (safe_norm(e) <= tol)
        a = (
            jnp.einsum("ilb,jlb->ijb", jac, jac) + lam2 * eye
        )  # J Jᵀ + λ² I, (3, 3, B); einsum, see _transforms.mm
        x = _solve3(a, e)
        dq = (
            x[0] * jac[0] + x[1] * jac[1] + x[2] * jac[2]
        )  # Jᵀ (J Jᵀ + λ² I)⁻¹ e, (L, B); unrolled, see mm
        big = jnp.max(jnp.abs(dq), axis=0)
        scale = jnp.minimum(1.0, max_step / jnp.maximum(big, 1e-12))
        qn = jnp.clip(qc + dq * scale, lo, hi)
        return jnp.where(done, qc, qn), done

    done0 = ~finite
    if early_exit:

        def cond(state):
            i, _, done = state
            return (i < max_iters) & ~jnp.all(done)

        def body(state):
            i, qc, done = state
            qc, done = step(qc, done)
            return i + 1, qc, done

        _, qc, _ = jax.lax.while_loop(cond, body, (jnp.int32(0), qc0, done0))
    else:
        qc, _ = jax.lax.fori_loop(0, max_iters, lambda _, s: step(*s), (qc0, done0))
    p, _ = chain_forward(g_r, g_t, axis, jtype, qc)
    err = safe_norm(goal - p)
    converged = finite & (err <= tol)
    err = jnp.where(finite, err, jnp.inf)
    # Scatter the chain back into the full configuration (padded slots write to a dropped row).
    cols = jnp.arange(q0.shape[0])[None]
    q = padded_q(q0_bl).at[arrays.chain_q[ee].T, cols].set(qc)[:-1].T
    return IKResult(q=q, err=err, converged=converged)


def solve_ik(
    arrays: RobotArrays,
    q0,
    ee,
    target,
    root,
    tol=1e-3,
    damping=0.02,
    max_step=0.3,
    *,
    max_iters: int = 64,
    early_exit: bool = True,
) -> IKResult:
    """Solve a batch of limb IK problems (jitted; arrays in, arrays out).

    ``q0 (B, n_q)`` start configurations, ``ee (B,)`` int end-effector indices
    (EE_NAMES order), ``target (B, 3)`` world contact-point targets, ``root
    (B, 7)`` world root poses. ``tol`` (m), ``damping`` (λ, m) and ``max_step``
    (rad per iteration) are traced; ``max_iters`` is static. ``early_exit``
    (static) stops when every lane has converged; it uses a while loop, which
    supports forward-mode but not reverse-mode differentiation: pass
    ``early_exit=False`` to take ``jax.grad`` through the solver.
    """
    dt = arrays.origin.dtype
    return _solve_ik(
        arrays,
        jnp.asarray(q0, dt),
        jnp.asarray(ee, jnp.int32),
        jnp.asarray(target, dt),
        jnp.asarray(root, dt),
        jnp.asarray(tol, dt),
        jnp.asarray(damping, dt),
        jnp.asarray(max_step, dt),
        max_iters=max_iters,
        early_exit=early_exit,
    )
