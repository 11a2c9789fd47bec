"""Walkable ground as layered height maps: built once per scene, a 2-D map per task.

:func:`build_terrain` (host, numpy/scipy, once per scene) rasterises every walkable primitive
onto a grid of ``cell`` (default 5 cm) in the world's xy plane. A primitive is walkable when
its normal lies within ``max_incline_deg`` of +z (floors, treads, landings, platforms, ramps)
and a foot fits on it (its oriented extents at least :data:`MIN_FOOT_EXTENT`); steeper planes
up to :data:`STEEP_DEG` are kept apart, to explain a refused slope. A cell holds up to
:data:`LAYERS` surfaces (the plane's height at the cell centre, sorted by height; surfaces
within :data:`MERGE` of each other are one), so a floor and the table top above it, or a floor
and a platform, stay distinct. Two surfaces in cells at most :data:`BRIDGE` cells apart are
connected when their heights differ by at most ``max_rise`` (a step a foot can climb); the
connected components of that graph (``scipy.sparse.csgraph``) are the regions a robot can
walk between.

:func:`task_terrain` (per task, milliseconds) keeps the component under the start and
flattens it to one height per cell: the highest surface of that component (a platform's top
rather than a floor patch the extraction carried under it). Its :class:`TerrainMap` holds two
channels for the kernel, bucketed to power-of-two rows so that scenes share compiled shapes:
the walkable height and, for a swing foot, the highest walkable height within
:data:`SWING_REACH` (a maximum filter). Cells without walkable ground read NaN in both.

:func:`terrain_height` (jittable, float32) reads the cell under each point (nearest cell, no
interpolation: the error on a ramp of slope ``a`` is at most ``cell / sqrt(2) * tan(a)``, 7 mm
for 5 cm cells at 12 degrees). :func:`blockage` walks the path line and says where walkable
ground ends and why (a rise or drop beyond ``max_rise``, a slope beyond ``max_incline_deg``,
no ground seen).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np
from jax import Array

from afford_jax.scene._primitive import Primitive

LAYERS = 4
"""Most distinct walkable surfaces kept per cell (the lowest ones)."""
MERGE = 0.03
"""Surfaces of one cell closer in height than this are one surface, metres."""
BRIDGE = 2
"""Surfaces connect across this many cells (a gap the extraction leaves at a riser's foot)."""
MIN_FOOT_EXTENT = 0.1
"""Shorter side of a primitive a foot needs, metres (a sole is about 0.1 x 0.25 m)."""
STEEP_DEG = 35.0
"""Planes steeper than ``max_incline_deg`` up to this angle are recorded as refused slopes."""
SWING_REACH = 0.15
"""Half the footprint a swing foot clears: the swing channel's maximum filter radius, metres."""
_MIN_ROWS = 1 << 10


@jdc.pytree_dataclass
class TerrainMap:
    """Walkable heights of one task's region, as the kernel reads them.

    ``values`` row ``y * nx + x`` holds the walkable height of cell (x, y) and the highest
    walkable height within :data:`SWING_REACH`; NaN where there is none and in padding rows.
    """

    values: Array
    """Heights, metres. Shape: (rows, 2), rows a power of two."""
    origin: Array
    """World (x, y) of cell (0, 0)'s centre. Shape: (2,)."""
    inv_cell: Array
    """1 / cell, 1/metres. Shape: ()."""
    dims: Array
    """Cells along x and y. Shape: (2,) int32."""


@dataclass(frozen=True)
class TerrainLayers:
    """Walkable surfaces of a scene per cell (host side, numpy), and their connectivity."""

    origin: np.ndarray
    """World (x, y) of cell (0, 0)'s centre. Shape: (2,)."""
    cell: float
    height: np.ndarray = field(repr=False)
    """Surface heights per cell, ascending, NaN where none. Shape: (ny, nx, LAYERS)."""
    label: np.ndarray = field(repr=False)
    """Connected component of each surface (-1 where none). Shape: (ny, nx, LAYERS)."""
    steep: np.ndarray = field(repr=False)
    """Incline of the steepest refused slope over each cell, degrees (0 where none). Shape: (ny, nx)."""
    max_rise: float
    max_incline_deg: float
    stats: dict

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape[:2]

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """Integer cell (ix, iy) of world points (unclipped). Shape: (..., 2)."""
        return np.floor((np.asarray(xy, float)[..., :2] - self.origin) / self.cell + 0.5).astype(
            np.int64
        )


def _incline_deg(p: Primitive) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(p.normal[2])))))


def _raster(
    p: Primitive, origin: np.ndarray, cell: float, shape, grow: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Flat cell indices inside ``p``'s boundary (grown by ``grow``, default half a cell) and
    the plane's height at their centres."""
    import shapely
    from shapely.geometry import Polygon

    ny, nx = shape
    world = p.boundary_world()
    grow = 0.5 * cell if grow is None else grow
    lo = np.floor((world[:, :2].min(0) - grow - origin) / cell).astype(int) - 1
    hi = np.ceil((world[:, :2].max(0) + grow - origin) / cell).astype(int) + 1
    lo, hi = np.maximum(lo, 0), np.minimum(hi, [nx - 1, ny - 1])
    if np.any(hi < lo):
        return np.zeros(0, np.int64), np.zeros(0)
    ix, iy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    xy = origin + cell * np.stack([ix.ravel(), iy.ravel()], axis=1)
    # Plane coordinates of the cell centres' vertical projections onto the plane.
    b = p.basis  # (2, 3)
    a = b[:, :2].T  # (2, 2): xy = c.xy + a @ uv
    uv = np.linalg.solve(a, (xy - p.centroid[:2]).T).T
    region = Polygon(p.boundary).buffer(grow)
    inside = shapely.contains_xy(region, uv[:, 0], uv[:, 1])
    z = p.centroid[2] + uv[inside] @ b[:, 2]
    return (iy.ravel()[inside] * nx + ix.ravel()[inside]).astype(np.int64), z


def build_terrain(
    primitives: list[Primitive],
    *,
    cell: float = 0.05,
    max_rise: float = 0.2,
    max_incline_deg: float = 12.0,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> TerrainLayers:
    """The walkable surfaces of a scene's primitives and their connectivity (module docstring).

    ``bounds`` (xy min, xy max) limits the grid (default: the walkable primitives' extent).
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    if not (cell > 0 and math.isfinite(cell)):
        raise ValueError(f"terrain cell must be a positive number of metres, got {cell!r}")
    if not (max_rise >= 0 and math.isfinite(max_rise)):
        raise ValueError(f"max_rise must be a non-negative number of metres, got {max_rise!r}")
    if not (0 <= max_incline_deg < STEEP_DEG):
        raise ValueError(f"max_incline_deg must lie in [0, {STEEP_DEG}), got {max_incline_deg!r}")
    t0 = time.perf_counter()
    walk, steep = [], []
    for p in primitives:
        if len(p.boundary) < 3 or float(np.min(p.extents)) < MIN_FOOT_EXTENT:
            continue
        inc = _incline_deg(p)
        if inc <= max_incline_deg:
            walk.append(p)
        elif inc <= STEEP_DEG:
            steep.append((p, inc))
    if bounds is None:
        corners = [p.boundary_world()[:, :2] for p in walk + [s for s, _ in steep]]
        if corners:
            allc = np.concatenate(corners)
            bounds = (allc.min(0) - cell, allc.max(0) + cell)
        else:
            bounds = (np.zeros(2), np.zeros(2))
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    nx, ny = (np.maximum(np.ceil((hi - lo) / cell).astype(int), 0) + 1).tolist()
    origin = lo
    cells, zs = [], []
    for p in walk:
        c, z = _raster(p, origin, cell, (ny, nx))
        cells.append(c)
        zs.append(z)
    height = np.full((ny * nx, LAYERS), np.nan)
    if cells:
        c, z = np.concatenate(cells), np.concatenate(zs)
        order = np.lexsort((z, c))
        c, z = c[order], z[order]
        # One surface per (cell, height within MERGE of the previous surface kept there).
        new_cell = np.r_[True, c[1:] != c[:-1]]
        keep = new_cell | (np.r_[np.inf, np.diff(z)] >= MERGE)
        c, z, new_cell = c[keep], z[keep], new_cell[keep]
        first = np.maximum.accumulate(np.where(np.r_[True, c[1:] != c[:-1]], np.arange(len(c)), 0))
        rank = np.arange(len(c)) - first
        ok = rank < LAYERS
        height[c[ok], rank[ok]] = z[ok]
    height = height.reshape(ny, nx, LAYERS)
    label = _components(height, max_rise, sparse, connected_components)
    steep_map = np.zeros(ny * nx)
    for p, inc in steep:
        c, _ = _raster(p, origin, cell, (ny, nx))
        steep_map[c] = np.maximum(steep_map[c], inc)
    stats = {
        "terrain_s": time.perf_counter() - t0,
        "terrain_cells": int(np.isfinite(height).sum()),
        "terrain_surfaces": len(walk),
        "terrain_cell": float(cell),
    }
    return TerrainLayers(
        origin=origin,
        cell=float(cell),
        height=height,
        label=label,
        steep=steep_map.reshape(ny, nx),
        max_rise=float(max_rise),
        max_incline_deg=float(max_incline_deg),
        stats=stats,
    )


# A hand leans on a surface from walkable ground within this of its boundary, at least this
# far below it (metres).
_STAND_REACH = 0.6
_STAND_BELOW = 0.25


def ground_below(layers: TerrainLayers, primitives: list[Primitive], default: float) -> np.ndarray:
    """Height of the walkable ground a robot leaning on each primitive stands on: the highest
    walkable surface within ``_STAND_REACH`` of the primitive's boundary and at least
    ``_STAND_BELOW`` below it (a landing for a table standing on it), else ``default`` (the
    floor). Planes steeper than 45 degrees get ``default``. Shape: (K,)."""
    out = np.full(len(primitives), float(default))
    ny, nx = layers.shape
    if ny * nx == 0:
        return out
    flat = layers.height.reshape(ny * nx, -1)
    for k, p in enumerate(primitives):
        if abs(float(p.normal[2])) < math.cos(math.radians(45.0)) or len(p.boundary) < 3:
            continue
        cells, _ = _raster(p, layers.origin, layers.cell, (ny, nx), grow=_STAND_REACH)
        if len(cells) == 0:
            continue
        h = flat[cells]
        h = h[np.isfinite(h) & (h <= float(p.centroid[2]) - _STAND_BELOW)]
        if len(h):
            out[k] = max(float(default), float(h.max()))
    return out


def _components(height: np.ndarray, max_rise: float, sparse, connected_components) -> np.ndarray:
    """Component label of each surface: surfaces in cells within BRIDGE of each other whose
    heights differ by at most ``max_rise`` (and, on one cell, ``max_rise`` too) are joined."""
    ny, nx, nl = height.shape
    ids = np.arange(ny * nx * nl).reshape(ny, nx, nl)
    have = np.isfinite(height)
    rows, cols = [], []
    offsets = [
        (dy, dx)
        for dy in range(0, BRIDGE + 1)
        for dx in range(-BRIDGE, BRIDGE + 1)
        if (dy, dx) > (0, 0) and dy * dy + dx * dx <= BRIDGE * BRIDGE
    ]
    for dy, dx in offsets:
        ya, yb = slice(0, ny - dy), slice(dy, ny)
        xa = slice(max(0, -dx), nx - max(0, dx))
        xb = slice(max(0, dx), nx - max(0, -dx))
        ha, hb = height[ya, xa], height[yb, xb]
        for la in range(nl):
            for lb in range(nl):
                ok = np.abs(ha[..., la] - hb[..., lb]) <= max_rise  # NaN compares False
                if ok.any():
                    rows.append(ids[ya, xa, la][ok])
                    cols.append(ids[yb, xb, lb][ok])
    n = ids.size
    if rows:
        r, c = np.concatenate(rows), np.concatenate(cols)
    else:
        r = c = np.zeros(0, np.int64)
    graph = sparse.coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(n, n)).tocsr()
    _, lab = connected_components(graph, directed=False)
    return np.where(have, lab.reshape(ny, nx, nl), -1).astype(np.int32)


@dataclass(frozen=True)
class TaskTerrain:
    """The walkable region of one task (the component under its start), host and kernel forms."""

    layers: TerrainLayers = field(repr=False)
    component: int
    """Label of the start's component (-1 when no walkable ground lies near the start)."""
    height: np.ndarray = field(repr=False)
    """Walkable height per cell (NaN where none). Shape: (ny, nx)."""
    swing: np.ndarray = field(repr=False)
    """Highest walkable height within SWING_REACH of each cell (NaN where none). Shape: (ny, nx)."""
    start_z: float
    """Walkable height at the start (NaN when none)."""
    map: TerrainMap = field(repr=False)

    def at(self, xy: np.ndarray, channel: int = 0) -> np.ndarray:
        """Height under world points ``xy`` (..., >=2), NaN off the region; as the kernel reads
        it (float32 cell arithmetic). Shape: (...)."""
        return terrain_height_np(self.map, xy, channel)


# The start's component: the lowest surface of the nearest cell with walkable ground within this.
_START_REACH = 0.3


def task_terrain(layers: TerrainLayers, start_xy: np.ndarray) -> TaskTerrain:
    """The component under ``start_xy`` flattened to one height per cell (module docstring)."""
    from scipy import ndimage

    ny, nx = layers.shape
    comp = -1
    if ny * nx > 0:
        ixy = layers.cell_of(np.asarray(start_xy, float)[:2])
        r = int(math.ceil(_START_REACH / layers.cell))
        best = None
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                x, y = ixy[0] + dx, ixy[1] + dy
                d2 = dx * dx + dy * dy
                if 0 <= x < nx and 0 <= y < ny and d2 * layers.cell**2 <= _START_REACH**2:
                    if np.isfinite(layers.height[y, x, 0]) and (best is None or d2 < best[0]):
                        best = (d2, x, y)
        if best is not None:
            comp = int(layers.label[best[2], best[1], 0])
    mine = layers.label == comp
    if comp >= 0 and mine.any():
        h = np.where(mine, layers.height, -np.inf).max(axis=2)
        h = np.where(np.isfinite(h), h, np.nan)
        size = 2 * int(round(SWING_REACH / layers.cell)) + 1
        top = ndimage.maximum_filter(
            np.nan_to_num(h, nan=-np.inf), size=size, mode="constant", cval=-np.inf
        )
        top = np.where(np.isfinite(top), top, np.nan)
    else:
        h = np.full((ny, nx), np.nan)
        top = h.copy()
    rows = max(_MIN_ROWS, 1 << max(0, (ny * nx - 1)).bit_length())
    values = np.full((rows, 2), np.nan, np.float32)
    values[: ny * nx, 0] = h.reshape(-1)
    values[: ny * nx, 1] = top.reshape(-1)
    tmap = TerrainMap(
        values=jnp.asarray(values),
        origin=jnp.asarray(layers.origin, jnp.float32),
        inv_cell=jnp.asarray(1.0 / layers.cell, jnp.float32),
        dims=jnp.asarray([nx, ny], jnp.int32),
    )
    out = TaskTerrain(
        layers=layers, component=comp, height=h, swing=top, start_z=math.nan, map=tmap
    )
    z = float(out.at(np.asarray(start_xy, float)[:2]))
    if not math.isfinite(z) and comp >= 0 and best is not None:
        z = float(layers.height[best[2], best[1], 0])
    return TaskTerrain(layers=layers, component=comp, height=h, swing=top, start_z=z, map=tmap)


def empty_terrain() -> TerrainMap:
    """A map without walkable ground (every lookup reads NaN)."""
    return TerrainMap(
        values=jnp.full((_MIN_ROWS, 2), jnp.nan, jnp.float32),
        origin=jnp.zeros(2, jnp.float32),
        inv_cell=jnp.asarray(20.0, jnp.float32),
        dims=jnp.asarray([0, 0], jnp.int32),
    )


def terrain_height(tmap: TerrainMap, xy: Array, channel: int = 0) -> Array:
    """Walkable height (channel 0) or swing height (channel 1) under points ``xy`` (..., >=2):
    the nearest cell's value, NaN off the map. Jittable, float32. Shape: (...)."""
    g = (xy[..., :2].astype(jnp.float32) - tmap.origin) * tmap.inv_cell + 0.5
    i = jnp.floor(g).astype(jnp.int32)
    inside = jnp.all((i >= 0) & (i < tmap.dims), axis=-1) & jnp.all(jnp.isfinite(g), axis=-1)
    row = jnp.where(inside, i[..., 1] * tmap.dims[0] + i[..., 0], 0)
    return jnp.where(inside, tmap.values[row, channel], jnp.nan)


def terrain_height_np(tmap: TerrainMap, xy: np.ndarray, channel: int = 0) -> np.ndarray:
    """:func:`terrain_height` in numpy with the kernel's float32 cell arithmetic (the reference
    planner reads the same cells)."""
    values = np.asarray(tmap.values)
    origin = np.asarray(tmap.origin, np.float32)
    inv = np.float32(tmap.inv_cell)
    dims = np.asarray(tmap.dims)
    g = (np.asarray(xy)[..., :2].astype(np.float32) - origin) * inv + np.float32(0.5)
    with np.errstate(invalid="ignore"):
        i = np.floor(g).astype(np.int64)
    inside = np.all((i >= 0) & (i < dims), axis=-1) & np.all(np.isfinite(g), axis=-1)
    row = np.where(inside, i[..., 1] * dims[0] + i[..., 0], 0)
    return np.where(inside, values[row, channel], np.nan).astype(np.float32)


# A path is blocked where its band (the feet's lane, half this wide) has no walkable ground
# over at least this length: a foot cannot bridge it.
_BAND = 0.15
_GAP = 0.3
# Surfaces of another region count as a step in the way up to this far above or below the
# path's ground (knee height: a table top over the feet's lane is no step), metres, when their
# region holds at least this much walkable area (a landing, a flight; a crate's top is an
# obstacle, which the body's collision test meets), square metres.
_GROUND_REACH = 0.5
_STEP_AREA = 1.0


def blockage(terrain: TaskTerrain, course, distance: float):
    """Where walkable ground along the path ``course`` (an afford_jax.path.Path) ends, and why:
    ``(s, kind, reason)`` (kind ``"rise"``, ``"drop"``, ``"slope"`` or ``"gap"``, ``s`` its arc
    length) for the first place
    in the feet's lane (``_BAND`` either side of the path) where the start's region has no
    ground for ``_GAP``, where another region's surface lies more than ``max_rise`` above or
    below it (a step too high, a drop), or where a slope steeper than ``max_incline_deg`` lies;
    ``None`` when there is none up to ``distance``."""
    lay = terrain.layers
    step = 0.5 * lay.cell
    s = np.arange(0.0, distance + step, step)
    lat = np.linspace(-_BAND, _BAND, 7)
    centre, heading = course.frame(s)
    left = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)  # (S, 2)
    xy = centre[:, None, :] + lat[None, :, None] * left[:, None, :]
    h = terrain.at(xy).astype(float)  # (S, 7)
    ny, nx = lay.shape
    ij = lay.cell_of(xy)
    inside = (ij[..., 0] >= 0) & (ij[..., 0] < nx) & (ij[..., 1] >= 0) & (ij[..., 1] < ny)
    ix, iy = np.where(inside, ij[..., 0], 0), np.where(inside, ij[..., 1], 0)
    lab = lay.label[iy, ix]  # (S, 7, LAYERS)
    area = (
        np.bincount(lay.label[lay.label >= 0].ravel()) * lay.cell**2
        if (lay.label >= 0).any()
        else np.zeros(1)
    )
    big = (lab >= 0) & (area[np.maximum(lab, 0)] >= _STEP_AREA)
    other = np.where(
        inside[..., None] & big & (lab != terrain.component), lay.height[iy, ix], np.nan
    )
    steep = np.where(inside, lay.steep[iy, ix], 0.0).max(axis=1)  # (S,)
    z = terrain.start_z
    where = lambda i: f"{s[i]:.2f} m along the path"  # noqa: E731
    run = 0
    for i in range(len(s)):
        row = h[i][np.isfinite(h[i])]
        if len(row):
            z, run = float(row.max()), 0
        else:
            run += 1
        dz = other[i][np.isfinite(other[i])] - z
        dz = dz[np.abs(dz) > lay.max_rise]
        if len(dz) and abs(dz).min() < _GROUND_REACH:  # ground the legs meet: a step, a drop
            k = int(np.argmin(np.abs(dz)))
            kind = "rises" if dz[k] > 0 else "drops"
            return (
                float(s[i]),
                ("rise" if dz[k] > 0 else "drop"),
                (
                    f"the ground {kind} {abs(dz[k]):.3f} m at {where(i)}: steps of at most "
                    f"max_rise={lay.max_rise:.3f} m can be climbed"
                ),
            )
        if steep[i] > 0:
            return (
                float(s[i]),
                "slope",
                (
                    f"the ground at {where(i)} is inclined {steep[i]:.0f} deg: slopes of at most "
                    f"max_incline_deg={lay.max_incline_deg:.0f} can be walked"
                ),
            )
        if run * step >= _GAP:
            i0 = i - run + 1
            return (
                float(s[i0]),
                "gap",
                (
                    f"no walkable ground seen at {where(i0)} (a gap, or ground the capture did not see)"
                ),
            )
    return None
