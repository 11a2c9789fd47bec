"""The baselines the benchmarks and tests compare the kernels with (host, numpy and scipy).

:func:`sample_beliefs_numpy`: the sampling and belief evaluation of
``afford_jax.affordance`` (``sample_beliefs``; the formulas in ``_belief.py`` and
``_functions.py``) as straightforward vectorized numpy over the same packed primitives and
grid, in float64. :func:`radius_query_ckdtree`: the support index's radius query answered by
scipy's ``cKDTree``.
"""

from __future__ import annotations

import numpy as np

from afford_jax.affordance import BeliefParams, PrimitiveArrays, RadiusResult, SampleGrid


def _soft(q, lo, hi):
    w = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(abs(w) > 1e-12, (q - lo) / np.where(abs(w) > 1e-12, w, 1.0), 0.0)
    s = np.where(abs(w) > 1e-12, s, np.where(w >= 0, q >= lo, q <= lo))
    return np.where(np.isfinite(s), np.clip(s, 0.0, 1.0), 0.0)


def _threshold(q, lo, hi, c):
    s = _soft(np.asarray(q, np.float64), lo, hi)
    return _masses(c * s * s, c * (1 - s) ** 2)


def _masses(t, f):
    t = np.clip(t, 0.0, 1.0)
    f = np.clip(f, 0.0, 1.0 - t)
    return np.stack([t, f, 1.0 - t - f], axis=-1)


def _conj(a, b):
    return _masses(a[..., 0] * b[..., 0], 1.0 - (1.0 - a[..., 1]) * (1.0 - b[..., 1]))


def _dempster(a, b):
    conflict = a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]
    norm = 1.0 - conflict
    ok = norm > 1e-12
    inv = 1.0 / np.where(ok, norm, 1.0)
    t = (a[..., 0] * b[..., 0] + a[..., 0] * b[..., 2] + a[..., 2] * b[..., 0]) * inv
    f = (a[..., 1] * b[..., 1] + a[..., 1] * b[..., 2] + a[..., 2] * b[..., 1]) * inv
    return _masses(np.where(ok, t, 0.0), np.where(ok, f, 0.0))


def _expect(m):
    return np.clip(m[..., 0] + 0.5 * m[..., 2], 0.0, 1.0)


def polygon_sdf_numpy(uv: np.ndarray, verts: np.ndarray, emask: np.ndarray):
    """Signed distance (> 0 inside) and nearest edge outward normal; ``uv (B,2)``, ``verts (B,E,2)``."""
    n_real = emask.sum(-1)
    b = np.roll(verts, -1, axis=-2)
    last = np.clip(n_real - 1, 0, verts.shape[-2] - 1)
    rows = np.arange(len(verts))
    b[rows, last] = verts[rows, 0]
    p = uv[:, None, :]
    ab = b - verts
    len2 = (ab * ab).sum(-1)
    ok = len2 > 1e-20
    t = np.where(ok, np.clip(((p - verts) * ab).sum(-1) / np.where(ok, len2, 1.0), 0, 1), 0.0)
    d2 = (((verts + t[..., None] * ab) - p) ** 2).sum(-1)
    d2 = np.where(emask, d2, 1e12)
    k = d2.argmin(-1)
    dist = np.sqrt(d2[rows, k])
    ay, by = verts[..., 1], b[..., 1]
    straddle = (ay > p[..., 1]) != (by > p[..., 1])
    dy = np.where(straddle, by - ay, 1.0)
    xc = verts[..., 0] + (p[..., 1] - ay) * (b[..., 0] - verts[..., 0]) / dy
    inside = ((straddle & (p[..., 0] < xc) & emask).sum(-1) % 2) == 1
    abk, lk = ab[rows, k], len2[rows, k]
    okk = lk > 1e-20
    normal = np.where(
        okk[:, None],
        np.stack([abk[:, 1], -abk[:, 0]], -1) / np.sqrt(np.where(okk, lk, 1.0))[:, None],
        0.0,
    )
    return np.where(inside, dist, -dist), normal


def sample_beliefs_numpy(
    prims: PrimitiveArrays, grid: SampleGrid, yaws: np.ndarray, params: BeliefParams
):
    """Positions, expectation (max over yaw) and sample mask of every grid position (no padding)."""
    P = {
        k: np.asarray(getattr(prims, k), np.float64)
        for k in ("normal", "centroid", "basis", "vertices", "area", "extent")
    }
    emask = np.asarray(prims.edge_mask)
    valid = np.asarray(prims.valid)
    bp = {k: np.asarray(v, np.float64) for k, v in vars(params).items()}
    offsets = np.asarray(grid.offsets).astype(np.int64)
    n = int(offsets[-1])
    slot = np.arange(n)
    pid = np.searchsorted(offsets[1:], slot, side="right")
    local = slot - offsets[pid]
    nu = np.maximum(np.asarray(grid.n_u)[pid], 1)
    uv = np.asarray(grid.origin, np.float64)[pid] + float(grid.spacing) * np.stack(
        [local % nu, local // nu], -1
    )
    world = P["centroid"][pid] + np.einsum("bi,bij->bj", uv, P["basis"][pid])
    sd, edge_n = polygon_sdf_numpy(uv, P["vertices"][pid], emask[pid])
    sample = valid[pid] & (sd >= 0)
    yaws = np.asarray(yaws, np.float64)
    ax = np.stack([np.cos(yaws), np.sin(yaws)], -1)
    ay = np.stack([-np.sin(yaws), np.cos(yaws)], -1)
    hs = bp["half_size"]
    reach = hs[0] * np.abs(edge_n @ ax.T) + hs[1] * np.abs(edge_n @ ay.T)
    fit = _threshold(sd[:, None] - reach, 0.0, bp["margin_full"], bp["fit_certainty"])
    orient = _threshold(1.0, bp["cos_ee_tilt_lo"], bp["cos_ee_tilt_hi"], bp["ee_tilt_certainty"])
    contact = _threshold(0.0, bp["contact_lo"], bp["contact_hi"], bp["contact_certainty"])
    h = world[:, 2] - np.asarray(prims.ground_z, np.float64)[pid]
    band = bp["height_band"]
    s_h = np.minimum(_soft(h, band[0], band[1]), _soft(h, band[3], band[2]))
    c_h = np.clip(bp["height_certainty"], 0, 1)
    reach = _masses(c_h * s_h**2, c_h * (1 - s_h) ** 2)[:, None, :]
    platform = _conj(_conj(fit, reach), _conj(orient, contact))
    horiz = _threshold(
        P["normal"][:, 2], bp["cos_tilt_lo"], bp["cos_tilt_hi"], bp["horizontal_certainty"]
    )
    size = _soft(P["area"], bp["area_lo"], bp["area_hi"]) * np.clip(bp["area_certainty"], 0, 1)
    struct = _soft(P["extent"], bp["extent_lo"], bp["extent_hi"]) * np.clip(
        bp["extent_certainty"], 0, 1
    )
    fixed = _dempster(_masses(size, 0 * size), _masses(struct, 0 * struct))
    per_prim = _conj(horiz, fixed)
    per_prim = np.where(valid[:, None], per_prim, np.array([0.0, 1.0, 0.0]))
    e = _expect(_conj(platform, per_prim[pid][:, None, :]))
    return world, np.where(sample, e.max(-1), 0.0), sample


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
