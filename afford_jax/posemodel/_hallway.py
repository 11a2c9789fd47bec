"""Randomized hallways for the synthetic demonstrations: a floor, tables and rails.

Every supporting surface is a horizontal rectangle ``[x0, x1] x [y0, y1]`` at
height ``z`` in the world frame of a demonstration (path along +x from the
origin, floor at z = 0). The floor is implicit and unbounded. Tables are deep
rectangles whose near edge lies 0.3-0.5 m to the side of the path at heights
0.65-0.95 m (typical tables); rails are 5 cm wide bars at 0.8-0.95 m. Distances to surfaces feed
the contact segmentation.

A hallway's ground may change height along the path (:func:`random_stair_hallway`): a
single step or a flight of stairs, up or down, as level segments ``(x_start, z)`` that hold
from ``x_start`` to the next segment's start (the first from ``-inf``). Treads and
platforms are support surfaces for the feet (:meth:`Hallway.boxes`), solid down to the floor
below them (their risers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RAIL_WIDTH = 0.05


@dataclass(frozen=True)
class Surface:
    """One horizontal support surface (a table top or a rail) of a hallway."""

    kind: str  # "table" or "rail"
    x0: float
    x1: float
    y0: float
    y1: float
    z: float

    @property
    def side(self) -> int:
        """+1 when the surface lies left of the path (y > 0), -1 when right."""
        return 1 if self.y0 + self.y1 > 0 else -1

    @property
    def near_edge(self) -> float:
        """Lateral distance of the edge nearest to the path (m)."""
        return float(min(abs(self.y0), abs(self.y1)))

    def mirrored(self) -> Surface:
        return Surface(self.kind, self.x0, self.x1, -self.y1, -self.y0, self.z)

    def as_row(self) -> list[float]:
        return [self.x0, self.x1, self.y0, self.y1, self.z]


# Lateral half-extent of treads and platforms as support boxes (m): wider than any stance.
GROUND_HALF_WIDTH = 2.0


@dataclass(frozen=True)
class Hallway:
    """A straight hallway: its length along +x, its support surfaces (floor implicit) and
    its ground: level segments ``(x_start, z)`` along the path (empty: the floor, z = 0)."""

    length: float
    surfaces: tuple[Surface, ...] = field(default_factory=tuple)
    ground: tuple[tuple[float, float], ...] = field(default_factory=tuple)

    def mirrored(self) -> Hallway:
        return Hallway(self.length, tuple(s.mirrored() for s in self.surfaces), self.ground)

    def segments(self) -> np.ndarray:
        """Level ground segments as rows ``(x0, x1, z)``, first from -inf, last to +inf."""
        if not self.ground:
            return np.array([[-np.inf, np.inf, 0.0]])
        g = np.asarray(self.ground, dtype=np.float64)
        x0 = np.r_[-np.inf, g[1:, 0]]
        x1 = np.r_[g[1:, 0], np.inf]
        return np.c_[x0, x1, g[:, 1]]

    def ground_at(self, x: np.ndarray | float) -> np.ndarray:
        """Ground height under positions ``x`` along the path (any shape)."""
        x = np.asarray(x, dtype=np.float64)
        if not self.ground:
            return np.zeros_like(x)
        g = np.asarray(self.ground, dtype=np.float64)
        return g[np.clip(np.searchsorted(g[:, 0], x, side="right") - 1, 0, len(g) - 1), 1]

    def ground_max_near(self, x: np.ndarray | float, reach: float) -> np.ndarray:
        """Highest ground within ``reach`` of positions ``x`` along the path."""
        x = np.asarray(x, dtype=np.float64)
        out = self.ground_at(x)
        for x0, x1, z in self.segments():
            near = (x + reach >= x0) & (x - reach < x1)
            out = np.where(near, np.maximum(out, z), out)
        return out

    def boxes(self) -> np.ndarray:
        """Support surfaces as rows ``(x0, x1, y0, y1, z)``: the hands' surfaces, then the
        ground's raised treads and platforms (the floor z = 0 is implicit). Shape: (S, 5)."""
        rows = [s.as_row() for s in self.surfaces]
        w = GROUND_HALF_WIDTH
        for x0, x1, z in self.segments():
            if z != 0.0:
                rows.append([max(x0, -w), min(x1, self.length + w), -w, w, z])
        return np.array(rows, dtype=np.float64).reshape(-1, 5)


def random_hallway(
    rng: np.random.Generator, length: float | None = None, scale: float = 1.0
) -> Hallway:
    """A hallway 3-6 m long lined with tables or rails on one or both sides.

    As in the paper's demonstrations, every walk has support: both sides with probability
    0.5, one side (left or right alike) with 0.5. A side's support begins right after the
    start stance (0-0.4 m along the path) and runs to 0.3-0.6 m before the end, as one run
    or (probability 0.25) two runs with a short gap, so walking without a hand on a surface
    happens only at the very start and end. ``scale`` (the demonstrator's size against
    ARMAR-4's) scales the surfaces' heights and their near edges' distances from the path.
    """
    length = float(rng.uniform(3.0, 6.0)) if length is None else float(length)
    u = float(rng.uniform())
    sides = (1, -1) if u < 0.5 else (1,) if u < 0.75 else (-1,)
    surfaces: list[Surface] = []
    for side in sides:
        x0 = float(rng.uniform(0.0, 0.4))
        x_end = length - float(rng.uniform(0.3, 0.6))
        bounds = [(x0, x_end)]
        if rng.uniform() < 0.25 and x_end - x0 > 2.4:
            cut = float(rng.uniform(x0 + 1.0, x_end - 1.2))
            gap = float(rng.uniform(0.15, 0.35))
            bounds = [(x0, cut), (cut + gap, x_end)]
        for a, b in bounds:
            kind = "rail" if rng.uniform() < 0.3 else "table"
            edge = float(rng.uniform(0.3, 0.5)) * scale
            if kind == "table":
                z = float(rng.uniform(0.65, 0.95)) * scale
                depth = float(rng.uniform(0.5, 0.9))
            else:
                z = float(rng.uniform(0.8, 0.95)) * scale
                depth = RAIL_WIDTH
            y_near, y_far = side * edge, side * (edge + depth)
            surfaces.append(Surface(kind, a, b, min(y_near, y_far), max(y_near, y_far), z))
    return Hallway(length, tuple(surfaces))


# Stairs and steps of the demonstrations (m): rises, runs, steps per flight; the share of
# walks with nothing beside them for the hands. 0, as for the hallway walks: whole feet-only
# sentences (NO_SUPPORT = 0.15 with 40 stair walks) made the n-gram model's plans in the
# paper's hallways drop every hand contact (docs/measurements.md, "Stair demonstrations"); the
# stair walks still walk stretches without a hand on anything, where a ledge or a table is out
# of reach.
NO_SUPPORT = 0.0
RISE_RANGE = (0.10, 0.18)
RUN_RANGE = (0.25, 0.35)
FLIGHT_STEPS = (2, 5)


def random_stair_hallway(
    rng: np.random.Generator,
    length: float | None = None,
    support: bool = True,
    same_ground: Hallway | None = None,
    scale: float = 1.0,
) -> Hallway:
    """A hallway 3.5-6 m long whose ground steps up or down: one step or a flight of stairs.

    Up or down alike; a single step with probability 0.4, else a flight of 2-5 steps, rises
    of 0.10-0.18 m and runs of 0.25-0.35 m (one of each per hallway). The change begins
    1.0-1.8 m along the path and the ground is level after it (a platform, a landing) to the
    end. Support along the walk (as in the hallways: both sides with probability 0.5, one
    side else) as pieces 0.6-1.4 m long (0.4-0.7 m over a change of level): a table beside
    level ground or a ledge (a wall top, 5 cm wide, stepping with the stairs), tops 0.7-0.9 m
    above the highest ground beside them; nothing without ``support``. ``same_ground``
    (a hallway) keeps its length and ground and draws only the support beside it. ``scale``
    (the demonstrator's size against ARMAR-4's) scales rises, runs, the support's heights
    and its distance from the path.
    """
    if same_ground is not None:
        base = Hallway(same_ground.length, (), same_ground.ground)
        return _stair_support(rng, base, support, scale)
    length = float(rng.uniform(3.5, 6.0)) if length is None else float(length)
    rise = float(rng.uniform(*RISE_RANGE)) * scale
    run = float(rng.uniform(*RUN_RANGE)) * scale
    n = 1 if rng.uniform() < 0.4 else int(rng.integers(FLIGHT_STEPS[0], FLIGHT_STEPS[1] + 1))
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    x_first = float(rng.uniform(1.0, 1.8))
    z0 = 0.0 if sign > 0 else n * rise
    levels = [(-np.inf, z0)] + [(x_first + i * run, z0 + sign * (i + 1) * rise) for i in range(n)]
    steps = tuple((float(x), float(z)) for x, z in levels)
    return _stair_support(rng, Hallway(length, (), steps), support, scale)


def _stair_support(
    rng: np.random.Generator, hallway: Hallway, support: bool, scale: float = 1.0
) -> Hallway:
    length = hallway.length
    surfaces: list[Surface] = []
    u = float(rng.uniform())
    sides = () if not support else (1, -1) if u < 0.5 else (int(rng.choice([1, -1])),)
    for side in sides:
        edge = float(rng.uniform(0.3, 0.45)) * scale
        x, x_end = float(rng.uniform(0.0, 0.3)), length - float(rng.uniform(0.3, 0.6))
        while x_end - x > 0.3:
            # One piece: a table beside level ground, else a ledge piece (a wall top that
            # steps with the stairs).
            b = min(x + float(rng.uniform(0.6, 1.4)), x_end)
            z_lo = float(hallway.ground_at(np.array([x, b])).min())
            z_hi = float(hallway.ground_max_near(0.5 * (x + b), 0.5 * (b - x)))
            level = z_hi - z_lo < 1e-9
            if not level:
                # Over a change of level a piece spans about two treads.
                b = min(x + float(rng.uniform(0.4, 0.7)), x_end)
                z_lo = float(hallway.ground_at(np.array([x, b])).min())
                z_hi = float(hallway.ground_max_near(0.5 * (x + b), 0.5 * (b - x)))
            kind = "table" if level and rng.uniform() < 0.6 else "ledge"
            depth = float(rng.uniform(0.5, 0.9)) if kind == "table" else RAIL_WIDTH
            y = (side * edge, side * (edge + depth))
            z = z_hi + float(rng.uniform(0.7, 0.9)) * scale
            surfaces.append(Surface(kind, x, b, min(y), max(y), z))
            x = b + float(rng.uniform(0.0, 0.2))
    return Hallway(length, tuple(surfaces), hallway.ground)


def surface_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance of points ``(..., 3)`` to the nearest supporting surface (floor z = 0 included).

    ``boxes`` are rows ``(x0, x1, y0, y1, z)`` ``(S, 5)``; a point counts as on a
    surface only from above or level with it (a hand under a table is not on it).
    Returns shape ``(...)``.
    """
    points = np.asarray(points, dtype=np.float64)
    best = np.abs(points[..., 2])
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    for x0, x1, y0, y1, z in boxes:
        dx = np.maximum(np.maximum(x0 - points[..., 0], points[..., 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - points[..., 1], points[..., 1] - y1), 0.0)
        dz = points[..., 2] - z
        # Below the top by more than 2 cm: not supported by it.
        dz = np.where(dz < -0.02, np.inf, np.abs(dz))
        best = np.minimum(best, np.sqrt(dx * dx + dy * dy + dz * dz))
    return best
