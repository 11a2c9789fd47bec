"""Planning from a scenario or from any point cloud: the functions users call."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from afford_jax._identity_cache import derived
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._plan import Plan, Task
from afford_jax.planner._problem import Environment, PoseModel, load_pose_model, perceive
from afford_jax.planner._search import _nearest_support, plan_path
from afford_jax.scene._scenario import Scenario
from afford_jax.terrain import blockage

DEFAULT_SCENARIO = "scenario_1a"

# A start is "inside an obstacle" when the scene has points in the robot's body column.
_BODY_RADIUS = 0.2
_BODY_Z = (0.25, 1.6)
_BODY_MAX_POINTS = 20


@functools.lru_cache(maxsize=4)
def pose_model(robot: str = "armar4") -> PoseModel:
    """The shipped pose model of ``robot`` (cached per process)."""
    return load_pose_model(robot)


def scenario_environment(
    scenario: str | Path | Scenario,
    seed: int = 0,
    lam: float = 0.5,
    cell_size: float = 0.25,
    field_cell: float = 0.03,
    max_rise: float = 0.2,
    max_incline_deg: float = 12.0,
) -> Environment:
    """Capture a scenario (name, YAML path or :class:`~afford_jax.scene.Scenario`) with the
    simulated sensor (``seed``) and perceive it.

    Cached per process by the scenario's content: an edited YAML file is captured again.
    """
    return _environment(
        _scenario(scenario), int(seed), float(lam), float(cell_size), float(field_cell),
        float(max_rise), float(max_incline_deg),
    )  # fmt: skip


@functools.lru_cache(maxsize=16)
def _environment(
    sc: Scenario, seed: int, lam: float, cell_size: float, field_cell: float, max_rise: float,
    max_incline_deg: float,
) -> Environment:  # fmt: skip
    from afford_jax.scene import capture

    return perceive(
        capture(sc, seed=seed),
        pivot_xy=sc.start,  # a tilted capture is levelled about the path start
        name=sc.name,
        lam=lam,
        seed=seed,
        cell_size=cell_size,
        field_cell=field_cell,
        max_rise=max_rise,
        max_incline_deg=max_incline_deg,
    )


def _scenario(scenario: str | Path | Scenario) -> Scenario:
    from afford_jax.scene import load_scenario

    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def _body_band(env: Environment, z: float):
    """A 2D tree of the scene points at body height above the ground at height ``z`` (built
    once per scene and start height; the points the distance field keeps, so isolated
    outliers do not count)."""
    from scipy.spatial import cKDTree

    pts = env.field_points
    h = pts[:, 2] - z
    return cKDTree(pts[(h > _BODY_Z[0]) & (h < _BODY_Z[1]), :2])


def _obstacle_reason(env: Environment, start: np.ndarray) -> str | None:
    z = round(float(start[2]), 3)
    tree = derived(env, ("body_band", z), lambda: _body_band(env, z))
    n = int(tree.query_ball_point(start[:2], _BODY_RADIUS, return_length=True))
    if n > _BODY_MAX_POINTS:
        return f"start ({start[0]:.2f}, {start[1]:.2f}) is inside an obstacle ({n} scene points in the robot's body column)"
    return None


def plan_in(
    env: Environment,
    start_xy,
    heading: float,
    distance: float,
    params: PlannerParams | None = None,
    model: PoseModel | None = None,
) -> Plan:
    """Plan in a perceived scene; ``heading`` in radians. Bad starts give ``found=False`` with the reason."""
    params = params or PlannerParams()
    model = model or pose_model()
    start_xy = np.asarray(start_xy, dtype=float).reshape(-1)
    if start_xy.shape != (2,) or not np.all(np.isfinite(start_xy)):
        raise ValueError(f"start must be two finite numbers X Y, got {start_xy.tolist()}")
    if not math.isfinite(heading):
        raise ValueError(f"heading must be finite, got {heading}")
    if not (math.isfinite(float(distance)) and float(distance) > 0):
        raise ValueError(f"distance must be a positive number of metres, got {distance!r}")
    lv = env.levelling
    given_xy, given_heading = start_xy, float(heading)
    if lv is not None:  # the start and heading are in the input frame: into the levelled one
        start_xy, heading = _level_task(lv, env.floor_z, start_xy, heading)
    ground = env.task_terrain(start_xy)
    start_z = ground.start_z if math.isfinite(ground.start_z) else env.floor_z
    task = Task(
        start=np.array([start_xy[0], start_xy[1], start_z]),
        heading=float(heading),
        distance=float(distance),
    )
    reason = None
    if not math.isfinite(ground.start_z):
        reason = (
            f"no walkable ground within 0.3 m of the start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) "
            "(start off the captured ground, or on a surface steeper than "
            f"max_incline_deg={params.max_incline_deg:g}); "
            + _nearest_support(env.foot.points, np.array([start_xy[0], start_xy[1], 0.0]))
        )
    if reason is None:
        # Ground no foot can pass (a step beyond max_rise, a slope beyond max_incline_deg in
        # the feet's lane) ends the task before the search; a gap in the seen ground does not.
        ahead = blockage(ground, task.start, task.direction, task.distance)
        if ahead is not None and ahead[1] != "gap":
            reason = f"the path is blocked: {ahead[2]}"
    # With the collision test on, the kernel checks the start pose's whole body instead.
    if reason is None and params.collision_margin < 0:
        reason = _obstacle_reason(env, task.start)
    if reason is not None:
        plan = Plan(
            task=task,
            env_name=env.name,
            model=model,
            params=params,
            found=False,
            reason=reason,
            stats=dict(env.stats),
        )
    else:
        plan = plan_path(env, model, task, params)
    if lv is not None:
        _unlevel_plan(plan, lv, given_xy, given_heading)
    return plan


def _level_task(lv, floor_z: float, start_xy: np.ndarray, heading: float):
    """An input-frame start (x, y on the captured floor) and heading in the levelled frame."""
    # The input floor is the levelled floor plane (z = floor_z) rotated back: up through
    # the pivot's foot on it.
    c = lv.unlevel_points(np.array([lv.pivot[0], lv.pivot[1], floor_z]))
    n = lv.up
    z = c[2] - (n[0] * (start_xy[0] - c[0]) + n[1] * (start_xy[1] - c[1])) / n[2]
    p = lv.level_points(np.array([start_xy[0], start_xy[1], z]))
    # The heading, too, is read in the input frame's plan view: the path runs along the input
    # floor under (cos h, sin h). Levelling (cos h, sin h, 0) itself and dropping its height
    # would turn the path by an angle of the order of the tilt squared (0.03 degrees at 2.8).
    c_h, s_h = math.cos(heading), math.sin(heading)
    d = lv.level_direction(np.array([c_h, s_h, -(n[0] * c_h + n[1] * s_h) / n[2]]))
    return p[:2], math.atan2(d[1], d[0])


def _unlevel_plan(plan: Plan, lv, start_xy, heading: float) -> None:
    """A plan made in the levelled frame written in the input frame: root poses and contacts
    rotated back, the task's start and heading as given; ``stats["levelling"]`` records it."""
    for pose in plan.poses:
        pose.root = lv.unlevel_pose7(np.asarray(pose.root, float)).tolist()
        pose.contacts = {
            ee: (lv.unlevel_points(np.asarray(pos, float)).tolist(), belief)
            for ee, (pos, belief) in pose.contacts.items()
        }
    start = lv.unlevel_points(np.asarray(plan.task.start, float))
    plan.task = Task(
        start=np.array([start_xy[0], start_xy[1], start[2]]),
        heading=heading,
        distance=plan.task.distance,
    )
    plan.stats["levelling"] = lv.to_dict()


def plan_scenario(
    scenario: str | Path | Scenario = DEFAULT_SCENARIO,
    distance: float | None = None,
    params: PlannerParams | None = None,
    seed: int = 0,
) -> Plan:
    """Plan a scenario (shipped name, YAML path or :class:`~afford_jax.scene.Scenario`) at
    ``distance`` (default: its first distance)."""
    params = params or PlannerParams()
    sc = _scenario(scenario)
    env = scenario_environment(
        sc, seed, params.lam, params.index_cell_size, params.field_cell, params.max_rise,
        params.max_incline_deg,
    )  # fmt: skip
    d = float(sc.distances[0] if distance is None else distance)
    from afford_jax.planner._source import scenario_source

    source = scenario_source(scenario, sc, seed)  # the file as planned: hashed before planning
    # A tilted capture (capture_tilt_deg) rotates the scene about the start: the path's
    # heading in the capture's frame.
    plan = plan_in(env, sc.start, sc.capture_heading(), d, params)
    plan.scene_source = source
    return plan


def plan_cloud(
    cloud: str | Path | np.ndarray,
    start_xy,
    distance: float,
    heading_deg: float = 0.0,
    params: PlannerParams | None = None,
    seed: int = 0,
    up=None,
) -> Plan:
    """Plan in any registered point cloud (file or (N, 3) array).

    Gravity: the cloud's up direction is estimated from its floor and other large
    near-horizontal planes (within 15 degrees of +z) and the cloud levelled when it is tilted;
    ``up`` (3 numbers, the input frame's up) overrides the estimate, ``up=False`` takes +z.
    ``start_xy`` and ``heading_deg`` are in the input frame, and so is the plan.
    """
    from afford_jax.scene import load_cloud

    params = params or PlannerParams()
    from afford_jax.planner._source import cloud_source
    from afford_jax.scene import check_cloud_limits

    points = load_cloud(cloud) if isinstance(cloud, (str, Path)) else np.asarray(cloud, float)
    name = str(cloud) if isinstance(cloud, (str, Path)) else "cloud"
    check_cloud_limits(points, name)  # extent and spacing, before anything large is allocated
    source = cloud_source(cloud, len(points), seed)
    env = perceive(
        points,
        name=name,
        lam=params.lam,
        seed=seed,
        cell_size=params.index_cell_size,
        field_cell=params.field_cell,
        max_rise=params.max_rise,
        max_incline_deg=params.max_incline_deg,
        up=up,
        pivot_xy=start_xy,
    )
    plan = plan_in(env, start_xy, math.radians(heading_deg), distance, params)
    plan.scene_source = source
    return plan
