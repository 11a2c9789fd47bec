"""Gravity and levelling: the up direction of a registered cloud, and the rotation that levels it.

A registered cloud from a hand-held or head-mounted sensor is often a few degrees off level, and
the planner assumes z up. :func:`estimate_up` takes the up direction from the cloud's large
near-horizontal planes (the floor first); :func:`levelling` builds the smallest rotation taking
that direction to +z, about a pivot point (the path start, so the scene does not move far). The
planner levels the cloud (or its primitives) with :meth:`Levelling.level_points` /
:meth:`Levelling.level_primitive`, plans, and writes its root poses back in the input frame with
:meth:`Levelling.unlevel_pose7`.

Host side, numpy, once per scene: an estimate from 100 primitives takes well under a millisecond,
levelling 300k points a few milliseconds.

Quaternions are ``(w, x, y, z)``, root poses ``(x, y, z, qw, qx, qy, qz)``, as everywhere in
the package.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from afford_jax import _quat
from afford_jax.scene._primitive import Primitive

_Z = np.array([0.0, 0.0, 1.0])

MAX_TILT_DEG = 15.0
"""Default tolerance of :func:`estimate_up`: planes more than this far from +z are not used."""
CLUSTER_DEG = 3.0
"""Default spread of :func:`estimate_up`: planes within this angle of the largest one are averaged."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _angle_deg(n: np.ndarray) -> float:
    """Angle of the unit vector ``n`` from +z, degrees (atan2: accurate for small angles)."""
    return math.degrees(math.atan2(math.hypot(float(n[0]), float(n[1])), float(n[2])))


@dataclass(frozen=True, eq=False)
class UpEstimate:
    """The up direction of a cloud, estimated from its near-horizontal planes."""

    up: np.ndarray
    """Unit up direction in the cloud's frame. Shape: (3,)."""
    tilt_deg: float
    """Angle of ``up`` from +z, degrees."""
    planes: int
    """Number of planes averaged."""
    area: float
    """Their total area, m^2."""

    def to_dict(self) -> dict:
        """JSON-ready record (``up`` as a list)."""
        return {
            "up": [float(x) for x in self.up],
            "tilt_deg": float(self.tilt_deg),
            "planes": int(self.planes),
            "area": float(self.area),
        }


def estimate_up(
    primitives: Sequence[Primitive],
    *,
    max_tilt_deg: float = MAX_TILT_DEG,
    cluster_deg: float = CLUSTER_DEG,
) -> UpEstimate:
    """Up direction of a registered cloud from its primitives (:func:`extract_primitives`).

    Every primitive's normal is flipped to point up (z >= 0); the ones within ``max_tilt_deg`` of
    +z are candidates. The candidate whose normal has the most candidate area within
    ``cluster_deg`` of it (the floor with its other patches, table tops and landings, in a
    hallway; not a large ramp) anchors the estimate; every candidate within ``cluster_deg`` of
    the anchor's normal is averaged with it, weighted by area.

    Area rather than inlier count: a plane's inlier count depends on how densely the sensor saw it
    (close surfaces and overlapping views count many times, a down-sampled cloud fewer) while its
    area is a property of the surface, and the large planes, whose fitted normals are the most
    accurate, are the ones that should dominate. A small table top seen from up close would
    otherwise weigh as much as the floor.

    Raises ``ValueError`` when no primitive lies within ``max_tilt_deg`` of +z (a capture tilted
    more than that, or no floor in view); ``--up X Y Z`` on the command line or the planner's
    ``up=`` argument then gives the direction instead.
    """
    if not (math.isfinite(max_tilt_deg) and 0.0 < max_tilt_deg < 90.0):
        raise ValueError(f"max_tilt_deg must lie in (0, 90) degrees, got {max_tilt_deg}")
    if not (math.isfinite(cluster_deg) and cluster_deg >= 0.0):
        raise ValueError(f"cluster_deg must be a non-negative number of degrees, got {cluster_deg}")
    prims = list(primitives)
    n_all = len(prims)
    if n_all:
        normals = np.array([np.asarray(p.normal, dtype=np.float64).reshape(3) for p in prims])
        areas = np.array([float(p.area) for p in prims])
        norm = np.linalg.norm(normals, axis=1)
        ok = np.isfinite(normals).all(1) & (norm > 0) & np.isfinite(areas) & (areas > 0)
        normals = normals / np.where(norm > 0, norm, 1.0)[:, None]
        normals *= np.where(normals[:, 2] < 0, -1.0, 1.0)[:, None]  # point up
        ok &= normals[:, 2] >= math.cos(math.radians(max_tilt_deg))
    else:
        ok = np.zeros(0, dtype=bool)
    if not ok.any():
        raise ValueError(
            f"cannot estimate the up direction: none of the {n_all} primitives is a plane within "
            f"{max_tilt_deg:g} deg of +z (max_tilt_deg); the capture is tilted more than that or "
            "shows no floor. Give the up direction instead: --up X Y Z on the command line, or "
            "the up= argument in Python"
        )
    idx = np.flatnonzero(ok)
    # The anchor is the candidate whose cluster (candidates within cluster_deg of it) holds the
    # most area: a floor in two patches and a landing outweigh one large ramp between them.
    cos_c = math.cos(math.radians(cluster_deg))
    near = normals[idx] @ normals[idx].T >= cos_c  # (C, C)
    mass = near.astype(float) @ areas[idx]
    anchor = normals[idx[np.argmax(mass)]]
    use = idx[normals[idx] @ anchor >= cos_c]
    up = (areas[use, None] * normals[use]).sum(0)
    up /= np.linalg.norm(up)
    return UpEstimate(
        up=_readonly(up),
        tilt_deg=_angle_deg(up),
        planes=int(use.shape[0]),
        area=float(areas[use].sum()),
    )


def _points(p, name: str) -> np.ndarray:
    a = np.asarray(p, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class Levelling:
    """The rotation that levels a cloud: ``p_level = pivot + R @ (p - pivot)``.

    ``R`` is the smallest rotation taking ``up`` to +z (about the horizontal axis ``up x z``;
    the identity when ``up`` is +z), so headings change only by a second-order amount (about
    0.035 deg for a 2 deg roll with a 2 deg pitch). Build it with :func:`levelling`.
    """

    up: np.ndarray
    """Unit up direction in the input frame. Shape: (3,)."""
    R: np.ndarray
    """Rotation from the input frame to the levelled frame (``R @ up = +z``). Shape: (3, 3)."""
    quat: np.ndarray
    """The same rotation as a unit quaternion (w, x, y, z), w >= 0. Shape: (4,)."""
    pivot: np.ndarray
    """Point that stays in place (e.g. the path start), input frame. Shape: (3,)."""
    tilt_deg: float
    """Angle of ``up`` from +z, degrees (the correction's size)."""

    def level_vectors(self, v) -> np.ndarray:
        """Directions (normals, axes) into the levelled frame (rotation only). Shape: (..., 3)."""
        return _points(v, "vectors") @ self.R.T

    def unlevel_vectors(self, v) -> np.ndarray:
        """Directions from the levelled frame back to the input frame. Shape: (..., 3)."""
        return _points(v, "vectors") @ self.R

    def level_points(self, p) -> np.ndarray:
        """Input-frame points into the levelled frame. Shape: (..., 3) -> (..., 3), float64."""
        p = _points(p, "points")
        return (p - self.pivot) @ self.R.T + self.pivot

    def unlevel_points(self, p) -> np.ndarray:
        """Levelled-frame points back to the input frame. Shape: (..., 3) -> (..., 3), float64."""
        p = _points(p, "points")
        return (p - self.pivot) @ self.R + self.pivot

    def _pose7(self, x, forward: bool) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim < 1 or x.shape[-1] != 7:
            raise ValueError(f"root poses must have shape (..., 7), got {x.shape}")
        q = self.quat if forward else _quat.conjugate(self.quat)
        pos = self.level_points(x[..., :3]) if forward else self.unlevel_points(x[..., :3])
        rot = _quat.multiply(np.broadcast_to(q, x[..., 3:].shape), x[..., 3:])
        return np.concatenate([pos, rot], axis=-1)

    def level_pose7(self, x) -> np.ndarray:
        """Input-frame root poses (x, y, z, qw, qx, qy, qz) into the levelled frame. Shape: (..., 7)."""
        return self._pose7(x, True)

    def unlevel_pose7(self, x) -> np.ndarray:
        """Levelled-frame root poses (x, y, z, qw, qx, qy, qz) back to the input frame: the
        position as :meth:`unlevel_points`, the orientation premultiplied by ``R^T``. Shape: (..., 7)."""
        return self._pose7(x, False)

    def level_direction(self, d) -> np.ndarray:
        """An input-frame direction (a path heading) in the levelled frame, re-projected onto the
        horizontal plane and normalised; ``ValueError`` for a direction along up. Shape: (..., 3)."""
        v = self.level_vectors(d).copy()
        v[..., 2] = 0.0
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        if not np.all(n > 1e-9):
            raise ValueError("a direction along the up direction has no heading")
        return v / n

    def level_primitive(self, prim: Primitive, *, horizontal_deg: float = 10.0) -> Primitive:
        """A primitive in the levelled frame: ``normal``, ``centroid`` and ``basis`` rotated;
        ``boundary``, ``extents``, ``area``, ``n_inliers`` and ``inliers`` are in plane coordinates
        or counts and stay as they are. Same dataclass type (``dataclasses.replace``).

        Primitives whose levelled normal lies within ``horizontal_deg`` of the vertical get it
        pointing up, as :func:`extract_primitives` orients horizontal patches (a plane tilted by
        more than its ``horizontal_deg`` in the input cloud may have been oriented towards the
        viewpoint instead): the normal and ``basis[1]`` change sign, and the boundary is mirrored
        in v and reversed so that it stays counter-clockwise.
        """
        n = self.level_vectors(prim.normal)
        basis = self.level_vectors(prim.basis)
        boundary = prim.boundary
        if n[2] < 0 and abs(n[2]) >= math.cos(math.radians(horizontal_deg)):
            n = -n
            basis = np.stack([basis[0], -basis[1]])
            b = np.asarray(boundary, dtype=np.float64) * np.array([1.0, -1.0])
            boundary = b[::-1].copy()
        return dataclasses.replace(
            prim,
            normal=n,
            centroid=self.level_points(prim.centroid),
            basis=basis,
            boundary=boundary,
        )

    def to_dict(self) -> dict:
        """JSON-ready record for the plan stats: ``up``, ``tilt_deg``, ``R`` (rows), ``pivot``."""
        return {
            "up": [float(x) for x in self.up],
            "tilt_deg": float(self.tilt_deg),
            "R": [[float(x) for x in row] for row in self.R],
            "pivot": [float(x) for x in self.pivot],
        }


def levelling(up, pivot=(0.0, 0.0, 0.0)) -> Levelling:
    """The :class:`Levelling` that takes ``up`` (3 values, or an :class:`UpEstimate`) to +z,
    rotating about ``pivot`` (3,).

    ``up`` need not be unit length, but must be finite, non-zero and less than 90 deg from +z
    (a positive z component: the sensor's up is roughly up); ``ValueError`` otherwise.
    """
    if isinstance(up, UpEstimate):
        up = up.up
    try:
        u = np.asarray(up, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"up must be 3 numbers (x, y, z), got {up!r}") from None
    if u.shape != (3,):
        raise ValueError(f"up must be 3 numbers (x, y, z), got shape {u.shape}")
    if not np.isfinite(u).all():
        raise ValueError(f"up must be finite, got {u.tolist()}")
    norm = float(np.linalg.norm(u))
    if not norm > 1e-12:
        raise ValueError(f"up must be a non-zero vector, got {u.tolist()}")
    u = u / norm
    if not u[2] > 0.0:
        raise ValueError(
            f"up {np.asarray(up, dtype=float).tolist()} is {_angle_deg(u):.1f} deg from +z; it must be "
            "less than 90 deg from +z (the z axis of the cloud must point roughly up)"
        )
    try:
        c = np.asarray(pivot, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"pivot must be 3 numbers (x, y, z), got {pivot!r}") from None
    if c.shape != (3,) or not np.isfinite(c).all():
        raise ValueError(f"pivot must be 3 finite numbers (x, y, z), got {pivot!r}")
    # Smallest rotation a -> b (here u -> z): v = a x b, cos = a . b,
    # R = I + [v]x + [v]x^2 / (1 + cos); quaternion (1 + cos, v), normalised.
    v = np.cross(u, _Z)
    cos = float(u @ _Z)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    R = np.eye(3) + k + (k @ k) / (1.0 + cos)
    q = np.concatenate([[1.0 + cos], v])
    q /= np.linalg.norm(q)
    return Levelling(
        up=_readonly(u),
        R=_readonly(R),
        quat=_readonly(q),
        pivot=_readonly(c),
        tilt_deg=_angle_deg(u),
    )
