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
from afford_jax.planner._search import plan_path
from afford_jax.scene._scenario import Scenario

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


def _cell_size(params: PlannerParams) -> float:
    # The grid index answers radii up to its cell size; 0.25 m covers the default search radius.
    return max(0.25, float(params.max_cand_dist))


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
            f"max_incline_deg={params.max_incline_deg:g})"
        )
    # With the collision test on, the kernel checks the start pose's whole body instead.
    if reason is None and params.collision_margin < 0:
        reason = _obstacle_reason(env, task.start)
    if reason is not None:
        return Plan(
            task=task,
            env_name=env.name,
            model=model,
            params=params,
            found=False,
            reason=reason,
            stats=dict(env.stats),
        )
    return plan_path(env, model, task, params)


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
        sc, seed, params.lam, _cell_size(params), params.field_cell, params.max_rise,
        params.max_incline_deg,
    )  # fmt: skip
    d = float(sc.distances[0] if distance is None else distance)
    from afford_jax.planner._source import scenario_source

    source = scenario_source(scenario, sc, seed)  # the file as planned: hashed before planning
    plan = plan_in(env, sc.start, math.radians(sc.heading_deg), d, params)
    plan.scene_source = source
    return plan


def plan_cloud(
    cloud: str | Path | np.ndarray,
    start_xy,
    distance: float,
    heading_deg: float = 0.0,
    params: PlannerParams | None = None,
    seed: int = 0,
) -> Plan:
    """Plan in any registered point cloud (file or (N, 3) array); only gravity along -z is assumed."""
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
        cell_size=_cell_size(params),
        field_cell=params.field_cell,
        max_rise=params.max_rise,
        max_incline_deg=params.max_incline_deg,
    )
    plan = plan_in(env, start_xy, math.radians(heading_deg), distance, params)
    plan.scene_source = source
    return plan
