"""Paths on the ground: a polyline of waypoints whose corners are rounded into circular arcs.

A :class:`Path` is a sequence of segments, each a straight line or a circular arc, joined
with a continuous tangent: the polyline through the waypoints with every interior corner
replaced by an arc of radius ``corner_radius``, tangent to both legs (the radius shrinks at a
corner whose legs are too short for it: each leg gives at most half its length to each of its
corners). Placed poses sit at their travelled arc length ``s`` along it and face along its
tangent there (:func:`path_frame`); before 0 and past the last waypoint the path runs on
straight along its first and last tangent. The straight path of the paper's evaluation is the
two-waypoint case, one line: its frame at ``s`` is ``start + s * direction``, the expression
the planner has always used, so a straight task plans as before.

The kernel form :class:`PathArrays` holds a fixed number of segment slots (padding slots
start at +inf and are never selected), so paths of up to that many segments share a compile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax._lanes import bucket

CORNER_RADIUS = 0.75
"""Default radius of the arcs at a path's corners, metres (``PlannerParams.corner_radius``)."""
MIN_LEG = 0.01
"""Shortest distance between consecutive waypoints, metres."""
MAX_CORNER_DEG = 150.0
"""Sharpest corner a path may turn at one waypoint, degrees (a reversal has no arc)."""
MAX_WAYPOINTS = 256
"""Most waypoints of one path."""
_SEGMENT_SLOTS = 4
"""Fewest segment slots of the kernel form (a straight path and one corner share them)."""


@jdc.pytree_dataclass
class PathArrays:
    """The segments of a :class:`Path` for kernels (float32), ``N`` slots, padding last
    (numpy arrays on the host, JAX arrays in kernels)."""

    s0: jax.Array | np.ndarray
    """Arc length where each segment starts (padding: +inf). Shape: (N,)."""
    origin: jax.Array | np.ndarray
    """A line's first point, an arc's centre. Shape: (N, 2)."""
    direction: jax.Array | np.ndarray
    """A line's unit direction (cos, sin of ``heading0``). Shape: (N, 2)."""
    heading0: jax.Array | np.ndarray
    """Heading at the segment's start, radians. Shape: (N,)."""
    curvature: jax.Array | np.ndarray
    """Signed curvature (0: a line; > 0 turns left), 1/metres. Shape: (N,)."""


def _xp(path: PathArrays, s):
    return jnp if isinstance(s, jax.Array) or isinstance(path.s0, jax.Array) else np


def segment_of(path: PathArrays, s):
    """Index of the segment that holds each arc length ``s (...)`` (the first before 0, the
    last past the end). Shape: (...)."""
    xp = _xp(path, s)
    n = path.s0.shape[0]
    return xp.clip(xp.sum(xp.asarray(s)[..., None] >= path.s0, axis=-1) - 1, 0, n - 1)


def path_frame(path: PathArrays, s):
    """Ground point ``(..., 2)`` and heading ``(...)`` (radians) of the path at arc lengths
    ``s (...)``. Works on numpy (host) and JAX arrays (kernels) alike."""
    xp = _xp(path, s)
    s = xp.asarray(s)
    i = segment_of(path, s)
    ds = s - path.s0[i]
    k = path.curvature[i]
    line = path.origin[i] + ds[..., None] * path.direction[i]
    heading = path.heading0[i] + k * ds
    arc = k != 0
    r = xp.where(arc, 1.0 / xp.where(arc, k, 1.0), 0.0).astype(s.dtype)
    around = path.origin[i] + r[..., None] * xp.stack([xp.sin(heading), -xp.cos(heading)], axis=-1)
    return xp.where(arc[..., None], around, line), heading


@dataclass(frozen=True)
class Path:
    """A path on the ground through ``waypoints`` (at least two), corners rounded (module
    docstring). Build one with :meth:`straight` or :meth:`through`."""

    waypoints: np.ndarray
    """Shape: (W, 2)."""
    corner_radius: float
    """Radius of the arcs at the corners (where the legs allow it), metres."""
    kinds: tuple[str, ...]
    """``"line"`` or ``"arc"`` per segment."""
    s0: np.ndarray = field(repr=False)
    origin: np.ndarray = field(repr=False)
    heading0: np.ndarray = field(repr=False)
    curvature: np.ndarray = field(repr=False)
    length: float = 0.0
    """Arc length from the first waypoint to the last, metres."""
    radii: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    """Radius of each corner's arc (interior waypoints), metres. Shape: (W - 2,)."""

    @staticmethod
    def straight(start_xy, heading: float, length: float) -> Path:
        """The paper's straight path: from ``start_xy`` along ``heading`` (radians) for ``length``."""
        start = np.asarray(start_xy, float)[:2]
        d = np.array([math.cos(heading), math.sin(heading)])
        return Path(
            waypoints=np.stack([start, start + length * d]),
            corner_radius=0.0,
            kinds=("line",),
            s0=np.zeros(1),
            origin=start[None],
            heading0=np.array([float(heading)]),
            curvature=np.zeros(1),
            length=float(length),
        )

    @staticmethod
    def through(waypoints, corner_radius: float) -> Path:
        """The path through ``waypoints`` ((W, 2), W >= 2) with its corners rounded to
        ``corner_radius``. Raises ValueError naming the bad waypoint."""
        w = check_waypoints(waypoints)
        r = float(corner_radius)
        if not (math.isfinite(r) and r >= 0):
            raise ValueError(
                f"corner_radius must be a finite number >= 0 metres, got {corner_radius!r}"
            )
        legs = np.diff(w, axis=0)
        length = np.linalg.norm(legs, axis=1)
        heading = np.arctan2(legs[:, 1], legs[:, 0])
        turn = np.angle(np.exp(1j * np.diff(heading)))  # signed, (-pi, pi]
        # Headings along the path are continuous (unwrapped): a pose's turn is a difference.
        heading = heading[0] + np.concatenate([[0.0], np.cumsum(turn)])
        for i, a in enumerate(turn):
            if abs(math.degrees(a)) > MAX_CORNER_DEG:
                raise ValueError(
                    f"waypoint {i + 1} {w[i + 1].tolist()} turns the path by "
                    f"{math.degrees(a):.0f} deg; at most {MAX_CORNER_DEG:g} deg per waypoint"
                )
        half = np.tan(np.abs(turn) / 2)  # tangent length per metre of radius
        # Each leg gives at most half its length to each corner it joins.
        limit = np.minimum(length[:-1], length[1:]) / 2
        radii = np.where(half > 1e-12, np.minimum(r, limit / np.maximum(half, 1e-12)), 0.0)
        cut = radii * half  # tangent length of each corner
        kinds: list[str] = []
        s0: list[float] = []
        origin: list[np.ndarray] = []
        h0: list[float] = []
        curv: list[float] = []

        def segment(kind: str, at: float, point: np.ndarray, h: float, k: float) -> None:
            kinds.append(kind)
            s0.append(at)
            origin.append(point)
            h0.append(h)
            curv.append(k)

        s = 0.0
        for j in range(len(legs)):
            a = w[j] + (cut[j - 1] if j > 0 else 0.0) * np.array(
                [math.cos(heading[j]), math.sin(heading[j])]
            )
            line = length[j] - (cut[j - 1] if j > 0 else 0.0) - (cut[j] if j < len(turn) else 0.0)
            segment("line", s, a, float(heading[j]), 0.0)
            s += line
            if j < len(turn) and radii[j] > 0:
                k = math.copysign(1.0 / radii[j], turn[j])
                p = a + line * np.array([math.cos(heading[j]), math.sin(heading[j])])
                centre = p - (1.0 / k) * np.array([math.sin(heading[j]), -math.cos(heading[j])])
                segment("arc", s, centre, float(heading[j]), k)
                s += radii[j] * abs(turn[j])
        return Path(
            waypoints=w,
            corner_radius=r,
            kinds=tuple(kinds),
            s0=np.array(s0),
            origin=np.array(origin),
            heading0=np.array(h0),
            curvature=np.array(curv),
            length=float(s),
            radii=radii,
        )

    @property
    def is_straight(self) -> bool:
        return self.kinds == ("line",)

    def frame(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Ground point (..., 2) and heading (...) at arc lengths ``s``, float64."""
        return path_frame(self._host, np.asarray(s, float))

    @property
    def _host(self) -> PathArrays:
        return PathArrays(
            s0=self.s0,
            origin=self.origin,
            direction=np.stack([np.cos(self.heading0), np.sin(self.heading0)], axis=1),
            heading0=self.heading0,
            curvature=self.curvature,
        )

    def arrays(self, slots: int | None = None) -> PathArrays:
        """The kernel form, float32, padded to ``slots`` (default: a power of two >= 4)."""
        n = len(self.kinds)
        slots = slots or bucket(n, _SEGMENT_SLOTS)
        if slots < n:
            raise ValueError(f"{n} segments do not fit {slots} slots")
        pad = slots - n
        host = self._host

        def f32(x, fill=0.0):
            x = np.asarray(x, np.float32)
            return np.concatenate([x, np.full((pad, *x.shape[1:]), fill, np.float32)])

        return PathArrays(
            s0=f32(host.s0, np.inf),
            origin=f32(host.origin),
            direction=f32(host.direction),
            heading0=f32(host.heading0),
            curvature=f32(host.curvature),
        )

    def project(self, xy: np.ndarray, step: float = 0.02) -> np.ndarray:
        """Arc length of the path point nearest to each of ``xy (M, 2)`` (to ``step``), over
        the path and a metre beyond each end. Shape: (M,)."""
        from scipy.spatial import cKDTree

        s = np.arange(-1.0, self.length + 1.0 + step, step)
        pts, _ = self.frame(s)
        _, i = cKDTree(pts).query(np.asarray(xy, float)[:, :2], workers=-1)
        return s[i]

    def to_dict(self) -> dict:
        return {
            "waypoints": self.waypoints.tolist(),
            "corner_radius": self.corner_radius,
            "length": self.length,
            "segments": list(self.kinds),
        }


def check_waypoints(waypoints) -> np.ndarray:
    """Waypoints as a (W, 2) float array, or ValueError naming what is wrong with them."""
    try:
        w = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"waypoints must be numbers X Y per point, got {waypoints!r}") from None
    if w.ndim == 1 and w.size % 2 == 0:
        w = w.reshape(-1, 2)
    if w.ndim != 2 or w.shape[1] != 2:
        raise ValueError(f"waypoints must be pairs X Y, got an array of shape {w.shape}")
    if len(w) < 2:
        raise ValueError(f"a path needs at least two waypoints, got {len(w)}")
    if len(w) > MAX_WAYPOINTS:
        raise ValueError(f"{len(w)} waypoints; at most {MAX_WAYPOINTS} are supported")
    bad = np.nonzero(~np.all(np.isfinite(w), axis=1))[0]
    if len(bad):
        raise ValueError(f"waypoint {int(bad[0])} is not finite: {w[bad[0]].tolist()}")
    leg = np.linalg.norm(np.diff(w, axis=0), axis=1)
    short = np.nonzero(leg < MIN_LEG)[0]
    if len(short):
        i = int(short[0])
        raise ValueError(
            f"waypoints {i} and {i + 1} repeat a point ({w[i].tolist()}, {w[i + 1].tolist()}): "
            f"consecutive waypoints must be at least {MIN_LEG} m apart"
        )
    return w
