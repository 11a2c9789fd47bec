"""Voxel grids of point clouds: the means of the points in each occupied voxel (the down-sampling
of the simulated capture, and the voxels that primitive extraction grows regions over)."""

from __future__ import annotations

import numpy as np


def voxel_down_sample(points: np.ndarray, voxel: float) -> np.ndarray:
    """Mean point per occupied voxel of side ``voxel``, in voxel-key order (deterministic)."""
    pts, _, _ = voxel_means(np.asarray(points, dtype=np.float64), voxel)
    return pts


def voxel_means(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxel means, per input point the index of its voxel, and each voxel's integer grid key.
    Shapes: (M, 3), (N,), (M, 3)."""
    if not voxel > 0:
        raise ValueError(f"voxel size must be positive, got {voxel}")
    keys = np.floor((points - points.min(0)) / voxel).astype(np.int64)
    dims = keys.max(0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    codes, inv, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    out = np.empty((counts.shape[0], 3))
    for k in range(3):
        out[:, k] = np.bincount(inv, weights=points[:, k], minlength=counts.shape[0]) / counts
    ijk = np.stack(
        [codes // (dims[1] * dims[2]), (codes // dims[2]) % dims[1], codes % dims[2]], axis=1
    )
    return out, inv, ijk
