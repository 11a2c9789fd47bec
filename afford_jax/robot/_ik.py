"""Batched position IK on limb chains: damped least squares with clamped steps.

For each lane (configuration ``q0``, end effector ``ee``, world target, root
pose) only the joints of ``ee``'s limb move; the root stays fixed. Each
iteration takes a damped least-squares step ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``,
limits its largest component to ``max_step`` rad, and clamps the result to the
joint limits, so limits hold at every iteration. A joint that sits at a limit
while the error's gradient ``Jᵀ e`` points out of its range is left out of the
step (its Jacobian column is zeroed), so the other joints take up the motion
that clamping would otherwise throw away. A lane stops changing once its
error is within ``tol`` (per-lane convergence mask). ``max_iters`` is static;
``tol``, ``damping``, ``max_step``, ``pace`` and ``active_set`` are traced.

Non-finite targets (NaN or inf) are masked: the lane keeps ``q0`` and returns
``converged=False`` with ``err=inf``. Unreachable targets end at the closest
point the iteration budget reaches (or, with ``pace > 0``, where the lane gave
up; see :func:`solve_limb_chains`) and return ``converged=False`` with their
finite residual.

Explicit leading batch axis ``B``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax._jit import KernelJit
from afford_jax._lanes import bucket, map_compact
from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._chain import ChainJoints, chain_joints, chain_segments
from afford_jax.robot._transforms import (
    cross,
    matmul,
    matvec,
    matvec_transposed,
    pose_to_rt,
    safe_norm,
)


@jdc.pytree_dataclass
class IKResult:
    """Solutions of a batch of IK problems.

    JAX arrays from :func:`solve_ik`, numpy arrays from the host wrapper ``Robot.ik``.
    """

    q: jax.Array | np.ndarray
    """Full configuration: q0 with the limb joints replaced by the solution. Shape: (B, n_q)."""
    err: jax.Array | np.ndarray
    """Final contact-point position error in metres (inf for non-finite targets). Shape: (B,)."""
    converged: jax.Array | np.ndarray
    """Whether err <= tol. Shape: (B,)."""


@jdc.pytree_dataclass
class _Options:
    """The solver's traced options (one value each, a sweep over them does not recompile)."""

    tol: jax.Array
    """Convergence: contact point within this distance of the goal, m."""
    lam2: jax.Array
    """Damping squared, λ², m²."""
    max_step: jax.Array
    """Largest joint change of one step, rad (or m for prismatic joints)."""
    pace: jax.Array
    """Give-up rule's factor (0: off); :func:`solve_limb_chains`."""
    active_set: jax.Array
    """Whether joints at a limit that the gradient pushes out leave the step (bool)."""


@jdc.pytree_dataclass
class _Chain:
    """Chain terms of :func:`_chain_point`, joint-major (lanes on axis 1)."""

    h_r: jax.Array
    """Constant rotations between joints, in joint frames (z the joint axis). Shape: (L+1, B, 3, 3)."""
    h_t: jax.Array
    """Constant translations between joints in those frames. Shape: (L+1, B, 3)."""
    jtype: jax.Array
    """Joint types (1 revolute, 2 prismatic, 0 padding). Shape: (L, B)."""


@jdc.pytree_dataclass
class _Tables:
    """What the iterations read of each lane's problem: its chain and its joint limits."""

    chain: _Chain
    lower: jax.Array
    """Lower limits of the limb joints. Shape: (B, L)."""
    upper: jax.Array
    """Upper limits of the limb joints. Shape: (B, L)."""

    def take(self, lanes: jax.Array) -> _Tables:
        """The tables of lanes ``lanes (C,)``."""
        chain = jax.tree.map(lambda a: a[:, lanes], self.chain)
        return _Tables(chain=chain, lower=self.lower[lanes], upper=self.upper[lanes])

    def select(self, mask: jax.Array, other: _Tables) -> _Tables:
        """Lane-wise ``where(mask (B,), self, other)``."""
        chain = jax.tree.map(lambda a, o: _select(mask, a, o, axis=1), self.chain, other.chain)
        return _Tables(
            chain=chain,
            lower=_select(mask, self.lower, other.lower),
            upper=_select(mask, self.upper, other.upper),
        )


def _solve3(a: jax.Array, e: jax.Array) -> jax.Array:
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


def _zframe(axis):
    """Rotations ``A (3, 3, *batch)`` with ``A e_z = axis``: columns ``(u, v, axis)``, right-handed.

    Batch-last, like :mod:`afford_jax.robot._transforms`: ``axis (3, *batch)``. A
    coordinate axis gives a signed permutation, so the change of frame is exact in
    floating point. A zero axis (padding) is read as ``e_z``.
    """
    n2 = axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]
    real = n2 > 0.5
    ax = jnp.where(real, axis[0], 0.0)
    ay = jnp.where(real, axis[1], 0.0)
    az = jnp.where(real, axis[2], 1.0)
    # u = h x a with h = e_x, or e_y when the axis is close to e_x.
    near_x = jnp.abs(ax) >= 0.9
    zero = jnp.zeros_like(ax)
    u = jnp.stack(
        [jnp.where(near_x, az, zero), jnp.where(near_x, zero, -az), jnp.where(near_x, -ax, ay)]
    )
    u = u / jnp.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    a = jnp.stack([ax, ay, az])
    return jnp.stack([u, cross(a, u), a], 1)


def _expand(g_r, g_t, axis):
    """Segments in joint frames whose z axis is the joint axis: ``H_k = A_{k-1}ᵀ G_k A_k``.

    With ``Rot(a, θ) = A Rot_z(θ) Aᵀ`` the chain ``G_0 M_0 G_1 ... M_{L-1} G_L``
    becomes ``H_0 Mz_0 H_1 ... Mz_{L-1} H_L``, so each joint's motion is a
    rotation about (or shift along) z. Batch-last in and out (XLA CPU vectorises
    the products over the batch): ``g_r (3, 3, L+1, B)``, ``g_t (3, L+1, B)``,
    ``axis (3, L, B)`` give ``h_r (3, 3, L+1, B)`` and ``h_t (3, L+1, B)``.
    """
    fr = _zframe(axis)  # (3, 3, L, B)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=g_r.dtype)[:, :, None, None], (3, 3, 1, fr.shape[-1]))
    left = jnp.swapaxes(jnp.concatenate([eye, fr], 2), 0, 1)  # A_{k-1}ᵀ, A_{-1} = I
    right = jnp.concatenate([fr, eye], 2)  # A_k, A_L = I
    return matmul(matmul(left, g_r), right), matvec(left, g_t)


def _chain_point(chain: _Chain, qc):
    """Contact point (B, 3) and Jacobian (B, L, 3) of chains at limb joints ``qc (B, L)``.

    ``chain`` (:meth:`LimbChains.tables`): the segments of :func:`_expand`, joint-major. The
    iteration runs batch-first with ``einsum`` contractions: on XLA CPU this is
    much faster than the batch-last element-wise form used for the one-off
    segment set-up (docs/measurements.md, "Figures moved from the code"); the
    batched 3x3 dots also keep XLA from fusing one joint's product into the
    next. Joint-major tables make each joint read one
    contiguous block (at batch 16384 the tables no longer fit in cache).
    """
    h_r, h_t, jtype = chain.h_r, chain.h_t, chain.jtype
    n = qc.shape[1]
    r, t = h_r[0], h_t[0]
    origins, axes = [], []
    for k in range(n):
        origins.append(t)
        axes.append(r[:, :, 2])  # the joint axis is z of its frame
        th = jnp.where(jtype[k] == 1, qc[:, k], 0.0)
        c, s = jnp.cos(th), jnp.sin(th)
        shift = jnp.where(jtype[k] == 2, qc[:, k], 0.0)
        # Rot_z(θ) then the segment after the joint: t += R (Rot_z H_t + shift e_z), R = R Rot_z H_r.
        g_r, g_t = h_r[k + 1], h_t[k + 1]
        x, y = g_t[:, 0], g_t[:, 1]
        w = jnp.stack([c * x - s * y, s * x + c * y, g_t[:, 2] + shift], -1)
        t = t + jnp.einsum("bij,bj->bi", r, w)
        if k + 1 < n:  # the rotation after the last joint is not needed for the point
            c, s = c[:, None], s[:, None]
            x, y = g_r[:, 0], g_r[:, 1]
            m = jnp.stack([c * x - s * y, s * x + c * y, g_r[:, 2]], 1)
            r = jnp.einsum("bij,bjk->bik", r, m)
    o = jnp.stack(origins, 1)
    z = jnp.stack(axes, 1)
    jt = jtype.T
    jac = jnp.where(
        (jt == 1)[..., None],
        jnp.cross(z, t[:, None] - o),
        jnp.where((jt == 2)[..., None], z, 0.0),
    )
    return t, jac


# A lane whose error changes by less than this in an iteration (and is not within tol) has stalled:
# it is at a joint limit or at the closest reachable point; it stops and reports not converged.
_STALL = 1e-7
# With pace > 0, a lane that is not held at a limit may give up only after this many steps:
# from a singular start (stretched limbs) the first steps of a solvable lane can be slow.
_PACE_WARMUP = 8
# Batches of at least _QUEUE_MIN lanes, and every solve with restarts, run as a queue
# (:func:`_solve_queue`): _SLOTS lanes iterate at once and every _TURN iterations a lane whose
# attempt has ended restarts in place or hands its slot to the next problem, so a slot never
# waits for the slowest lane of its batch. When the queue is empty the slots still iterating
# move into a buffer of half the size, down to _MIN_SLOTS.
_QUEUE_MIN = 512
_SLOTS = 2048
_MIN_SLOTS = 16
_TURN = 4
# With ``stragglers`` (solve_limb_chains), every lane takes up to this many steps together
# before the lanes still iterating go on in small buffers.
_STAGED_FIRST = 2


# Defaults of the solver's traced options (robot.ik, solve_ik, solve_limb_chains).
IK_DAMPING = 0.02  # λ, m
IK_MAX_STEP = 0.5  # rad per iteration


def _restart_fractions(r: int, n: int) -> np.ndarray:
    """Start of restart ``r`` as fractions of each limb joint's range (fixed, so solves are deterministic)."""
    return np.random.default_rng(7919 + r).uniform(0.1, 0.9, n).astype(np.float32)


def _step(
    tables: _Tables, goal, opts: _Options, budget: int, qc, done, prev, i, early_exit: bool = True
):
    """One damped least-squares iteration of lanes ``(B, L)`` that have taken ``i`` steps.

    Done lanes stay put. A lane is done once within ``tol``, once it has stalled
    (or, with ``pace > 0``, given up: :func:`solve_limb_chains`), or at a step
    with ``i >= budget``, where it only measures its error (without
    ``early_exit`` only ``tol`` stops a lane). ``i`` is a scalar or per lane
    ``(B,)``. Returns ``(qc, done, prev, err)`` with ``err`` the error
    of the incoming ``qc``.
    """
    lo, hi = tables.lower, tables.upper
    tol, pace = opts.tol, opts.pace
    eye = jnp.eye(3, dtype=qc.dtype)
    moving = tables.chain.jtype.T != 0  # (B, L): real joints, not padding
    p, jac = _chain_point(tables.chain, qc)
    e = goal - p
    err = safe_norm(e.T)
    left = jnp.asarray(budget - i, qc.dtype)
    # Joints at a limit that the gradient Jᵀ e pushes further out leave the step (active set):
    # clamping would cancel their share of the step and the rest would not make up for it.
    grad = jnp.einsum("bli,bi->bl", jac, e)
    blocked = opts.active_set & (((qc <= lo) & (grad < 0)) | ((qc >= hi) & (grad > 0)))
    jac = jnp.where(blocked[..., None], 0.0, jac)
    a = jnp.einsum("bli,blj->bij", jac, jac) + opts.lam2 * eye  # J Jᵀ + λ² I
    x = _solve3(jnp.transpose(a, (1, 2, 0)), e.T).T
    dq = jnp.einsum("bli,bi->bl", jac, x)  # Jᵀ (J Jᵀ + λ² I)⁻¹ e
    big = jnp.max(jnp.abs(dq), axis=1, keepdims=True)
    scale = jnp.minimum(1.0, opts.max_step / jnp.maximum(big, 1e-12))
    qt = qc + dq * scale
    qn = jnp.clip(qt, lo, hi)
    # A limb joint at a limit, or one this step pushes past it: a lane bouncing on a limit
    # is at it every other step.
    pinned = jnp.any(moving & ((qc <= lo) | (qc >= hi) | (qt < lo) | (qt > hi)), axis=1)
    gain = prev - err  # inf at the first step; negative when a step overshot
    # Past _PACE_WARMUP steps any lane may give up (a lane whose error grew made no progress).
    slow = (pinned & (gain >= 0)) | (i >= _PACE_WARMUP)
    slow = (pace > 0) & slow & (err - pace * jnp.maximum(gain, 0.0) * left > tol)
    stalled = (err > tol) & ((jnp.abs(prev - err) < _STALL) | slow)
    done = done | (err <= tol) | (early_exit & (stalled | (i >= budget)))
    return jnp.where(done[:, None], qc, qn), done, jnp.where(done, prev, err), err


def _iterate(tables: _Tables, goal, qc, done, opts: _Options, n_iters: int, early_exit: bool):
    """``n_iters`` iterations of lanes ``(B, L)`` from ``qc``; returns the final joints.

    With ``early_exit`` the loop ends once every lane is done; without it every
    lane that is not within ``tol`` runs all ``n_iters`` steps (no stall test), a
    fixed loop that reverse-mode differentiation can go through.
    """
    prev = jnp.full(qc.shape[:1], jnp.inf, qc.dtype)
    if not early_exit:

        def fixed(i, s):
            return _step(tables, goal, opts, n_iters, *s, i, early_exit=False)[:3]

        return jax.lax.fori_loop(0, n_iters, fixed, (qc, done, prev))[0]

    return _run_steps(tables, goal, opts, n_iters, (jnp.int32(0), qc, done, prev), n_iters)[1]


def _run_steps(tables: _Tables, goal, opts: _Options, budget: int, state, i_end: int):
    """Early-exit steps of ``state = (i, qc, done, prev)`` until step ``i_end`` or every lane is done."""

    def cond(st):
        i, _, dn, _ = st
        return (i < i_end) & ~jnp.all(dn)

    def body(st):
        i, q, dn, pv = st
        return (i + 1, *_step(tables, goal, opts, budget, q, dn, pv, i)[:3])

    return jax.lax.while_loop(cond, body, state)


def _iterate_staged(
    tables: _Tables, goal, qc, done, opts: _Options, n_iters: int, first: int, capacity: int
):
    """:func:`_iterate` with early exit, for batches in which most lanes finish in a few steps.

    Every lane takes up to ``first`` steps together; the lanes still iterating then go on in
    buffers of ``capacity`` lanes (as many as needed) from their own state, so a few slow
    lanes no longer hold the whole batch in the loop. Each lane takes exactly the steps of
    :func:`_iterate`.
    """
    prev = jnp.full(qc.shape[:1], jnp.inf, qc.dtype)
    state = (jnp.int32(0), qc, done, prev)
    _, qc, done, prev = _run_steps(tables, goal, opts, n_iters, state, min(first, n_iters))
    if first >= n_iters:
        return qc

    def rest(lanes, valid):
        state = (jnp.int32(first), qc[lanes], done[lanes] | ~valid, prev[lanes])
        return _run_steps(tables.take(lanes), goal[lanes], opts, n_iters, state, n_iters)[1]

    return map_compact(~done, capacity, rest, qc)


def _residual(tables: _Tables, goal, qc):
    p, _ = _chain_point(tables.chain, qc)
    return safe_norm((goal - p).T)


def _select(mask, new, old, axis: int = 0):
    """``where(mask, new, old)`` with ``mask (C,)`` on axis ``axis`` of the arrays."""
    shape = [1] * new.ndim
    shape[axis] = mask.shape[0]
    return jnp.where(mask.reshape(shape), new, old)


@jdc.pytree_dataclass
class _Slots:
    """The queue's slots (:func:`_solve_queue`): the problem each holds and its attempt so far.

    Every field has the slot on its first axis except ``tables`` (see :class:`_Tables`).
    """

    tables: _Tables
    """The problem's chain and limits."""
    goal: jax.Array
    """The problem's contact-point goal, root-link frame. Shape: (C, 3)."""
    lane: jax.Array
    """The lane (problem) the slot holds; B when none. Shape: (C,)."""
    active: jax.Array
    """Whether the slot holds a problem. Shape: (C,)."""
    qc: jax.Array
    """Limb joints of the current attempt. Shape: (C, L)."""
    done: jax.Array
    """Whether the current attempt has ended. Shape: (C,)."""
    prev_err: jax.Array
    """Error before the attempt's last step (inf at its start). Shape: (C,)."""
    end_err: jax.Array
    """Error at which the attempt ended (inf while it runs). Shape: (C,)."""
    steps: jax.Array
    """Steps the attempt has taken. Shape: (C,)."""
    attempt: jax.Array
    """Restarts taken (0: the attempt from ``qc0``). Shape: (C,)."""
    best_q: jax.Array
    """Limb joints of the best attempt so far. Shape: (C, L)."""
    best_err: jax.Array
    """Error of the best attempt so far. Shape: (C,)."""

    def take(self, rows: jax.Array) -> _Slots:
        """Slots ``rows (C',)`` of this queue, as a queue of C' slots."""
        rest = {
            f.name: getattr(self, f.name)[rows]
            for f in dataclasses.fields(self)
            if f.name != "tables"
        }
        return _Slots(tables=self.tables.take(rows), **rest)


def _solve_queue(
    tables: _Tables, goal, qc0, pending, opts: _Options, max_iters: int, restarts: int
):
    """The attempts of every ``pending`` lane of ``(B, L)`` as a queue of slots: (joints, error).

    A slot holds one problem: its tables, joints, steps taken, attempt and best
    result so far. Every _TURN iterations the slots whose attempt has ended
    (within tol, stalled, given up or out of budget) either restart in place,
    from the next of the fixed restart configurations, or write their best
    result and take the next pending lane, in lane order. Each lane runs exactly
    the iterations of a solve on its own, so the answer does not depend on the
    schedule. Lanes that are not pending keep ``qc0`` with an infinite error.
    """
    b, n_l = qc0.shape
    dt = qc0.dtype
    tol = opts.tol
    inf = jnp.asarray(jnp.inf, dt)
    order = jnp.nonzero(pending, size=b, fill_value=0)[0]  # the queue: pending lanes, in order
    n_pend = jnp.sum(pending.astype(jnp.int32))
    fracs = jnp.asarray(np.stack([_restart_fractions(r, n_l) for r in range(max(restarts, 1))]))

    def empty(c) -> _Slots:
        zero = jnp.zeros(c, jnp.int32)
        return _Slots(
            tables=tables.take(zero),
            goal=goal[zero],
            lane=jnp.full(c, b, jnp.int32),
            active=jnp.zeros(c, bool),
            qc=qc0[zero],
            done=jnp.ones(c, bool),
            prev_err=jnp.full(c, inf),
            end_err=jnp.full(c, inf),
            steps=zero,
            attempt=zero,
            best_q=qc0[zero],
            best_err=jnp.full(c, inf),
        )

    def refill(st: _Slots, nxt):
        free = ~st.active
        src = nxt + jnp.cumsum(free.astype(jnp.int32)) - 1
        take = free & (src < n_pend)
        lane = order[jnp.clip(src, 0, b - 1)]
        q_n = qc0[lane]
        st = jdc.replace(
            st,
            tables=tables.take(lane).select(take, st.tables),
            goal=_select(take, goal[lane], st.goal),
            qc=_select(take, q_n, st.qc),
            best_q=_select(take, q_n, st.best_q),
            lane=jnp.where(take, lane, st.lane),
            active=st.active | take,
            done=st.done & ~take,
            prev_err=jnp.where(take, inf, st.prev_err),
            end_err=jnp.where(take, inf, st.end_err),
            best_err=jnp.where(take, inf, st.best_err),
            steps=jnp.where(take, 0, st.steps),
            attempt=jnp.where(take, 0, st.attempt),
        )
        return st, nxt + jnp.sum(take.astype(jnp.int32))

    def iterate(st: _Slots) -> _Slots:
        def one(_, s):
            qc, done, prev, it, fin = s
            qn, dn, pv, err = _step(st.tables, st.goal, opts, max_iters, qc, done, prev, it)
            return qn, dn, pv, it + (~done).astype(jnp.int32), jnp.where(dn & ~done, err, fin)

        s = (st.qc, st.done, st.prev_err, st.steps, st.end_err)
        qc, done, prev, it, fin = jax.lax.fori_loop(0, _TURN, one, s)
        return jdc.replace(st, qc=qc, done=done, prev_err=prev, steps=it, end_err=fin)

    def turn(st: _Slots, out_q, out_err):
        """Slots whose attempt ended: keep the best, then restart in place or retire."""
        ended = st.active & st.done
        better = ended & (st.end_err < st.best_err)
        best_q = _select(better, st.qc, st.best_q)
        best_err = jnp.where(better, st.end_err, st.best_err)
        retire = ended & ((best_err <= tol) | (st.attempt >= restarts))
        again = ended & ~retire
        at = jnp.where(retire, st.lane, b)  # b: out of range, dropped
        out_q = out_q.at[at].set(best_q, mode="drop")
        out_err = out_err.at[at].set(best_err, mode="drop")
        attempt = st.attempt + again.astype(jnp.int32)
        lo, hi = st.tables.lower, st.tables.upper
        start = lo + (hi - lo) * fracs[jnp.maximum(attempt - 1, 0)]
        st = jdc.replace(
            st,
            best_q=best_q,
            best_err=best_err,
            attempt=attempt,
            qc=_select(again, start, st.qc),
            done=st.done & ~again,
            prev_err=jnp.where(again, inf, st.prev_err),
            end_err=jnp.where(again, inf, st.end_err),
            steps=jnp.where(again, 0, st.steps),
            active=st.active & ~retire,
            lane=jnp.where(retire, b, st.lane),
        )
        return st, out_q, out_err

    def phase(carry, c_next: int):
        """Iterate until every slot is done, or the queue is empty and ``c_next`` slots suffice."""

        def cond(cs):
            st, nxt, _, _ = cs
            n_act = jnp.sum(st.active.astype(jnp.int32))
            return (n_act > 0) & ((nxt < n_pend) | (n_act > c_next))

        def body(cs):
            st, nxt, out_q, out_err = cs
            st, out_q, out_err = turn(iterate(st), out_q, out_err)
            st, nxt = refill(st, nxt)
            return st, nxt, out_q, out_err

        return jax.lax.while_loop(cond, body, carry)

    def shrink(st: _Slots, c: int) -> _Slots:
        """The active slots (at most ``c``) moved into a buffer of ``c`` slots."""
        moved = st.take(jnp.nonzero(st.active, size=c, fill_value=0)[0])
        # Padding rows repeat slot 0 and must stay inactive.
        real = jnp.arange(c) < jnp.sum(st.active.astype(jnp.int32))
        return jdc.replace(
            moved,
            active=moved.active & real,
            done=moved.done | ~real,
            lane=jnp.where(real, moved.lane, b),
        )

    sizes = [min(_SLOTS, bucket(b))]
    while sizes[-1] > _MIN_SLOTS:
        sizes.append(sizes[-1] // 2)
    st, nxt = refill(empty(sizes[0]), jnp.int32(0))
    carry = (st, nxt, qc0, jnp.full(b, inf))
    for c_next in [*sizes[1:], 0]:
        st, nxt, out_q, out_err = phase(carry, c_next)
        carry = (shrink(st, c_next) if c_next else st, nxt, out_q, out_err)
    _, _, out_q, out_err = carry
    return out_q, out_err


@jdc.pytree_dataclass
class LimbChains:
    """IK tables of limb chains in the root-link frame, one lane per problem.

    Built once from start configurations by :func:`limb_chains`; a caller that
    solves many problems from the same few configurations (the planner: every
    configuration pose times every end effector) builds them once and gathers
    lanes with :meth:`rows`, and the solve then skips the chain set-up.
    """

    h_r: jax.Array
    """Constant rotations between limb joints, in joint frames whose z is the joint axis
    (:func:`_expand`). Shape: (B, L + 1, 3, 3)."""
    h_t: jax.Array
    """Constant translations between limb joints in those frames (the last ends at the contact
    point). Shape: (B, L + 1, 3)."""
    jtype: jax.Array
    """Joint types (1 revolute, 2 prismatic, 0 padding). Shape: (B, L)."""
    lower: jax.Array
    """Lower joint limits (0 in padding). Shape: (B, L)."""
    upper: jax.Array
    """Upper joint limits (0 in padding). Shape: (B, L)."""
    q: jax.Array
    """Start values of the limb joints. Shape: (B, L)."""
    slot: jax.Array
    """Index of each limb joint in the configuration vector (n_q in padding). Shape: (B, L)."""

    def tables(self) -> _Tables:
        """The iterations' tables: chain terms joint-major, and the limits."""
        chain = _Chain(
            h_r=jnp.swapaxes(self.h_r, 0, 1), h_t=jnp.swapaxes(self.h_t, 0, 1), jtype=self.jtype.T
        )
        return _Tables(chain=chain, lower=self.lower, upper=self.upper)

    def rows(self, lanes: jax.Array) -> LimbChains:
        """The chains of lanes ``lanes (C,)`` (rows gathered from every field)."""
        return jax.tree.map(lambda a: a[lanes], self)

    def contact(self, qc: jax.Array | None = None) -> jax.Array:
        """Contact point in the root-link frame at limb joints ``qc`` (default: the start). Shape: (B, 3)."""
        p, _ = _chain_point(self.tables().chain, self.q if qc is None else qc)
        return p


def limb_chains(arrays: RobotArrays, q0: jax.Array, ee: jax.Array) -> LimbChains:
    """:class:`LimbChains` of end effectors ``ee (B,)`` from configurations ``q0 (B, n_q)`` (traceable)."""
    q0_batch_last = jnp.asarray(q0, arrays.origin.dtype).T
    ee = jnp.asarray(ee, jnp.int32)
    g_r, g_t = chain_segments(arrays, q0_batch_last, ee)
    return chains_from_segments(g_r, g_t, chain_joints(arrays, q0_batch_last, ee))


def chains_from_segments(g_r, g_t, joints: ChainJoints) -> LimbChains:
    """:class:`LimbChains` from batch-last chain tables (the layout of :mod:`afford_jax.robot._chain`).

    ``g_r (3, 3, L+1, B)`` and ``g_t (3, L+1, B)`` the constant segments, ``joints`` the limb
    joints between them.
    """
    h_r, h_t = _expand(g_r, g_t, joints.axis)
    return LimbChains(
        h_r=jnp.transpose(h_r, (3, 2, 0, 1)),
        h_t=jnp.transpose(h_t, (2, 1, 0)),
        jtype=joints.jtype.T,
        lower=joints.lower.T,
        upper=joints.upper.T,
        q=joints.q.T,
        slot=joints.slot.T,
    )


def solve_limb_chains(
    chains: LimbChains,
    goal: jax.Array,
    tol,
    damping,
    max_step=IK_MAX_STEP,
    pace=0.0,
    active_set=True,
    *,
    max_iters: int,
    early_exit: bool = True,
    restarts: int = 0,
    stragglers: int = 0,
):
    """The iterations of :func:`solve_ik` on prepared chains (traceable; call it inside a jit).

    ``goal (B, 3)`` contact-point targets in the root-link frame; non-finite
    goals are masked. Returns limb joints ``(B, L)``, the error ``(B,)`` (inf
    for masked lanes) and the converged flag ``(B,)``.

    ``pace`` (traced; 0, the default, turns it off): with ``early_exit``, a lane
    gives up, not converged, when even ``pace`` times its last step's progress
    over the steps its budget has left could not bring it within ``tol``:
    ``err - pace * max(prev_err - err, 0) * steps_left > tol``. The rule applies
    from the first steps to a lane with a limb joint at a limit or pushed past
    one by the step (and then only while its error falls), and to every lane
    after ``_PACE_WARMUP`` steps (the first steps from a stretched, singular start
    can be slow). Lanes pressed against a limit, bouncing on it, or creeping
    towards a residual of centimetres would otherwise spend the whole budget; a
    lane that is getting there gains a large fraction of its error per step.
    Lanes the rule does not stop run exactly the same iterations; a lane whose
    progress picks up late is lost (docs/measurements.md, "Figures moved from the
    code"), so the rule trades some success for time. The planner uses it, with the
    same value in its sequential reference.

    ``active_set`` (traced, default True): joints at a limit that the gradient
    pushes further out leave the step (see :func:`solve_ik`).

    ``stragglers`` (static, with ``early_exit`` and no restarts; 0, the default,
    turns it off): every lane takes its first steps with the whole batch, then
    the lanes still iterating go on in buffers of ``stragglers`` lanes. For
    batches in which most lanes converge in a step or two (the planner's
    contacts, which start next to their targets), a few slow lanes then no
    longer keep the whole batch iterating. Every lane takes the same steps as
    in one batch, so the answer is the same.
    """
    dt = chains.q.dtype
    tables = chains.tables()
    qc0 = chains.q
    finite = jnp.all(jnp.isfinite(goal), axis=1)
    # Masked lanes aim at where they already are (their start point, only computed if needed).
    goal = jax.lax.cond(
        jnp.all(finite),
        lambda: goal,
        lambda: jnp.where(finite[:, None], goal, _chain_point(tables.chain, qc0)[0]),
    )
    opts = _Options(
        tol=jnp.asarray(tol, dt),
        lam2=jnp.asarray(damping, dt) ** 2,
        max_step=jnp.asarray(max_step, dt),
        pace=jnp.asarray(pace, dt),
        active_set=jnp.asarray(active_set, bool),
    )
    b = qc0.shape[0]
    if early_exit and not restarts and stragglers > 0:
        qc = _iterate_staged(
            tables, goal, qc0, ~finite, opts, max_iters, _STAGED_FIRST, min(stragglers, b)
        )
        err = _residual(tables, goal, qc)
    elif early_exit and (restarts or b >= _QUEUE_MIN):
        qc, err = _solve_queue(tables, goal, qc0, finite, opts, max_iters, restarts)
    else:
        qc = _iterate(tables, goal, qc0, ~finite, opts, max_iters, early_exit)
        err = _residual(tables, goal, qc)
    converged = finite & (err <= opts.tol)
    return qc, jnp.where(finite, err, jnp.inf), converged


def _solve_ik_impl(
    arrays: RobotArrays,
    q0: jax.Array,
    ee: jax.Array,
    target: jax.Array,
    root: jax.Array,
    tol,
    damping,
    max_step,
    pace,
    active_set=True,
    *,
    max_iters: int,
    early_exit: bool,
    restarts: int = 0,
) -> IKResult:
    world_r_root, world_t_root = pose_to_rt(root.T)
    # Work in the root-link frame: the root is fixed, so the chain segments are constants.
    target_root = matvec_transposed(world_r_root, target.T - world_t_root).T  # (B, 3)
    chains = limb_chains(arrays, q0, ee)
    qc, err, converged = solve_limb_chains(
        chains,
        target_root,
        tol,
        damping,
        max_step,
        pace,
        active_set,
        max_iters=max_iters,
        early_exit=early_exit,
        restarts=restarts,
    )
    # Scatter the chain back into the full configuration (padded slots, index n_q, are dropped).
    rows = jnp.arange(q0.shape[0])[:, None]
    q = q0.at[rows, chains.slot].set(qc, mode="drop")
    return IKResult(q=q, err=err, converged=converged)


_solve_ik = KernelJit(_solve_ik_impl, static_argnames=("max_iters", "early_exit", "restarts"))


def solve_ik(
    arrays: RobotArrays,
    q0,
    ee,
    target,
    root,
    tol=1e-3,
    damping=IK_DAMPING,
    max_step=IK_MAX_STEP,
    pace=0.0,
    active_set=True,
    *,
    max_iters: int = 64,
    early_exit: bool = True,
    restarts: int = 0,
) -> IKResult:
    """Solve a batch of limb IK problems (jitted; arrays in, arrays out).

    ``q0 (B, n_q)`` start configurations, ``ee (B,)`` int end-effector indices
    (EE_NAMES order), ``target (B, 3)`` world contact-point targets, ``root
    (B, 7)`` world root poses. ``tol`` (m), ``damping`` (λ, m) and ``max_step``
    (rad per iteration) are traced; ``max_iters`` is static. ``early_exit``
    (static) stops when every lane has converged; it uses a while loop, which
    supports forward-mode but not reverse-mode differentiation: pass
    ``early_exit=False`` to take ``jax.grad`` through the solver.

    ``restarts`` (static): lanes that have not converged after ``max_iters``
    start again, up to this many times, from fixed spread-out limb
    configurations (the r-th restart puts every limb joint at a fixed fraction
    of its range), each with the same iteration budget; the lowest error wins.
    Restarts leave the start configuration behind, so a caller that wants the
    solution near ``q0`` (the planner) keeps ``restarts=0``. They need
    ``early_exit=True``.

    ``pace`` (traced, default 0 = off): give up on lanes held at a joint limit that
    cannot converge at their current progress; see :func:`solve_limb_chains`.

    ``active_set`` (traced, default True): a limb joint at a limit whose share
    of the gradient ``Jᵀ e`` points out of its range is left out of that step
    (its Jacobian column is zeroed), so the other joints take up the motion the
    clamp would discard. False gives the plain clamped step.
    """
    if restarts < 0:
        raise ValueError(f"restarts must be >= 0, got {restarts}")
    if restarts and not early_exit:
        raise ValueError("restarts need early_exit=True (restarts run in while loops)")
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
        jnp.asarray(pace, dt),
        jnp.asarray(active_set, bool),
        max_iters=max_iters,
        early_exit=early_exit,
        restarts=int(restarts),
    )
