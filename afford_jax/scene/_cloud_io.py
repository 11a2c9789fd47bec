"""Point-cloud files: ``.ply`` (read here, written by open3d), ``.pcd`` (open3d), ``.xyz`` (text)
and ``.npy`` (numpy).

A file that cannot be read completely is an error naming the file and what is wrong (a
truncated binary PLY, a header that promises more vertices than the file holds, a line of an
ASCII PLY with too few values, a file whose content is another format than its name says).
Rows that are read but hold NaN or infinity are dropped and counted in :class:`CloudInfo`.

Limits (checked before the points are converted): at most :data:`MAX_CLOUD_POINTS` points per
file. :func:`check_cloud_limits` checks what planning needs of a scene (extent and point
spacing, in metres) before any large allocation.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afford_jax._errors import BadInput

CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".npy")
MIN_PLANE_POINTS = 3

MAX_CLOUD_POINTS = 20_000_000
"""Most points one cloud file may hold (a scenario capture holds 0.3-0.4 million)."""
MAX_EXTENT_M = 100.0
"""Largest horizontal extent (x or y) of a scene to plan in, metres."""
MAX_HEIGHT_M = 20.0
"""Largest vertical extent (z) of a scene to plan in, metres."""
MIN_EXTENT_M = 0.5
"""Smallest horizontal extent of a scene to plan in, metres (the robot is wider)."""
MAX_SPACING_M = 0.25
"""Coarsest point spacing (median nearest-neighbour distance) in which surfaces are found, metres."""

_NPY_MAGIC = b"\x93NUMPY"
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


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
        raise BadInput(
            f"unsupported point-cloud format {suffix!r} of {str(path)!r}; supported: {', '.join(CLOUD_SUFFIXES)}"
        )
    return suffix


def _sniff(path: Path) -> str | None:
    """The format a file's first bytes announce (``.npy``, ``.ply``, ``.pcd``), or None."""
    with path.open("rb") as f:
        head = f.read(64)
    if head.startswith(_NPY_MAGIC):
        return ".npy"
    if re.match(rb"ply\r?\n", head):
        return ".ply"
    if head.startswith(b"# .PCD") or head.startswith(b"VERSION"):
        return ".pcd"
    return None


_FORMAT_NAMES = {".npy": "a NumPy .npy file", ".ply": "a PLY file", ".pcd": "a PCD file"}


def _check_content(path: Path, suffix: str) -> None:
    """The file's content is of the format its name says (messages say what it is instead)."""
    if path.stat().st_size == 0:
        raise BadInput(f"point-cloud file {str(path)!r} is empty (0 bytes)")
    found = _sniff(path)
    if found is not None and found != suffix:
        raise BadInput(
            f"point-cloud file {str(path)!r} is {_FORMAT_NAMES[found]}, but its name ends in "
            f"{suffix!r}; rename it to end in {found!r}"
        )
    if suffix in (".npy", ".ply") and found is None:
        raise BadInput(
            f"point-cloud file {str(path)!r} is not {_FORMAT_NAMES[suffix]} "
            f"(it does not start with {'the NumPy magic' if suffix == '.npy' else repr('ply')})"
        )


def _check_count(path: Path, n: int) -> None:
    if n > MAX_CLOUD_POINTS:
        raise BadInput(
            f"point cloud {str(path)!r} holds {n:,} points; at most {MAX_CLOUD_POINTS:,} are "
            "supported (down-sample it, e.g. to a 1-2 cm voxel grid)"
        )


def _read_npy(path: Path) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
    except ValueError as e:
        if "allow_pickle" in str(e):
            raise BadInput(
                f"{str(path)!r} holds Python objects, not numbers; refused (loading it would run code)"
            ) from None
        raise BadInput(f"{str(path)!r} is not a readable .npy file: {e}") from None
    except EOFError as e:
        raise BadInput(f"{str(path)!r} is truncated: {e}") from None
    if not isinstance(arr, np.ndarray):
        raise BadInput(f"{str(path)!r} must hold one array of points, not an archive")
    if arr.dtype.kind not in "iuf":
        raise BadInput(f"{str(path)!r} must hold numbers (N, 3), got dtype {arr.dtype}")
    if arr.ndim == 2:
        _check_count(path, arr.shape[0])
    return np.array(arr[:, :3] if arr.ndim == 2 else arr, dtype=np.float64)


def _ply_header(path: Path, data: bytes) -> tuple[str, list[tuple[str, int, list]], int]:
    """(format, elements as (name, count, properties), offset of the body)."""
    m = re.search(rb"end_header[ \t]*\r?\n", data[:65536])
    if m is None:
        raise BadInput(f"PLY file {str(path)!r} has no complete header (no end_header line)")
    lines = data[: m.start()].decode("ascii", "replace").splitlines()
    fmt: str | None = None
    elements: list[tuple[str, int, list[tuple[str, str, str, str | None]]]] = []
    for k, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        try:
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                if not elements:
                    raise ValueError("property before any element")
                props: tuple[str, str, str, str | None]
                if words[1] == "list":
                    props = (words[4], "list", _PLY_TYPES[words[2]], _PLY_TYPES[words[3]])
                else:
                    props = (words[2], "scalar", _PLY_TYPES[words[1]], None)
                elements[-1][2].append(props)
            else:
                raise ValueError(f"unknown keyword {words[0]!r}")
        except (IndexError, KeyError, ValueError) as e:
            raise BadInput(f"PLY file {str(path)!r}: bad header line {k} {line!r} ({e})") from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise BadInput(f"PLY file {str(path)!r}: unknown or missing format {fmt!r}")
    return fmt, elements, m.end()


def _read_ply(path: Path) -> np.ndarray:
    data = path.read_bytes()
    fmt, elements, body = _ply_header(path, data)
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise BadInput(f"PLY file {str(path)!r} has no vertex element")
    vi = names.index("vertex")
    n, props = elements[vi][1], elements[vi][2]
    pnames = [p[0] for p in props]
    for c in "xyz":
        if c not in pnames:
            raise BadInput(f"PLY file {str(path)!r}: its vertices have no property {c!r}")
    _check_count(path, n)
    if fmt == "ascii":
        return _read_ply_ascii(path, data[body:], elements, vi, pnames)
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = body
    for k, (name, count, eprops) in enumerate(elements[: vi + 1]):
        if any(p[1] == "list" for p in eprops):
            if k == vi:
                raise BadInput(
                    f"PLY file {str(path)!r}: list properties of vertices are not supported"
                )
            offset = _skip_binary_lists(path, data, offset, name, count, eprops, order)
            continue
        dtype = np.dtype([(p[0], order + p[2]) for p in eprops])
        need = count * dtype.itemsize
        have = len(data) - offset
        if have < need:
            raise BadInput(
                f"PLY file {str(path)!r} is truncated: its header promises {count:,} {name} "
                f"records ({need:,} bytes), the file holds {have:,} bytes of them "
                f"({have // max(dtype.itemsize, 1):,} complete)"
            )
        if k == vi:
            rec = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            fixed = all(p[1] == "scalar" for e in elements for p in e[2])
            rest = (
                len(data)
                - offset
                - need
                - sum(
                    e[1] * np.dtype([(p[0], order + p[2]) for p in e[2]]).itemsize
                    for e in elements[vi + 1 :]
                )
            )
            if fixed and rest < 0:
                raise BadInput(
                    f"PLY file {str(path)!r} is truncated: it ends {-rest:,} bytes before the "
                    "elements its header promises after the vertices"
                )
            if fixed and rest >= dtype.itemsize:
                raise BadInput(
                    f"PLY file {str(path)!r} holds {rest:,} bytes more than its header describes "
                    f"({count:,} vertices): the header does not match the data"
                )
            return np.stack([rec[c].astype(np.float64) for c in "xyz"], axis=1)
        offset += need
    raise AssertionError("unreachable")


def _skip_binary_lists(path, data, offset, name, count, eprops, order) -> int:
    """Offset past ``count`` records of an element with list properties (before the vertices)."""
    for _ in range(count):
        for _, kind, t, it in eprops:
            if kind == "scalar":
                offset += np.dtype(t).itemsize
                continue
            ct = np.dtype(order + t)
            if offset + ct.itemsize > len(data):
                raise BadInput(f"PLY file {str(path)!r} is truncated inside its {name} element")
            m = int(np.frombuffer(data, ct, 1, offset)[0])
            offset += ct.itemsize + m * np.dtype(it).itemsize
    if offset > len(data):
        raise BadInput(f"PLY file {str(path)!r} is truncated inside its {name} element")
    return offset


def _read_ply_ascii(path: Path, body: bytes, elements, vi: int, pnames: list[str]) -> np.ndarray:
    lines = body.decode("ascii", "replace").splitlines()
    start = sum(e[1] for e in elements[:vi])
    n = elements[vi][1]
    scalar = all(p[1] == "scalar" for p in elements[vi][2])
    rows = lines[start : start + n]
    if len(rows) < n:
        raise BadInput(
            f"PLY file {str(path)!r} is truncated: its header promises {n:,} vertices, "
            f"the file holds {max(len(rows), 0):,} vertex lines"
        )
    if not scalar:
        raise BadInput(f"PLY file {str(path)!r}: list properties of vertices are not supported")
    cols = [pnames.index(c) for c in "xyz"]
    out = np.empty((n, 3))
    width = len(pnames)
    for k, line in enumerate(rows):
        words = line.split()
        if len(words) != width:
            raise BadInput(
                f"PLY file {str(path)!r}: vertex line {k + 1} holds {len(words)} values, "
                f"its header declares {width} ({line[:60]!r})"
            )
        try:
            out[k] = [float(words[c]) for c in cols]
        except ValueError:
            raise BadInput(
                f"PLY file {str(path)!r}: vertex line {k + 1} is not numbers ({line[:60]!r})"
            ) from None
    return out


def _read_pcd(path: Path) -> np.ndarray:
    import open3d as o3d

    # open3d drops non-finite points itself unless told otherwise; keep them to count them here.
    pcd = o3d.io.read_point_cloud(
        str(path),  # type: ignore[arg-type]  # open3d's stubs say PathLike; it takes str
        format="auto",
        remove_nan_points=False,
        remove_infinite_points=False,
    )
    arr = np.asarray(pcd.points)
    with path.open("rb") as f:
        head = f.read(4096).decode("ascii", "replace")
    m = re.search(r"^POINTS\s+(\d+)", head, re.MULTILINE)
    if m is not None and int(m.group(1)) != arr.shape[0]:
        raise BadInput(
            f"PCD file {str(path)!r} could not be read completely: its header promises "
            f"{int(m.group(1)):,} points, {arr.shape[0]:,} were read (truncated or corrupt)"
        )
    return arr


def _read_raw(path: Path, suffix: str) -> np.ndarray:
    _check_content(path, suffix)
    if suffix == ".npy":
        arr = _read_npy(path)
    elif suffix == ".xyz":
        try:
            arr = np.loadtxt(path, ndmin=2, comments="#")
        except (ValueError, UnicodeDecodeError) as e:
            raise BadInput(
                f"{str(path)!r} is not a whitespace-separated x y z text file: {e}"
            ) from None
        if arr.size == 0:
            arr = np.zeros((0, 3))
    elif suffix == ".ply":
        arr = _read_ply(path)
    else:
        arr = _read_pcd(path)
    arr = np.asarray(arr, dtype=np.float64)
    if arr.size == 0 and arr.ndim < 2:
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise BadInput(
            f"{str(path)!r} must hold points of shape (N, 3) (extra columns ignored), got {arr.shape}"
        )
    _check_count(path, arr.shape[0])
    return arr[:, :3]


def load_cloud(path: str | Path, *, min_points: int = MIN_PLANE_POINTS, return_info: bool = False):
    """Read a cloud from ``.ply``, ``.pcd``, ``.xyz`` or ``.npy``; non-finite points are dropped.

    Returns ``points`` (N, 3) float64, or ``(points, CloudInfo)`` with ``return_info``.
    Raises ``ValueError`` (:class:`~afford_jax.cli.BadInput`) for a missing file, a folder, an
    unknown format, content of another format than the name says, a file that cannot be read
    completely, more than :data:`MAX_CLOUD_POINTS` points, an empty cloud, or fewer than
    ``min_points`` finite points (3: the fewest that span a plane).
    """
    p = Path(path)
    suffix = _check_suffix(p)
    if p.is_dir():
        raise BadInput(f"point-cloud file {str(p)!r} is a folder, not a file")
    if not p.is_file():
        raise BadInput(f"point-cloud file {str(p)!r} does not exist")
    raw = _read_raw(p, suffix)
    finite = np.all(np.isfinite(raw), axis=1)
    pts = raw[finite]
    n_drop = int(raw.shape[0] - pts.shape[0])
    if raw.shape[0] == 0:
        raise BadInput(f"point cloud {str(p)!r} is empty (no points)")
    if pts.shape[0] < min_points:
        raise BadInput(
            f"point cloud {str(p)!r} has {pts.shape[0]} finite points ({n_drop} non-finite dropped); "
            f"at least {min_points} are needed for a plane"
        )
    info = CloudInfo(str(p), int(raw.shape[0]), n_drop)
    return (pts, info) if return_info else pts


def check_cloud_limits(points: np.ndarray, source: str = "cloud") -> None:
    """Refuse a scene that planning cannot handle, before anything large is allocated.

    The planner works in metres: a scene's horizontal extent must lie within
    [:data:`MIN_EXTENT_M`, :data:`MAX_EXTENT_M`], its height within :data:`MAX_HEIGHT_M`, and
    its points must be no sparser than :data:`MAX_SPACING_M` (median nearest-neighbour
    distance). A cloud in centimetres or millimetres fails the extent check, and the message
    says so. Raises :class:`~afford_jax.cli.BadInput`.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < MIN_PLANE_POINTS:
        raise BadInput(f"{source}: points must have shape (N >= 3, 3), got {pts.shape}")
    if pts.shape[0] > MAX_CLOUD_POINTS:
        raise BadInput(
            f"{source}: {pts.shape[0]:,} points; at most {MAX_CLOUD_POINTS:,} are supported"
        )
    finite = pts[np.all(np.isfinite(pts), axis=1)]
    if finite.shape[0] < MIN_PLANE_POINTS:
        raise BadInput(f"{source}: fewer than {MIN_PLANE_POINTS} finite points")
    ext = finite.max(0) - finite.min(0)
    size = f"{ext[0]:.3g} x {ext[1]:.3g} x {ext[2]:.3g}"
    units = " Is it in centimetres or millimetres? The planner expects metres."
    if max(ext[0], ext[1]) > MAX_EXTENT_M or ext[2] > MAX_HEIGHT_M:
        raise BadInput(
            f"{source}: the scene spans {size} units; at most {MAX_EXTENT_M:g} m across and "
            f"{MAX_HEIGHT_M:g} m high are supported.{units}"
        )
    if max(ext[0], ext[1]) < MIN_EXTENT_M:
        raise BadInput(
            f"{source}: the scene spans only {size} units; at least {MIN_EXTENT_M:g} m across "
            "is needed. Is it in kilometres? The planner expects metres."
        )
    from afford_jax.scene._extract import cloud_spacing

    spacing = cloud_spacing(finite)
    if spacing > MAX_SPACING_M:
        raise BadInput(
            f"{source}: its points are {spacing:.3g} units apart (median); surfaces are found in "
            f"clouds no sparser than {MAX_SPACING_M:g} m (or is it not in metres?)"
        )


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
        import open3d as o3d

        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        if not o3d.io.write_point_cloud(str(p), pcd, write_ascii=False):  # type: ignore[arg-type]
            raise ValueError(f"open3d could not write {str(p)!r}")
    return p
