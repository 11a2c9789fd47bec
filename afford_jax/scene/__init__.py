"""Scenes and perception: scenario files, scene meshes, simulated capture, cloud I/O, planar primitives,
levelling (the up direction of a cloud)."""

from afford_jax.scene._capture import (
    View,
    capture,
    capture_views,
    look_view,
    scenario_views,
)
from afford_jax.scene._cloud_io import (
    CLOUD_SUFFIXES,
    CloudInfo,
    check_cloud_limits,
    load_cloud,
    save_cloud,
)
from afford_jax.scene._extract import (
    cloud_spacing,
    extract_primitives,
    find_floor,
    surface_noise,
)
from afford_jax.scene._figures import (
    interactive_view,
    plot_cloud,
    plot_primitives,
    save_scene_figures,
)
from afford_jax.scene._level import (
    Levelling,
    UpEstimate,
    estimate_up,
    levelling,
)
from afford_jax.scene._mesh import build_scene_mesh, scene_parts
from afford_jax.scene._primitive import Primitive
from afford_jax.scene._scenario import (
    PATH_SCENARIOS,
    ROBOT_SCENARIOS,
    SCENARIO_NAMES,
    UNEVEN_SCENARIOS,
    Box,
    Hallway,
    Ramp,
    Scenario,
    SensorConfig,
    Stairs,
    Table,
    available_scenarios,
    load_scenario,
    parse_scenario,
    scenario_path,
)
from afford_jax.scene._voxels import voxel_down_sample

__all__ = [
    "CLOUD_SUFFIXES",
    "SCENARIO_NAMES",
    "PATH_SCENARIOS",
    "ROBOT_SCENARIOS",
    "UNEVEN_SCENARIOS",
    "Box",
    "Stairs",
    "CloudInfo",
    "Hallway",
    "Levelling",
    "Primitive",
    "Ramp",
    "Scenario",
    "SensorConfig",
    "Table",
    "UpEstimate",
    "View",
    "available_scenarios",
    "build_scene_mesh",
    "capture",
    "capture_views",
    "check_cloud_limits",
    "cloud_spacing",
    "estimate_up",
    "extract_primitives",
    "find_floor",
    "interactive_view",
    "levelling",
    "load_cloud",
    "load_scenario",
    "look_view",
    "parse_scenario",
    "plot_cloud",
    "plot_primitives",
    "save_cloud",
    "save_scene_figures",
    "scenario_path",
    "scenario_views",
    "scene_parts",
    "surface_noise",
    "voxel_down_sample",
]
