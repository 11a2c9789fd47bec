"""Forward kinematics of the whole tree and the end-effector contact points.

Public functions take a leading batch axis ``B``; the world frame is
``world_T_link = root ∘ root_T_link`` with ``root`` the 7-vector world pose of
the profile's root link.

Layout. The kernels work on a blocked batch: ``B = bo * bi`` with ``bi`` a
short SIMD-width block (8) kept minor-most, so that every product is
element-wise work over the batch. Each link's world transform is a 3x4
matrix, and the block index leads: ``(bo, n, 3, 4, bi)``. Then a block's
links are one contiguous run (26 KB for ARMAR-4's 69 links), the transpose to the public
``(B, n_links, 4, 4)`` layout moves data within a block only, and XLA splits
every fusion evenly over the cores along ``bo`` (with the links first, the
transpose read across the whole array and the small levels split unevenly,
and the kernel ran slower: docs/measurements.md, "Figures moved from the code").

Fusion. The per-link inputs (joint terms, joint values, their sines and
cosines from :func:`sincos`) are gathered once, in level order; links are then
composed a depth level at a time, each level from the previous one and from
static slices of those inputs, so that every level is one fusion and the
kernel has about two dozen (ARMAR-4: 14 levels, 24 fusions; gathering per level
made 89). The output stage (concatenating the levels, the transpose to the
public layout) is bound by memory bandwidth and takes a large share of the
kernel's time. The kernels are compiled with XLA CPU's classic loop emitters
(``xla_cpu_use_fusion_emitters=False``): for these small broadcast patterns
the newer fusion emitters produce slower code (figures: docs/measurements.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from afford_jax import _quat
from afford_jax._jit import KernelJit
from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._transforms import sincos

_BLOCK = 8  # batch block kept minor-most (one AVX2 vector of float32)


def padded_q(q_batch_last: jax.Array) -> jax.Array:
    """``q`` batch-last ``(n_q, B)`` with a zero row appended, so index n_q reads 0."""
    return jnp.concatenate([q_batch_last, jnp.zeros_like(q_batch_last[:1])], axis=0)


def _skew(a: jax.Array) -> jax.Array:
    """Cross-product matrices of ``(n, 3)`` vectors. Shape: (n, 3, 3)."""
    z = jnp.zeros_like(a[:, 0])
    x, y, w = a[:, 0], a[:, 1], a[:, 2]
    return jnp.stack(
        [jnp.stack([z, -w, y], -1), jnp.stack([w, z, -x], -1), jnp.stack([-y, x, z], -1)], -2
    )


def _joint_terms(arrays: RobotArrays, dt):
    """Per link, the 3x4 parent <- link transform as ``A + sin·Bs + (1-cos)·C + shift·D``.

    Rodrigues: ``Rot(a, θ) = I + sin θ K + (1 - cos θ) K²`` with ``K = [a]×``, so
    ``origin ∘ (Rot, 0) = [O | o] + sin θ [O K | 0] + (1 - cos θ) [O K² | 0]``; a
    prismatic shift ``s`` along ``a`` adds ``s [0 | O a]``. Shape: (4, n_links, 3, 4).
    """
    n = arrays.n_links
    o = jnp.asarray(arrays.origin, dt)
    axis = jnp.asarray(arrays.axis, dt)
    rot = o[:, :3, :3]
    k = _skew(axis)
    ok = rot @ k
    okk = ok @ k
    oa = jnp.einsum("nij,nj->ni", rot, axis)
    z1 = jnp.zeros((n, 3, 1), dt)
    return jnp.stack(
        [
            o[:, :3, :4],
            jnp.concatenate([ok, z1], 2),
            jnp.concatenate([okk, z1], 2),
            jnp.concatenate([jnp.zeros((n, 3, 3), dt), oa[:, :, None]], 2),
        ]
    )


def batch_blocks(b: int) -> tuple[int, int, int]:
    """(bi, bo, padded batch) of the blocked layout for batch ``b``."""
    bi = _BLOCK if b >= _BLOCK else b
    bp = -(-b // bi) * bi
    return bi, bp // bi, bp


def levels_fk(arrays: RobotArrays, q: jax.Array, root: jax.Array, keep=None):
    """World 3x4 transforms, one ``(bo, n, 3, 4, bi)`` array per depth level (base first).

    ``q (bp, n_q)`` and ``root (bp, 7)`` with ``bp`` a multiple of the block;
    ``keep`` (a set of links closed under parents) limits the work to those
    links. Returns ``(outs, where)`` with ``where[link] = (level, slot)``.
    """
    parent = arrays.parent
    if parent[0] != -1 or any(p < 0 for p in parent[1:]):
        raise ValueError("FK expects link 0 to be the only root of the tree")
    dt = q.dtype
    bp = q.shape[0]
    bi, bo, _ = batch_blocks(bp)
    terms = _joint_terms(arrays, dt)  # (4, n_links, 3, 4)
    qb = padded_q(q.T).reshape(-1, bo, bi)  # (n_q + 1, bo, bi)
    world_root = root.T.reshape(7, bo, bi)  # world poses of the root link
    world_r_root = _quat.to_matrix_bl(world_root[3:7])  # (3, 3, bo, bi)
    world_t_root = world_root[:3]
    root_from_base = jnp.asarray(arrays.root_from_base, dt)
    # world <- base = [world_r_root | world_t_root] ∘ root_from_base, as a 3x4 (3, 4, bo, bi);
    # unrolled sums (XLA CPU, jaxlib 0.10.2, miscompiles broadcast-multiply-reduce at large batches).
    world_from_base = sum(
        world_r_root[:, m, None] * root_from_base[m][None, :, None, None] for m in range(3)
    )
    world_from_base = world_from_base + jnp.concatenate(
        [jnp.zeros((3, 3, bo, bi), dt), world_t_root[:, None]], 1
    )
    outs = [jnp.transpose(world_from_base, (2, 0, 1, 3))[:, None]]  # (bo, 1, 3, 4, bi)
    where = {0: (0, 0)}
    e3 = jnp.array([0.0, 0.0, 0.0, 1.0], dt)[None, None, None, :, None]
    levels = []
    for level in arrays.levels:
        links = [li for li in level if keep is None or li in keep]
        if not links:  # keep is closed under parents: no deeper level keeps a link
            break
        levels.append(links)
    # Every per-link input gathered once, in level order; a level reads a static slice.
    order = np.asarray([li for lv in levels for li in lv], np.int64)
    t_all = terms[:, order]  # (4, n, 3, 4)
    val = (
        arrays.qmul[order][:, None, None] * qb[arrays.qidx[order]]
        + arrays.qoff[order][:, None, None]
    )
    val = jnp.transpose(val, (1, 0, 2))  # (bo, n, bi)
    jt = arrays.jtype[order][None, :, None]
    sin, cos = sincos(jnp.where(jt == 1, val, 0.0))
    coeff = jnp.stack([sin, 1.0 - cos, jnp.where(jt == 2, val, 0.0)])  # (3, bo, n, bi)
    start = 0
    for links in levels:
        sl = slice(start, start + len(links))
        start += len(links)
        pslot = np.array([where[parent[li]][1] for li in links])
        prev = outs[-1]
        same = len(pslot) == prev.shape[1] and np.array_equal(pslot, np.arange(len(pslot)))
        p = prev if same else prev[:, pslot]  # (bo, n, 3, 4, bi)
        tl, cl = t_all[:, sl], coeff[:, :, sl]
        local = tl[0][None, :, :, :, None] + sum(
            cl[j][:, :, None, None, :] * tl[j + 1][None, :, :, :, None] for j in range(3)
        )  # (bo, n, 3, 4, bi)
        m = sum(p[:, :, :, k : k + 1] * local[:, :, k : k + 1] for k in range(3))
        outs.append(m + p[:, :, :, 3:4] * e3)
        d = len(outs) - 1
        where.update({li: (d, s) for s, li in enumerate(links)})
    return outs, where


def pad_batch(q: jax.Array, root: jax.Array):
    b = q.shape[0]
    _, _, bp = batch_blocks(b)
    if bp != b:
        q = jnp.pad(q, ((0, bp - b), (0, 0)))
        root = jnp.pad(root, ((0, bp - b), (0, 0)))
    return q, root


def _fk_links_impl(arrays: RobotArrays, q: jax.Array, root: jax.Array) -> jax.Array:
    b, n = q.shape[0], arrays.n_links
    if b == 0:
        return jnp.zeros((0, n, 4, 4), q.dtype)
    q, root = pad_batch(q, root)
    bi, bo, bp = batch_blocks(b)
    outs, where = levels_fk(arrays, q, root)
    order = [li for _, li in sorted((v, li) for li, v in where.items())]  # level order
    y = jnp.concatenate(outs, 1)[:, np.argsort(order)]  # (bo, n_links, 3, 4, bi), link order
    bottom = jnp.array([0.0, 0.0, 0.0, 1.0], q.dtype)[None, None, None, :, None]
    y = jnp.concatenate([y, jnp.broadcast_to(bottom, (bo, n, 1, 4, bi))], 2)
    out = jnp.transpose(y, (0, 4, 1, 2, 3)).reshape(bp, n, 4, 4)
    return out[:b]


_fk_links = KernelJit(_fk_links_impl)


def fk_links(arrays: RobotArrays, q, root) -> jax.Array:
    """World transforms of all links for ``q (B, n_q)`` and root poses ``root (B, 7)``. Shape: (B, n_links, 4, 4).

    Jitted; inside a caller's ``jax.jit`` it is traced into the caller's kernel.
    """
    dt = arrays.origin.dtype
    return _fk_links(arrays, jnp.asarray(q, dt), jnp.asarray(root, dt))


def _contact_points_impl(arrays: RobotArrays, q: jax.Array, root: jax.Array) -> jax.Array:
    b = q.shape[0]
    if b == 0:
        return jnp.zeros((0, len(arrays.paths), 3), q.dtype)
    q, root = pad_batch(q, root)
    _, _, bp = batch_blocks(b)
    # Only the end effectors' paths: the static paths name the same links as ee_link.
    ends = [path[-1][0] if path else 0 for path in arrays.paths]
    keep = {0} | {li for path in arrays.paths for li, *_ in path}
    outs, where = levels_fk(arrays, q, root, keep)
    off = jnp.asarray(arrays.ee_offset, q.dtype)
    pts = []
    for e, li in enumerate(ends):
        d, s = where[li]
        m = outs[d][:, s]  # (bo, 3, 4, bi)
        pts.append(m[:, :, 3] + sum(m[:, :, k] * off[e, k] for k in range(3)))  # (bo, 3, bi)
    p = jnp.stack(pts, 1)  # (bo, 4, 3, bi)
    return jnp.transpose(p, (0, 3, 1, 2)).reshape(bp, len(ends), 3)[:b]


_contact_points = KernelJit(_contact_points_impl)


def contact_points(arrays: RobotArrays, q, root) -> jax.Array:
    """World contact points of the end effectors (EE_NAMES order) for ``q (B, n_q)``, ``root (B, 7)``. Shape: (B, 4, 3).

    Jitted; inside a caller's ``jax.jit`` it is traced into the caller's kernel.
    """
    dt = arrays.origin.dtype
    return _contact_points(arrays, jnp.asarray(q, dt), jnp.asarray(root, dt))
