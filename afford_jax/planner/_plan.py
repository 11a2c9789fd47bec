"""The task, the plan and its JSON form (schema ``afford_jax.plan/1``)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA = "afford_jax.plan/1"


@dataclass(frozen=True)
class Task:
    """Walk ``distance`` metres from ``start`` (a floor point) along ``heading`` (radians)."""

    start: np.ndarray
    """Floor point below the root at the start, world frame. Shape: (3,)."""
    heading: float
    """Path direction, radians from +x about +z."""
    distance: float
    """Goal distance along the path, metres."""

    @property
    def direction(self) -> np.ndarray:
        return np.array([math.cos(self.heading), math.sin(self.heading), 0.0])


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

    def to_json(self) -> dict[str, Any]:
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
        }


@dataclass
class Plan:
    task: Task
    env_name: str
    model: Any = field(repr=False)
    params: Any = field(repr=False)
    found: bool = False
    reason: str | None = None
    log10_prob: float | None = None
    poses: list[PlanPose] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    scene_source: dict | None = None
    """What ``afford-jax show`` needs to redraw the planned scene (afford_jax.planner._source)."""

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.poses]

    @property
    def hand_contacts(self) -> int:
        """Number of hand contacts (LH or RH) over all poses of the plan."""
        return sum(ee in ("LH", "RH") for p in self.poses for ee in p.contacts)

    def to_json(self) -> dict[str, Any]:
        robot = self.model.robot
        return {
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
            **({"scene_source": self.scene_source} if self.scene_source is not None else {}),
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


def load_plan(path: str | Path) -> dict[str, Any]:
    """Read a plan JSON and check its schema."""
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
    return data
