"""Uniform-grid spatial index of the support point cloud, and radius queries usable inside kernels.

:func:`build_index` (host, once per scene) bins the points into cells of
``cell_size`` in y and z and ``cell_size / 4`` in x over their bounding box
and sorts them by cell (z, y, x; x fastest; within a cell by point index):
a compressed table of the sorted coordinates (``(3, N + L)``, structure of
arrays), their point indices and each cell's start offset. The cells of one
(y, z) row that meet ``[qx - r, qx + r]`` are then one contiguous range of
the sorted points, at most ``L`` long (``L``, the longest window of 9 x-cells
over the grid, rounded up to a multiple of 8, is computed at build time).
Nothing is dropped unless the caller caps the occupancy of a cell
(``cell_capacity=``); dropped points (the highest indices of an over-full
cell) are counted in ``index.dropped``.

:func:`radius_query` is a pure jittable function (callable inside another
``jax.jit``): each query slices the 3 x 3 (y, z) neighbour rows around it
(``reach = 1``) as contiguous ranges of ``L`` points (rows that cannot meet
the sphere are empty). Only rows that hold points take a range: ``R``, the
most non-empty rows among the 3 x 3 around any cell (3 for points on
horizontal planes, 9 for a volume), is fixed at build time, and a query's
non-empty rows fill its ``R`` ranges in order. The z-layers start 0, 1/4, 1/2
or 3/4 of a cell below the lowest point, whichever gives the smallest ``R``
(two nearby planes on either side of a layer boundary would otherwise double
it). The query computes squared distances, masks by ``radius`` and keeps the
``M`` nearest with ``lax.top_k``; batches above 256 queries run in
chunks of 256. ``count`` is the true number of points within ``radius``; past
the capacity ``M`` the ``M`` nearest are returned, sorted by (distance, point
index), exactly, for any number of equal distances: ``top_k`` takes the M + 1
nearest by distance, which is already that order when no two of them are at
equal distance (then the M-th is strictly nearer than any point left out); a
chunk where two are is sorted in full by (distance, index) instead. ``radius`` is
traced; a radius above ``reach * cell_size`` cannot be answered by the static
neighbourhood: the host wrapper raises, and a traced one is clamped to
``reach * cell_size`` (documented, never silent on the host).

The planner's ranking of support candidates over the same rows,
:func:`~afford_jax.affordance.ranked_query`, is in ``_ranked.py``.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax._jit import KernelJit, traced
from afford_jax.affordance._geometry import next_pow2

# Coordinates of padded slots: far from any query, finite so squared distances stay finite.
_PAD = 1e9
_MAX_SLOTS = 1 << 26
_MAX_CELLS = 1 << 24
INT32_MAX = np.iinfo(np.int32).max
# Queries per chunk of a large batch (faster than one big gather on 2 CPU cores;
# docs/measurements.md).
_CHUNK = 256
# x-cells per cell_size: a row's range then covers [qx - r, qx + r] plus at most one x-cell.
_X_SPLIT = 4
_WINDOW = 2 * _X_SPLIT + 1  # x-cells that [qx - r, qx + r] can meet, r <= cell_size
# (dy, dz) of the 9 neighbour rows, the query's own row first, then the sides, then the corners:
# top_k's heap then fills with near points early and fewer later ones replace them (less time
# for the query than in grid order, same answers; docs/measurements.md).
_ROWS = np.array(
    [(0, 0), (0, -1), (-1, 0), (1, 0), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)], np.int32
)


@jdc.pytree_dataclass
class GridIndex:
    """Points sorted by grid cell (compressed rows), with each cell's start offset."""

    points: jax.Array
    """The indexed points, input order (then far-away pad rows when built with ``bucket``). Shape: (N, 3)."""
    expectation: jax.Array
    """E(Theta_Support) of each point (0 in pad rows). Shape: (N,)."""
    sorted_points: jax.Array
    """Coordinates in cell order, x/y/z rows, then ``row_len`` pad columns of 1e9. Shape: (3, K + L)."""
    sorted_index: jax.Array
    """Point index of each sorted slot, -1 pad. Shape: (K + L,)."""
    sorted_expectation: jax.Array
    """E of each sorted slot, 0 pad. Shape: (K + L,)."""
    cell_start: jax.Array
    """Offset of each cell's first point in the sorted order; the last entry is K. Shape: (n_cells + 1,)."""
    origin: jax.Array
    """Lower corner of cell (0, 0, 0). Shape: (3,)."""
    cell_size: jax.Array
    """Edge length of a cell in y and z (x: cell_size / 4), m. Shape: ()."""
    dims: jax.Array
    """Cells along x, y, z. Shape: (3,)."""
    dropped: jax.Array
    """Points left out because their cell was full. Shape: ()."""
    index_s: jax.Array
    """Host seconds spent building the index (Table I's octree column). Shape: ()."""
    n_points: jax.Array
    """Number of indexed points (pad rows excluded). Shape: ()."""
    reach: jdc.Static[int] = 1
    """Neighbourhood half-width in cells (1: 3 x 3 rows in y, z)."""
    row_len: jdc.Static[int] = 8
    """L: static length of one row range (the longest window of 9 x-cells, multiple of 8)."""
    n_rows: jdc.Static[int] = 9
    """R: row ranges read per query, the most non-empty (y, z) rows among the 3 x 3 around any cell."""

    @property
    def stats(self) -> dict:
        """Host summary: index_s, cell capacity (slots per row range), cells, dropped points."""
        return {
            "index_s": float(self.index_s),
            "cell_capacity": int(self.row_len),
            "rows_per_query": int(self.n_rows),
            "n_cells": int(self.cell_start.shape[0] - 1),
            "dropped": int(self.dropped),
            "n_points": int(self.n_points),
        }


@jdc.pytree_dataclass
class RadiusResult:
    """Up to M neighbours per query, nearest first.

    JAX arrays from :func:`radius_query`, numpy arrays from the cKDTree baseline (``afford_jax.bench.baselines``).
    """

    idx: jax.Array | np.ndarray
    """Point indices, -1 pad. Shape: (Q, M)."""
    dist: jax.Array | np.ndarray
    """Distances, +inf in padded slots. Shape: (Q, M)."""
    expectation: jax.Array | np.ndarray
    """E of each neighbour, 0 in padded slots. Shape: (Q, M)."""
    mask: jax.Array | np.ndarray
    """True for real neighbours. Shape: (Q, M)."""
    count: jax.Array | np.ndarray
    """Number of points within the radius (may exceed M). Shape: (Q,)."""


def _bucket_size(k: int) -> int:
    """A power of four >= k, at least 4096: coarse steps, so similar scenes share shapes."""
    n = max(next_pow2(k), 4096)
    return n if n.bit_length() % 2 == 1 else 2 * n


def build_index(
    points: np.ndarray,
    expectation: np.ndarray | None = None,
    cell_size: float = 0.25,
    *,
    cell_capacity: int | None = None,
    bucket: bool = False,
) -> GridIndex:
    """Sort ``points (N, 3)`` into a :class:`GridIndex` with cells of ``cell_size`` (>= the query radius).

    ``cell_capacity`` caps the points kept per cell (``cell_size / 4`` in x,
    ``cell_size`` in y and z); the rest are counted in ``dropped``. ``bucket``
    pads the point, slot and cell arrays to powers of four (far-away points of
    E = 0, never within a query's radius), so indexes of scenes of similar
    size have equal shapes and a kernel that takes them compiles once; the
    answers are the same.
    """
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
    origin[2] -= _layer_shift(pts, origin, cs, bucket)
    step = np.array([cs / _X_SPLIT, cs, cs], np.float32)
    dims = np.floor((top - origin) / step).astype(np.int64) + 1
    n_cells = int(np.prod(dims))
    if n_cells > _MAX_CELLS:
        raise ValueError(
            f"cell_size {cs} gives {n_cells} cells over the points' box (max {_MAX_CELLS}); use larger cells"
        )
    cell3 = np.clip(np.floor((pts - origin) / step).astype(np.int64), 0, dims - 1)
    lin = (cell3[:, 2] * dims[1] + cell3[:, 1]) * dims[0] + cell3[:, 0]
    order = np.argsort(lin, kind="stable")  # stable: within a cell, by point index
    lin_sorted = lin[order]
    occupancy = np.bincount(lin, minlength=n_cells)
    if cell_capacity is not None:
        starts = np.concatenate([[0], np.cumsum(occupancy)])[:-1]
        keep = np.arange(n) - starts[lin_sorted] < int(cell_capacity)
        order, lin_sorted = order[keep], lin_sorted[keep]
        occupancy = np.minimum(occupancy, int(cell_capacity))
    kept = len(order)
    cell_start = np.concatenate([[0], np.cumsum(occupancy)]).astype(np.int64)
    # Longest run of _WINDOW consecutive x-cells within a (y, z) row: the static range length.
    row_cum = np.concatenate(
        [
            np.zeros((dims[2], dims[1], 1), np.int64),
            np.cumsum(occupancy.reshape(dims[::-1]), axis=2),
        ],
        axis=2,
    )
    hi = np.minimum(np.arange(dims[0]) + _WINDOW, dims[0])
    longest = int((row_cum[..., hi] - row_cum[..., : dims[0]]).max()) if n_cells else 0
    row_len = max(8, -(-longest // 8) * 8)
    rows_per_query = _rows_per_query(occupancy.reshape(dims[::-1]).sum(axis=2) > 0, bucket)
    if kept + row_len > _MAX_SLOTS:
        raise ValueError(
            f"index of {kept} points is too large; raise cell_size or cap cell_capacity"
        )
    grow = _bucket_size if bucket else (lambda k: k)  # noqa: E731
    n_slots = grow(kept + row_len)
    sorted_points = np.full((3, n_slots), _PAD, np.float32)
    sorted_points[:, :kept] = pts[order].T
    sorted_index = np.full(n_slots, -1, np.int32)
    sorted_index[:kept] = order
    sorted_e = np.zeros(n_slots, np.float32)
    sorted_e[:kept] = e[order]
    cell_start = np.concatenate(
        [cell_start, np.full(grow(len(cell_start)) - len(cell_start), kept, np.int64)]
    )  # entries past the last cell are never read
    n_rows = grow(max(n, 1)) if bucket else n
    pts_out = np.full((n_rows, 3), _PAD, np.float32)
    pts_out[:n] = pts
    e_out = np.zeros(n_rows, np.float32)
    e_out[:n] = e
    dropped = int(n - kept)
    index_s = time.perf_counter() - t0
    return GridIndex(
        points=jnp.asarray(pts_out),
        expectation=jnp.asarray(e_out),
        sorted_points=jnp.asarray(sorted_points),
        sorted_index=jnp.asarray(sorted_index),
        sorted_expectation=jnp.asarray(sorted_e),
        cell_start=jnp.asarray(cell_start.astype(np.int32)),
        origin=jnp.asarray(origin, jnp.float32),
        cell_size=jnp.asarray(cs, jnp.float32),
        dims=jnp.asarray(dims.astype(np.int32)),
        dropped=jnp.asarray(dropped, jnp.int32),
        index_s=jnp.asarray(index_s, jnp.float32),
        n_points=jnp.asarray(n, jnp.int32),
        reach=1,
        row_len=row_len,
        n_rows=rows_per_query,
    )


def _layer_shift(pts: np.ndarray, origin: np.ndarray, cs: float, bucket: bool) -> float:
    """How far below the lowest point the z-layers start: the shift (0, 1/4, 1/2 or 3/4 of a cell)
    that gives the fewest rows per query (:func:`_rows_per_query`), the smallest on a tie.

    Points on a few horizontal planes fill few z-layers, unless a layer boundary falls between
    two nearby planes (tables of 0.70 and 0.78 m with cells of 0.25 m): a shift moves it. The
    rows are counted once, in quarter-cell layers; this only picks the shift (the index's R is
    counted again from its own cells).
    """
    if len(pts) == 0:
        return 0.0
    zq = np.floor((pts[:, 2] - origin[2]) / (cs / 4)).astype(np.int64)
    yc = np.floor((pts[:, 1] - origin[1]) / cs).astype(np.int64)
    quarter = np.zeros((zq.max() + 1, yc.max() + 1), bool)
    quarter[zq, yc] = True
    best, best_rows = 0, None
    for k in range(4):
        pad = (-(k + quarter.shape[0])) % 4
        lifted = np.pad(quarter, ((k, pad), (0, 0)))
        rows = _rows_per_query(np.any(lifted.reshape(-1, 4, quarter.shape[1]), axis=1), bucket)
        if best_rows is None or rows < best_rows:
            best, best_rows = k, rows
        if best_rows <= 3:  # one layer of rows: no shift can do better once bucketed
            break
    return best * cs / 4


def _rows_per_query(filled: np.ndarray, bucket: bool) -> int:
    """R: the most rows holding points among the 3 x 3 (y, z) rows around any cell.

    ``filled (nz, ny)`` marks the rows with at least one point. A query outside the
    grid meets a subset of the rows around the nearest cell inside, so R bounds
    every query's non-empty rows. ``bucket`` rounds R up to a multiple of 3.
    """
    if filled.size == 0 or not filled.any():
        return 3 if bucket else 1
    pad = np.pad(filled.astype(np.int32), 1)
    nz, ny = filled.shape
    count = np.sum(
        [pad[1 + dz : 1 + dz + nz, 1 + dy : 1 + dy + ny] for dz, dy in _ROWS[:, ::-1]], 0
    )
    r = int(count.max())
    return -(-r // 3) * 3 if bucket else r


def _check_radius(index: GridIndex, radius) -> None:
    """Raise for a concrete radius that is not finite, negative or beyond the index's reach."""
    if isinstance(radius, jax.core.Tracer):
        return  # clamped in the kernel
    if not isinstance(radius, (int, float, np.floating, np.integer)):
        if np.ndim(radius) != 0:
            return  # not a scalar: left to the kernel's own shape rules
        radius = float(np.asarray(radius))
    r = float(radius)
    if not np.isfinite(r) or r < 0:
        raise ValueError(f"radius must be a finite length >= 0, got {radius}")
    # Inside a jit the index may be traced: then the radius is clamped in the kernel instead.
    if isinstance(index.cell_size, jax.core.Tracer):
        return
    limit = index.reach * float(index.cell_size)
    if r > limit * (1 + 1e-6):
        raise ValueError(
            f"radius {r} exceeds the index's reach of {limit} (reach x cell_size); "
            "rebuild the index with cell_size >= radius"
        )


def radius_query(
    index: GridIndex, queries: jax.Array, radius: jax.Array | float, max_candidates: int = 16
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
    _check_radius(index, radius)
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


def row_ranges(index: GridIndex, q: jax.Array, radius: jax.Array):
    """The neighbour rows of each query: (finite-safe query (Q, 3), clamped radius, start (Q, R), length (Q, R)).

    Range ``j`` of query ``i`` is the contiguous slice ``start[i, j] : start[i, j] + length[i, j]``
    of the sorted points (length 0 for rows that cannot meet the sphere, and for unused ranges).
    """
    dims = index.dims
    finite = jnp.all(jnp.isfinite(q), axis=-1)
    qs = jnp.where(finite[:, None], q, index.origin)
    r = jnp.minimum(jnp.maximum(radius, 0.0), index.reach * index.cell_size)
    step = jnp.stack([index.cell_size / _X_SPLIT, index.cell_size, index.cell_size])

    def cell(v):
        # Clip before the cast so far-away queries cannot overflow int32.
        return jnp.clip(jnp.floor((v - index.origin) / step), -4.0, 1e8).astype(jnp.int32)

    lo, hi = cell(qs - r), cell(qs + r)  # the cells [q - r, q + r] meets, per axis
    c = cell(qs)
    y = c[:, 1:2] + _ROWS[None, :, 0]
    z = c[:, 2:3] + _ROWS[None, :, 1]
    ok = (
        (y >= jnp.maximum(lo[:, 1:2], 0)) & (y <= jnp.minimum(hi[:, 1:2], dims[1] - 1))
        & (z >= jnp.maximum(lo[:, 2:3], 0)) & (z <= jnp.minimum(hi[:, 2:3], dims[2] - 1))
        & (hi[:, 0:1] >= 0) & (lo[:, 0:1] < dims[0]) & finite[:, None]
    )  # fmt: skip
    row = (z * dims[1] + y) * dims[0]
    x_lo = jnp.clip(lo[:, 0:1], 0, dims[0] - 1)
    x_hi = jnp.clip(hi[:, 0:1], 0, dims[0] - 1)
    start = jnp.where(ok, index.cell_start[jnp.where(ok, row + x_lo, 0)], 0)
    end = jnp.where(ok, index.cell_start[jnp.where(ok, row + x_hi + 1, 0)], 0)
    length = end - start
    n_rows = index.n_rows
    if n_rows >= len(_ROWS):
        return qs, r, start, length
    # The non-empty rows, in _ROWS order, into the first of n_rows ranges (the rest empty):
    # build_index made n_rows at least every query's count of non-empty rows.
    filled = length > 0
    rank = jnp.cumsum(filled.astype(jnp.int32), axis=1) - 1
    pick = filled[:, None, :] & (rank[:, None, :] == jnp.arange(n_rows)[None, :, None])
    start = jnp.sum(jnp.where(pick, start[:, None, :], 0), axis=2)
    length = jnp.sum(jnp.where(pick, length[:, None, :], 0), axis=2)
    return qs, r, start, length


def slice_rows(table: jax.Array, start: jax.Array, width: int) -> jax.Array:
    """``table[..., s : s + width]`` for every row start ``s`` of ``start (Q, R)``: (Q, R, [3,] L)."""
    if table.ndim == 1:
        return jax.vmap(jax.vmap(lambda s: jax.lax.dynamic_slice(table, (s,), (width,))))(start)
    return jax.vmap(jax.vmap(lambda s: jax.lax.dynamic_slice(table, (0, s), (3, width))))(start)


def point_of(index: GridIndex, start: jax.Array, slot: jax.Array) -> jax.Array:
    """Point index of slots ``(Q, k)`` of the R rows (slot ``s`` is ``start[s // L] + s % L``)."""
    width = index.row_len
    at = jnp.take_along_axis(start, slot // width, axis=1) + slot % width
    return index.sorted_index[jnp.clip(at, 0, index.sorted_index.shape[0] - 1)]


def _slots(index: GridIndex, q: jax.Array, radius: jax.Array):
    """Candidate slots of each query: d2, within (Q, R L) and each row range's start (Q, R).

    Slot ``s`` holds sorted point ``start[s // L] + s % L``: a caller gathers the point
    indices of the few slots it keeps only.
    """
    n_q = q.shape[0]
    width = index.row_len
    qs, r, start, length = row_ranges(index, q, radius)
    # Each row range is one contiguous slice of the sorted points (a slice gather, no per-slot index).
    pts = slice_rows(index.sorted_points, start, width)  # (Q, R, 3, L)
    d2 = (
        (pts[:, :, 0] - qs[:, None, 0:1]) ** 2
        + (pts[:, :, 1] - qs[:, None, 1:2]) ** 2
        + (pts[:, :, 2] - qs[:, None, 2:3]) ** 2
    )
    within = (d2 <= r * r) & (jnp.arange(width) < length[..., None])
    d2 = d2.reshape(n_q, -1)
    within = within.reshape(n_q, -1)
    return d2, within, start


def _radius_query(index: GridIndex, q: jax.Array, radius: jax.Array, m: int) -> RadiusResult:
    d2, within, start = _slots(index, q, radius)
    n_q, n_slots = d2.shape
    # f32 sum: XLA CPU runs float reductions much faster than integer ones.
    count = jnp.sum(jnp.where(within, 1.0, 0.0), axis=-1).astype(jnp.int32)
    key = jnp.where(within, -d2, -jnp.inf)
    if m + 1 > n_slots:
        # More slots asked than candidates exist: pad the candidate list.
        key = jnp.pad(key, ((0, 0), (0, m + 1 - n_slots)), constant_values=-jnp.inf)
    # The M + 1 nearest by distance alone (top_k orders equal keys by slot). Without equal
    # distances among them that is the (distance, point index) order, and the M-th is strictly
    # nearer than every point left out; the rare chunk with equal distances is sorted in full.
    # The barrier keeps XLA from folding the slices below into the top-k's sort: it only runs
    # top-k as a partial sort (TopK) when the sort's results are read from their start.
    vals, slot = jax.lax.optimization_barrier(jax.lax.top_k(key, m + 1))
    tie = (vals[:, 1:] == vals[:, :-1]) & (vals[:, 1:] > -jnp.inf)

    def fast(_):
        ok = vals[:, :m] > -jnp.inf
        return jnp.where(ok, -vals[:, :m], jnp.inf), jnp.where(
            ok, point_of(index, start, slot[:, :m]), -1
        )

    def exact(_):
        # Every candidate slot ordered by (distance, point index): exact for any number of ties.
        all_slots = jnp.broadcast_to(jnp.arange(key.shape[1], dtype=jnp.int32), key.shape)
        pid = jnp.where(
            key > -jnp.inf, point_of(index, start, jnp.minimum(all_slots, n_slots - 1)), INT32_MAX
        )
        sd2, sid = jax.lax.sort((-key, pid), num_keys=2)
        ok = sd2[:, :m] < jnp.inf
        return jnp.where(ok, sd2[:, :m], jnp.inf), jnp.where(ok, sid[:, :m], -1)

    sel_d2, sel_id = jax.lax.cond(jnp.any(tie), exact, fast, None)
    mask = sel_id >= 0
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


# XLA CPU's classic loop emitters (afford_jax._jit; figures in docs/measurements.md).
_radius_query_jit = KernelJit(radius_query, static_argnames=("max_candidates",))


def radius_query_jit(
    index: GridIndex, queries: jax.Array, radius: jax.Array | float, max_candidates: int = 16
) -> RadiusResult:
    """:func:`radius_query` jitted: with ``afford_jax._jit.CPU_OPTIONS`` called with concrete arrays, plain under a caller's jit.

    A concrete ``radius`` (a number or a concrete scalar array) is checked on the host,
    as :func:`radius_query` does.
    """
    if not traced(index, queries, radius):
        _check_radius(index, radius)
    return _radius_query_jit(index, queries, radius, max_candidates=max_candidates)
