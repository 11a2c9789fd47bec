"""Forward kinematics of the whole tree and the end-effector contact points.

Explicit leading batch axis ``B`` everywhere. The world frame is
``world_T_link = root ∘ root_T_link`` with ``root`` the 7-vector world pose of
the profile's root link.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._transforms import compose, joint_motion, mm, mv, pose_to_rt


def joint_values(arrays: RobotArrays, q: jnp.ndarray, idx, mul, off) -> jnp.ndarray:
    """Coordinate of joints ``idx`` ((n,) shared or (B, n) per lane) read from ``q (B, n_q)``; n_q reads 0."""
    qpad = jnp.concatenate([q, jnp.zeros_like(q[:, :1])], axis=1)
    picked = (
        jnp.take(qpad, idx, axis=1) if idx.ndim == 1 else jnp.take_along_axis(qpad, idx, axis=1)
    )
    return mul * picked + off


def local_transforms(arrays: RobotArrays, q: jnp.ndarray):
    """(R (B, n_links, 3, 3), t (B, n_links, 3)): parent -> link transform of every link."""
    val = joint_values(arrays, q, arrays.qidx, arrays.qmul, arrays.qoff)
    rm, tm = joint_motion(arrays.jtype, arrays.axis, val)
    ro, to = arrays.origin[:, :3, :3], arrays.origin[:, :3, 3]
    return compose(ro, to, rm, tm)


def _fk_rt(arrays: RobotArrays, q: jnp.ndarray, root: jnp.ndarray):
    """(R, t) world transforms of all links. Shapes: (B, n_links, 3, 3), (B, n_links, 3)."""
    lr, lt = local_transforms(arrays, q)
    r, t = lr, lt  # base row is overwritten with identity below; others by level
    b = q.shape[0]
    r = r.at[:, 0].set(jnp.broadcast_to(jnp.eye(3, dtype=lr.dtype), (b, 3, 3)))
    t = t.at[:, 0].set(0.0)
    parent = np.asarray(arrays.parent)
    for level in arrays.levels:  # one gather + compose per depth, not per link
        idx = np.asarray(level)
        pr, pt = r[:, parent[idx]], t[:, parent[idx]]
        cr, ct = compose(pr, pt, lr[:, idx], lt[:, idx])
        r, t = r.at[:, idx].set(cr), t.at[:, idx].set(ct)
    rr, rt = pose_to_rt(root)
    cb = arrays.root_from_base
    wr, wt = compose(rr, rt, cb[:3, :3], cb[:3, 3])  # world <- base
    return compose(wr[:, None], wt[:, None], r, t)


@jax.jit
def _fk_links(arrays: RobotArrays, q: jnp.ndarray, root: jnp.ndarray) -> jnp.ndarray:
    r, t = _fk_rt(arrays, q, root)
    top = jnp.concatenate([r, t[..., None]], axis=-1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], r.dtype), top.shape[:-2] + (1, 4))
    return jnp.concatenate([top, bottom], axis=-2)


def fk_links(arrays: RobotArrays, q, root) -> jnp.ndarray:
    """World transforms of all links for ``q (B, n_q)`` and root poses ``root (B, 7)``. Shape: (B, n_links, 4, 4)."""
    return _fk_links(
        arrays, jnp.asarray(q, arrays.origin.dtype), jnp.asarray(root, arrays.origin.dtype)
    )


def _contact_points(arrays: RobotArrays, q: jnp.ndarray, root: jnp.ndarray) -> jnp.ndarray:
    r, t = _fk_rt(arrays, q, root)
    er, et = r[:, arrays.ee_link], t[:, arrays.ee_link]
    return et + mv(er, arrays.ee_offset)


_contact_points_jit = jax.jit(_contact_points)


def contact_points(arrays: RobotArrays, q, root) -> jnp.ndarray:
    """World contact points of the end effectors (EE_NAMES order). Shape: (B, 4, 3)."""
    return _contact_points_jit(
        arrays, jnp.asarray(q, arrays.origin.dtype), jnp.asarray(root, arrays.origin.dtype)
    )


__all__ = ["fk_links", "contact_points", "local_transforms", "joint_values", "mm"]
