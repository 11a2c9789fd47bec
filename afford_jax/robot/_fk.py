"""Forward kinematics of the whole tree and the end-effector contact points.

Public functions take a leading batch axis ``B``; internally the kernels work
batch-last (see :mod:`afford_jax.robot._transforms`). The world frame is
``world_T_link = root ∘ root_T_link`` with ``root`` the 7-vector world pose of
the profile's root link.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._transforms import compose, joint_motion, mv, pose_to_rt


def padded_q(q_bl: jnp.ndarray) -> jnp.ndarray:
    """``q`` batch-last ``(n_q, B)`` with a zero row appended, so index n_q reads 0."""
    return jnp.concatenate([q_bl, jnp.zeros_like(q_bl[:1])], axis=0)


def _fk_rt(arrays: RobotArrays, q_bl: jnp.ndarray, root_bl: jnp.ndarray):
    """World (R (3, 3, n_links, B), t (3, n_links, B)) of all links, batch-last."""
    b = q_bl.shape[1]
    val = arrays.qmul[:, None] * padded_q(q_bl)[arrays.qidx] + arrays.qoff[:, None]  # (n_links, B)
    axis = jnp.broadcast_to(arrays.axis.T[:, :, None], (3, arrays.n_links, b))
    jt = jnp.broadcast_to(arrays.jtype[:, None], val.shape)
    mr, mt = joint_motion(jt, axis, val)
    orr = jnp.transpose(arrays.origin[:, :3, :3], (1, 2, 0))[..., None]  # (3, 3, n_links, 1)
    ot = arrays.origin[:, :3, 3].T[..., None]
    lr, lt = compose(orr, ot, mr, mt)
    dt = lr.dtype
    r = lr.at[:, :, 0].set(jnp.eye(3, dtype=dt)[..., None])
    t = lt.at[:, 0].set(0.0)
    parent = np.asarray(arrays.parent)
    for level in arrays.levels:  # one gather + compose per depth, not per link
        idx = np.asarray(level)
        cr, ct = compose(r[:, :, parent[idx]], t[:, parent[idx]], lr[:, :, idx], lt[:, idx])
        r, t = r.at[:, :, idx].set(cr), t.at[:, idx].set(ct)
    rr, rt = pose_to_rt(root_bl)
    cb = arrays.root_from_base
    wr, wt = compose(rr, rt, cb[:3, :3, None], cb[:3, 3, None])  # world <- base, (3, 3, B)
    return compose(wr[:, :, None], wt[:, None], r, t)


@jax.jit
def _fk_links(arrays: RobotArrays, q: jnp.ndarray, root: jnp.ndarray) -> jnp.ndarray:
    r, t = _fk_rt(arrays, q.T, root.T)
    top = jnp.concatenate([r, t[:, None]], axis=1)  # (3, 4, n_links, B)
    bottom = jnp.broadcast_to(
        jnp.array([0.0, 0.0, 0.0, 1.0], r.dtype)[None, :, None, None], (1, 4) + r.shape[2:]
    )
    return jnp.transpose(jnp.concatenate([top, bottom], axis=0), (3, 2, 0, 1))


def fk_links(arrays: RobotArrays, q, root) -> jnp.ndarray:
    """World transforms of all links for ``q (B, n_q)`` and root poses ``root (B, 7)``. Shape: (B, n_links, 4, 4)."""
    dt = arrays.origin.dtype
    return _fk_links(arrays, jnp.asarray(q, dt), jnp.asarray(root, dt))


@jax.jit
def _contact_points(arrays: RobotArrays, q: jnp.ndarray, root: jnp.ndarray) -> jnp.ndarray:
    r, t = _fk_rt(arrays, q.T, root.T)
    er, et = r[:, :, arrays.ee_link], t[:, arrays.ee_link]  # (3, 3, 4, B), (3, 4, B)
    p = et + mv(er, arrays.ee_offset.T[:, :, None])
    return jnp.transpose(p, (2, 1, 0))


def contact_points(arrays: RobotArrays, q, root) -> jnp.ndarray:
    """World contact points of the end effectors (EE_NAMES order) for ``q (B, n_q)``, ``root (B, 7)``. Shape: (B, 4, 3)."""
    dt = arrays.origin.dtype
    return _contact_points(arrays, jnp.asarray(q, dt), jnp.asarray(root, dt))
