"""URDF -> kinematic tree on the host (numpy), parsed directly from the XML.

The tree is the input of :mod:`afford_jax.robot._arrays`; kernels never see it.
pytorch-kinematics is kept as the independent reference for tests, so this
parser does not use it. Links are ordered depth-first with children in
document order, which puts every link after its parent and gives ``q`` the
same joint order as pytorch-kinematics' ``get_joint_parameter_names()``.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

# Joint type codes shared with the kernels.
FIXED, REVOLUTE, PRISMATIC = 0, 1, 2
_TYPES = {"fixed": FIXED, "revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}
# Joints with more than one degree of freedom are held at their origin (not actuated).
_HELD = {"floating", "planar"}


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint as the tree needs it."""

    name: str
    type: int
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) parent link -> joint frame
    axis: np.ndarray  # (3,) unit axis in the joint frame
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None  # (source joint, multiplier, offset)


@dataclasses.dataclass(frozen=True)
class UrdfTree:
    """Links in topological order (parents first) and the joint that attaches each."""

    name: str
    links: tuple[str, ...]
    parent_joint: tuple[UrdfJoint | None, ...]  # None for the base link
    joints: dict[str, UrdfJoint]

    @property
    def base(self) -> str:
        return self.links[0]


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, n: int, default: float, what: str) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    try:
        vals = np.array([float(v) for v in text.split()])
    except ValueError as exc:
        raise ValueError(f"URDF: {what} = {text!r} is not {n} numbers") from exc
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise ValueError(f"URDF: {what} = {text!r} is not {n} finite numbers")
    return vals


def _parse_joint(el: ET.Element) -> UrdfJoint:
    name = el.get("name")
    kind = el.get("type")
    if not name:
        raise ValueError("URDF: a <joint> has no name")
    if kind not in _TYPES and kind not in _HELD:
        raise ValueError(
            f"URDF: joint {name!r} has unknown type {kind!r}; supported: {sorted(_TYPES)}"
        )
    parent, child = el.find("parent"), el.find("child")
    parent_link = parent.get("link", "") if parent is not None else ""
    child_link = child.get("link", "") if child is not None else ""
    if not parent_link or not child_link:
        raise ValueError(f"URDF: joint {name!r} needs <parent link=..> and <child link=..>")
    org = el.find("origin")
    xyz = _floats(None if org is None else org.get("xyz"), 3, 0.0, f"joint {name!r} origin xyz")
    rpy = _floats(None if org is None else org.get("rpy"), 3, 0.0, f"joint {name!r} origin rpy")
    origin = np.eye(4)
    origin[:3, :3] = rpy_matrix(rpy)
    origin[:3, 3] = xyz
    ax = el.find("axis")
    axis = np.array([1.0, 0.0, 0.0])  # URDF default axis
    if ax is not None:
        axis = _floats(ax.get("xyz"), 3, 0.0, f"joint {name!r} axis")
    type_code = _TYPES.get(kind, FIXED)
    if type_code != FIXED:
        norm = np.linalg.norm(axis)
        if norm < 1e-9:
            raise ValueError(f"URDF: joint {name!r} has a zero axis")
        axis = axis / norm
    lim = el.find("limit")
    lower, upper = -np.inf, np.inf
    if kind in ("revolute", "prismatic"):
        if lim is None:
            raise ValueError(f"URDF: {kind} joint {name!r} has no <limit>")
        lower = float(_floats(lim.get("lower"), 1, 0.0, f"joint {name!r} lower")[0])
        upper = float(_floats(lim.get("upper"), 1, 0.0, f"joint {name!r} upper")[0])
        if lower > upper:
            raise ValueError(f"URDF: joint {name!r} has lower {lower} > upper {upper}")
    mim = el.find("mimic")
    mimic = None
    if mim is not None and type_code != FIXED:
        mimic = (
            mim.get("joint", ""),
            float(_floats(mim.get("multiplier"), 1, 1.0, f"joint {name!r} mimic multiplier")[0]),
            float(_floats(mim.get("offset"), 1, 0.0, f"joint {name!r} mimic offset")[0]),
        )
    return UrdfJoint(name, type_code, parent_link, child_link, origin, axis, lower, upper, mimic)


def parse_urdf(source: str | Path | bytes) -> UrdfTree:
    """Parse a URDF file path (or its XML as bytes) into a :class:`UrdfTree`.

    Raises ``ValueError`` for XML that does not parse, a missing ``<robot>``,
    joints naming unknown links, a link with two parents, or several roots.
    """
    if isinstance(source, bytes):
        text, where = source, "<bytes>"
    else:
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"URDF file not found: {path}")
        text, where = path.read_bytes(), str(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"URDF {where} does not parse as XML: {exc}") from exc
    if root.tag != "robot":
        raise ValueError(f"URDF {where}: top element is <{root.tag}>, expected <robot>")
    link_names = [el.get("name", "") for el in root.findall("link")]
    if not link_names or any(not n for n in link_names):
        raise ValueError(f"URDF {where}: no links, or a <link> without a name")
    if len(set(link_names)) != len(link_names):
        raise ValueError(f"URDF {where}: duplicate link names")
    joints = [_parse_joint(el) for el in root.findall("joint")]
    known = set(link_names)
    by_child: dict[str, UrdfJoint] = {}
    children: dict[str, list[UrdfJoint]] = {n: [] for n in link_names}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in known:
                raise ValueError(f"URDF {where}: joint {j.name!r} names unknown link {end!r}")
        if j.child in by_child:
            raise ValueError(f"URDF {where}: link {j.child!r} has two parent joints")
        by_child[j.child] = j
        children[j.parent].append(j)
    roots = [n for n in link_names if n not in by_child]
    if len(roots) != 1:
        raise ValueError(f"URDF {where}: expected one root link, found {roots}")
    order: list[str] = []
    stack = [roots[0]]
    while stack:  # depth-first, children in document order
        link = stack.pop()
        order.append(link)
        stack.extend(j.child for j in reversed(children[link]))
    if len(order) != len(link_names):
        raise ValueError(
            f"URDF {where}: links {sorted(known - set(order))} are not connected to the root"
        )
    by_name = {j.name: j for j in joints}
    for j in joints:
        if j.mimic is not None and j.mimic[0] not in by_name:
            raise ValueError(f"URDF {where}: joint {j.name!r} mimics unknown joint {j.mimic[0]!r}")
    return UrdfTree(
        name=root.get("name", ""),
        links=tuple(order),
        parent_joint=tuple(by_child.get(n) for n in order),
        joints=by_name,
    )
