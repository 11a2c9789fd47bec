"""Pose-sequence planning (Algorithms 1-3): host search, jitted expansion kernel, sequential reference."""

from afford_jax.planner._api import (
    DEFAULT_SCENARIO,
    plan_cloud,
    plan_in,
    plan_scenario,
    plan_scenario_in,
    plan_scenario_path,
    plan_to_goal,
    pose_model,
    scenario_environment,
)
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._plan import SCHEMA, Plan, PlanJSON, PlanPose, Task, load_plan
from afford_jax.planner._problem import (
    Environment,
    PoseModel,
    check_robot,
    load_pose_model,
    perceive,
)
from afford_jax.planner._reference import ReferencePlanner
from afford_jax.planner._search import compile_count, plan_path, pose_spheres

__all__ = [
    "DEFAULT_SCENARIO",
    "SCHEMA",
    "Environment",
    "Plan",
    "PlanJSON",
    "PlanPose",
    "PlannerParams",
    "PoseModel",
    "ReferencePlanner",
    "Task",
    "check_robot",
    "compile_count",
    "load_plan",
    "load_pose_model",
    "perceive",
    "plan_cloud",
    "plan_in",
    "plan_path",
    "plan_scenario",
    "plan_scenario_in",
    "plan_scenario_path",
    "plan_to_goal",
    "pose_model",
    "pose_spheres",
    "scenario_environment",
]
