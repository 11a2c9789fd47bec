"""Scenario files: a hallway with tables, ramps and boxes, a start pose and path distances.

A scenario is a YAML file validated with pydantic. Every size is in metres,
every angle in degrees, the world frame is z up with the floor at
``floor_z``. The shipped files live in ``afford_jax/scenarios/`` (package data, so an
installed package finds them); the repository's top-level ``scenarios/`` is a link to that
folder, not a copy.

A scenario may also describe a capture that is not level (``capture_tilt_deg``): the simulated
registered cloud is then rotated about the path start, as a hand-held or head-mounted sensor's
registration error would leave it; the scene itself (meshes, ground truth) stays level.

Every number must be finite (``.inf`` and ``.nan`` are refused). Limits on a scene's size,
checked before anything is built: a file of at most :data:`MAX_SCENARIO_BYTES`, at most :data:`MAX_SCENE_OBJECTS` tables, ramps and boxes
together, a hallway at most :data:`MAX_HALLWAY_M` long and wide, path distances of at most
:data:`MAX_DISTANCE_M`, and a sensor image of at most :data:`MAX_SENSOR_PIXELS` pixels.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Annotated

import numpy as np
import pydantic
import yaml
from pydantic import BaseModel, ConfigDict, Field

SCENARIO_NAMES = ("scenario_1a", "scenario_1b", "scenario_2", "scenario_3", "scenario_4")
UNEVEN_SCENARIOS = ("scenario_step", "scenario_stairs", "scenario_ramp", "scenario_4_tilted")
"""Shipped scenarios beyond the paper's flat hallway: a step, stairs, a ramp, a tilted capture."""
PATH_SCENARIOS = ("scenario_corner",)
"""Shipped scenarios whose path turns (``path``): an L-shaped corridor."""
ROBOT_SCENARIOS: dict[str, tuple[str, ...]] = {"g1": ("scenario_g1",)}
"""Shipped scenarios sized for a robot other than ARMAR-4 (the paper's are ARMAR-4's): robot
profile -> scenario names (tables at its working height)."""

MAX_SCENE_OBJECTS = 200
"""Most tables, ramps and boxes in one scenario, together (the shipped ones have 0-3)."""
MAX_HALLWAY_M = 100.0
"""Longest hallway length and width, metres."""
MAX_DISTANCE_M = 50.0
"""Longest path distance, metres."""
MAX_SENSOR_PIXELS = 1280 * 960
"""Most pixels per simulated view (width x height)."""
MAX_CAPTURE_TILT_DEG = 15.0
"""Largest capture roll and pitch (``Scenario.capture_tilt_deg``), degrees each."""
MAX_SCENARIO_BYTES = 1_000_000
"""Largest scenario file, bytes (checked before it is parsed; the shipped ones are < 3 kB)."""

_PACKAGE_DIR = Path(__file__).resolve().parent.parent / "scenarios"

Pos = Annotated[float, Field(gt=0.0)]
Length = Annotated[float, Field(gt=0.0, le=MAX_HALLWAY_M)]
Distance = Annotated[float, Field(gt=0.0, le=MAX_DISTANCE_M)]
NonNeg = Annotated[float, Field(ge=0.0)]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Size2 = tuple[Pos, Pos]
Size3 = tuple[Pos, Pos, Pos]
TiltDeg = Annotated[float, Field(ge=-MAX_CAPTURE_TILT_DEG, le=MAX_CAPTURE_TILT_DEG)]


class _Strict(BaseModel):
    """Unknown keys and non-finite numbers are errors; models are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Hallway(_Strict):
    """Floor slab and two side walls, parallel to the hallway's long axis."""

    center: Vec2
    """Hallway centre (x, y) on the floor, metres."""
    length: Length
    """Length along the long axis, metres."""
    width: Length
    """Distance between the inner faces of the two walls, metres."""
    yaw_deg: float = 0.0
    """Direction of the long axis, degrees from +x."""
    wall_height: Pos = 2.4
    """Height of the walls above the floor, metres."""
    wall_thickness: Pos = 0.1
    """Thickness of walls and floor slab, metres."""
    end_walls: bool = False
    """Also close the two short ends with walls."""


class Table(_Strict):
    """A table: a top slab on four legs, with a front apron on the side facing the path."""

    name: str
    """Name used in ground-truth tables and figures."""
    center: Vec2
    """Centre (x, y) of the top, metres."""
    size: Size2
    """Top length (along ``yaw_deg``) and depth, metres."""
    height: Pos
    """Height of the top surface above the floor, metres."""
    yaw_deg: float = 0.0
    """Direction of the top's length axis, degrees from +x."""
    top_thickness: Pos = 0.03
    """Thickness of the top slab, metres."""
    apron_height: NonNeg = 0.12
    """Height of the vertical front panel below the top (0: none), metres."""
    leg_size: Pos = 0.05
    """Side of the square legs, metres."""
    leg_inset: NonNeg = 0.06
    """Distance of the legs' outer faces from the top's edges, metres."""
    base_z: float | None = None
    """Height of the ground the table stands on (a landing, a platform), metres; default the
    floor (``floor_z``). ``height`` is measured from it."""


class Ramp(_Strict):
    """An inclined planar slab."""

    center: Vec3
    """Centre of the slab's top surface (x, y, z), metres."""
    size: Size3
    """Length (along ``yaw_deg``, before tilting), width and thickness, metres."""
    slope_deg: Annotated[float, Field(gt=-90.0, lt=90.0)]
    """Inclination: the surface rises along +length by this angle, degrees."""
    yaw_deg: float = 0.0
    """Direction of the ramp's length axis, degrees from +x."""


class Stairs(_Strict):
    """A flight of solid steps up from the ground and a landing at its top (``steps = 0``: a
    platform; ``steps = 1``: a single step onto a platform).

    Step ``k`` (1..steps) covers ``[(k - 1) run, k run)`` along ``yaw_deg`` from ``start`` and
    rises to ``base_z + k * rise``; the landing continues at the top height for ``landing``
    metres. Every step is a solid block down to the floor, so risers are walls.
    """

    start: Vec2
    """Foot of the first riser on the flight's centre line (x, y), metres."""
    yaw_deg: float = 0.0
    """Direction the flight climbs, degrees from +x."""
    width: Pos
    """Width of the steps and the landing, metres."""
    rise: Annotated[float, Field(gt=0.0, le=1.0)] = 0.15
    """Height of each step, metres."""
    run: Pos = 0.3
    """Depth of each tread, metres."""
    steps: Annotated[int, Field(ge=0, le=50)] = 1
    """Number of steps below the landing."""
    landing: NonNeg = 1.0
    """Length of the landing at the top, metres."""
    base_z: float = 0.0
    """Height above ``floor_z`` of the ground the flight starts from, metres."""

    @pydantic.model_validator(mode="after")
    def _nonempty(self):
        if self.steps == 0 and self.landing <= 0:
            raise ValueError("stairs need at least one step or a landing")
        return self

    def blocks(self) -> list[tuple[float, float, float]]:
        """(along from, along to, top height above ``floor_z``) of each step and the landing."""
        out = [
            ((k - 1) * self.run, k * self.run, self.base_z + k * self.rise)
            for k in range(1, self.steps + 1)
        ]
        if self.landing > 0:
            top = self.base_z + self.steps * self.rise
            out.append((self.steps * self.run, self.steps * self.run + self.landing, top))
        return out

    def top_at(self, xy: np.ndarray) -> np.ndarray:
        """Height above ``floor_z`` of the stairs' top surface over points ``xy`` (..., 2);
        NaN off the stairs. Shape: (...)."""
        a = math.radians(self.yaw_deg)
        u = np.array([math.cos(a), math.sin(a)])
        v = np.array([-u[1], u[0]])
        rel = np.asarray(xy, float)[..., :2] - np.asarray(self.start)
        along, side = rel @ u, rel @ v
        out = np.full(along.shape, np.nan)
        for lo, hi, top in self.blocks():
            out = np.where(
                (along >= lo) & (along < hi) & (np.abs(side) <= self.width / 2), top, out
            )
        return out


class Box(_Strict):
    """An axis-aligned (up to yaw) solid box."""

    center: Vec3
    """Centre of the box (x, y, z), metres."""
    size: Size3
    """Side lengths along the box's yawed x, y and world z, metres."""
    yaw_deg: float = 0.0
    """Rotation about z, degrees."""


class SensorConfig(_Strict):
    """Simulated Xtion-like depth sensor and where it is carried along the path."""

    width: Annotated[int, Field(gt=0)] = 160
    """Horizontal pixels per view."""
    height: Annotated[int, Field(gt=0)] = 120
    """Vertical pixels per view."""
    fov_deg: tuple[Pos, Pos] = (58.0, 45.0)
    """Horizontal and vertical field of view, degrees."""
    min_range: Pos = 0.5
    """Nearest valid depth, metres."""
    max_range: Pos = 3.5
    """Farthest valid depth, metres."""
    noise_k: NonNeg = 1.5e-3
    """Depth noise sigma = noise_k * depth^2, 1/metre."""
    dropout_base: Annotated[float, Field(ge=0.0, le=1.0)] = 0.02
    """Dropout probability at normal incidence."""
    grazing_start_deg: NonNeg = 60.0
    """Incidence angle where grazing dropouts begin, degrees."""
    grazing_end_deg: NonNeg = 85.0
    """Incidence angle beyond which every ray drops out, degrees."""
    eye_height: Pos = 1.5
    """Height of the head-mounted views above the floor, metres."""
    station_spacing: Pos = 1.5
    """Distance between viewing stations along the path, metres."""
    pitch_deg: float = 25.0
    """Downward pitch of the forward views, degrees."""
    side_yaw_deg: float = 70.0
    """Yaw of the side views from the path direction, degrees."""
    side_pitch_deg: float = 40.0
    """Downward pitch of the side views, degrees."""
    overview_height: Pos = 2.1
    """Height of the extra overview views (a raised sensor over each table), metres."""

    @pydantic.model_validator(mode="after")
    def _image_size(self):
        if self.width * self.height > MAX_SENSOR_PIXELS:
            raise ValueError(
                f"{self.width} x {self.height} pixels per view; at most {MAX_SENSOR_PIXELS:,} are supported"
            )
        return self


class Scenario(_Strict):
    """A hallway scene, a start pose and a straight path (see the module docstring)."""

    name: str
    """Scenario name, e.g. ``scenario_1a``."""
    description: str = ""
    """What the scenario tests."""
    floor_z: float = 0.0
    """Height of the floor surface, metres."""
    start: Vec2
    """Start of the path (x, y) on the floor, metres."""
    heading_deg: float = 0.0
    """Direction of the straight path (with ``path``: of its first leg), degrees from +x."""
    distances: Annotated[tuple[Distance, ...], Field(min_length=1)] = (2.0, 4.0, 6.0)
    """Path lengths to plan, metres (at least one)."""
    path: tuple[Vec2, ...] = ()
    """Waypoints (x, y) the path turns through after ``start``, the last its end (none: the
    straight path along ``heading_deg``); the corners are rounded (afford_jax.path). Left out
    of :meth:`model_dump` when empty."""
    hallway: Hallway
    """Floor and walls."""
    tables: tuple[Table, ...] = ()
    """Tables (support opportunities for the hands)."""
    ramps: tuple[Ramp, ...] = ()
    """Inclined slabs."""
    boxes: tuple[Box, ...] = ()
    """Solid boxes."""
    stairs: tuple[Stairs, ...] = ()
    """Steps, flights of stairs and platforms (walkable, unlike boxes)."""
    sensor: SensorConfig = SensorConfig()
    """Simulated capture settings."""
    capture_tilt_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)
    """Registration error of the captured cloud, (roll, pitch) in degrees, each within
    +-:data:`MAX_CAPTURE_TILT_DEG`: :func:`afford_jax.scene.capture` returns the cloud rotated
    about :attr:`start_point` by :meth:`capture_rotation`: one tilt by ``hypot(roll, pitch)``
    about the horizontal axis ``roll * direction + pitch * left`` (right-handed: a positive roll
    lifts the left side, a positive pitch lowers the path ahead; for one of them alone, a
    rotation about the path direction or its left axis). The scene, its meshes and its ground truth stay level. Left out
    of :meth:`model_dump` when zero, so the records and hashes of level scenarios do not change."""

    @pydantic.model_validator(mode="after")
    def _scene_size(self):
        n = len(self.tables) + len(self.ramps) + len(self.boxes) + len(self.stairs)
        if n > MAX_SCENE_OBJECTS:
            raise ValueError(
                f"{n:,} tables, ramps, boxes and stairs; at most {MAX_SCENE_OBJECTS} are supported"
            )
        return self

    @pydantic.model_validator(mode="after")
    def _path_follows_heading(self):
        if self.path:
            from afford_jax.path import check_waypoints

            w = check_waypoints(self.waypoints())
            first = math.degrees(math.atan2(w[1, 1] - w[0, 1], w[1, 0] - w[0, 0]))
            if abs((first - self.heading_deg + 180.0) % 360.0 - 180.0) > 0.5:
                raise ValueError(
                    f"heading_deg {self.heading_deg:g} must be the direction of the path's first "
                    f"leg, {first:.1f} deg"
                )
        return self

    @pydantic.model_serializer(mode="wrap")
    def _omit_level_capture(self, handler):
        data = handler(self)
        if isinstance(data, dict) and tuple(self.capture_tilt_deg) == (0.0, 0.0):
            data.pop("capture_tilt_deg", None)
        if isinstance(data, dict) and not self.path:
            data.pop("path", None)
        return data

    def waypoints(self) -> np.ndarray:
        """The path's waypoints from the start (``start`` then ``path``), or the straight
        path's two ends at the longest distance. Shape: (W, 2)."""
        if self.path:
            return np.array([self.start, *self.path], dtype=float)
        d = self.direction[:2]
        return np.array([self.start, np.asarray(self.start) + max(self.distances) * d])

    def course(self, corner_radius: float | None = None):
        """The path as an :class:`afford_jax.path.Path` (corners rounded by ``corner_radius``)."""
        from afford_jax.path import CORNER_RADIUS
        from afford_jax.path import Path as GroundPath

        corner_radius = CORNER_RADIUS if corner_radius is None else corner_radius
        if not self.path:
            return GroundPath.straight(
                self.start, math.radians(self.heading_deg), max(self.distances)
            )
        return GroundPath.through(self.waypoints(), corner_radius)

    def capture_rotation(self) -> np.ndarray:
        """Rotation from the scenario's (level) frame to its capture frame, about :attr:`start_point`:
        ``p_capture = start + R @ (p - start)`` (see ``capture_tilt_deg``); the identity when the
        capture is level. Shape: (3, 3)."""
        roll, pitch = (math.radians(a) for a in self.capture_tilt_deg)
        if roll == 0.0 and pitch == 0.0:
            return np.eye(3)
        # One tilt about a horizontal axis (the rotation vector roll * d + pitch * left): a
        # registration error tilts the up direction, it does not turn the scene about it.
        d = self.direction
        left = np.array([-d[1], d[0], 0.0])
        axis = roll * d + pitch * left
        angle = float(np.linalg.norm(axis))
        return _axis_rotation(axis / angle, angle)

    def capture_heading(self) -> float:
        """The path's heading in the capture's frame, radians (``heading_deg`` when level)."""
        d = self.capture_rotation() @ self.direction
        return math.atan2(d[1], d[0])

    @property
    def direction(self) -> np.ndarray:
        """Unit path direction (cos h, sin h, 0). Shape: (3,)."""
        h = math.radians(self.heading_deg)
        return np.array([math.cos(h), math.sin(h), 0.0])

    @property
    def start_point(self) -> np.ndarray:
        """Path start on the floor (x, y, floor_z). Shape: (3,)."""
        return np.array([self.start[0], self.start[1], self.floor_z])

    def ground_height(self, xy) -> np.ndarray:
        """World height of the walkable ground over points ``xy`` (..., 2): the highest of the
        floor, the stairs' treads and landings and the ramps' surfaces there (boxes are
        obstacles, not ground). Shape: (...)."""
        xy = np.asarray(xy, float)[..., :2]
        out = np.zeros(xy.shape[:-1])
        for st in self.stairs:
            out = np.fmax(out, st.top_at(xy))
        for r in self.ramps:
            out = np.fmax(out, _ramp_top(r, xy) - self.floor_z)
        return self.floor_z + out

    def table_base(self, t: Table) -> float:
        """World height of the ground table ``t`` stands on."""
        return self.floor_z + (0.0 if t.base_z is None else t.base_z)

    def ground_truth_tops(self) -> list[dict]:
        """One record per table top: ``name``, ``center`` (3,) world centre of the top surface,
        ``size`` (2,) length and depth, ``height`` above the floor, ``z`` world height, ``area`` m^2,
        ``yaw_deg``, ``lateral`` signed distance of the top's centre from the path line (left > 0)
        and ``near_edge`` distance of its nearest point from the path line."""
        out = []
        d = self.direction
        left = np.array([-d[1], d[0], 0.0])
        for t in self.tables:
            corners = _table_corners(t)
            rel = corners - self.start_point[:2]
            lat = rel @ left[:2]
            near = 0.0 if lat.min() <= 0.0 <= lat.max() else float(np.min(np.abs(lat)))
            c = np.array([t.center[0], t.center[1], self.table_base(t) + t.height])
            out.append(
                {
                    "name": t.name,
                    "center": c,
                    "size": np.array(t.size, dtype=float),
                    "height": float(t.height),
                    "z": float(c[2]),
                    "area": float(t.size[0] * t.size[1]),
                    "yaw_deg": float(t.yaw_deg),
                    "lateral": float((c[:2] - self.start_point[:2]) @ left[:2]),
                    "near_edge": near,
                }
            )
        return out


def _ramp_top(r: Ramp, xy: np.ndarray) -> np.ndarray:
    """World height of a ramp's top surface over points ``xy`` (..., 2); NaN off it."""
    length, width, _ = r.size
    a, sl = math.radians(r.yaw_deg), math.radians(r.slope_deg)
    u = np.array([math.cos(a), math.sin(a)])
    v = np.array([-u[1], u[0]])
    rel = xy - np.asarray(r.center[:2])
    along, side = rel @ u, rel @ v
    half = 0.5 * length * math.cos(sl)
    z = r.center[2] + along * math.tan(sl)
    return np.where((np.abs(along) <= half) & (np.abs(side) <= width / 2), z, np.nan)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Right-handed rotation by ``angle`` (radians) about the unit ``axis`` (Rodrigues). Shape: (3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _table_corners(t: Table) -> np.ndarray:
    """Corners (x, y) of a table top. Shape: (4, 2)."""
    a = math.radians(t.yaw_deg)
    u = np.array([math.cos(a), math.sin(a)])
    v = np.array([-u[1], u[0]])
    half = np.array(t.size) / 2.0
    c = np.array(t.center)
    return np.array(
        [c + su * half[0] * u + sv * half[1] * v for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )


def scenario_path(name: str) -> Path:
    """The YAML file of a shipped scenario (``afford_jax/scenarios/NAME.yaml``)."""
    p = _PACKAGE_DIR / f"{name}.yaml"
    if p.is_file():
        return p
    raise ValueError(f"unknown scenario {name!r}; available: {', '.join(available_scenarios())}")


def available_scenarios() -> tuple[str, ...]:
    """Names of the shipped scenario files."""
    return tuple(sorted(p.stem for p in _PACKAGE_DIR.glob("*.yaml")))


_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when installed


@functools.lru_cache(maxsize=64)
def _parse_file(path: str, text: str) -> Scenario:
    """A scenario file's text parsed and validated; kept per (file, text): a sweep loads the
    same files once per cell, and parsing and validating a file costs milliseconds
    (docs/measurements.md). Scenarios are immutable, so sharing one is safe."""
    try:
        data = yaml.load(text, Loader=_YAML_LOADER)
    except yaml.YAMLError as e:
        raise ValueError(f"scenario file {path!r} is not valid YAML: {e}") from e
    if not isinstance(data, dict):
        raise ValueError(f"scenario file {path!r} must hold a mapping at the top level")
    return parse_scenario(data, source=path)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by shipped name (``"scenario_1a"``) or by YAML path.

    Raises ``ValueError`` naming the file and the offending field on a missing field,
    a wrong type, a non-positive size or an unknown key. A file is parsed again only
    when its text changed.
    """
    p = Path(name_or_path)
    if p.suffix.lower() in (".yaml", ".yml") or p.is_file():
        if p.is_dir():
            raise ValueError(f"scenario file {str(p)!r} is a folder, not a file")
        if not p.is_file():
            raise ValueError(f"scenario file {str(p)!r} does not exist")
    else:
        p = scenario_path(str(name_or_path))
    size = p.stat().st_size
    if size > MAX_SCENARIO_BYTES:
        raise ValueError(
            f"scenario file {str(p)!r} is {size:,} bytes; at most {MAX_SCENARIO_BYTES:,} are "
            f"supported (at most {MAX_SCENE_OBJECTS} tables, ramps and boxes)"
        )
    try:
        text = p.read_text()
    except UnicodeDecodeError as e:
        raise ValueError(f"scenario file {str(p)!r} is not UTF-8 text: {e}") from None
    return _parse_file(str(p), text)


def parse_scenario(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a mapping (as read from YAML)."""
    if isinstance(data, dict):  # the size limit first: validating 100,000 tables takes long
        n = sum(
            len(v)
            for k in ("tables", "ramps", "boxes")
            if isinstance(v := data.get(k), (list, tuple))
        )
        if n > MAX_SCENE_OBJECTS:
            raise ValueError(
                f"scenario file {source!r} is invalid: {n:,} tables, ramps and boxes; at most "
                f"{MAX_SCENE_OBJECTS} are supported"
            )
    try:
        return Scenario.model_validate(data)
    except pydantic.ValidationError as e:
        lines = []
        for err in e.errors():
            loc = ".".join(str(x) for x in err["loc"]) or "<root>"
            lines.append(f"field '{loc}': {err['msg']}")
        raise ValueError(f"scenario file {source!r} is invalid: " + "; ".join(lines)) from None
