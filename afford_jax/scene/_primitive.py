"""Planar primitive: the contract between perception and affordances."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Primitive:
    """A planar patch extracted from a point cloud (host-side, numpy).

    The plane frame is ``centroid`` plus in-plane axes ``basis[0]`` (u) and
    ``basis[1]`` (v); ``normal = u x v``. For horizontal patches the normal
    points up (+z); for others it points towards the side the points were seen
    from.
    """

    normal: np.ndarray
    """Unit plane normal. Shape: (3,)."""
    centroid: np.ndarray
    """Mean of the inliers, on the plane. Shape: (3,)."""
    basis: np.ndarray
    """In-plane orthonormal axes u, v (rows), u along the patch's longer extent. Shape: (2, 3)."""
    extents: np.ndarray
    """Side lengths of the inliers' oriented bounding rectangle along u and v, metres. Shape: (2,)."""
    boundary: np.ndarray
    """Boundary polygon in plane coordinates (u, v) relative to ``centroid``, counter-clockwise, not closed. Shape: (K, 2)."""
    n_inliers: int
    """Number of cloud points assigned to this patch."""
    area: float = 0.0
    """Area of the boundary polygon, m^2."""
    inliers: np.ndarray | None = field(default=None, repr=False, compare=False)
    """Optional indices of the inlier points in the source cloud. Shape: (n_inliers,)."""

    def boundary_world(self) -> np.ndarray:
        """Boundary polygon in world coordinates. Shape: (K, 3)."""
        return self.centroid + self.boundary @ self.basis

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Plane coordinates to world points. Shape: (..., 2) -> (..., 3)."""
        return self.centroid + np.asarray(uv) @ self.basis
