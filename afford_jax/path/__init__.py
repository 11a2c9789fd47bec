"""Paths that turn: polylines of waypoints with rounded corners, and routes round obstacles.

:class:`Path` is the path a task walks (the paper's straight line is its two-waypoint case);
:func:`path_frame` gives its ground point and heading at an arc length, on the host and in the
planner's kernels; :func:`route_to_goal` routes a path to a goal over the walkable ground.
"""

from afford_jax.path._polyline import (
    CORNER_RADIUS,
    MAX_CORNER_DEG,
    MAX_WAYPOINTS,
    MIN_LEG,
    Path,
    PathArrays,
    check_waypoints,
    path_frame,
    segment_of,
)
from afford_jax.path._route import Route, body_half_width, free_cells, route_to_goal

__all__ = [
    "CORNER_RADIUS",
    "MAX_CORNER_DEG",
    "MAX_WAYPOINTS",
    "MIN_LEG",
    "Path",
    "PathArrays",
    "check_waypoints",
    "path_frame",
    "segment_of",
    "Route",
    "body_half_width",
    "free_cells",
    "route_to_goal",
]
