"""Limb chains: the serial path of one end effector reduced to its limb joints.

With every joint outside the limb held at its value in ``q0``, the contact
point is ``G_0 M_0(q_0) G_1 M_1(q_1) ... M_{L-1}(q_{L-1}) G_L · 0`` where
``M_k`` is the motion of limb joint ``k`` and ``G_k`` the constant transforms
between them (root-link frame; ``G_L`` ends at the contact offset). The ``G``
are computed once from ``q0``; IK then iterates on the chain only. Lanes of
different end effectors share one batch: per-effector tables are gathered per
lane. Internals are batch-last (see :mod:`afford_jax.robot._transforms`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc

from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._fk import padded_q
from afford_jax.robot._transforms import compose, cross, joint_motion, matvec, pose_to_rt


def _segments_of(arrays: RobotArrays, q0_batch_last: jax.Array, e: int):
    """Segments of end effector ``e`` (static) for every lane: (3, 3, L+1, B), (3, L+1, B)."""
    b, L = q0_batch_last.shape[1], arrays.chain_q.shape[1]
    dt = arrays.origin.dtype
    n_q = q0_batch_last.shape[0]
    root_from_base = arrays.root_from_base
    cum_r = jnp.broadcast_to(root_from_base[:3, :3, None], (3, 3, b))
    cum_t = jnp.broadcast_to(root_from_base[:3, 3, None], (3, b))
    gs_r, gs_t = [], []
    for li, slot, jt, qi in arrays.paths[e]:  # static structure, unrolled
        org = arrays.origin[li]
        o_r, o_t = org[:3, :3, None], org[:3, 3, None]
        cum_r, cum_t = compose(cum_r, cum_t, o_r, o_t)
        if slot >= 0:
            # A limb joint closes the current segment at its origin; its motion starts the next one.
            gs_r.append(cum_r)
            gs_t.append(cum_t)
            cum_r = jnp.broadcast_to(jnp.eye(3, dtype=dt)[..., None], (3, 3, b))
            cum_t = jnp.zeros((3, b), dt)
        elif jt != 0 and qi < n_q:  # a joint outside the limb, held at q0
            val = arrays.qmul[li] * q0_batch_last[qi] + arrays.qoff[li]
            ax = jnp.broadcast_to(arrays.axis[li][:, None], (3, b))
            mr, mt = joint_motion(jnp.full((b,), jt), ax, val)
            cum_r, cum_t = compose(cum_r, cum_t, mr, mt)
    gs_t.append(cum_t + matvec(cum_r, jnp.broadcast_to(arrays.ee_offset[e][:, None], (3, b))))
    gs_r.append(cum_r)
    while len(gs_r) < L + 1:  # pad shorter limbs with identity segments after the tail
        gs_r.append(jnp.broadcast_to(jnp.eye(3, dtype=dt)[..., None], (3, 3, b)))
        gs_t.append(jnp.zeros((3, b), dt))
    return jnp.stack(gs_r, axis=2), jnp.stack(gs_t, axis=1)


def chain_segments(arrays: RobotArrays, q0_batch_last: jax.Array, ee: jax.Array):
    """Constant segments of each lane's chain, root-link frame: (3, 3, L+1, B), (3, L+1, B).

    Each of the four limbs is built with static structure for every lane and the
    lane's own is selected; a limb that no lane of the batch names is skipped (a
    branch), so a batch of one limb pays for one. Lanes whose ``ee`` names no limb
    get zero segments.
    """
    n_l = arrays.chain_q.shape[1]
    b = q0_batch_last.shape[1]
    dt = arrays.origin.dtype
    acc = (jnp.zeros((3, 3, n_l + 1, b), dt), jnp.zeros((3, n_l + 1, b), dt))
    for e in range(arrays.ee_link.shape[0]):

        def put(acc, e=e):
            r_e, t_e = _segments_of(arrays, q0_batch_last, e)
            return jnp.where(ee == e, r_e, acc[0]), jnp.where(ee == e, t_e, acc[1])

        acc = jax.lax.cond(jnp.any(ee == e), put, lambda acc: acc, acc)
    return acc


@jdc.pytree_dataclass
class ChainJoints:
    """The limb joints of each lane's chain, batch-last (padding joints: type 0, limits 0)."""

    slot: jax.Array
    """Index of each limb joint in the configuration vector (n_q in padding). Shape: (L, B)."""
    q: jax.Array
    """Values of the limb joints in ``q0``. Shape: (L, B)."""
    axis: jax.Array
    """Joint axes in the joints' frames. Shape: (3, L, B)."""
    jtype: jax.Array
    """Joint types (1 revolute, 2 prismatic, 0 padding). Shape: (L, B)."""
    lower: jax.Array
    """Lower joint limits. Shape: (L, B)."""
    upper: jax.Array
    """Upper joint limits. Shape: (L, B)."""


def chain_joints(arrays: RobotArrays, q0_batch_last: jax.Array, ee: jax.Array) -> ChainJoints:
    """The :class:`ChainJoints` of end effectors ``ee (B,)`` at configurations ``q0 (n_q, B)``."""
    slot = jnp.asarray(arrays.chain_q)[ee].T
    return ChainJoints(
        slot=slot,
        q=jnp.take_along_axis(padded_q(q0_batch_last), slot, axis=0),
        axis=jnp.transpose(arrays.chain_axis[ee], (2, 1, 0)),
        jtype=arrays.chain_type[ee].T,
        lower=arrays.chain_lower[ee].T,
        upper=arrays.chain_upper[ee].T,
    )


def chain_forward(g_r, g_t, axis, jtype, qc):
    """Contact point ``p (3, B)`` and position Jacobian ``J (3, L, B)`` of chains at ``qc (L, B)``."""
    r, t = g_r[:, :, 0], g_t[:, 0]
    origins, axes = [], []
    for k in range(qc.shape[0]):
        origins.append(t)
        axes.append(matvec(r, axis[:, k]))  # the axis is unchanged by its own rotation
        mr, mt = joint_motion(jtype[k], axis[:, k], qc[k])
        r, t = compose(r, t, mr, mt)
        r, t = compose(r, t, g_r[:, :, k + 1], g_t[:, k + 1])
    p = t
    o = jnp.stack(origins, axis=1)  # (3, L, B)
    z = jnp.stack(axes, axis=1)
    rev = cross(z, p[:, None] - o)
    jac = jnp.where(jtype == 1, rev, jnp.where(jtype == 2, z, 0.0))
    return p, jac


@jax.jit
def _limb_jacobian(arrays: RobotArrays, q, root, ee):
    q_batch_last = q.T  # (n_q, B)
    g_r, g_t = chain_segments(arrays, q_batch_last, ee)
    joints = chain_joints(arrays, q_batch_last, ee)
    p_root, jac_root = chain_forward(g_r, g_t, joints.axis, joints.jtype, joints.q)
    world_r_root, world_t_root = pose_to_rt(root.T)
    p_world = world_t_root + matvec(world_r_root, p_root)
    jac_world = sum(
        world_r_root[:, j, None] * jac_root[None, j] for j in range(3)
    )  # world-frame columns, (3, L, B); unrolled, see _transforms.matmul
    return p_world.T, jnp.transpose(jac_world, (2, 0, 1))


def limb_jacobian(arrays: RobotArrays, q, root, ee):
    """World contact point ``(B, 3)`` and analytic position Jacobian ``(B, 3, L)`` of limbs ``ee (B,)``.

    Column k is the derivative with respect to ``q[robot.limb_joints[ee][k]]``;
    columns past the limb's length are zero.
    """
    dt = arrays.origin.dtype
    return _limb_jacobian(
        arrays, jnp.asarray(q, dt), jnp.asarray(root, dt), jnp.asarray(ee, jnp.int32)
    )
