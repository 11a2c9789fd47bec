"""The task, the plan and its JSON form (schema ``afford_jax.plan/1``).

:meth:`Plan.save` writes :meth:`Plan.to_json`, a :class:`PlanJSON`; :func:`load_plan` reads
one back, checked, as the same typed dict (the pose model and the parameters objects stay
behind: the file names the robot and holds the parameters' values).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict, cast

import numpy as np

if TYPE_CHECKING:
    from afford_jax.path import Path as GroundPath
    from afford_jax.planner._params import PlannerParams
    from afford_jax.planner._problem import PoseModel

SCHEMA = "afford_jax.plan/1"


@dataclass(frozen=True)
class Task:
    """Walk ``distance`` metres from ``start`` (a floor point) along ``heading`` (radians), or
    along ``path`` when one is given (afford_jax.path: waypoints with rounded corners)."""

    start: np.ndarray
    """Floor point below the root at the start, world frame. Shape: (3,)."""
    heading: float
    """Path direction at the start, radians from +x about +z."""
    distance: float
    """Goal distance (arc length) along the path, metres."""
    path: GroundPath | None = None
    """The path through waypoints (its first is the start's x, y); None: the straight line
    along ``heading``."""

    @property
    def direction(self) -> np.ndarray:
        """Unit direction at the start. Shape: (3,)."""
        return np.array([math.cos(self.heading), math.sin(self.heading), 0.0])

    @cached_property
    def course(self) -> GroundPath:
        """The path the task walks: ``path``, or the straight line along ``heading``."""
        from afford_jax.path import Path as GroundPath

        if self.path is not None:
            return self.path
        return GroundPath.straight(self.start[:2], self.heading, self.distance)


class ContactJSON(TypedDict):
    position: list[float]
    """Support point, world frame, metres."""
    belief: float
    """E(Theta_Support) of the support point."""


class PoseJSON(TypedDict):
    """One pose of a plan (:meth:`PlanPose.to_json`)."""

    name: str
    support: list[str]
    distance: float
    """Arc length travelled along the path (the straight path's distance), metres."""
    root: list[float]
    joints: list[float]
    contacts: dict[str, ContactJSON]
    clearance: float | None
    clearance_link: str | None
    heading: float
    """Heading of the root (the path's tangent at ``distance``), radians from +x."""


class EffectorJSON(TypedDict):
    link: str
    offset: list[float]


class RobotJSON(TypedDict):
    name: str
    urdf: str
    root_link: str
    joint_names: list[str]
    end_effectors: dict[str, EffectorJSON]


class _PlanJSONFields(TypedDict):
    schema: str
    robot: RobotJSON
    scene: str
    start: list[float]
    direction: list[float]
    distance_m: float
    params: dict[str, Any]
    found: bool
    reason: str | None
    log10_prob: float | None
    poses: list[PoseJSON]
    stats: dict[str, Any]


class PathJSON(TypedDict):
    waypoints: list[list[float]]
    """The path's waypoints (x, y), the first at the start, world frame."""
    corner_radius: float
    length: float
    """Arc length from the first waypoint to the last, metres."""
    segments: list[str]


class PlanJSON(_PlanJSONFields, total=False):
    """A plan file's content (schema ``afford_jax.plan/1``): :meth:`Plan.to_json`, :func:`load_plan`."""

    path: PathJSON
    """The path the poses follow (a task through waypoints; absent for a straight task)."""
    route: dict[str, Any]
    """How the path was routed to a goal (``--goal``; absent otherwise)."""

    scene_source: dict[str, Any]
    """What ``afford-jax show`` needs to redraw the planned scene (only when known)."""


@dataclass
class PlanPose:
    name: str
    support: list[str]
    distance: float
    root: list[float]
    joints: list[float]
    contacts: dict[str, tuple[list[float], float]]
    """End effector -> (support position, belief)."""
    clearance: float | None = None
    """Smallest distance of the body (hands and feet in contact apart) to the scene, metres
    (None: the collision test was off)."""
    clearance_link: str | None = None
    """Link of the sphere that has ``clearance``."""
    heading: float = 0.0
    """Heading of the root, radians from +x (the path's tangent at ``distance``)."""

    def to_json(self) -> PoseJSON:
        return {
            "name": self.name,
            "support": self.support,
            "distance": self.distance,
            "root": self.root,
            "joints": self.joints,
            "contacts": {
                ee: {"position": pos, "belief": b} for ee, (pos, b) in self.contacts.items()
            },
            "clearance": self.clearance,
            "clearance_link": self.clearance_link,
            "heading": self.heading,
        }


def set_headings(poses: list[PlanPose], task: Task) -> list[PlanPose]:
    """Each pose's ``heading``: the tangent of the task's path at the pose's arc length."""
    if poses:
        _, heading = task.course.frame(np.array([p.distance for p in poses], float))
        for p, h in zip(poses, heading, strict=True):
            p.heading = float(h)
    return poses


@dataclass
class Plan:
    """A planned pose sequence (or why there is none) with the model and parameters that made it."""

    task: Task
    env_name: str
    model: PoseModel = field(repr=False)
    params: PlannerParams = field(repr=False)
    found: bool = False
    reason: str | None = None
    log10_prob: float | None = None
    poses: list[PlanPose] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)
    scene_source: dict[str, Any] | None = None
    """What ``afford-jax show`` needs to redraw the planned scene (afford_jax.planner._source)."""
    route: dict[str, Any] | None = None
    """How the path was routed to a goal (afford_jax.path.route_to_goal), when it was."""

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.poses]

    @property
    def hand_contacts(self) -> int:
        """Number of hand contacts (LH or RH) over all poses of the plan."""
        return sum(ee in ("LH", "RH") for p in self.poses for ee in p.contacts)

    def to_json(self) -> PlanJSON:
        robot = self.model.robot
        out: PlanJSON = {
            "schema": SCHEMA,
            "robot": {
                "name": robot.name,
                "urdf": str(robot.urdf_path),
                "root_link": robot.root_link,
                "joint_names": list(robot.joint_names),
                "end_effectors": {
                    ee: {
                        "link": robot.ee_link[ee],
                        "offset": np.asarray(robot.ee_offset[ee], float).tolist(),
                    }
                    for ee in robot.ee_link
                },
            },
            "scene": self.env_name,
            "start": np.asarray(self.task.start, float).tolist(),
            "direction": self.task.direction.tolist(),
            "distance_m": float(self.task.distance),
            "params": {**self.params.to_dict(), "ngram_order": int(self.model.tables.order)},
            "found": bool(self.found),
            "reason": self.reason,
            "log10_prob": self.log10_prob,
            "poses": [p.to_json() for p in self.poses],
            "stats": {
                k: (float(v) if isinstance(v, (float, np.floating)) else v)
                for k, v in self.stats.items()
            },
        }
        if self.task.path is not None:
            out["path"] = cast("PathJSON", self.task.path.to_dict())
        if self.route is not None:
            out["route"] = self.route
        if self.scene_source is not None:
            out["scene_source"] = self.scene_source
        return out

    def save(self, path: str | Path) -> None:
        """Write the plan JSON; atomically (a temporary file renamed over ``path``)."""
        from afford_jax._paths import write_atomic

        text = json.dumps(self.to_json(), indent=1, allow_nan=False, default=_jsonable)
        write_atomic(path, text)


def _jsonable(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v)}")


def load_plan(path: str | Path) -> PlanJSON:
    """Read a plan file written by :meth:`Plan.save` and check its schema and main fields."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a plan JSON file ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not an afford_jax plan (a JSON {type(data).__name__})")
    if data.get("schema") != SCHEMA:
        raise ValueError(
            f"{path}: not an afford_jax plan (schema {data.get('schema')!r}, expected {SCHEMA!r})"
        )
    missing = [k for k in ("robot", "scene", "params", "found", "poses") if k not in data]
    if missing:
        raise ValueError(f"{path}: the plan has no field {', '.join(map(repr, missing))}")
    if not isinstance(data["poses"], list) or not all(isinstance(p, dict) for p in data["poses"]):
        raise ValueError(f"{path}: field 'poses' must be a list of poses")
    return cast(PlanJSON, data)
