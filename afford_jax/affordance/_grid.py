"""Uniform-grid spatial index of the support point cloud, and radius queries usable inside kernels.

:func:`build_index` (host, once per scene) bins the points into cubic cells of
``cell_size`` over their bounding box and stores a dense table of
``(n_cells + 1, cell_capacity)`` slots (point coordinates, indices, -1 pad; the
extra last cell is always empty and stands for "outside the grid"). The
capacity is the largest cell's occupancy bucketed to a power of two, so nothing
is dropped unless the caller caps it (``cell_capacity=``); dropped points (the
highest indices of an over-full cell) are counted in ``index.dropped``.

:func:`radius_query` is a pure jittable function (callable inside another
``jax.jit``): each query gathers the 3 x 3 x 3 cells around it (``reach = 1``),
computes squared distances, masks by ``radius`` and keeps the ``M`` nearest
with ``lax.top_k``; batches above 256 queries run in chunks of 256. ``count`` is the true number of points within ``radius``;
past the capacity ``M`` the ``M`` nearest are returned, sorted by (distance,
point index): the 2M nearest by ``top_k`` are re-sorted by (distance, index),
so ties are exact unless more than M + 1 points share the M-th distance.
``radius`` is traced; a radius above ``reach * cell_size`` cannot be answered
by the static neighbourhood: the host wrapper raises, and a traced one is
clamped to ``reach * cell_size`` (documented, never silent on the host).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np
from jax import Array

from afford_jax.affordance._geometry import next_pow2

# Coordinates of padded slots: far from any query, finite so squared distances stay finite.
_PAD = 1e9
_MAX_SLOTS = 1 << 26
_MAX_CELLS = 1 << 24
# Queries per chunk of a large batch (measured on 2 CPU cores: 2-3x faster than one big gather).
_CHUNK = 256


@jdc.pytree_dataclass
class GridIndex:
    """Uniform grid over a point cloud with a fixed number of slots per cell."""

    points: Array
    """The indexed points, input order. Shape: (N, 3)."""
    expectation: Array
    """E(Theta_Support) of each point. Shape: (N,)."""
    cell_points: Array
    """Coordinates per cell slot (1e9 in padded slots). Shape: (n_cells + 1, cap, 3)."""
    cell_index: Array
    """Point index per cell slot, -1 pad. Shape: (n_cells + 1, cap)."""
    origin: Array
    """Lower corner of cell (0, 0, 0). Shape: (3,)."""
    cell_size: Array
    """Edge length of a cell, m. Shape: ()."""
    dims: Array
    """Cells along x, y, z. Shape: (3,)."""
    dropped: Array
    """Points left out because their cell was full. Shape: ()."""
    index_s: Array
    """Host seconds spent building the index (Table I's octree column). Shape: ()."""
    reach: jdc.Static[int] = 1
    """Neighbourhood half-width in cells (1: 3 x 3 x 3)."""

    @property
    def stats(self) -> dict:
        """Host summary: index_s, cell capacity, cells, dropped points."""
        return {
            "index_s": float(self.index_s),
            "cell_capacity": int(self.cell_index.shape[1]),
            "n_cells": int(self.cell_index.shape[0] - 1),
            "dropped": int(self.dropped),
            "n_points": int(self.points.shape[0]),
        }


@jdc.pytree_dataclass
class RadiusResult:
    """Up to M neighbours per query, nearest first."""

    idx: Array
    """Point indices, -1 pad. Shape: (Q, M)."""
    dist: Array
    """Distances, +inf in padded slots. Shape: (Q, M)."""
    expectation: Array
    """E of each neighbour, 0 in padded slots. Shape: (Q, M)."""
    mask: Array
    """True for real neighbours. Shape: (Q, M)."""
    count: Array
    """Number of points within the radius (may exceed M). Shape: (Q,)."""


def build_index(
    points: np.ndarray,
    expectation: np.ndarray | None = None,
    cell_size: float = 0.25,
    *,
    cell_capacity: int | None = None,
) -> GridIndex:
    """Bin ``points (N, 3)`` into a :class:`GridIndex` with cells of ``cell_size`` (>= the query radius)."""
    t0 = time.perf_counter()
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points contain non-finite coordinates")
    n = pts.shape[0]
    if expectation is None:
        e = np.ones(n, np.float32)
    else:
        e = np.asarray(expectation, dtype=np.float32).reshape(-1)
        if e.shape[0] != n:
            raise ValueError(f"expectation has {e.shape[0]} values for {n} points")
        if not np.all(np.isfinite(e)):
            raise ValueError("expectation contains non-finite values")
    try:
        cs = float(cell_size)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"cell_size must be a number, got {cell_size!r}") from exc
    if not np.isfinite(cs) or cs <= 0:
        raise ValueError(f"cell_size must be a positive length, got {cell_size}")
    if cell_capacity is not None and int(cell_capacity) < 1:
        raise ValueError(f"cell_capacity must be >= 1, got {cell_capacity}")

    origin = pts.min(axis=0) if n else np.zeros(3, np.float32)
    top = pts.max(axis=0) if n else np.zeros(3, np.float32)
    dims = np.floor((top - origin) / cs).astype(np.int64) + 1
    n_cells = int(np.prod(dims))
    if n_cells > _MAX_CELLS:
        raise ValueError(
            f"cell_size {cs} gives {n_cells} cells over the points' box (max {_MAX_CELLS}); use larger cells"
        )
    cell3 = np.clip(np.floor((pts - origin) / cs).astype(np.int64), 0, dims - 1)
    lin = (cell3[:, 2] * dims[1] + cell3[:, 1]) * dims[0] + cell3[:, 0]
    order = np.argsort(lin, kind="stable")  # stable: within a cell, by point index
    lin_sorted = lin[order]
    occupancy = np.bincount(lin, minlength=n_cells)
    cap = (
        next_pow2(int(occupancy.max()) if n else 1, 4)
        if cell_capacity is None
        else int(cell_capacity)
    )
    if (n_cells + 1) * cap > _MAX_SLOTS:
        raise ValueError(
            f"index table of {n_cells + 1} cells x {cap} slots is too large; "
            "raise cell_size or cap cell_capacity"
        )
    starts = np.concatenate([[0], np.cumsum(occupancy)])[:-1]
    rank = np.arange(n) - starts[lin_sorted]
    keep = rank < cap
    cell_index = np.full((n_cells + 1, cap), -1, np.int32)
    cell_index[lin_sorted[keep], rank[keep]] = order[keep]
    cell_points = np.full((n_cells + 1, cap, 3), _PAD, np.float32)
    cell_points[lin_sorted[keep], rank[keep]] = pts[order[keep]]
    dropped = int(n - keep.sum())
    index_s = time.perf_counter() - t0
    return GridIndex(
        points=jnp.asarray(pts),
        expectation=jnp.asarray(e),
        cell_points=jnp.asarray(cell_points),
        cell_index=jnp.asarray(cell_index),
        origin=jnp.asarray(origin, jnp.float32),
        cell_size=jnp.asarray(cs, jnp.float32),
        dims=jnp.asarray(dims.astype(np.int32)),
        dropped=jnp.asarray(dropped, jnp.int32),
        index_s=jnp.asarray(index_s, jnp.float32),
        reach=1,
    )


def _offsets(reach: int) -> np.ndarray:
    r = np.arange(-reach, reach + 1)
    return np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.int32)


def radius_query(
    index: GridIndex, queries: Array, radius: Array | float, max_candidates: int = 16
) -> RadiusResult:
    """The ``max_candidates`` nearest indexed points within ``radius`` of each query ``(Q, 3)``.

    Pure and traceable (use it inside your own ``jax.jit``; ``max_candidates``
    must be a Python int). A concrete ``radius`` is checked here: it must be
    finite, >= 0 and <= ``reach * cell_size``. Non-finite queries get no
    neighbours (count 0).
    """
    m = int(max_candidates)
    if m < 1:
        raise ValueError(f"max_candidates must be >= 1, got {max_candidates}")
    if isinstance(radius, (int, float, np.floating, np.integer)):
        r = float(radius)
        if not np.isfinite(r) or r < 0:
            raise ValueError(f"radius must be a finite length >= 0, got {radius}")
        # Inside a jit the index may be traced: then the radius is clamped in the kernel instead.
        concrete = not isinstance(index.cell_size, jax.core.Tracer)
        limit = index.reach * float(index.cell_size) if concrete else np.inf
        if r > limit * (1 + 1e-6):
            raise ValueError(
                f"radius {r} exceeds the index's reach of {limit} (reach x cell_size); "
                "rebuild the index with cell_size >= radius"
            )
    if isinstance(queries, np.ndarray) and (queries.ndim != 2 or queries.shape[-1] != 3):
        raise ValueError(f"queries must have shape (Q, 3), got {queries.shape}")
    q = jnp.asarray(queries, jnp.float32)
    r = jnp.asarray(radius, jnp.float32)
    n_q = q.shape[0]
    if n_q <= _CHUNK:
        return _with_expectation(index, _radius_query(index, q, r, m))
    # Large batches run in chunks (lax.map): the gathered candidates of a chunk stay in cache.
    n_chunks = -(-n_q // _CHUNK)
    pad = n_chunks * _CHUNK - n_q
    qp = jnp.concatenate([q, jnp.full((pad, 3), jnp.nan, q.dtype)]) if pad else q
    res = jax.lax.map(lambda x: _radius_query(index, x, r, m), qp.reshape(n_chunks, _CHUNK, 3))
    res = jax.tree_util.tree_map(lambda a: a.reshape(n_chunks * _CHUNK, *a.shape[2:])[:n_q], res)
    return _with_expectation(index, res)


def _radius_query(index: GridIndex, q: Array, radius: Array, m: int) -> RadiusResult:
    n_cells = index.cell_index.shape[0] - 1
    finite = jnp.all(jnp.isfinite(q), axis=-1)
    qs = jnp.where(finite[:, None], q, index.origin)
    # Clip before the cast so far-away queries cannot overflow int32; they map to the empty cell.
    rel = jnp.clip(jnp.floor((qs - index.origin) / index.cell_size), -4.0, 1e8)
    c = rel.astype(jnp.int32)
    nc = c[:, None, :] + jnp.asarray(_offsets(index.reach))[None]
    inb = jnp.all((nc >= 0) & (nc < index.dims), axis=-1)
    lin = (nc[..., 2] * index.dims[1] + nc[..., 1]) * index.dims[0] + nc[..., 0]
    lin = jnp.where(inb, lin, n_cells)
    n_q = q.shape[0]
    pts = index.cell_points[lin].reshape(n_q, -1, 3)
    pid = index.cell_index[lin].reshape(n_q, -1)
    d2 = jnp.sum((pts - qs[:, None, :]) ** 2, axis=-1)
    # Materialize the gathered candidates once: otherwise XLA re-fuses the gather into every consumer.
    d2, pid = jax.lax.optimization_barrier((d2, pid))
    r = jnp.minimum(jnp.maximum(radius, 0.0), index.reach * index.cell_size)
    within = (d2 <= r * r) & (pid >= 0) & finite[:, None]
    count = jnp.sum(within, axis=-1).astype(jnp.int32)
    if m > pid.shape[1]:
        # More slots asked than candidates exist: pad the candidate list.
        extra = m - pid.shape[1]
        d2 = jnp.pad(d2, ((0, 0), (0, extra)), constant_values=jnp.inf)
        pid = jnp.pad(pid, ((0, 0), (0, extra)), constant_values=-1)
        within = jnp.pad(within, ((0, 0), (0, extra)))
    key = jnp.where(within, -d2, -jnp.inf)
    # Take 2M by distance (top_k orders ties by slot), then order those by (distance, point
    # index) and keep M: exact unless more than M + 1 points tie at the M-th distance.
    k = min(2 * m, key.shape[1])
    vals, slot = jax.lax.top_k(key, k)
    ok = vals > -jnp.inf
    cand_d2 = jnp.where(ok, -vals, jnp.inf)
    cand_id = jnp.where(ok, jnp.take_along_axis(pid, slot, axis=-1), jnp.iinfo(jnp.int32).max)
    cand_d2, cand_id = jax.lax.sort((cand_d2, cand_id), num_keys=2)
    sel_d2 = cand_d2[:, :m]
    sel_id = jnp.where(sel_d2 < jnp.inf, cand_id[:, :m], -1)
    mask = sel_d2 < jnp.inf
    sel_id = jnp.where(mask, sel_id, -1)
    pos = mask & (sel_d2 > 0)
    dist = jnp.where(pos, jnp.sqrt(jnp.where(pos, sel_d2, 1.0)), jnp.where(mask, 0.0, jnp.inf))
    return RadiusResult(
        idx=sel_id, dist=dist, expectation=jnp.zeros_like(dist), mask=mask, count=count
    )


def _with_expectation(index: GridIndex, res: RadiusResult) -> RadiusResult:
    """Fill in E of the neighbours (once per batch, outside the chunk loop: the pad copies N values)."""
    # One zero slot past the end: padded lanes (and an empty index) gather it.
    e_all = jnp.pad(index.expectation, (0, 1))
    e = e_all[jnp.where(res.mask, res.idx, index.expectation.shape[0])]
    return RadiusResult(idx=res.idx, dist=res.dist, expectation=e, mask=res.mask, count=res.count)


radius_query_jit = jax.jit(radius_query, static_argnames=("max_candidates",))


def radius_query_ckdtree(
    points: np.ndarray,
    expectation: np.ndarray | None,
    queries: np.ndarray,
    radius: float,
    max_candidates: int = 16,
) -> RadiusResult:
    """The same query answered by scipy's ``cKDTree.query_ball_point`` (host, numpy): the comparison path."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, np.float64).reshape(-1, 3)
    q = np.asarray(queries, np.float64).reshape(-1, 3)
    e = np.ones(len(pts)) if expectation is None else np.asarray(expectation, np.float64)
    m = int(max_candidates)
    idx = np.full((len(q), m), -1, np.int32)
    dist = np.full((len(q), m), np.inf, np.float32)
    ee = np.zeros((len(q), m), np.float32)
    count = np.zeros(len(q), np.int32)
    if len(pts):
        tree = cKDTree(pts)
        finite = np.all(np.isfinite(q), axis=1)
        lists = tree.query_ball_point(np.where(finite[:, None], q, 0.0), float(radius))
        for i, nb in enumerate(lists):
            if not finite[i] or not nb:
                continue
            nb = np.asarray(nb, np.int64)
            d = np.linalg.norm(pts[nb] - q[i], axis=1)
            order = np.lexsort((nb, d))[:m]
            count[i] = len(nb)
            idx[i, : len(order)] = nb[order]
            dist[i, : len(order)] = d[order]
            ee[i, : len(order)] = e[nb[order]]
    return RadiusResult(idx=idx, dist=dist, expectation=ee, mask=idx >= 0, count=count)
