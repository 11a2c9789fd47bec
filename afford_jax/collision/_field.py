"""Distance field of the scene cloud: truncated distances to the nearest point on a regular grid.

:func:`build_distance_field` (host, numpy/scipy, once per scene) first drops isolated points
(:func:`isolated_points`: fewer than 5 other occupied 2.5 cm voxels in the 5 x 5 x 5
voxels around a point's own), then lays nodes ``cell`` apart over the kept cloud's
box padded by ``trunc`` (or over ``bounds``), clipped in z to ``z_range``, and stores at each
node the exact Euclidean distance to the nearest kept point (scipy ``cKDTree``), truncated
at ``trunc``. Only nodes that a cube dilation of the points' node occupancy marks as possibly
within ``trunc`` are queried; the others hold ``trunc``. Points outside the grid but within
``trunc`` of it still count. ``subsets`` gives one channel per boolean mask over the input
points (channel 0 = all points, channel 1 = points off horizontal supports, ...): a node whose
nearest point among all channels' points lies in a channel's subset takes that distance for
the channel, so only the other nodes are queried again against the subset. A grid that would
exceed ``max_cells`` (padded) nodes gets a coarser cell, down to 0.1 m; beyond that the build
raises (a cloud in centimetres would ask for gigabytes).

:func:`field_distance` (jittable, float32, explicit leading batch axes ``...``; no ``vmap``
needed) interpolates the node values trilinearly: the 8 corner rows of all channels come from
one gather. Points outside the grid, and non-finite points, read ``trunc`` (free space).
The error against the exact (truncated) distance to the cloud is at most ``cell * sqrt(3) / 2``
anywhere (a convex combination of corner values of a 1-Lipschitz function), and near zero in a
cell whose nearest surface is a plane that does not cross it (the distance is linear there).
In cells that a surface crosses the lookup reads high (the kink of the distance; 14 mm at most
for 3 cm cells in a test over a plane): a check that must not miss contact subtracts the bound.

Static and traced: the padded row count of ``values`` (a power of two, at least 4096, so
scenes of similar size share one shape) and the channel count are the only static shape;
origin, cell, node counts and ``trunc`` are traced fields, so a kernel that takes the field
compiles once per bucket.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

_MIN_ROWS = 1 << 12
# Coarsest cell the budget may choose, metres: a body of spheres 5-15 cm across needs no less.
_COARSEST = 0.1
# Isolated points: voxel side (m), reach (voxels each side) and the fewest other occupied voxels.
_OUTLIER_VOXEL = 0.025
_OUTLIER_REACH = 2
_OUTLIER_MIN = 5
# Dense voxel counts up to this many voxels (uint8, ~100 MB at most in flight), a kd-tree over
# the occupied voxels beyond (a box made large by a few far-away points).
_OUTLIER_DENSE_MAX = 1 << 25
# Nodes per kd-tree query batch (bounds the host memory of node coordinates to ~24 MB).
_QUERY_CHUNK = 1 << 20
# Lookups of more points than this run in chunks of this many (lax.map), so that a chunk's
# gathered corner rows stay in cache: on 2 CPU cores, chunks keep lookups of millions of points
# faster than one gather and cost little for fewer points (docs/measurements.md, "Figures
# moved from the code").
LOOKUP_CHUNK = 1 << 16
# Corner (bx, by, bz) of each of the 8 gathered rows, z fastest.
_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], np.int32)


@jdc.pytree_dataclass
class DistanceField:
    """Truncated distances from the nodes of a regular grid to the nearest scene point, per channel."""

    values: jax.Array
    """Distance at each node, node (i, j, k) at row (i * ny + j) * nz + k, then pad rows of trunc. Shape: (n_cells_padded, C)."""
    origin: jax.Array
    """World position of node (0, 0, 0), metres. Shape: (3,)."""
    inv_cell: jax.Array
    """1 / cell (node spacing), 1/m. Shape: ()."""
    dims: jax.Array
    """Nodes along x, y, z (int32, each >= 2). Shape: (3,)."""
    trunc: jax.Array
    """Truncation distance: every value is <= trunc, and points outside the grid read it. Shape: ()."""

    @property
    def n_channels(self) -> int:
        """C: distance channels (one per subset of the cloud)."""
        return int(self.values.shape[-1])


def _bucket(n: int) -> int:
    """Rows of the padded value array: a power of two >= n, at least 4096."""
    return max(_MIN_ROWS, 1 << (max(int(n), 1) - 1).bit_length())


def empty_field(channels: int = 1, *, trunc: float = 0.25, rows: int = _MIN_ROWS) -> DistanceField:
    """A field of a scene without points: every lookup reads ``trunc``.

    ``rows`` pads the values to that many rows (rounded up to a bucket), so that the field can
    take the shape of another scene's and share its compiled kernel. The grid is one 3 cm cell
    at the origin; with every value at ``trunc`` its placement does not matter.
    """
    c = int(channels)
    if c < 1:
        raise ValueError(f"channels must be >= 1, got {channels}")
    t = _positive("trunc", trunc)
    return DistanceField(
        values=jnp.full((_bucket(rows), c), t, jnp.float32),
        origin=jnp.zeros(3, jnp.float32),
        inv_cell=jnp.asarray(1.0 / 0.03, jnp.float32),
        dims=jnp.full(3, 2, jnp.int32),
        trunc=jnp.asarray(t, jnp.float32),
    )


def field_distance(field: DistanceField, x: jax.Array) -> jax.Array:
    """Distance to the scene at points ``x (..., 3)``, per channel: shape ``(..., C)``, float32.

    Trilinear interpolation of the node values (pure and traceable: call it inside your own
    ``jax.jit``). Points outside the grid read ``trunc``, as do points with a non-finite
    coordinate (their gradient is 0). Batches of more than :data:`LOOKUP_CHUNK` points run in
    chunks of that size.
    """
    x = jnp.asarray(x, jnp.float32)
    if x.ndim == 0 or x.shape[-1] != 3:
        raise ValueError(f"x must have shape (..., 3), got {x.shape}")
    batch, c = x.shape[:-1], field.values.shape[-1]
    n = math.prod(batch)
    if n <= LOOKUP_CHUNK:
        return _lookup(field, x.reshape(n, 3)).reshape(*batch, c)
    n_chunks = -(-n // LOOKUP_CHUNK)
    flat = x.reshape(n, 3)
    pad = n_chunks * LOOKUP_CHUNK - n
    if pad:
        flat = jnp.concatenate([flat, jnp.full((pad, 3), jnp.nan, jnp.float32)])
    out = jax.lax.map(lambda xc: _lookup(field, xc), flat.reshape(n_chunks, LOOKUP_CHUNK, 3))
    return out.reshape(n_chunks * LOOKUP_CHUNK, c)[:n].reshape(*batch, c)


def _lookup(field: DistanceField, x: jax.Array) -> jax.Array:
    """Trilinear lookup of points ``x (Q, 3)``: (Q, C)."""
    dims = field.dims
    u = (x - field.origin) * field.inv_cell  # node units
    # NaN compares False: non-finite points count as outside.
    inside = jnp.all((u >= 0.0) & (u <= (dims - 1).astype(jnp.float32)), axis=-1)
    u = jnp.where(inside[:, None], u, 0.0)
    # The last node of an axis (u == dims - 1) uses the last cell, at fraction 1.
    base = jnp.minimum(jnp.floor(u).astype(jnp.int32), dims - 2)
    frac = u - base.astype(jnp.float32)
    stride_z = dims[2]
    stride_y = dims[1] * stride_z
    row = base[:, 0] * stride_y + base[:, 1] * stride_z + base[:, 2]
    offset = _CORNERS[:, 0] * stride_y + _CORNERS[:, 1] * stride_z + _CORNERS[:, 2]
    # One gather of the 8 corner rows, all channels at once; rows are in range for inside points.
    v = jnp.take(field.values, row[:, None] + offset, axis=0, mode="clip")  # (Q, 8, C)
    hi = _CORNERS.astype(bool)
    w = (
        jnp.where(hi[:, 0], frac[:, 0:1], 1.0 - frac[:, 0:1])
        * jnp.where(hi[:, 1], frac[:, 1:2], 1.0 - frac[:, 1:2])
        * jnp.where(hi[:, 2], frac[:, 2:3], 1.0 - frac[:, 2:3])
    )  # (Q, 8)
    # Interpolate the shortfall from trunc: corners all at trunc read trunc exactly, never above.
    d = field.trunc - jnp.einsum("qk,qkc->qc", w, field.trunc - v.astype(jnp.float32))
    return jnp.where(inside[:, None], d, field.trunc)


# --- host build ------------------------------------------------------------------------------


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive length, got {value}")
    return v


def _check_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    return pts


def _check_subsets(subsets, n: int) -> np.ndarray:
    """Channel masks as a (C, N) bool array (None: one channel of every point)."""
    if subsets is None:
        return np.ones((1, n), bool)
    masks = [np.asarray(m) for m in subsets]
    if not masks:
        raise ValueError("subsets must hold at least one mask")
    for c, m in enumerate(masks):
        if m.shape != (n,) or m.dtype != np.bool_:
            raise ValueError(
                f"subsets[{c}] must be a boolean mask of shape ({n},), got {m.dtype} {m.shape}"
            )
    return np.stack(masks)


def _check_box(bounds) -> tuple[np.ndarray, np.ndarray]:
    try:
        b = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"bounds must be ((xlo, ylo, zlo), (xhi, yhi, zhi)), got {bounds!r}"
        ) from exc
    if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
        raise ValueError(
            f"bounds must be finite ((xlo, ylo, zlo), (xhi, yhi, zhi)) with hi > lo, got {bounds!r}"
        )
    return b[0].copy(), b[1].copy()


def _check_z_range(z_range) -> tuple[float, float] | None:
    if z_range is None:
        return None
    try:
        lo, hi = (float(z) for z in z_range)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"z_range must be (zlo, zhi), got {z_range!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"z_range must be finite (zlo, zhi) with zhi > zlo, got {z_range!r}")
    return lo, hi


def _node_dims(lo: np.ndarray, hi: np.ndarray, cell: float) -> np.ndarray:
    """Nodes per axis covering [lo, hi] (at least 2), as float64 so that huge boxes cannot overflow."""
    return np.maximum(np.ceil((hi - lo) / cell - 1e-9) + 1.0, 2.0)


def _extent_error(lo, hi, coarsest: float, max_cells: int) -> ValueError:
    ext = hi - lo
    n = float(np.prod(_node_dims(lo, hi, coarsest)))
    return ValueError(
        f"the grid spans {ext[0]:.4g} x {ext[1]:.4g} x {ext[2]:.4g} (units of the points): even with "
        f"{coarsest:g} cells it needs {n:.3g} nodes, above max_cells={max_cells}. Are the points "
        "in metres? (a cloud in centimetres or millimetres needs scaling by 0.01 or 0.001); "
        "bounds= or z_range= limit the grid"
    )


def _fit_cell(lo: np.ndarray, hi: np.ndarray, cell: float, max_cells: int) -> float:
    """``cell``, or the smallest coarser cell (a whole number of mm) whose padded grid fits ``max_cells``."""
    if _bucket_f(np.prod(_node_dims(lo, hi, cell))) <= max_cells:
        return cell
    coarsest = max(cell, _COARSEST)
    if _bucket_f(np.prod(_node_dims(lo, hi, coarsest))) > max_cells:
        raise _extent_error(lo, hi, coarsest, max_cells)
    c = cell * (float(np.prod(_node_dims(lo, hi, cell))) / max_cells) ** (1.0 / 3.0)
    c = min(math.ceil(c * 1000.0) / 1000.0, coarsest)
    while c < coarsest and _bucket_f(np.prod(_node_dims(lo, hi, c))) > max_cells:
        c = min(c + 0.001, coarsest)
    return c


def _bucket_f(n: float) -> float:
    return float(_bucket(int(n))) if n < 2.0**62 else math.inf


def isolated_points(points: np.ndarray) -> np.ndarray:
    """True for points with fewer than ``_OUTLIER_MIN`` (5) other occupied voxels around their own.

    Voxels of ``_OUTLIER_VOXEL`` (2.5 cm); "around" is the 5 x 5 x 5 voxels centred on the
    point's (a 12.5 cm cube). A surface seen by a depth sensor fills a plane of voxels (about
    20 of the 124 neighbours, half that along an edge, a quarter at a corner); stray points,
    a few percent of a cloud spread through a room (100-250 per m^3), have 0.2-0.5 others in
    the cube on average, 5 or more with probability 1e-5 to 1e-4. Structures one voxel thin in
    two directions (a cable) can be dropped. ``points (N, 3)`` finite; returns (N,) bool.
    """
    pts = np.asarray(points, np.float64)
    if len(pts) == 0:
        return np.zeros(0, bool)
    r = _OUTLIER_REACH
    keys = np.floor((pts - pts.min(axis=0)) / _OUTLIER_VOXEL).astype(np.int64)
    dims = keys.max(axis=0) + 1
    if float(np.prod(dims + 2 * r)) <= _OUTLIER_DENSE_MAX:
        occ = np.zeros(tuple(dims + 2 * r), np.uint8)
        occ[keys[:, 0] + r, keys[:, 1] + r, keys[:, 2] + r] = 1
        count = occ
        for axis in range(3):  # box sum of width 2r + 1 along each axis (<= 125: fits uint8)
            n = count.shape[axis] - 2 * r
            sl = [slice(None)] * 3
            sl[axis] = slice(0, n)
            total = count[tuple(sl)].copy()
            for s in range(1, 2 * r + 1):
                sl[axis] = slice(s, s + n)
                total = total + count[tuple(sl)]
            count = total
        others = count[keys[:, 0], keys[:, 1], keys[:, 2]].astype(np.int32) - 1
        return others < _OUTLIER_MIN
    # The same count from a kd-tree over the occupied voxels (Chebyshev distance <= r).
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    if len(uniq) <= _OUTLIER_MIN:
        return np.ones(len(pts), bool)
    tree = cKDTree(uniq.astype(np.float64))
    d, _ = tree.query(
        uniq.astype(np.float64),
        k=_OUTLIER_MIN + 1,
        p=np.inf,
        distance_upper_bound=r + 0.5,
        workers=-1,
    )
    return (d[:, -1] > r)[inverse.reshape(-1)]


def _robust_box(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis 0.1 and 99.9 percentiles: the box of the cloud without a few stray points."""
    lo, hi = np.percentile(pts, [0.1, 99.9], axis=0)
    return lo, hi


def build_distance_field(
    points: np.ndarray,
    *,
    cell: float = 0.03,
    trunc: float = 0.25,
    bounds=None,
    z_range=None,
    subsets=None,
    outliers: bool = True,
    max_cells: int = 2**25,
) -> tuple[DistanceField, dict]:
    """Grid of truncated distances from nodes ``cell`` apart to the nearest point of ``points (N, 3)``.

    ``bounds`` ((xlo, ylo, zlo), (xhi, yhi, zhi)) sets the grid's box (default: the kept
    points' box padded by ``trunc``); ``z_range`` (zlo, zhi) clips it in z (the body's band
    above the floor). ``subsets``: C boolean masks over ``points``, one channel each (None:
    one channel of all points). ``outliers`` drops isolated points first
    (:func:`isolated_points`; the kept mask applies to every channel); points with a
    non-finite coordinate are always dropped. ``max_cells`` caps the padded node count: a
    larger grid gets a coarser cell (``stats["cell"]``), down to 0.1 m; beyond, ValueError.

    Returns the field and host stats: ``field_s`` (build seconds), ``field_mb`` (MiB of the
    values), ``cell``, ``shape`` (nodes per axis), ``n_cells_padded``, ``channels``,
    ``points_kept``, ``outliers_dropped``, ``nonfinite_dropped``, ``queried`` (kd-tree
    queries, all channels).
    """
    t0 = time.perf_counter()
    pts = _check_points(points)
    cell = _positive("cell", cell)
    trunc = _positive("trunc", trunc)
    try:
        max_cells = int(max_cells)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"max_cells must be an integer, got {max_cells!r}") from exc
    if max_cells < _MIN_ROWS:
        raise ValueError(f"max_cells must be >= {_MIN_ROWS}, got {max_cells}")
    masks = _check_subsets(subsets, len(pts))
    box = _check_box(bounds) if bounds is not None else None
    zr = _check_z_range(z_range)
    n_ch = masks.shape[0]

    finite = np.all(np.isfinite(pts), axis=1)
    keep = finite.copy()
    coarsest = max(cell, _COARSEST)
    if box is None and finite.any():
        # Refuse a cloud in the wrong units before anything scales with its box.
        lo, hi = pts[finite].min(axis=0) - trunc, pts[finite].max(axis=0) + trunc
        if _bucket_f(np.prod(_node_dims(lo, hi, coarsest))) > max_cells:
            rlo, rhi = _robust_box(pts[finite])
            rlo, rhi = rlo - trunc, rhi + trunc
            if _bucket_f(np.prod(_node_dims(rlo, rhi, coarsest))) > max_cells:
                raise _extent_error(rlo, rhi, coarsest, max_cells)
    if outliers and finite.any():
        keep[finite] = ~isolated_points(pts[finite])
    stats = {
        "points_kept": int(keep.sum()),
        "outliers_dropped": int(finite.sum() - keep.sum()),
        "nonfinite_dropped": int(len(pts) - finite.sum()),
        "channels": n_ch,
    }

    if box is None:
        if not keep.any():
            field = empty_field(n_ch, trunc=trunc)
            return field, _finish(stats, field, t0, cell, (2, 2, 2), 0)
        kept = pts[keep]
        lo, hi = kept.min(axis=0) - trunc, kept.max(axis=0) + trunc
    else:
        lo, hi = box
    if zr is not None:
        lo[2], hi[2] = max(lo[2], zr[0]), min(hi[2], zr[1])
        if hi[2] <= lo[2]:  # the points lie outside the band: a one-cell slab at its edge
            lo[2], hi[2] = (zr[0], zr[0] + cell) if lo[2] >= zr[1] else (zr[1] - cell, zr[1])
    cell = _fit_cell(lo, hi, cell, max_cells)
    dims = _node_dims(lo, hi, cell).astype(np.int64)
    origin = lo.astype(np.float32)
    inv_cell = np.float32(1.0 / cell)
    n_nodes = int(np.prod(dims))
    values = np.full((_bucket(n_nodes), n_ch), trunc, np.float32)
    # Nodes where the lookup puts them: origin + index / inv_cell, from the float32 fields.
    node_cell = 1.0 / float(inv_cell)
    queried = _fill(
        values, pts[keep], masks[:, keep], origin.astype(np.float64), dims, node_cell, trunc
    )
    field = DistanceField(
        values=jnp.asarray(values),
        origin=jnp.asarray(origin),
        inv_cell=jnp.asarray(inv_cell),
        dims=jnp.asarray(dims.astype(np.int32)),
        trunc=jnp.asarray(trunc, jnp.float32),
    )
    return field, _finish(stats, field, t0, cell, tuple(int(d) for d in dims), queried)


def _finish(stats: dict, field: DistanceField, t0: float, cell: float, shape, queried: int) -> dict:
    stats.update(
        cell=float(cell),
        shape=shape,
        n_cells_padded=int(field.values.shape[0]),
        field_mb=field.values.nbytes / 2**20,
        queried=int(queried),
    )
    stats["field_s"] = time.perf_counter() - t0
    return stats


def _near_nodes(p: np.ndarray, origin: np.ndarray, dims: np.ndarray, cell: float, trunc: float):
    """Nodes that may lie within ``trunc`` of a point of ``p``: (nx, ny, nz) bool.

    A point rounds to a node within half a cell per axis (clipping into the grid only brings it
    nearer to the grid's nodes), so a cube of ``ceil(trunc / cell + 1/2)`` nodes each side of
    the occupied nodes holds every node nearer than ``trunc``.
    """
    q = np.clip(np.rint((p - origin) / cell).astype(np.int64), 0, dims - 1)
    occ = np.zeros(tuple(dims), np.uint8)
    occ[q[:, 0], q[:, 1], q[:, 2]] = 1
    size = 2 * math.ceil(trunc / cell + 0.5) + 1
    for axis in range(3):
        occ = ndimage.maximum_filter1d(occ, size, axis=axis, mode="constant")
    return occ.astype(bool)


def _fill(values, pts, masks, origin, dims, cell, trunc) -> int:
    """Write the exact truncated distances of the nodes near points into ``values``; returns queries made."""
    lo, hi = origin - trunc, origin + (dims - 1) * cell + trunc
    near = np.all((pts >= lo) & (pts <= hi), axis=1)  # points that can reach a node
    pts, masks = pts[near], masks[:, near]
    union = masks.any(axis=0)
    if not union.any():
        return 0
    upts, umask = pts[union], masks[:, union]
    n_u = len(upts)
    tree = cKDTree(upts, leafsize=32, balanced_tree=False, compact_nodes=False)
    whole = umask.all(axis=1)  # channels that hold every point of the union
    sub_trees, sub_near = {}, {}
    for c in np.flatnonzero(~whole).tolist():
        if umask[c].any():
            sub_trees[c] = cKDTree(
                upts[umask[c]], leafsize=32, balanced_tree=False, compact_nodes=False
            )
            sub_near[c] = _near_nodes(upts[umask[c]], origin, dims, cell, trunc)
    band = _near_nodes(upts, origin, dims, cell, trunc)
    nx, ny, nz = (int(d) for d in dims)
    step = max(1, _QUERY_CHUNK // (ny * nz))
    queried = 0
    for i0 in range(0, nx, step):
        ii, jj, kk = np.nonzero(band[i0 : i0 + step])
        if not len(ii):
            continue
        ii += i0
        rows = (ii * ny + jj) * nz + kk
        xyz = np.empty((len(ii), 3))
        xyz[:, 0] = origin[0] + ii * cell
        xyz[:, 1] = origin[1] + jj * cell
        xyz[:, 2] = origin[2] + kk * cell
        d, j = tree.query(xyz, distance_upper_bound=trunc, workers=-1)
        queried += len(ii)
        hit = j < n_u  # a point within trunc
        d = np.minimum(d, trunc)
        for c in range(values.shape[1]):
            if whole[c]:
                values[rows, c] = d
                continue
            own = hit & umask[c][np.minimum(j, n_u - 1)]
            dc = np.where(own, d, trunc)
            if c in sub_trees:
                # The subset's distance is >= the union's: query only where it may be < trunc.
                ask = hit & ~own & sub_near[c][ii, jj, kk]
                if ask.any():
                    dq, _ = sub_trees[c].query(xyz[ask], distance_upper_bound=trunc, workers=-1)
                    dc[ask] = np.minimum(dq, trunc)
                    queried += int(ask.sum())
            values[rows, c] = dc
    return queried
