"""Randomized hallways for the synthetic demonstrations: a floor, tables and rails.

Every supporting surface is a horizontal rectangle ``[x0, x1] x [y0, y1]`` at
height ``z`` in the world frame of a demonstration (path along +x from the
origin, floor at z = 0). The floor is implicit and unbounded. Tables are deep
rectangles whose near edge lies 0.3-0.5 m to the side of the path at heights
0.65-0.95 m (typical tables); rails are 5 cm wide bars at 0.8-0.95 m. Distances to surfaces feed
the contact segmentation.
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


@dataclass(frozen=True)
class Hallway:
    """A straight hallway: its length along +x and its support surfaces (floor implicit)."""

    length: float
    surfaces: tuple[Surface, ...] = field(default_factory=tuple)

    def mirrored(self) -> Hallway:
        return Hallway(self.length, tuple(s.mirrored() for s in self.surfaces))

    def boxes(self) -> np.ndarray:
        """Surfaces as rows ``(x0, x1, y0, y1, z)``. Shape: (S, 5)."""
        return np.array([s.as_row() for s in self.surfaces], dtype=np.float64).reshape(-1, 5)


def random_hallway(rng: np.random.Generator, length: float | None = None) -> Hallway:
    """A hallway 3-6 m long lined with tables or rails on one or both sides.

    As in the paper's demonstrations, every walk has support: both sides with probability
    0.5, one side (left or right alike) with 0.5. A side's support begins right after the
    start stance (0-0.4 m along the path) and runs to 0.3-0.6 m before the end, as one run
    or (probability 0.25) two runs with a short gap, so walking without a hand on a surface
    happens only at the very start and end.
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
            edge = float(rng.uniform(0.3, 0.5))
            if kind == "table":
                z = float(rng.uniform(0.65, 0.95))
                depth = float(rng.uniform(0.5, 0.9))
            else:
                z = float(rng.uniform(0.8, 0.95))
                depth = RAIL_WIDTH
            y_near, y_far = side * edge, side * (edge + depth)
            surfaces.append(Surface(kind, a, b, min(y_near, y_far), max(y_near, y_far), z))
    return Hallway(length, tuple(surfaces))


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
