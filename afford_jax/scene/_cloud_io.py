"""Point-cloud files: ``.ply`` and ``.pcd`` (open3d), ``.xyz`` (text) and ``.npy`` (numpy)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d

CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".npy")
MIN_PLANE_POINTS = 3


@dataclass(frozen=True)
class CloudInfo:
    """What :func:`load_cloud` read."""

    path: str
    """The file read."""
    n_read: int
    """Points in the file."""
    n_dropped: int
    """Non-finite points dropped."""


def _check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise ValueError(
            f"unsupported point-cloud format {suffix!r} of {str(path)!r}; supported: {', '.join(CLOUD_SUFFIXES)}"
        )
    return suffix


def _read_raw(path: Path, suffix: str) -> np.ndarray:
    if suffix == ".npy":
        arr = np.load(path, allow_pickle=False)
    elif suffix == ".xyz":
        try:
            arr = np.loadtxt(path, ndmin=2, comments="#")
        except ValueError as e:
            raise ValueError(
                f"{str(path)!r} is not a whitespace-separated x y z text file: {e}"
            ) from e
        if arr.size == 0:
            arr = np.zeros((0, 3))
    else:
        # open3d drops non-finite points itself unless told otherwise; keep them to count them here.
        pcd = o3d.io.read_point_cloud(
            str(path), format="auto", remove_nan_points=False, remove_infinite_points=False
        )
        arr = np.asarray(pcd.points)
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise ValueError(
            f"{str(path)!r} must hold points of shape (N, 3) (extra columns ignored), got {arr.shape}"
        )
    return arr[:, :3]


def load_cloud(path: str | Path, *, min_points: int = MIN_PLANE_POINTS, return_info: bool = False):
    """Read a cloud from ``.ply``, ``.pcd``, ``.xyz`` or ``.npy``; non-finite points are dropped.

    Returns ``points`` (N, 3) float64, or ``(points, CloudInfo)`` with ``return_info``.
    Raises ``ValueError`` for a missing file, an unknown format, an empty cloud, or fewer than
    ``min_points`` finite points (3: the fewest that span a plane).
    """
    p = Path(path)
    suffix = _check_suffix(p)
    if not p.is_file():
        raise ValueError(f"point-cloud file {str(p)!r} does not exist")
    raw = _read_raw(p, suffix)
    finite = np.all(np.isfinite(raw), axis=1)
    pts = raw[finite]
    n_drop = int(raw.shape[0] - pts.shape[0])
    if raw.shape[0] == 0:
        raise ValueError(f"point cloud {str(p)!r} is empty")
    if pts.shape[0] < min_points:
        raise ValueError(
            f"point cloud {str(p)!r} has {pts.shape[0]} finite points ({n_drop} non-finite dropped); "
            f"at least {min_points} are needed for a plane"
        )
    info = CloudInfo(str(p), int(raw.shape[0]), n_drop)
    return (pts, info) if return_info else pts


def save_cloud(path: str | Path, points: np.ndarray) -> Path:
    """Write ``points`` (N, 3) as ``.ply`` / ``.pcd`` (binary, open3d), ``.xyz`` (text) or ``.npy``."""
    p = Path(path)
    suffix = _check_suffix(p)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    p.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".npy":
        np.save(p, pts)
    elif suffix == ".xyz":
        np.savetxt(p, pts, fmt="%.6f")
    else:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        if not o3d.io.write_point_cloud(str(p), pcd, write_ascii=False):
            raise ValueError(f"open3d could not write {str(p)!r}")
    return p
