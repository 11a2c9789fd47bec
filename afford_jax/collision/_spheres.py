"""The robot's collision model: spheres per link, fitted to the URDF's collision geometry.

Fitting (host, numpy and scipy, once per robot). Every ``<collision>`` of a link (mesh, box,
cylinder or sphere, with its ``<origin>`` and mesh ``scale``; ``package://`` paths resolved
against the installed package the URDF lives in) becomes solids in the link's frame: each
watertight component of a mesh is a solid; any other component stands for its convex hull
(or, if that is flat, for a sheet). Two bounds make the fit correct by construction:

* Protrusion. A candidate centre is a grid point inside a solid (exact winding number along
  +z per grid column) and its radius is its exact distance to the solid's surface plus
  ``tolerance``: the sphere lies within ``tolerance`` of the solid.
* Coverage. Surface samples are the corners of the triangles left by bisecting longest edges
  until every surface point is within ``h = tolerance / (3 sqrt 3)`` of a sample; a sample
  counts as covered by a sphere within ``radius + tolerance - h`` of its centre, so that once
  every sample is covered, no surface point lies more than ``tolerance`` outside the union.

The candidates kept are those near the medial axis (a grid point whose ball lies, but for half
a pitch, inside a neighbour's is dropped). A lazy greedy set cover picks the spheres (most
newly covered samples first, ties to the lower index); samples that no inner candidate covers
(features thinner than the grid) get spheres of radius ``tolerance`` centred on them; last,
spheres whose samples all lie in others are dropped. A link with the same single element as
an earlier link up to a mirroring scale (Talos's right limbs) gets the earlier fit, mirrored.
Every step is deterministic: the same URDF and meshes give bit-identical spheres.

Cache. A fit is kept in-process and on disk (``$AFFORD_JAX_SPHERE_CACHE``, default
``~/.cache/afford_jax/spheres``; ``off`` disables it) as an ``.npz`` keyed by a hash of the
URDF's bytes, the collision mesh files' bytes, the fitting parameters and
:data:`FITTER_VERSION`. A cache folder that cannot be used gives a warning and a fit in memory.

Groups, distal spheres and self-collision pairs. A sphere's group is its body part: 1 left
arm, 2 right arm, 3 left leg, 4 right leg when its link lies at or below the child link of the
first joint of the LH, RH, LF or RF chain, else 0 (torso, pelvis, head). A sphere is distal
for an end effector when its link lies in the subtree of the end-effector link's rigid body
(the links joined to ``robot.ee_link`` by fixed joints: Talos's sole frame carries no geometry,
its ankle link does). Self-collision pairs join spheres of different groups, arm-torso,
arm-arm, arm-leg and leg-leg (not leg-torso: the hips sit in the pelvis), never of adjacent
links (parent and child after merging links joined by fixed joints), and never two spheres
that overlap (``distance < r_i + r_j``) in the neutral pose: those touch by design, as an upper
arm sphere against the shoulder. :func:`drop_overlapping_pairs` also drops the pairs that
overlap in other known-good configurations (the planner's pose vocabulary).

Kernel. :func:`sphere_centers` carries an explicit leading batch axis, like
:func:`afford_jax.robot.fk_links`, whose blocked level-by-level FK it reuses.
"""

from __future__ import annotations

import dataclasses
import hashlib
import heapq
import importlib.util
import json
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, cast

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import ConvexHull, QhullError, cKDTree

from afford_jax._identity_cache import derived
from afford_jax._jit import KernelJit
from afford_jax.robot._arrays import RobotArrays
from afford_jax.robot._fk import batch_blocks, levels_fk, pad_batch
from afford_jax.robot._profile import EE_NAMES
from afford_jax.robot._urdf import FIXED, parse_urdf, rpy_matrix

FITTER_VERSION = 1
"""Bump when the fit changes: it is part of every cache key."""
TORSO, LEFT_ARM, RIGHT_ARM, LEFT_LEG, RIGHT_LEG = 0, 1, 2, 3, 4
# Body-part pairs checked for self-collision (arm-torso, arm-arm, arm-leg, leg-leg).
CHECKED_GROUPS = frozenset({(0, 1), (0, 2), (1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4)})
_GAP = 1.0 / (3.0 * np.sqrt(3.0))  # surface points are this fraction of the tolerance from a sample
_MAX_GRID = 40_000  # grid points per solid's bounding box (the pitch grows to keep it)
_DOMINANCE = 0.5  # a candidate inside a neighbour's ball but for this many pitches is dropped
_THIN_CELLS = 4.0  # grid pitch at most the solid's smallest extent / this
_PITCH = 0.5  # and at most this fraction of the tolerance (unless the grid cap needs more)
_MIN_PITCH = 0.15  # but at least this fraction (thinner parts get surface-centred spheres)
_CYLINDER_SECTIONS = 256  # the polygon is within 8e-5 r of the circle
_SPHERE_SUBDIVISIONS = 4  # the icosphere is within 3e-4 r of the sphere
_MARGIN = 1e-5  # m kept below the tolerance, for float32 rounding of centres and radii
_POSE_CHUNK = 64  # poses per FK call when dropping pairs


@jdc.pytree_dataclass
class RobotSpheres:
    """The robot's collision spheres, their body parts and the sphere pairs checked for self-collision."""

    link: jax.Array
    """Link of each sphere, an index into ``robot.link_names`` (the fk_links order). Shape: (Ns,)."""
    center: jax.Array
    """Centre of each sphere in its link's frame (float32). Shape: (Ns, 3)."""
    radius: jax.Array
    """Radius of each sphere (float32). Shape: (Ns,)."""
    group: jax.Array
    """Body part: 0 torso/pelvis/head, 1 left arm, 2 right arm, 3 left leg, 4 right leg. Shape: (Ns,)."""
    distal: jax.Array
    """Whether the sphere belongs to the hand or foot of LH, RH, LF, RF (EE_NAMES order). Shape: (Ns, 4)."""
    pairs: jax.Array
    """Sphere index pairs ``i < j`` checked for self-collision (int32). Shape: (Np, 2)."""
    link_names: jdc.Static[tuple[str, ...]]
    """Link name of each sphere, for messages. Length: Ns."""
    tolerance: jdc.Static[float]
    """Fitting tolerance in metres (coverage and protrusion bound). Shape: ()."""

    @property
    def n_spheres(self) -> int:
        return int(self.radius.shape[0])


# ----- URDF collision geometry -----


@dataclasses.dataclass(frozen=True)
class _Collision:
    """One ``<collision>`` element: its link, geometry and link <- geometry transform."""

    link: str
    kind: str  # "mesh", "box", "cylinder", "sphere"
    params: tuple  # mesh: (path, scale (3,)); box: size (3,); cylinder: (radius, length); sphere: (radius,)
    origin: np.ndarray  # (4, 4)


def _numbers(text: str | None, n: int, default: float, what: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError as exc:
        raise ValueError(f"URDF collision: {what} = {text!r} is not {n} numbers") from exc
    if len(vals) != n or not all(np.isfinite(vals)):
        raise ValueError(f"URDF collision: {what} = {text!r} is not {n} finite numbers")
    return vals


def _resolve_mesh(filename: str, urdf_path: Path) -> Path:
    """``package://pkg/rest``: ``rest`` under the URDF's ancestor folder named ``pkg`` (or the importable package)."""
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        for base in urdf_path.resolve().parents:
            if base.name == pkg and (base / rest).is_file():
                return base / rest
        spec = importlib.util.find_spec(pkg.replace("-", "_")) if pkg else None
        for location in (spec.submodule_search_locations or []) if spec else []:
            if (Path(location) / rest).is_file():
                return Path(location) / rest
        raise ValueError(f"URDF {urdf_path}: mesh {filename!r} not found under package {pkg!r}")
    path = Path(filename[len("file://") :] if filename.startswith("file://") else filename)
    path = path if path.is_absolute() else urdf_path.parent / path
    if not path.is_file():
        raise ValueError(f"URDF {urdf_path}: mesh {filename!r} not found ({path})")
    return path


def _collisions(urdf_path: Path, urdf_bytes: bytes) -> list[_Collision]:
    """Every ``<collision>`` of the URDF, in document order."""
    out = []
    for link in ET.fromstring(urdf_bytes).findall("link"):
        name = link.get("name", "")
        for k, col in enumerate(link.findall("collision")):
            what = f"link {name!r} collision {k}"
            org = col.find("origin")
            xyz = _numbers(None if org is None else org.get("xyz"), 3, 0.0, f"{what} xyz")
            rpy = _numbers(None if org is None else org.get("rpy"), 3, 0.0, f"{what} rpy")
            origin = np.eye(4)
            origin[:3, :3] = rpy_matrix(np.asarray(rpy))
            origin[:3, 3] = xyz
            geo = col.find("geometry")
            shape = None if geo is None or len(geo) == 0 else geo[0]
            if shape is None:
                raise ValueError(f"URDF {urdf_path}: {what} has no geometry")
            params: tuple[Any, ...]
            if shape.tag == "mesh":
                path = _resolve_mesh(shape.get("filename", ""), urdf_path)
                scale = _numbers(shape.get("scale"), 3, 1.0, f"{what} scale")
                params = (path, scale)
            elif shape.tag == "box":
                params = _numbers(shape.get("size"), 3, 0.0, f"{what} box size")
            elif shape.tag == "cylinder":
                params = (
                    _numbers(shape.get("radius"), 1, 0.0, f"{what} radius")[0],
                    _numbers(shape.get("length"), 1, 0.0, f"{what} length")[0],
                )
            elif shape.tag == "sphere":
                params = _numbers(shape.get("radius"), 1, 0.0, f"{what} radius")
            else:
                raise ValueError(
                    f"URDF {urdf_path}: {what} has geometry <{shape.tag}>; supported: mesh, box, cylinder, sphere"
                )
            if (
                shape.tag != "mesh" and min(cast(tuple[float, ...], params)) <= 0
            ):  # placeholders (ARMAR-4: radius 0)
                continue
            out.append(_Collision(name, shape.tag, params, origin))
    return out


def link_collision_meshes(urdf_path: str | Path) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """Per link: the triangle meshes of its ``<collision>`` elements in the link frame, as
    ``(vertices (V, 3) float64, faces (F, 3) int64)``, in document order (links without
    collision geometry are absent)."""
    path = Path(urdf_path)
    by_link: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for col in _collisions(path, path.read_bytes()):
        by_link.setdefault(col.link, []).append(_geometry_mesh(col))
    return by_link


def _geometry_mesh(col: _Collision) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) in the link frame and faces (F, 3) of one collision element."""
    import trimesh

    if col.kind == "mesh":
        path, scale = col.params
        mesh = trimesh.load(str(path), force="mesh", process=True)
        assert isinstance(mesh, trimesh.Trimesh)  # force="mesh"
        v = np.asarray(mesh.vertices, np.float64) * np.asarray(scale)
        f = np.asarray(mesh.faces, np.int64)
    else:
        if col.kind == "box":
            mesh = trimesh.creation.box(extents=col.params)
        elif col.kind == "cylinder":
            r, length = col.params
            mesh = trimesh.creation.cylinder(radius=r, height=length, sections=_CYLINDER_SECTIONS)
        else:
            mesh = trimesh.creation.icosphere(
                subdivisions=_SPHERE_SUBDIVISIONS, radius=col.params[0]
            )
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    v = v @ col.origin[:3, :3].T + col.origin[:3, 3]
    return v, f


def _components(v: np.ndarray, f: np.ndarray):
    """Split a mesh into ``(solid_v, solid_f, surface_v, surface_f)`` per connected component.

    A closed, consistently wound component is its own solid; another one stands for its
    convex hull, or for nothing (``None, None``) if that is flat. Only a consistent winding
    matters (the winding number is tested against 0 and distances are unsigned), not its sense.
    """
    import trimesh

    out: list[tuple[np.ndarray | None, np.ndarray | None, np.ndarray, np.ndarray]] = []
    for part in trimesh.Trimesh(v, f, process=False).split(only_watertight=False):
        pv, pf = np.asarray(part.vertices, np.float64), np.asarray(part.faces, np.int64)
        if len(pf) == 0:
            continue
        if part.is_watertight and part.is_winding_consistent:
            out.append((pv, pf, pv, pf))
            continue
        try:
            hull = ConvexHull(pv)
        except QhullError:  # flat: a sheet, covered by surface-centred spheres only
            out.append((None, None, pv, pf))
            continue
        remap = np.full(len(pv), -1, np.int64)
        remap[hull.vertices] = np.arange(len(hull.vertices))
        hv, hf = pv[hull.vertices], remap[hull.simplices]
        # Wind every hull face away from the centroid (qhull's simplices are unoriented).
        a, b, c = hv[hf[:, 0]], hv[hf[:, 1]], hv[hf[:, 2]]
        inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - hv.mean(0)) < 0
        out.append((hv, np.where(inward[:, None], hf[:, ::-1], hf), pv, pf))
    return out


# ----- fitting -----


def _cover_radius(tri: np.ndarray) -> np.ndarray:
    """Farthest a point of each triangle (T, 3, 3) can be from its nearest corner. Shape: (T,).

    The circumradius for an acute triangle, half the longest edge otherwise.
    """
    e2 = np.sum((tri[:, [1, 2, 0]] - tri) ** 2, axis=-1)  # squared edges
    longest = e2.max(1)
    acute = 2 * longest < e2.sum(1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    circum = np.sqrt(np.prod(e2, axis=1)) / (2 * np.where(acute, area2, 1.0))
    return np.where(acute, circum, 0.5 * np.sqrt(longest))


def _surface_samples(v: np.ndarray, f: np.ndarray, gap: float) -> np.ndarray:
    """Points such that every point of the triangles is within ``gap`` of one. Shape: (S, 3).

    The corners of the triangles left by bisecting longest edges until every triangle's cover
    radius is at most ``gap``: a long thin triangle becomes a strip, not a grid.
    """
    tri = v[f]  # (F, 3, 3)
    done = []
    while len(tri):
        big = _cover_radius(tri) > gap
        done.append(tri[~big])
        tri = tri[big]
        k = np.argmax(np.sum((tri[:, [1, 2, 0]] - tri) ** 2, axis=-1), axis=1)  # edge k: k -> k + 1
        r = np.arange(len(tri))
        a, b, c = tri[r, k], tri[r, (k + 1) % 3], tri[r, (k + 2) % 3]
        m = 0.5 * (a + b)
        tri = np.concatenate([np.stack([a, m, c], 1), np.stack([m, b, c], 1)])
    return np.concatenate(done).reshape(-1, 3)


def _edge_sign(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Side of ``q`` (perturbed by (eps, eps^2)) of the directed 2D edge p0 -> p1, in {-1, +1}.

    The edge is evaluated from its lexicographically smaller end, so the two triangles
    sharing an edge get exactly opposite signs and a ray is counted in exactly one of them.
    """
    swap = (p1[:, 0] < p0[:, 0]) | ((p1[:, 0] == p0[:, 0]) & (p1[:, 1] < p0[:, 1]))
    u = np.where(swap[:, None], p1, p0)
    w = np.where(swap[:, None], p0, p1)
    dx, dy = w[:, 0] - u[:, 0], w[:, 1] - u[:, 1]
    e = dx * (q[:, 1] - u[:, 1]) - dy * (q[:, 0] - u[:, 0])
    s = np.where(e != 0, np.sign(e), np.where(dy != 0, -np.sign(dy), np.sign(dx)))
    return np.where(swap, -s, s)


def _inside_grid(v: np.ndarray, f: np.ndarray, lo: np.ndarray, pitch: float, shape) -> np.ndarray:
    """Whether grid points ``lo + (i, j, k) * pitch`` lie inside the closed mesh. Shape: shape.

    Winding number along +z: the signed count of faces crossed above each point.
    """
    nx, ny, nz = shape
    tri = v[f]  # (F, 3, 3)
    area2 = (tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1]) - (
        tri[:, 1, 1] - tri[:, 0, 1]
    ) * (tri[:, 2, 0] - tri[:, 0, 0])
    tri = tri[area2 != 0]  # vertical faces are never crossed by a perturbed vertical ray
    orient = np.sign(area2[area2 != 0]).astype(np.int64)
    i0 = np.clip(np.ceil((tri[:, :, 0].min(1) - lo[0]) / pitch), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor((tri[:, :, 0].max(1) - lo[0]) / pitch), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil((tri[:, :, 1].min(1) - lo[1]) / pitch), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor((tri[:, :, 1].max(1) - lo[1]) / pitch), -1, ny - 1).astype(np.int64)
    wi, wj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = wi * wj
    t = np.repeat(np.arange(len(tri)), count)  # one (triangle, column) pair per row
    r = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    ci, cj = i0[t] + r // wj[t], j0[t] + r % wj[t]
    q = np.stack([lo[0] + ci * pitch, lo[1] + cj * pitch], 1)
    p = tri[t]
    s01 = _edge_sign(p[:, 0, :2], p[:, 1, :2], q)
    s12 = _edge_sign(p[:, 1, :2], p[:, 2, :2], q)
    s20 = _edge_sign(p[:, 2, :2], p[:, 0, :2], q)
    o = orient[t]
    hit = (s01 == o) & (s12 == o) & (s20 == o)
    p, q, o, ci, cj = p[hit], q[hit], o[hit], ci[hit], cj[hit]

    def edge(a, b):
        return (b[:, 0] - a[:, 0]) * (q[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[:, 0] - a[:, 0])

    w0, w1, w2 = edge(p[:, 1], p[:, 2]), edge(p[:, 2], p[:, 0]), edge(p[:, 0], p[:, 1])
    z = (w0 * p[:, 0, 2] + w1 * p[:, 1, 2] + w2 * p[:, 2, 2]) / (w0 + w1 + w2)
    k = np.clip(np.ceil((z - lo[2]) / pitch), 0, nz).astype(np.int64)  # grid levels below z
    d = np.zeros((nx * ny, nz + 1), np.int64)
    np.add.at(d, (ci * ny + cj, k), o)  # an exit (o = +1) counts for every level below it
    wind = np.cumsum(d[:, ::-1], axis=1)[:, ::-1][:, 1:]
    return (wind != 0).reshape(nx, ny, nz)


def _dot(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Dot products of points (P, 3) with per-face vectors (F, 3), term by term. Shape: (P, F)."""
    return (
        p[:, 0, None] * m[None, :, 0]
        + p[:, 1, None] * m[None, :, 1]
        + p[:, 2, None] * m[None, :, 2]
    )


def _surface_distance(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Exact distance of each point to the triangles (brute force, in chunks). Shape: (P,)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    unit = n / np.sqrt(np.where(nn > 0, nn, 1.0))[:, None]
    edges = [(u, w - u) for u, w in ((a, b), (b, c), (c, a))]
    inner = [np.cross(n, e) for _, e in edges]  # points of the face's side of edge e
    out = np.empty(len(points))
    step = max(1, 200_000 // max(len(f), 1))
    for s0 in range(0, len(points), step):
        p = points[s0 : s0 + step]
        ins = np.broadcast_to(nn[None] > 0, (len(p), len(f))).copy()
        for (u, _), m in zip(edges, inner, strict=True):
            ins &= _dot(p, m) >= np.einsum("ij,ij->i", u, m)[None]
        best = np.where(ins, np.abs(_dot(p, unit) - np.einsum("ij,ij->i", a, unit)[None]), np.inf)
        for u, e in edges:
            ee = np.einsum("ij,ij->i", e, e)
            t = (_dot(p, e) - np.einsum("ij,ij->i", u, e)[None]) / np.where(ee > 0, ee, 1.0)[None]
            t = np.clip(t, 0.0, 1.0)
            d2 = sum((p[:, k, None] - u[None, :, k] - t * e[None, :, k]) ** 2 for k in range(3))
            best = np.minimum(best, np.sqrt(d2))
        out[s0 : s0 + step] = best.min(axis=1)
    return out


def _unique_points(pts: np.ndarray) -> np.ndarray:
    """``pts`` without repeats (points within a micrometre merge; the first is kept), in order."""
    q = np.round((pts - pts.min(0)) * 1e6).astype(np.int64)
    if q.max() < 1 << 21:  # one int64 key per point: much faster than unique rows
        _, first = np.unique((q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2], return_index=True)
    else:
        _, first = np.unique(q, axis=0, return_index=True)
    return pts[np.sort(first)]


def _candidates(v: np.ndarray, f: np.ndarray, tolerance: float, extra: float):
    """Centres inside a solid, near its medial axis, and their radii (distance to the surface + ``extra``)."""
    lo_b, hi_b = v.min(0), v.max(0)
    ext = hi_b - lo_b
    fine = max(min(float(ext.min()) / _THIN_CELLS, _PITCH * tolerance), _MIN_PITCH * tolerance)
    pitch = max(fine, float(np.prod(ext) / _MAX_GRID) ** (1 / 3), 1e-4)
    shape = np.maximum(np.floor(ext / pitch).astype(np.int64), 1)
    lo = lo_b + 0.5 * (ext - (shape - 1) * pitch)  # grid centred in the bounding box
    inside = _inside_grid(v, f, lo, pitch, tuple(int(x) for x in shape))
    idx = np.argwhere(inside)
    if len(idx) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    centres = lo + idx * pitch
    # Distance to the nearest outside grid point: an estimate, only to pick the candidates.
    depth = distance_transform_edt(np.pad(inside, 1))[tuple((idx + 1).T)] * pitch
    # Drop centres whose ball lies (within a quarter pitch) inside a neighbour's ball: what
    # is left is near the medial axis, where the large spheres are.
    pairs = cKDTree(centres).query_pairs(1.8 * pitch, output_type="ndarray")
    if len(pairs):
        gap = (
            np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1) - _DOMINANCE * pitch
        )
        dr = depth[pairs[:, 0]] - depth[pairs[:, 1]]
        dominated = np.zeros(len(centres), bool)
        dominated[pairs[dr >= gap, 1]] = True
        dominated[pairs[-dr >= gap, 0]] = True
        centres = centres[~dominated]
    return centres, _surface_distance(centres, v, f) + extra


def _greedy_cover(tree: cKDTree, covered: np.ndarray, centres, reach, chosen: list) -> None:
    """Lazy greedy set cover: append (centre, reach, samples) to ``chosen`` until no candidate adds samples.

    Gains only shrink, so a candidate whose refreshed gain still tops the heap is the best.
    """
    gain = np.asarray(tree.query_ball_point(centres, reach, return_length=True, workers=1))
    heap = [(-int(g), j) for j, g in enumerate(gain) if g > 0]
    heapq.heapify(heap)
    members: dict[int, np.ndarray] = {}
    while heap and not covered.all():
        _, j = heapq.heappop(heap)
        if j not in members:
            members[j] = np.asarray(tree.query_ball_point(centres[j], reach[j]), np.int64)
        idx = members[j]
        new = int(np.count_nonzero(~covered[idx]))
        if new == 0:
            continue
        if heap and (-new, j) > heap[0]:  # a stale bound: put it back with its true gain
            heapq.heappush(heap, (-new, j))
            continue
        chosen.append((centres[j], reach[j], idx))
        covered[idx] = True


def _fit_link(solids, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Spheres (centres (k, 3), radii (k,)) covering one link's solids."""
    h = tolerance * _GAP
    extra = tolerance - _MARGIN
    slack = tolerance - h - _MARGIN  # a sample within radius + slack of a centre is covered
    samples = _unique_points(np.concatenate([_surface_samples(sv, sf, h) for *_, sv, sf in solids]))
    tree = cKDTree(samples)
    covered = np.zeros(len(samples), bool)
    cands = [_candidates(vv, ff, tolerance, extra) for vv, ff, *_ in solids if vv is not None]
    chosen: list = []
    if cands:
        centres = np.concatenate([c for c, _ in cands])
        radius = np.concatenate([r for _, r in cands])
        _greedy_cover(tree, covered, centres, radius + slack, chosen)
    if not covered.all():  # thin features: spheres centred on the samples themselves
        rest = samples[~covered]
        _greedy_cover(tree, covered, rest, np.full(len(rest), extra + slack), chosen)
    # Drop spheres whose samples are all covered by others (latest first).
    count = np.zeros(len(samples), np.int64)
    for _, _, idx in chosen:
        count[idx] += 1
    keep = []
    for c, reach, idx in reversed(chosen):
        if count[idx].min() >= 2:
            count[idx] -= 1
        else:
            keep.append((c, reach - slack))
    keep.reverse()
    return np.array([c for c, _ in keep]).reshape(-1, 3), np.array([r for _, r in keep])


def _mirror_key(cols: list[_Collision]):
    """``(key, signs)``: links with equal keys hold the same geometry up to mirroring by ``signs``.

    Only single-element links: a mesh with scale ``S diag(signs)`` is the one with scale ``S``
    reflected by ``R diag(signs) R^T`` about its origin ``(R, t)``; a primitive is its own mirror.
    """
    if len(cols) != 1:
        return None, None
    (col,) = cols
    if col.kind != "mesh":
        return (col.kind, col.params, col.origin.tobytes()), np.ones(3)
    path, scale = col.params
    return ("mesh", str(path), tuple(np.abs(scale)), col.origin.tobytes()), np.sign(scale)


def _fit(collisions: list[_Collision], links: tuple[str, ...], tolerance: float):
    """Spheres of every link with collision geometry, in ``links`` order."""
    by_link: dict[str, list] = {}
    for col in collisions:
        by_link.setdefault(col.link, []).append(col)
    loaded: dict = {}
    fitted: dict = {}  # mirror key -> (signs, centres, radii) of the first link fitted
    names, centres, radii = [], [], []
    for link in links:
        cols = by_link.get(link)
        if not cols:
            continue
        key, signs = _mirror_key(cols)
        if key is not None and key in fitted:  # the same geometry (Talos: left and right limbs)
            signs0, c, r = fitted[key]
            if np.any(signs != signs0):
                rot, t = cols[0].origin[:3, :3], cols[0].origin[:3, 3]
                flip = rot @ np.diag(signs * signs0) @ rot.T
                c = (c - t) @ flip.T + t
        else:
            solids = []
            for col in cols:
                mkey = (col.kind, str(col.params), col.origin.tobytes())
                if mkey not in loaded:
                    loaded[mkey] = _components(*_geometry_mesh(col))
                solids.extend(loaded[mkey])
            c, r = _fit_link(solids, tolerance)
            if key is not None:
                fitted[key] = (signs, c, r)
        names.extend([link] * len(r))
        centres.append(c)
        radii.append(r)
    if not names:
        return (), np.zeros((0, 3)), np.zeros(0)
    return tuple(names), np.concatenate(centres), np.concatenate(radii)


# ----- cache -----

_FITS: dict[str, tuple[tuple[str, ...], np.ndarray, np.ndarray]] = {}


def _cache_key(urdf_bytes: bytes, collisions: list[_Collision], tolerance: float) -> str:
    h = hashlib.sha256()
    params = {
        "version": FITTER_VERSION,
        "tolerance": float(tolerance),
        "gap": _GAP,
        "max_grid": _MAX_GRID,
        "thin_cells": _THIN_CELLS,
        "pitch": _PITCH,
        "min_pitch": _MIN_PITCH,
        "sections": _CYLINDER_SECTIONS,
        "subdivisions": _SPHERE_SUBDIVISIONS,
        "dominance": _DOMINANCE,
        "margin": _MARGIN,
    }
    h.update(json.dumps(params, sort_keys=True).encode())
    h.update(hashlib.sha256(urdf_bytes).digest())
    # Mesh contents in order of first use (their names are in the URDF's bytes already).
    for path in dict.fromkeys(str(c.params[0]) for c in collisions if c.kind == "mesh"):
        h.update(hashlib.sha256(Path(path).read_bytes()).digest())
    return h.hexdigest()


def _cache_dir() -> Path | None:
    where = os.environ.get("AFFORD_JAX_SPHERE_CACHE")
    if where is not None and where.strip().lower() in ("off", "0", "none", ""):
        return None
    return Path(where) if where is not None else Path.home() / ".cache" / "afford_jax" / "spheres"


def _load_cached(path: Path):
    try:
        with np.load(path, allow_pickle=False) as z:
            names, centres, radii = tuple(str(n) for n in z["link"]), z["center"], z["radius"]
        if centres.shape != (len(names), 3) or radii.shape != (len(names),):
            raise ValueError(
                f"arrays of shapes {centres.shape} and {radii.shape} for {len(names)} links"
            )
        return names, centres, radii
    except (OSError, ValueError, KeyError) as exc:
        warnings.warn(f"sphere cache {path} is unreadable ({exc}); fitting again", stacklevel=4)
        return None


def _store_cached(path: Path, fit) -> None:
    names, centres, radii = fit
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, link=np.array(names, dtype=str), center=centres, radius=radii)
        os.replace(tmp, path)  # readers see the old file or the whole new one
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        warnings.warn(
            f"cannot write the sphere cache in {str(path.parent)!r} ({exc}); the fit is kept in memory "
            "(set AFFORD_JAX_SPHERE_CACHE to a writable folder, or to off)",
            stacklevel=4,
        )


def fit_spheres(robot, *, tolerance: float = 0.015, cache: bool = True):
    """Fit (or read from the caches) the spheres of ``robot``'s links.

    Returns ``(link_names, centres (Ns, 3) float64, radii (Ns,) float64)`` with spheres in
    ``robot.link_names`` order (read-only arrays when cached); ``cache=False`` fits afresh and
    stores nothing.
    """
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"robot_spheres: tolerance must be > 0, got {tolerance}")
    urdf_path = Path(robot.urdf_path)
    urdf_bytes = urdf_path.read_bytes()
    collisions = _collisions(urdf_path, urdf_bytes)
    if not cache:
        return _fit(collisions, tuple(robot.link_names), float(tolerance))
    key = _cache_key(urdf_bytes, collisions, tolerance)
    if key in _FITS:
        return _FITS[key]
    try:
        folder = _cache_dir()
    except RuntimeError:  # no home folder
        folder = None
    stem = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in robot.name)
    path = None if folder is None else folder / f"{stem}-{key[:24]}.npz"
    fit = _load_cached(path) if path is not None and path.is_file() else None
    if fit is None:
        fit = _fit(collisions, tuple(robot.link_names), float(tolerance))
        if path is not None:
            _store_cached(path, fit)
    for a in fit[1:]:
        a.flags.writeable = False  # shared by every caller
    _FITS[key] = fit
    return fit


# ----- groups, distal spheres, pairs -----


def _body_root(parent, jtype, i: int) -> int:
    """The top link of ``i``'s rigid body (climbing fixed joints)."""
    while parent[i] >= 0 and jtype[i] == FIXED:
        i = parent[i]
    return i


def _subtree(parent, top: int) -> np.ndarray:
    """Whether each link is ``top`` or below it. Shape: (n_links,)."""
    inside = np.zeros(len(parent), bool)
    for i in range(len(parent)):  # parents come first
        inside[i] = i == top or (parent[i] >= 0 and inside[parent[i]])
    return inside


def _link_groups_distal(robot) -> tuple[np.ndarray, np.ndarray]:
    """Group (n_links,) and distal (n_links, 4) of every link."""
    parent = robot.arrays.parent
    jtype = np.asarray(robot.arrays.jtype)
    tree = parse_urdf(robot.urdf_path)
    child_of = {j.name: j.child for j in tree.parent_joint if j is not None}
    index = {n: i for i, n in enumerate(robot.link_names)}
    group = np.zeros(len(parent), np.int32)
    depth = np.full(len(parent), -1)
    for g, ee in enumerate(EE_NAMES, start=1):
        top = index[child_of[robot.profile.end_effectors[ee].chain[0]]]
        d = len(_ancestors(parent, top))
        sel = _subtree(parent, top) & (depth < d)  # nested chains: the deepest wins
        group[sel], depth[sel] = g, d
    distal = np.stack(
        [_subtree(parent, _body_root(parent, jtype, index[robot.ee_link[ee]])) for ee in EE_NAMES],
        1,
    )
    return group, distal


def _ancestors(parent, i: int) -> list[int]:
    out = []
    while i >= 0:
        out.append(i)
        i = parent[i]
    return out


def self_collision_pairs(robot, link: np.ndarray, group: np.ndarray) -> np.ndarray:
    """Sphere pairs ``i < j`` of checked body parts on links that are not adjacent. Shape: (Np, 2).

    ``link`` and ``group`` are per sphere; :func:`robot_spheres` then drops the pairs that
    overlap in the neutral pose (:func:`drop_overlapping_pairs`).
    """
    parent = robot.arrays.parent
    jtype = np.asarray(robot.arrays.jtype)
    body = np.array([_body_root(parent, jtype, i) for i in range(len(parent))])
    up = np.array([body[parent[b]] if parent[b] >= 0 else -1 for b in body])  # parent body
    i, j = np.triu_indices(len(link), k=1)
    bi, bj = body[link[i]], body[link[j]]
    adjacent = (bi == bj) | (up[link[i]] == bj) | (up[link[j]] == bi)
    table = np.zeros((5, 5), bool)
    for a, b in CHECKED_GROUPS:
        table[a, b] = table[b, a] = True
    keep = table[group[i], group[j]] & ~adjacent
    return np.stack([i[keep], j[keep]], 1).astype(np.int32)


def drop_overlapping_pairs(arrays: RobotArrays, spheres: RobotSpheres, q_ok) -> RobotSpheres:
    """``spheres`` without the pairs that overlap (distance < r_i + r_j) in any of ``q_ok (P, n_q)``."""
    q_ok = np.asarray(q_ok, np.float64)
    if q_ok.ndim != 2 or q_ok.shape[1] != arrays.n_q or not np.all(np.isfinite(q_ok)):
        raise ValueError(
            f"drop_overlapping_pairs: q_ok must be finite with shape (P, {arrays.n_q}), got {q_ok.shape}"
        )
    pairs = np.asarray(spheres.pairs)
    if len(pairs) == 0 or len(q_ok) == 0:
        return spheres
    r = np.asarray(spheres.radius, np.float64)
    reach = r[pairs[:, 0]] + r[pairs[:, 1]]
    keep = np.ones(len(pairs), bool)
    step = min(len(q_ok), _POSE_CHUNK)  # one compilation for any number of poses
    root = np.tile(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), (step, 1))
    for s0 in range(0, len(q_ok), step):
        q = q_ok[s0 : s0 + step]
        q = np.concatenate([q, np.repeat(q[:1], step - len(q), axis=0)])  # pad the last chunk
        pos = np.asarray(sphere_centers(arrays, spheres, q, root), np.float64)  # (step, Ns, 3)
        gap = np.linalg.norm(pos[:, pairs[:, 0]] - pos[:, pairs[:, 1]], axis=-1) - reach
        keep &= np.all(gap >= 0, axis=0)
    return jdc.replace(spheres, pairs=jnp.asarray(pairs[keep], jnp.int32))


def robot_spheres(robot, *, tolerance: float = 0.015, cache: bool = True) -> RobotSpheres:
    """The robot's collision spheres (fitted once per robot and tolerance, cached), groups and self pairs."""
    if cache:
        return derived(
            robot, ("robot_spheres", float(tolerance)), lambda: _build(robot, tolerance, True)
        )
    return _build(robot, tolerance, False)


def _build(robot, tolerance: float, cache: bool) -> RobotSpheres:
    names, centres, radii = fit_spheres(robot, tolerance=tolerance, cache=cache)
    index = {n: i for i, n in enumerate(robot.link_names)}
    link = np.array([index[n] for n in names], np.int32)
    link_group, link_distal = _link_groups_distal(robot)
    group = link_group[link]
    spheres = RobotSpheres(
        link=jnp.asarray(link),
        center=jnp.asarray(centres, jnp.float32),
        radius=jnp.asarray(radii, jnp.float32),
        group=jnp.asarray(group, jnp.int32),
        distal=jnp.asarray(link_distal[link].reshape(-1, 4)),
        pairs=jnp.asarray(self_collision_pairs(robot, link, group)),
        link_names=tuple(names),
        tolerance=float(tolerance),
    )
    return drop_overlapping_pairs(robot.arrays, spheres, robot.neutral[None])


# ----- kernel -----


def _sphere_centers_impl(arrays: RobotArrays, spheres: RobotSpheres, q, root):
    b, ns = q.shape[0], spheres.radius.shape[0]
    if b == 0 or ns == 0:
        return jnp.zeros((b, ns, 3), q.dtype)
    q, root = pad_batch(q, root)
    _, _, bp = batch_blocks(b)
    outs, where = levels_fk(arrays, q, root)
    slot = np.zeros(arrays.n_links, np.int32)  # each link's row in the level-ordered stack
    for pos, (_, li) in enumerate(sorted((v, li) for li, v in where.items())):
        slot[li] = pos
    m = jnp.take(
        jnp.concatenate(outs, 1), jnp.asarray(slot)[spheres.link], axis=1
    )  # (bo, Ns, 3, 4, bi)
    c = spheres.center.astype(q.dtype)
    p = m[:, :, :, 3] + sum(m[:, :, :, k] * c[None, :, k, None, None] for k in range(3))
    return jnp.transpose(p, (0, 3, 1, 2)).reshape(bp, ns, 3)[:b]


_sphere_centers = KernelJit(_sphere_centers_impl)


def sphere_centers(arrays: RobotArrays, spheres: RobotSpheres, q, root) -> jax.Array:
    """World centres of the spheres for ``q (B, n_q)`` and root poses ``root (B, 7)``. Shape: (B, Ns, 3).

    Jitted; inside a caller's ``jax.jit`` it is traced into the caller's kernel.
    """
    dt = arrays.origin.dtype
    return _sphere_centers(arrays, spheres, jnp.asarray(q, dt), jnp.asarray(root, dt))
