"""Planning from a scenario or from any point cloud: the functions users call."""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np

from afford_jax._identity_cache import derived
from afford_jax.path import Path as GroundPath
from afford_jax.path import check_waypoints
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._plan import Plan, Task
from afford_jax.planner._problem import (
    Environment,
    PoseModel,
    check_robot,
    load_pose_model,
    perceive,
    robot_affordance,
)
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
    robot: str = "armar4",
) -> Environment:
    """Capture a scenario (name, YAML path or :class:`~afford_jax.scene.Scenario`) with the
    simulated sensor (``seed``) and perceive it for ``robot``'s palm and sole.

    Cached per process by the scenario's content: an edited YAML file is captured again.
    """
    return _environment(
        _scenario(scenario), int(seed), float(lam), float(cell_size), float(field_cell),
        float(max_rise), float(max_incline_deg), str(robot),
    )  # fmt: skip


@functools.lru_cache(maxsize=16)
def _environment(
    sc: Scenario, seed: int, lam: float, cell_size: float, field_cell: float, max_rise: float,
    max_incline_deg: float, robot: str = "armar4",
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
        affordance=robot_affordance(robot),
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
    start_xy=None,
    heading: float = 0.0,
    distance: float | None = None,
    params: PlannerParams | None = None,
    model: PoseModel | None = None,
    *,
    waypoints=None,
) -> Plan:
    """Plan in a perceived scene: from ``start_xy`` along ``heading`` (radians) for
    ``distance`` metres, or along the path through ``waypoints`` ((W, 2), the first the start;
    corners rounded by ``params.corner_radius``) for ``distance`` (default: the whole path).
    Bad starts and waypoints off the walkable ground give ``found=False`` with the reason."""
    params = params or PlannerParams()
    model = model or pose_model(params.robot)
    given_path = None
    if waypoints is not None:
        given = check_waypoints(waypoints)
        if start_xy is not None and not np.allclose(np.asarray(start_xy, float), given[0]):
            raise ValueError(
                f"start {np.asarray(start_xy).tolist()} is not the first waypoint {given[0].tolist()}"
            )
        given_path = GroundPath.through(given, params.corner_radius)
        start_xy, heading = given[0], float(given_path.heading0[0])
        if distance is None:
            distance = given_path.length
        elif float(distance) > given_path.length + 1e-9:
            raise ValueError(
                f"distance {distance} m exceeds the length {given_path.length:.3f} m of the path "
                "through the waypoints"
            )
    if start_xy is None or distance is None:
        raise ValueError("give a start and a distance, or waypoints")
    start_xy = np.asarray(start_xy, dtype=float).reshape(-1)
    if start_xy.shape != (2,) or not np.all(np.isfinite(start_xy)):
        raise ValueError(f"start must be two finite numbers X Y, got {start_xy.tolist()}")
    if not math.isfinite(heading):
        raise ValueError(f"heading must be finite, got {heading}")
    if not (math.isfinite(float(distance)) and float(distance) > 0):
        raise ValueError(f"distance must be a positive number of metres, got {distance!r}")
    lv = env.levelling
    given_xy, given_heading = start_xy, float(heading)
    level_w = None if given_path is None else given_path.waypoints
    if lv is not None:  # the start and heading are in the input frame: into the levelled one
        start_xy, heading = _level_task(lv, env.floor_z, start_xy, heading)
        if level_w is not None:
            level_w = np.stack([_level_task(lv, env.floor_z, w, 0.0)[0] for w in level_w])
    path = None if level_w is None else GroundPath.through(level_w, params.corner_radius)
    if path is not None:
        start_xy, heading = path.waypoints[0], float(path.heading0[0])
        distance = min(float(distance), path.length)
    ground = env.task_terrain(start_xy)
    start_z = ground.start_z if math.isfinite(ground.start_z) else env.floor_z
    task = Task(
        start=np.array([start_xy[0], start_xy[1], start_z]),
        heading=float(heading),
        distance=float(distance),
        path=path,
    )
    reason = None
    if not math.isfinite(ground.start_z):
        reason = (
            f"no walkable ground within 0.3 m of the start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) "
            "(start off the captured ground, or on a surface steeper than "
            f"max_incline_deg={params.max_incline_deg:g}); "
            + _nearest_support(env.foot.points, np.array([start_xy[0], start_xy[1], 0.0]))
        )
    if reason is None and path is not None:
        reason = _off_ground_waypoint(ground, path, given_path)
    if reason is None:
        # Ground no foot can pass (a step beyond max_rise, a slope beyond max_incline_deg in
        # the feet's lane) ends the task before the search; a gap in the seen ground does not.
        ahead = blockage(ground, task.course, task.distance)
        if ahead is not None and ahead[1] != "gap":
            reason = f"the path is blocked: {ahead[2]}"
    # With the collision test on, the kernel checks the start pose's whole body instead.
    if reason is None and params.collision_margin < 0:
        reason = _obstacle_reason(env, task.start)
    if reason is not None:
        plan = _refused(task, env, model, params, reason)
    else:
        plan = plan_path(env, model, task, params)
    if lv is not None:
        _unlevel_plan(plan, lv, given_xy, given_heading, given_path)
    return plan


def _refused(task: Task, env: Environment, model: PoseModel, params: PlannerParams, reason: str):
    """The plan of a task refused before the search: ``found=False`` with ``reason``."""
    return Plan(
        task=task,
        env_name=env.name,
        model=model,
        params=params,
        found=False,
        reason=reason,
        stats=dict(env.stats),
    )


# A waypoint lies on the task's walkable ground when some of it is within this of the point.
_WAYPOINT_GROUND = 0.3


def _off_ground_waypoint(ground, path: GroundPath, given: GroundPath | None) -> str | None:
    """The reason a task through ``path`` cannot start: its first waypoint (after the start)
    with no walkable ground of the start's region within ``_WAYPOINT_GROUND``, or None."""
    ring = _WAYPOINT_GROUND * np.stack(
        [
            np.cos(np.linspace(0, 2 * np.pi, 8, endpoint=False)),
            np.sin(np.linspace(0, 2 * np.pi, 8, endpoint=False)),
        ],
        axis=1,
    )
    shown = (given or path).waypoints
    for i, w in enumerate(path.waypoints[1:], start=1):
        probe = np.concatenate([w[None], w[None] + ring, w[None] + 0.5 * ring])
        if not np.isfinite(ground.at(probe)).any():
            return (
                f"waypoint {i} ({shown[i][0]:.2f}, {shown[i][1]:.2f}) is off the walkable ground "
                "of the start's region (off the captured floor, or on ground no step reaches)"
            )
    return None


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


def _unlevel_plan(plan: Plan, lv, start_xy, heading: float, path: GroundPath | None = None) -> None:
    """A plan made in the levelled frame written in the input frame: root poses and contacts
    rotated back, the task's start, heading and path as given, each pose's heading its root's;
    ``stats["levelling"]`` records it."""
    for pose in plan.poses:
        pose.root = lv.unlevel_pose7(np.asarray(pose.root, float)).tolist()
        pose.contacts = {
            ee: (lv.unlevel_points(np.asarray(pos, float)).tolist(), belief)
            for ee, (pos, belief) in pose.contacts.items()
        }
        h = lv.unlevel_vectors(np.array([math.cos(pose.heading), math.sin(pose.heading), 0.0]))
        pose.heading = math.atan2(h[1], h[0])
    start = lv.unlevel_points(np.asarray(plan.task.start, float))
    plan.task = Task(
        start=np.array([start_xy[0], start_xy[1], start[2]]),
        heading=heading,
        distance=plan.task.distance,
        path=path,
    )
    plan.stats["levelling"] = lv.to_dict()


def plan_scenario(
    scenario: str | Path | Scenario = DEFAULT_SCENARIO,
    distance: float | None = None,
    params: PlannerParams | None = None,
    seed: int = 0,
) -> Plan:
    """Plan a scenario (shipped name, YAML path or :class:`~afford_jax.scene.Scenario`) at
    ``distance`` (default: its first distance; a scenario with a ``path``: the whole path)."""
    params = params or PlannerParams()
    sc, env, source = _scenario_setup(scenario, params, seed)
    # A tilted capture (capture_tilt_deg) rotates the scene about the start: the path's
    # heading (or its waypoints) in the capture's frame.
    plan = plan_scenario_in(env, sc, distance, params)
    plan.scene_source = source
    return plan


def _scenario_setup(scenario: str | Path | Scenario, params: PlannerParams, seed: int):
    """The scenario, its perceived scene (cached) and its ``scene_source`` record (the file as
    planned: hashed before planning)."""
    from afford_jax.planner._source import scenario_source

    check_robot(params.robot)  # a bad robot or a missing pose model, before perception
    sc = _scenario(scenario)
    env = scenario_environment(
        sc, seed, params.lam, params.index_cell_size, params.field_cell, params.max_rise,
        params.max_incline_deg, params.robot,
    )  # fmt: skip
    return sc, env, scenario_source(scenario, sc, seed)


def plan_scenario_in(
    env: Environment,
    sc: Scenario,
    distance: float | None = None,
    params: PlannerParams | None = None,
    model: PoseModel | None = None,
) -> Plan:
    """Plan a scenario's own task in its perceived scene ``env``: its straight path along
    ``heading_deg`` (``distance`` default: its first), or its ``path`` (default: the whole
    path), in the capture's frame."""
    if sc.path:
        waypoints = _in_capture(sc, sc.waypoints())
        return plan_in(env, None, 0.0, distance, params, model, waypoints=waypoints)
    d = float(sc.distances[0] if distance is None else distance)
    return plan_in(env, sc.start, sc.capture_heading(), d, params, model)


def _in_capture(sc: Scenario, xy) -> np.ndarray:
    """Floor points (x, y) of a scenario in its capture's frame (``capture_tilt_deg``). Shape: (N, 2)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    start = sc.start_point
    p = np.column_stack([xy, np.full(len(xy), start[2])])
    return ((p - start) @ sc.capture_rotation().T + start)[:, :2]


def plan_scenario_path(
    scenario: str | Path | Scenario = DEFAULT_SCENARIO,
    waypoints=None,
    goal=None,
    distance: float | None = None,
    params: PlannerParams | None = None,
    seed: int = 0,
) -> Plan:
    """Plan in a scenario's scene along other ``waypoints`` ((W, 2), the first the start), or
    from its start to ``goal`` (x, y), routed (:func:`plan_to_goal`). Points in the scenario's
    frame."""
    if (waypoints is None) == (goal is None):
        raise ValueError("give waypoints or a goal")
    params = params or PlannerParams()
    sc, env, source = _scenario_setup(scenario, params, seed)
    if goal is not None:
        start, end = _in_capture(sc, [sc.start, goal])
        plan = plan_to_goal(env, start, end, params)
    else:
        plan = plan_in(
            env, None, 0.0, distance, params, waypoints=_in_capture(sc, check_waypoints(waypoints))
        )
    plan.scene_source = source
    return plan


def plan_cloud(
    cloud: str | Path | np.ndarray,
    start_xy=None,
    distance: float | None = None,
    heading_deg: float = 0.0,
    params: PlannerParams | None = None,
    seed: int = 0,
    up=None,
    *,
    waypoints=None,
    goal=None,
) -> Plan:
    """Plan in any registered point cloud (file or (N, 3) array).

    The path: from ``start_xy`` along ``heading_deg`` for ``distance``; or through
    ``waypoints`` ((W, 2), the first the start; ``distance`` defaults to the whole path); or
    from ``start_xy`` to ``goal`` (x, y), routed round what blocks the straight line
    (afford_jax.path.route; the route is recorded in ``plan.route``).

    Gravity: the cloud's up direction is estimated from its floor and other large
    near-horizontal planes (within 15 degrees of +z) and the cloud levelled when it is tilted;
    ``up`` (3 numbers, the input frame's up) overrides the estimate, ``up=False`` takes +z.
    ``start_xy``, ``heading_deg``, the waypoints and the goal are in the input frame, and so
    is the plan.
    """
    if sum(x is not None for x in (waypoints, goal)) > 1:
        raise ValueError("give waypoints or a goal, not both")
    if waypoints is not None:
        waypoints = check_waypoints(waypoints)
        start_xy = waypoints[0] if start_xy is None else start_xy
    if start_xy is None:
        raise ValueError("plan_cloud needs a start (start_xy) or waypoints")
    from afford_jax.scene import load_cloud

    params = params or PlannerParams()
    check_robot(params.robot)  # a bad robot or a missing pose model, before perception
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
        affordance=robot_affordance(params.robot),
    )
    if goal is not None:
        plan = plan_to_goal(env, start_xy, goal, params)
    else:
        plan = plan_in(
            env, start_xy, math.radians(heading_deg), distance, params, waypoints=waypoints
        )
    plan.scene_source = source
    return plan


def plan_to_goal(
    env: Environment,
    start_xy,
    goal,
    params: PlannerParams | None = None,
    model: PoseModel | None = None,
) -> Plan:
    """Plan from ``start_xy`` to ``goal`` (x, y, input frame) along a route over the walkable
    ground round what blocks the straight line (afford_jax.path.route_to_goal), written in
    ``plan.route``; no route gives ``found=False`` with the reason."""
    from afford_jax.path import route_to_goal

    params = params or PlannerParams()
    model = model or pose_model(params.robot)
    start_xy = np.asarray(start_xy, float).reshape(-1)
    goal_xy = np.asarray(goal, float).reshape(-1)
    for what, v in (("start", start_xy), ("goal", goal_xy)):
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{what} must be two finite numbers X Y, got {v.tolist()}")
    lv = env.levelling
    if lv is None:
        route = route_to_goal(env, start_xy, goal_xy, params, model)
    else:  # routed in the levelled frame, its waypoints written back in the input frame
        s_l = _level_task(lv, env.floor_z, start_xy, 0.0)[0]
        g_l = _level_task(lv, env.floor_z, goal_xy, 0.0)[0]
        route = route_to_goal(env, s_l, g_l, params, model)
        if route.waypoints is not None:
            w3 = np.column_stack([route.waypoints, np.full(len(route.waypoints), env.floor_z)])
            back = lv.unlevel_points(w3)[:, :2]
            back[0] = start_xy
            route = dataclasses.replace(route, waypoints=back, goal=goal_xy)
    if route.waypoints is None:
        start = np.asarray(start_xy, float)
        task = Task(start=np.array([start[0], start[1], env.floor_z]), heading=0.0, distance=1.0)
        plan = _refused(task, env, model, params, f"no route to the goal: {route.reason}")
    else:
        plan = plan_in(env, None, 0.0, None, params, model, waypoints=route.waypoints)
    plan.route = route.to_dict()
    return plan
