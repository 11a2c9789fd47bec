"""Primitives as padded arrays, and the signed distance to a boundary polygon.

:func:`pack_primitives` turns a list of host :class:`~afford_jax.scene.Primitive`
into one :class:`PrimitiveArrays` pytree: primitives padded to a power-of-two
bucket ``K``, boundary polygons padded to a power-of-two number of edges ``E``
(simplified when longer than ``max_edges``), non-finite geometry replaced by
zeros and flagged invalid. The polygon kernels carry explicit leading batch
axes.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax.scene._primitive import Primitive

# Distance used for padded edges: far beyond any scene, finite so that gradients stay finite.
_FAR = 1e6


def next_pow2(n: int, minimum: int = 1) -> int:
    """Smallest power of two >= max(n, minimum)."""
    n = max(int(n), int(minimum), 1)
    return 1 << (n - 1).bit_length()


@jdc.pytree_dataclass
class PrimitiveArrays:
    """Planar primitives padded to a static bucket (host-built, kernel-read)."""

    normal: jax.Array
    """Unit plane normals (zeros where invalid). Shape: (K, 3)."""
    centroid: jax.Array
    """Plane origins. Shape: (K, 3)."""
    basis: jax.Array
    """In-plane axes u, v as rows. Shape: (K, 2, 3)."""
    vertices: jax.Array
    """Counter-clockwise boundary vertices in plane coordinates, padded by repeating the last. Shape: (K, E, 2)."""
    edge_mask: jax.Array
    """True for real edges (vertex i to i + 1, closing edge included). Shape: (K, E)."""
    area: jax.Array
    """Boundary polygon area, m^2. Shape: (K,)."""
    extent: jax.Array
    """Longest side of the oriented bounding rectangle, m. Shape: (K,)."""
    valid: jax.Array
    """True for real primitives with finite geometry. Shape: (K,)."""
    floor_z: jax.Array
    """Height of the floor: the lowest horizontal primitive of >= 1 m^2 (else the lowest horizontal, else 0). Shape: ()."""
    ground_z: jax.Array
    """Height of the ground a robot using each primitive stands on (the effectors' working
    height band is measured from it); ``floor_z`` unless given. Shape: (K,)."""


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _simplify(poly: np.ndarray, max_edges: int) -> np.ndarray:
    """Reduce a polygon to at most ``max_edges`` vertices (shapely simplification, then subsampling)."""
    if len(poly) <= max_edges:
        return poly
    try:
        from shapely.geometry import Polygon

        shape = Polygon(poly)
        tol = 1e-3
        for _ in range(20):
            simple = shape.simplify(tol, preserve_topology=True)
            if simple.geom_type == "Polygon" and len(simple.exterior.coords) - 1 <= max_edges:
                return np.asarray(simple.exterior.coords, dtype=np.float64)[:-1]
            tol *= 2.0
    except Exception:  # noqa: BLE001 - an invalid polygon falls back to subsampling
        pass
    keep = np.linspace(0, len(poly), max_edges, endpoint=False).astype(int)
    return poly[keep]


def _finite(*arrays: np.ndarray) -> bool:
    return all(np.all(np.isfinite(a)) for a in arrays)


def pack_primitives(
    primitives: Sequence[Primitive],
    max_edges: int = 64,
    ground_z: Sequence[float] | np.ndarray | None = None,
) -> PrimitiveArrays:
    """Pad ``primitives`` into a :class:`PrimitiveArrays` (K and E bucketed to powers of two)."""
    if max_edges < 3:
        raise ValueError(f"max_edges must be >= 3, got {max_edges}")
    prims = list(primitives)
    for i, p in enumerate(prims):
        if not isinstance(p, Primitive):
            raise ValueError(f"primitives[{i}] is a {type(p).__name__}, not a scene Primitive")
    polys: list[np.ndarray] = []
    for p in prims:
        poly = np.asarray(p.boundary, dtype=np.float64).reshape(-1, 2)
        poly = poly[np.all(np.isfinite(poly), axis=1)]
        if len(poly) >= 3 and _polygon_area(poly) < 0:
            poly = poly[
                ::-1
            ]  # kernels assume counter-clockwise (outward normal to the right of an edge)
        polys.append(_simplify(poly, max_edges))
    k = next_pow2(len(prims))
    e = min(next_pow2(max((len(q) for q in polys), default=4), 4), next_pow2(max_edges))
    normal = np.zeros((k, 3), np.float32)
    centroid = np.zeros((k, 3), np.float32)
    basis = np.zeros((k, 2, 3), np.float32)
    verts = np.zeros((k, e, 2), np.float32)
    emask = np.zeros((k, e), bool)
    area = np.zeros(k, np.float32)
    extent = np.zeros(k, np.float32)
    valid = np.zeros(k, bool)
    for i, (p, poly) in enumerate(zip(prims, polys, strict=False)):
        n = np.asarray(p.normal, np.float64).reshape(3)
        c = np.asarray(p.centroid, np.float64).reshape(3)
        b = np.asarray(p.basis, np.float64).reshape(2, 3)
        ext = np.asarray(p.extents, np.float64).reshape(-1)
        nn = np.linalg.norm(n) if _finite(n) else 0.0
        if not _finite(c, b, ext) or nn < 1e-9 or len(poly) < 1:
            continue  # stays invalid: zeros everywhere, never sampled, belief "no affordance"
        normal[i] = n / nn
        centroid[i] = c
        basis[i] = b
        m = len(poly)
        verts[i, :m] = poly
        verts[i, m:] = poly[-1]
        emask[i, :m] = m >= 2
        area[i] = abs(_polygon_area(poly)) if m >= 3 else 0.0
        extent[i] = float(np.max(ext)) if ext.size else 0.0
        valid[i] = True
    horizontal = valid & (normal[:, 2] > 0.95)
    big = horizontal & (area >= 1.0)
    pick = big if big.any() else horizontal
    floor_z = float(centroid[pick, 2].min()) if pick.any() else 0.0
    ground = np.full(k, floor_z, np.float32)
    if ground_z is not None:
        g = np.asarray(ground_z, np.float64).reshape(-1)
        if g.shape != (len(prims),) or not np.all(np.isfinite(g)):
            raise ValueError(
                f"ground_z must be one finite height per primitive ({len(prims)}), got {g.shape}"
            )
        ground[: len(prims)] = g
    return PrimitiveArrays(
        normal=jnp.asarray(normal),
        centroid=jnp.asarray(centroid),
        basis=jnp.asarray(basis),
        vertices=jnp.asarray(verts),
        edge_mask=jnp.asarray(emask),
        area=jnp.asarray(area),
        extent=jnp.asarray(extent),
        valid=jnp.asarray(valid),
        floor_z=jnp.asarray(floor_z, jnp.float32),
        ground_z=jnp.asarray(ground, jnp.float32),
    )


def polygon_signed_distance(
    uv: jax.Array, vertices: jax.Array, edge_mask: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Signed distance of points to their polygon's boundary (> 0 inside), and the nearest edge's outward normal.

    ``uv`` (B, 2), ``vertices`` (B, E, 2) counter-clockwise, ``edge_mask`` (B, E).
    Returns ``(sd (B,), normal (B, 2))``. Inside-ness is the crossing-number
    test; a polygon without real edges gives ``-1e6`` (far outside) and a zero
    normal; a zero-length edge has a zero normal.
    """
    a = vertices
    b = jnp.roll(vertices, -1, axis=-2)
    # The closing edge of a padded polygon runs from the last real vertex back to vertex 0.
    n_real = jnp.sum(edge_mask, axis=-1)
    last = jnp.clip(n_real - 1, 0, vertices.shape[-2] - 1)
    idx = jnp.arange(vertices.shape[-2])
    is_last = idx[None, :] == last[:, None]
    b = jnp.where(is_last[..., None], vertices[:, :1, :], b)
    p = uv[:, None, :]
    ab = b - a
    len2 = jnp.sum(ab * ab, axis=-1)
    ok_len = len2 > 1e-20
    t = jnp.sum((p - a) * ab, axis=-1) / jnp.where(ok_len, len2, 1.0)
    t = jnp.where(ok_len, jnp.clip(t, 0.0, 1.0), 0.0)
    closest = a + t[..., None] * ab
    d2 = jnp.sum((p - closest) ** 2, axis=-1)
    d2 = jnp.where(edge_mask, d2, _FAR * _FAR)
    k = jnp.argmin(d2, axis=-1)
    d2min = jnp.take_along_axis(d2, k[:, None], axis=-1)[:, 0]
    pos = d2min > 0
    dist = jnp.where(pos, jnp.sqrt(jnp.where(pos, d2min, 1.0)), 0.0)
    # Crossing number: edges straddling the horizontal line through p, crossed to the right of p.
    ay, by = a[..., 1], b[..., 1]
    straddle = (ay > p[..., 1]) != (by > p[..., 1])
    dy = jnp.where(straddle, by - ay, 1.0)
    x_cross = a[..., 0] + (p[..., 1] - ay) * (b[..., 0] - a[..., 0]) / dy
    crossings = jnp.sum(straddle & (p[..., 0] < x_cross) & edge_mask, axis=-1)
    inside = (crossings % 2) == 1
    sd = jnp.where(inside, dist, -dist)
    # Outward normal of a counter-clockwise edge (dx, dy) is (dy, -dx) / |edge|.
    abk = jnp.take_along_axis(ab, k[:, None, None], axis=-2)[:, 0, :]
    lk = jnp.take_along_axis(len2, k[:, None], axis=-1)[:, 0]
    okk = lk > 1e-20
    inv = 1.0 / jnp.sqrt(jnp.where(okk, lk, 1.0))
    normal = jnp.where(
        okk[:, None], jnp.stack([abk[:, 1], -abk[:, 0]], axis=-1) * inv[:, None], 0.0
    )
    return sd, normal


def _edge_tables(
    vertices: jax.Array, edge_mask: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array]:
    """Per-primitive edge start, end's y, direction, squared length and outward normal.
    Shapes: (K, E, 2) / (K, E)."""
    a = vertices
    n_real = jnp.sum(edge_mask, axis=-1)
    last = jnp.clip(n_real - 1, 0, vertices.shape[-2] - 1)
    is_last = jnp.arange(vertices.shape[-2])[None, :] == last[:, None]
    b = jnp.where(is_last[..., None], vertices[:, :1, :], jnp.roll(vertices, -1, axis=-2))
    ab = b - a
    len2 = jnp.sum(ab * ab, axis=-1)
    ok = len2 > 1e-20
    inv = 1.0 / jnp.sqrt(jnp.where(ok, len2, 1.0))
    normal = jnp.where(
        ok[..., None], jnp.stack([ab[..., 1], -ab[..., 0]], axis=-1) * inv[..., None], 0.0
    )
    return a, b[..., 1], ab, len2, normal


def polygon_signed_distance_by_id(
    uv: jax.Array, pid: jax.Array, vertices: jax.Array, edge_mask: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """As :func:`polygon_signed_distance` for points ``uv (B, 2)`` on primitives ``pid (B,)`` of the tables ``(K, E, 2)``.

    Loops over the E edges (``lax.fori_loop``) gathering one edge per point per
    step, so no ``(B, E, 2)`` intermediate is built: the fast path for the
    million-sample kernel.
    """
    a, b_y, ab, len2, normal = _edge_tables(vertices, edge_mask)
    x, y = uv[:, 0], uv[:, 1]

    def step(e, carry):
        best, nx, ny, crossings = carry
        ax, ay = a[pid, e, 0], a[pid, e, 1]
        dx, dy = ab[pid, e, 0], ab[pid, e, 1]
        l2 = len2[pid, e]
        real = edge_mask[pid, e]
        ok = l2 > 1e-20
        t = ((x - ax) * dx + (y - ay) * dy) / jnp.where(ok, l2, 1.0)
        t = jnp.where(ok, jnp.clip(t, 0.0, 1.0), 0.0)
        d2 = (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2
        d2 = jnp.where(real, d2, _FAR * _FAR)
        closer = d2 < best
        # The end's own y, not ay + dy: a vertex on the line through a point must read the same
        # for both its edges, or the crossing count breaks (float32 rounding of ay + dy).
        by = b_y[pid, e]
        straddle = (ay > y) != (by > y)
        x_cross = ax + (y - ay) * dx / jnp.where(straddle, dy, 1.0)
        crossings = crossings + (straddle & (x < x_cross) & real).astype(jnp.int32)
        return (
            jnp.where(closer, d2, best),
            jnp.where(closer, normal[pid, e, 0], nx),
            jnp.where(closer, normal[pid, e, 1], ny),
            crossings,
        )

    init = (
        jnp.full(x.shape, _FAR * _FAR, x.dtype),
        jnp.zeros_like(x),
        jnp.zeros_like(x),
        jnp.zeros(x.shape, jnp.int32),
    )
    best, nx, ny, crossings = jax.lax.fori_loop(0, vertices.shape[1], step, init)
    pos = best > 0
    dist = jnp.where(pos, jnp.sqrt(jnp.where(pos, best, 1.0)), 0.0)
    sd = jnp.where((crossings % 2) == 1, dist, -dist)
    return sd, jnp.stack([nx, ny], axis=-1)
