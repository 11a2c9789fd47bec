"""Limb chains: the serial path of one end effector reduced to its limb joints.

With every joint outside the limb held at its value in ``q0``, the contact
point is ``G_0 M_0(q_0) G_1 M_1(q_1) ... M_{L-1}(q_{L-1}) G_L · 0`` where
``M_k`` is the motion of limb joint ``k`` and ``G_k`` the constant transforms
between them (root frame; ``G_L`` ends at the contact offset). The ``G`` are
computed once from ``q0``; IK iterates only on the chain. Lanes of different
end effectors share one batch: all per-effector tables are gathered per lane.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._fk import joint_values
from afford_jax.robot._transforms import compose, joint_motion, mm, mv


def chain_segments(arrays: RobotArrays, q0: jnp.ndarray, ee: jnp.ndarray):
    """Constant segments of each lane's chain, root-link frame. Shapes: (B, L+1, 3, 3), (B, L+1, 3)."""
    b, L = q0.shape[0], arrays.chain_q.shape[1]
    dt = arrays.origin.dtype
    links = arrays.path_link[ee]  # (B, P)
    slots = arrays.path_slot[ee]  # (B, P)
    valid = links >= 0
    li = jnp.where(valid, links, 0)  # padded slots read link 0, masked below
    val = joint_values(arrays, q0, arrays.qidx[li], arrays.qmul[li], arrays.qoff[li])
    org = arrays.origin[li]
    mr, mt = joint_motion(arrays.jtype[li], arrays.axis[li], val)
    lr, lt = compose(org[..., :3, :3], org[..., :3, 3], mr, mt)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=dt), (b, 3, 3))
    cb = arrays.root_from_base
    cum_r = jnp.broadcast_to(cb[:3, :3], (b, 3, 3))
    cum_t = jnp.broadcast_to(cb[:3, 3], (b, 3))
    g_r = jnp.broadcast_to(jnp.eye(3, dtype=dt), (b, L + 1, 3, 3))
    g_t = jnp.zeros((b, L + 1, 3), dt)
    slot_ids = jnp.arange(L + 1)
    for j in range(links.shape[1]):  # P is small (tree depth) and static
        s = slots[:, j]
        is_joint = s >= 0
        # A limb joint closes the current segment with its origin; its motion starts the next.
        cr, ct = compose(cum_r, cum_t, org[:, j, :3, :3], org[:, j, :3, 3])
        hit = (slot_ids[None] == s[:, None])[..., None]
        g_r = jnp.where(hit[..., None], cr[:, None], g_r)
        g_t = jnp.where(hit, ct[:, None], g_t)
        nr, nt = compose(cum_r, cum_t, lr[:, j], lt[:, j])
        keep = (~valid[:, j])[:, None]
        nr = jnp.where(keep[..., None], cum_r, nr)
        nt = jnp.where(keep, cum_t, nt)
        cum_r = jnp.where(is_joint[:, None, None], eye, nr)
        cum_t = jnp.where(is_joint[:, None], 0.0, nt)
    off = arrays.ee_offset[ee]
    tail_t = cum_t + mv(cum_r, off)
    hit = (slot_ids[None] == arrays.tail_slot[ee][:, None])[..., None]
    g_r = jnp.where(hit[..., None], cum_r[:, None], g_r)
    g_t = jnp.where(hit, tail_t[:, None], g_t)
    return g_r, g_t


def chain_forward(g_r, g_t, axis, jtype, qc):
    """Contact point ``p (B, 3)`` and position Jacobian ``J (B, 3, L)`` of chains at ``qc (B, L)``."""
    r, t = g_r[:, 0], g_t[:, 0]
    origins, axes = [], []
    for k in range(qc.shape[1]):
        origins.append(t)
        axes.append(mv(r, axis[:, k]))
        mr, mt = joint_motion(jtype[:, k], axis[:, k], qc[:, k])
        r, t = compose(r, t, mr, mt)
        r, t = compose(r, t, g_r[:, k + 1], g_t[:, k + 1])
    p = t
    o = jnp.stack(origins, axis=-1)  # (B, 3, L)
    z = jnp.stack(axes, axis=-1)
    lever = p[:, :, None] - o
    rev = jnp.cross(z, lever, axis=1)
    jt = jtype[:, None, :]
    jac = jnp.where(jt == 1, rev, jnp.where(jt == 2, z, 0.0))
    return p, jac


def chain_state(arrays: RobotArrays, q0, ee):
    """Per-lane chain tables: coordinates ``qc``, axis, type, lower, upper (padded slots 0)."""
    idx = arrays.chain_q[ee]  # (B, L)
    qpad = jnp.concatenate([q0, jnp.zeros_like(q0[:, :1])], axis=1)
    qc = jnp.take_along_axis(qpad, idx, axis=1)
    return (
        qc,
        arrays.chain_axis[ee],
        arrays.chain_type[ee],
        arrays.chain_lower[ee],
        arrays.chain_upper[ee],
    )


def _limb_jacobian(arrays: RobotArrays, q, root, ee):
    from afford_jax.robot._transforms import pose_to_rt

    g_r, g_t = chain_segments(arrays, q, ee)
    qc, axis, jtype, _, _ = chain_state(arrays, q, ee)
    p, jac = chain_forward(g_r, g_t, axis, jtype, qc)
    rr, rt = pose_to_rt(root)
    return rt + mv(rr, p), mm(rr, jac)


_limb_jacobian_jit = jax.jit(_limb_jacobian)


def limb_jacobian(arrays: RobotArrays, q, root, ee):
    """World contact point ``(B, 3)`` and analytic position Jacobian ``(B, 3, L)`` of limb ``ee (B,)``.

    Column k is the derivative with respect to ``q[robot.limb_joints[ee][k]]``;
    columns past the limb's length are zero.
    """
    dt = arrays.origin.dtype
    return _limb_jacobian_jit(
        arrays, jnp.asarray(q, dt), jnp.asarray(root, dt), jnp.asarray(ee, jnp.int32)
    )
