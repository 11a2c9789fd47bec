"""The collision test in float64, one pose at a time, with plain numpy and scipy.

The same rules as :mod:`afford_jax.collision._check`. Distances come from a callable: exact
ones from scipy's cKDTree over the scene points (:func:`tree_distances`), which tests compare
the kernel against within the field's error, or the same distance field read in float64 by
plain numpy (:func:`field_distances`), which the sequential reference planner uses so that its
verdicts, and so its plans, are those of the float32 kernel.
"""

from __future__ import annotations

import numpy as np

from afford_jax.collision._check import CONTACT_REACH
from afford_jax.robot import EE_NAMES

_FEET = (EE_NAMES.index("LF"), EE_NAMES.index("RF"))


def sphere_centers_np(robot, spheres, q, root) -> np.ndarray:
    """World centres of the spheres of one pose ``q (n_q,)`` at ``root (7,)``. Shape: (Ns, 3)."""
    t = robot.fk(np.asarray(q, float)[None], np.asarray(root, float)[None])[0]  # (n_links, 4, 4)
    link = np.asarray(spheres.link)
    center = np.asarray(spheres.center, np.float64)
    return np.einsum("sij,sj->si", t[link, :3, :3], center) + t[link, :3, 3]


def tree_distances(points: np.ndarray, off_support: np.ndarray):
    """Exact distances (Ns, 2) to the points and to those off the support surfaces."""
    from scipy.spatial import cKDTree

    trees = [cKDTree(p) if len(p) else None for p in (points, points[off_support])]

    def distances(c: np.ndarray) -> np.ndarray:
        return np.stack(
            [t.query(c)[0] if t is not None else np.full(len(c), np.inf) for t in trees], 1
        )

    return distances


def field_distances(field):
    """The distance field's trilinear interpolation, in float64 numpy. Shape: (Ns, C)."""
    values = np.asarray(field.values, np.float64)
    origin = np.asarray(field.origin, np.float64)
    inv = float(field.inv_cell)
    dims = np.asarray(field.dims, np.int64)
    trunc = float(field.trunc)

    def distances(c: np.ndarray) -> np.ndarray:
        u = (np.asarray(c, np.float64) - origin) * inv
        inside = np.all((u >= 0) & (u <= dims - 1), axis=1)
        u = np.where(inside[:, None], u, 0.0)
        base = np.minimum(np.floor(u).astype(np.int64), dims - 2)
        f = u - base
        out = np.zeros((len(u), values.shape[1]))
        for i in (0, 1):
            for j in (0, 1):
                for k in (0, 1):
                    w = (f[:, 0] if i else 1 - f[:, 0]) * (f[:, 1] if j else 1 - f[:, 1])
                    w = w * (f[:, 2] if k else 1 - f[:, 2])
                    row = ((base[:, 0] + i) * dims[1] + base[:, 1] + j) * dims[2] + base[:, 2] + k
                    out += w[:, None] * (trunc - values[row])
        return np.where(inside[:, None], trunc - out, trunc)

    return distances


def reference_clearance(robot, spheres, distances, q, root, contact, in_contact, margin, ground):
    """(ok, clearance, nearest sphere, worst sphere, slack) of one pose, as ``body_clearance``
    defines them; ``slack`` is the smallest slack over the rules (>= 0: the pose passes).

    ``contact (4, 3)`` contact points, ``in_contact (4,)`` end effectors in contact.

    ``distances``: centres (Ns, 3) -> distances (Ns, 2) to the scene points and to those off
    the horizontal support surfaces (:func:`tree_distances`, :func:`field_distances`).
    """
    c = sphere_centers_np(robot, spheres, q, root)
    r = np.asarray(spheres.radius, np.float64)
    d = distances(c)
    d_all, d_off = d[:, 0] - r, d[:, 1] - r
    distal = np.asarray(spheres.distal, bool)
    group = np.asarray(spheres.group)
    in_contact = np.asarray(in_contact, bool)
    own = np.zeros(len(c), bool)
    for e in np.flatnonzero(in_contact):
        near = np.linalg.norm(c - np.asarray(contact[e], np.float64), axis=1) <= CONTACT_REACH
        own |= distal[:, e] | ((group == e + 1) & near)
    foot = np.zeros(len(EE_NAMES), bool)
    foot[list(_FEET)] = True
    swing = np.any(distal & (foot & ~in_contact)[None, :], axis=1) & ~own
    slack = np.where(
        own,
        d_off - margin,
        np.where(swing, np.minimum(d_off - margin, d_all + ground), d_all - margin),
    )
    pairs = np.asarray(spheres.pairs)
    if len(pairs):
        gap = (
            np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
            - r[pairs[:, 0]]
            - r[pairs[:, 1]]
        )
    else:
        gap = np.zeros(0)
    ok = bool(np.all(slack >= 0.0) and np.all(gap >= 0.0))
    body = np.where(own, np.inf, np.where(swing, d_off, d_all))
    worst = int(np.argmin(slack))
    if len(gap) and gap.min() < slack.min():
        worst = int(pairs[np.argmin(gap), 0])
    low = min(float(slack.min()), float(gap.min()) if len(gap) else np.inf)
    return ok, float(body.min()), int(np.argmin(body)), worst, low
