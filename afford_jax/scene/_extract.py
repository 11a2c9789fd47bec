"""Planar primitive extraction (host, numpy + open3d normals).

Method: voxel down-sampling (numpy, voxel-key order, so deterministic), open3d
normals, then iterative one-point RANSAC: each hypothesis is a voxel point and
its normal; hypotheses are scored on a random subset of the remaining points
(distance below the inlier distance and normal within ``angle_deg``); the winner is
refined by least squares on all remaining points. Its inliers are split into
patches connected on the voxel grid (so two tables at one height give two
primitives) and removed from the pool. Finally, patches that touch on the
voxel grid and share a plane are merged (one surface cut by two hypotheses).
Each patch becomes a :class:`Primitive` with a convex (or concave) hull
boundary. All randomness comes from one numpy ``Generator`` seeded by ``seed``.

The voxel size adapts to the cloud's resolution: 3 cm by default, or 1.25
times the spacing of the 3 cm voxel means when the cloud is sparser than
that (a cloud down-sampled to 5 cm would otherwise leave voxels that do not
touch, and no surface would be connected). The inlier distance adapts to the
sensor: by default it is 2 cm or 2.5 times the cloud's surface noise,
whichever is larger (:func:`surface_noise`: the median spread of voxel
neighbourhoods along their normals). A depth sensor noisier than about three
times an Xtion's otherwise breaks the floor into fragments that need not
cover the robot's start.
"""

from __future__ import annotations

import math

import numpy as np
import open3d as o3d
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from afford_jax.scene._primitive import Primitive
from afford_jax.scene._voxels import voxel_means

# Default inlier distance: at least _MIN_DISTANCE, and _NOISE_FACTOR times the surface noise.
_MIN_DISTANCE = 0.02
# Default voxel: _VOXEL, or _SPARSE_GROW x the voxel means' spacing when that exceeds _SPARSE x _VOXEL.
_VOXEL = 0.03
_SPARSE = 1.0
_SPARSE_GROW = 1.25
_NOISE_FACTOR = 2.5
_NOISE_SAMPLES = 4096  # voxels the noise is estimated on
_MAX_FAILS = 5  # consecutive hypotheses without a new patch before the search stops
_DENSE_CELLS = 8_000_000  # largest bounding grid labelled densely (8 MB of booleans)
# Half of the 26 voxel neighbours: the graph is undirected.
_NEIGHBOURS = [
    (i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) > (0, 0, 0)
]


def _check_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        raise ValueError("point cloud is empty")
    if not np.all(np.isfinite(pts)):
        raise ValueError(
            f"points hold {int(np.sum(~np.isfinite(pts).all(1)))} non-finite rows; drop them first (load_cloud does)"
        )
    if pts.shape[0] < 3:
        raise ValueError(
            f"point cloud has {pts.shape[0]} points; at least 3 are needed for a plane"
        )
    return pts


def _plane_axes(n: np.ndarray) -> np.ndarray:
    """Any orthonormal in-plane axes (rows) with a x b = n. Shape: (2, 3)."""
    e = np.eye(3)[int(np.argmin(np.abs(n)))]
    a = np.cross(n, e)
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(n, a)])


def _fit_plane(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane: (centroid, unit normal) of points (K, 3)."""
    c = p.mean(0)
    q = p - c
    # Eigenvector of the 3x3 scatter matrix with the smallest eigenvalue (cheaper than an SVD of q).
    _, vec = np.linalg.eigh(q.T @ q)
    return c, vec[:, 0]


def _minor_width(p: np.ndarray) -> float:
    """Width of points (K, 3) across their in-plane minor axis, as for a uniform strip: sqrt(12) sigma."""
    q = p - p.mean(0)
    lam = np.linalg.eigvalsh(q.T @ q / p.shape[0])
    return float(math.sqrt(12.0 * max(lam[1], 0.0)))


def _grid_keys(ijk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat keys of voxel grid coordinates (K, 3) and the strides that step one voxel along i, j, k."""
    g = ijk - ijk.min(0) + 1
    dims = g.max(0) + 2
    keys = (g[:, 0] * dims[1] + g[:, 1]) * dims[2] + g[:, 2]
    return keys, np.array([dims[1] * dims[2], dims[2], 1])


def _neighbour_pairs(keys: np.ndarray, strides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (a, b) of voxels that are 26-neighbours, each pair once."""
    order = np.argsort(keys)
    sk = keys[order]
    rows, cols = [], []
    for off in _NEIGHBOURS:
        nb = sk + int(np.dot(off, strides))
        pos = np.clip(np.searchsorted(sk, nb), 0, sk.shape[0] - 1)
        hit = sk[pos] == nb
        rows.append(order[np.nonzero(hit)[0]])
        cols.append(order[pos[hit]])
    return np.concatenate(rows), np.concatenate(cols)


def _components(ijk: np.ndarray) -> np.ndarray:
    """Connected components of occupied voxels with integer keys (K, 3), 26-neighbourhood. Shape: (K,)."""
    g = ijk - ijk.min(0)
    shape = tuple(int(x) for x in g.max(0) + 1)
    if np.prod(shape, dtype=np.float64) <= _DENSE_CELLS:
        # A plane's voxels fill a thin box: labelling a dense grid is far cheaper than neighbour search.
        grid = np.zeros(shape, dtype=bool)
        grid[g[:, 0], g[:, 1], g[:, 2]] = True
        lab, _ = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
        return lab[g[:, 0], g[:, 1], g[:, 2]] - 1
    keys, strides = _grid_keys(ijk)
    r, c = _neighbour_pairs(keys, strides)
    graph = coo_matrix((np.ones(r.shape[0]), (r, c)), shape=(keys.shape[0],) * 2)
    return connected_components(graph, directed=False)[1]


def _touch(ijk_a: np.ndarray, ijk_b: np.ndarray) -> bool:
    """Whether some voxel of a is a 26-neighbour of (or equal to) some voxel of b."""
    g = np.vstack([ijk_a, ijk_b])
    keys, strides = _grid_keys(g)
    ka, kb = np.sort(keys[: ijk_a.shape[0]]), keys[ijk_a.shape[0] :]
    for off in (*_NEIGHBOURS, (0, 0, 0)):
        for sgn in (1, -1):
            q = kb + sgn * int(np.dot(off, strides))
            pos = np.clip(np.searchsorted(ka, q), 0, ka.shape[0] - 1)
            if np.any(ka[pos] == q):
                return True
    return False


def _merge_coplanar(found, pts, ijk, distance: float, cos_merge: float):
    """Merge patches that touch on the voxel grid and lie in one plane (a surface that RANSAC cut in
    two, e.g. when one hypothesis grazed two tables of nearly the same height). Returns new patches."""
    if len(found) < 2:
        return found
    planes = [_fit_plane(pts[v]) for v, _ in found]
    rows, cols = [], []
    for i in range(len(found)):
        for j in range(i + 1, len(found)):
            (ci, ni), (cj, nj) = planes[i], planes[j]
            coplanar = (
                abs(ni @ nj) > cos_merge
                and abs((cj - ci) @ ni) < distance
                and abs((ci - cj) @ nj) < distance
            )
            if coplanar and _touch(ijk[found[i][0]], ijk[found[j][0]]):
                rows.append(i)
                cols.append(j)
    if not rows:
        return found
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(found),) * 2)
    _, group = connected_components(graph, directed=False)
    merged = []
    for g in range(group.max() + 1):
        members = np.nonzero(group == g)[0]  # ascending: the first patch found leads
        v = np.sort(np.concatenate([found[k][0] for k in members]))
        merged.append((v, found[members[0]][1]))
    return merged


def _min_area_rect(hull_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Direction (2,) of the longer side and side lengths (long, short) of the min-area rectangle."""
    edges = np.roll(hull_uv, -1, axis=0) - hull_uv
    ang = np.arctan2(edges[:, 1], edges[:, 0])
    best = None
    for a in ang:
        d = np.array([math.cos(a), math.sin(a)])
        e = np.array([-d[1], d[0]])
        s, t = hull_uv @ d, hull_uv @ e
        ext = np.array([np.ptp(s), np.ptp(t)])
        area = ext[0] * ext[1]
        if best is None or area < best[0] - 1e-12:
            best = (area, d, e, ext)
    assert best is not None  # a hull has edges
    _, d, e, ext = best
    return (d, ext) if ext[0] >= ext[1] else (e, ext[::-1])


def _boundary(uv: np.ndarray, hull: str, concave_ratio: float) -> np.ndarray | None:
    """Counter-clockwise boundary polygon of points (K, 2), or None when they span no area."""
    try:
        h = ConvexHull(uv)
    except (QhullError, ValueError):
        return None
    poly = uv[h.vertices]  # scipy gives 2-D hull vertices counter-clockwise
    if hull == "concave":
        import shapely
        from shapely.geometry import MultiPoint, Polygon
        from shapely.geometry.polygon import orient

        g = shapely.concave_hull(MultiPoint(uv), ratio=concave_ratio)
        if isinstance(g, Polygon) and g.area > 0:
            poly = np.asarray(orient(g, 1.0).exterior.coords)[:-1]
    return poly


def _primitive(pts, src_idx, hull, concave_ratio, view_ref, horizontal_cos) -> Primitive | None:
    c, n = _fit_plane(pts)
    if abs(n[2]) >= horizontal_cos:
        n = n if n[2] > 0 else -n  # horizontal patches face up
    elif (view_ref - c) @ n < 0:
        n = -n  # others face the viewer side
    ab = _plane_axes(n)
    uv0 = (pts - c) @ ab.T
    poly0 = _boundary(uv0, "convex", concave_ratio)
    if poly0 is None:
        return None
    d, ext = _min_area_rect(poly0)
    u = d[0] * ab[0] + d[1] * ab[1]
    u /= np.linalg.norm(u)
    basis = np.stack([u, np.cross(n, u)])
    uv = (pts - c) @ basis.T
    poly = _boundary(uv, hull, concave_ratio)
    if poly is None:
        return None
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return Primitive(
        normal=n,
        centroid=c,
        basis=basis,
        extents=np.asarray(ext, dtype=np.float64),
        boundary=poly,
        n_inliers=int(src_idx.shape[0]),
        area=area,
        inliers=src_idx,
    )


def extract_primitives(
    points,
    seed: int = 0,
    *,
    voxel: float | None = None,
    distance: float | None = None,
    angle_deg: float = 20.0,
    min_points: int = 40,
    max_planes: int = 64,
    n_hypotheses: int = 128,
    n_eval: int = 2048,
    knn: int = 16,
    hull: str = "convex",
    concave_ratio: float = 0.2,
    horizontal_deg: float = 10.0,
    viewpoint=None,
) -> list[Primitive]:
    """Planar primitives of a cloud (N, 3), largest first.

    ``voxel`` (down-sampling size) and ``distance`` (inlier distance) are in metres. ``voxel``
    None (the default) is 3 cm, or 1.25 times the cloud's spacing for clouds sparser than 3 cm
    (:func:`cloud_spacing`); ``distance`` None takes the larger of 2 cm and 2.5 times
    :func:`surface_noise`. A plane's inliers
    are split into patches connected on the voxel grid, so coplanar surfaces more than two voxels apart
    become separate primitives; patches with fewer than ``min_points`` voxels, or narrower than two
    voxels (edges, not surfaces), are dropped. Horizontal patches (normal within
    ``horizontal_deg`` of z) get an upward normal; others face ``viewpoint`` (3,), by default the cloud's
    centroid. ``inliers`` index the input cloud, ``n_inliers`` counts input points.
    """
    pts_in = _check_points(points)
    for name, val in (("voxel", voxel), ("distance", distance), ("angle_deg", angle_deg)):
        if val is None and name in ("voxel", "distance"):
            continue
        if val is None or not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive number, got {val}")
    if hull not in ("convex", "concave"):
        raise ValueError(f"hull must be 'convex' or 'concave', got {hull!r}")
    if hull == "concave":
        try:
            import shapely  # noqa: F401 - only the concave hull needs it
        except ImportError as e:
            raise ValueError("hull='concave' needs shapely (pip install shapely)") from e
    if min_points < 3 or max_planes < 1 or n_hypotheses < 1 or n_eval < 1 or knn < 3:
        raise ValueError(
            "min_points and knn must be >= 3, max_planes, n_hypotheses and n_eval >= 1"
        )
    tree = None  # KD-tree of the voxel means, for the spacing and noise estimates
    if voxel is None:
        voxel = _VOXEL
        pts, inv, ijk = voxel_means(pts_in, voxel)
        tree = _tree(pts)
        spacing = _spacing(tree)
        if spacing > _SPARSE * voxel:
            voxel = _SPARSE_GROW * spacing
            pts, inv, ijk = voxel_means(pts_in, voxel)
            tree = None
    else:
        pts, inv, ijk = voxel_means(pts_in, voxel)
    m = pts.shape[0]
    if m < 3:
        raise ValueError(
            f"only {m} voxels of {voxel} m are occupied; at least 3 are needed for a plane"
        )
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3.0 * voxel, max_nn=knn))
    nrm = np.asarray(pcd.normals)
    if distance is None:
        tree = _tree(pts) if tree is None else tree
        distance = max(_MIN_DISTANCE, _NOISE_FACTOR * _normal_spread(tree, nrm, voxel, knn))
    # Centre the cloud for the float32 scoring so that far-from-origin clouds keep their precision.
    pts32 = (pts - pts.mean(0)).astype(np.float32)
    nrm32 = nrm.astype(np.float32)
    view_ref = (
        pts.mean(0) if viewpoint is None else np.asarray(viewpoint, dtype=np.float64).reshape(3)
    )

    rng = np.random.default_rng(seed)
    cos_a = math.cos(math.radians(angle_deg))
    horizontal_cos = math.cos(math.radians(horizontal_deg))
    remaining = np.ones(m, dtype=bool)
    found: list[tuple[np.ndarray, np.ndarray]] = []  # (voxel indices, normal) per patch
    fails = 0
    for _ in range(max_planes):
        rem = np.nonzero(remaining)[0]
        if rem.shape[0] < min_points:
            break
        hyp = rem[rng.integers(0, rem.shape[0], size=n_hypotheses)]
        ev = rem[rng.integers(0, rem.shape[0], size=min(n_eval, rem.shape[0]))]
        # Scoring in float32 halves its cost; the winner is then refined in float64.
        hn = nrm32[hyp]
        off = np.sum(pts32[hyp] * hn, axis=1)
        dist = pts32[ev] @ hn.T
        dist -= off
        np.abs(dist, out=dist)
        agree = nrm32[ev] @ hn.T
        np.abs(agree, out=agree)
        score = np.count_nonzero((dist < distance) & (agree > cos_a), axis=0)
        b = int(np.argmax(score))  # first maximum: deterministic
        n_b, c_b = nrm[hyp[b]], pts[hyp[b]]
        first = sel = hyp[b : b + 1]
        p_rem, n_rem = pts[rem], nrm[rem]
        for it in range(2):
            ok = (np.abs((p_rem - c_b) @ n_b) < distance) & (np.abs(n_rem @ n_b) > cos_a)
            sel = rem[ok]
            first = sel if it == 0 else first
            if sel.shape[0] < min_points:
                break
            c_b, n_b = _fit_plane(pts[sel])
        if sel.shape[0] < min_points:
            # A hypothesis that does not survive refinement sits on junk (edges, corners): drop that
            # junk so that it cannot win again and hide a small real plane.
            remaining[first] = False
            remaining[hyp[b]] = False
            fails += 1
            if fails >= _MAX_FAILS:
                break
            continue
        remaining[sel] = False
        comp = _components(ijk[sel])
        counts = np.bincount(comp)
        kept = 0
        for k in np.nonzero(counts >= min_points)[0].tolist():
            vox = sel[comp == k]
            if _minor_width(pts[vox]) < 2.0 * voxel:
                continue  # a strip (edge, leg face) is not a support surface: counts as a miss
            found.append((vox, n_b))
            kept += 1
        fails = 0 if kept else fails + 1
        if fails >= _MAX_FAILS:
            break

    found = _merge_coplanar(found, pts, ijk, distance, math.cos(math.radians(angle_deg / 2)))
    vox_label = np.full(m, -1, dtype=np.int64)
    for k, (vox, _) in enumerate(found):
        vox_label[vox] = k
    pt_label = vox_label[inv]
    order = np.argsort(pt_label, kind="stable")  # source points grouped by patch, ascending index
    bounds = np.searchsorted(pt_label[order], np.arange(len(found) + 1))
    prims: list[Primitive] = []
    for k, (vox, _) in enumerate(found):
        src = order[bounds[k] : bounds[k + 1]]
        p = _primitive(pts[vox], src, hull, concave_ratio, view_ref, horizontal_cos)
        if p is not None and p.extents[1] >= 2.0 * voxel:
            prims.append(p)
    prims.sort(key=lambda p: (-p.n_inliers, float(p.centroid[2])))
    return prims


def _tree(pts: np.ndarray) -> cKDTree:
    return cKDTree(pts, balanced_tree=False, compact_nodes=False)  # faster to build here


def _sampled_neighbours(tree: cKDTree, k: int, radius: float = np.inf):
    """Up to ``k`` neighbours (self included) of an evenly strided subset of at most
    ``_NOISE_SAMPLES`` of the tree's points (deterministic): subset indices, distances
    (inf: none), indices."""
    m = tree.n
    sub = np.arange(0, m, max(1, m // _NOISE_SAMPLES))
    dist, nb = tree.query(tree.data[sub], k=min(k, m), distance_upper_bound=radius)
    return sub, dist, nb


def _spacing(tree: cKDTree) -> float:
    """Median nearest-neighbour distance of the tree's points, over a strided subset."""
    if tree.n < 2:
        return 0.0
    _, dist, _ = _sampled_neighbours(tree, 2)
    return float(np.median(dist[:, 1]))


def cloud_spacing(points) -> float:
    """Resolution of a cloud (N, 3), metres: the median nearest-neighbour distance of its 3 cm
    voxel means. Below 3 cm for clouds denser than the voxels (1.6-1.8 cm for the scenarios'
    captures); the point spacing of sparser ones.

    :func:`extract_primitives` grows its default voxel with it.
    """
    pts, _, _ = voxel_means(_check_points(points), _VOXEL)
    return _spacing(_tree(pts))


def _normal_spread(tree: cKDTree, nrm: np.ndarray, voxel: float, knn: int) -> float:
    """Median standard deviation of voxel neighbourhoods along their normals (m).

    Over an evenly strided subset of at most ``_NOISE_SAMPLES`` voxels; each neighbourhood is
    up to ``knn`` voxels within three voxels, as for the normals.
    """
    pts, m = tree.data, tree.n
    if m < 3:
        return 0.0
    sub, dist, nb = _sampled_neighbours(tree, knn, 3.0 * voxel)
    real = np.isfinite(dist)  # missing neighbours come back as inf, index m
    h = np.einsum("snk,sk->sn", pts[np.minimum(nb, m - 1)], nrm[sub])  # heights along the normal
    cnt = real.sum(1)
    mean = np.where(real, h, 0.0).sum(1) / cnt
    var = np.where(real, (h - mean[:, None]) ** 2, 0.0).sum(1) / cnt
    ok = cnt >= 3
    return float(np.sqrt(np.median(var[ok]))) if ok.any() else 0.0


def surface_noise(points, *, voxel: float = 0.03, knn: int = 16) -> float:
    """Surface noise of a cloud (N, 3), metres: how far points scatter off their local plane.

    The median, over the occupied ``voxel`` cells (voxel means), of the standard deviation of
    each cell's neighbourhood (up to ``knn`` cells within three voxels) along its normal. About
    4 mm for the simulated Xtion at its default noise; :func:`extract_primitives` scales its
    default inlier distance with it.
    """
    pts_in = _check_points(points)
    if not (np.isfinite(voxel) and voxel > 0):
        raise ValueError(f"voxel must be a positive number, got {voxel}")
    pts, _, _ = voxel_means(pts_in, voxel)
    if pts.shape[0] < 3:
        raise ValueError(
            f"only {pts.shape[0]} voxels of {voxel} m are occupied; at least 3 are needed"
        )
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3.0 * voxel, max_nn=knn))
    return _normal_spread(_tree(pts), np.asarray(pcd.normals), voxel, knn)


def find_floor(
    primitives: list[Primitive], *, min_area: float = 1.0, horizontal_deg: float = 10.0
) -> Primitive:
    """The lowest horizontal primitive of at least ``min_area`` m^2; ``ValueError`` when there is none."""
    cos_h = math.cos(math.radians(horizontal_deg))
    cand = [p for p in primitives if abs(p.normal[2]) >= cos_h and p.area >= min_area]
    if not cand:
        n_h = sum(abs(p.normal[2]) >= cos_h for p in primitives)
        raise ValueError(
            f"no floor: none of the {len(primitives)} primitives is horizontal (within {horizontal_deg} deg) "
            f"with area >= {min_area} m^2 ({n_h} horizontal ones, all smaller)"
        )
    return min(cand, key=lambda p: float(p.centroid[2]))
