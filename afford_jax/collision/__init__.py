"""Collision: the robot as spheres per link, the scene as a distance field, and body clearance.

``robot_spheres(robot)`` fits spheres to the URDF's collision meshes (once per robot, cached on
disk); ``build_distance_field(points)`` turns a registered cloud into a grid of distances to the
nearest scene point (once per scene); the planner's expansion kernel checks every validated pose's
spheres against the field and against each other.
"""

from afford_jax.collision._check import (
    CONTACT_REACH,
    Clearance,
    PairBlocks,
    body_clearance,
    contact_spheres,
    pair_blocks,
    self_slack,
    sphere_slack,
)
from afford_jax.collision._field import (
    DistanceField,
    build_distance_field,
    empty_field,
    field_distance,
    isolated_points,
)
from afford_jax.collision._reference import (
    field_distances,
    reference_clearance,
    sphere_centers_np,
    tree_distances,
)
from afford_jax.collision._spheres import (
    RobotSpheres,
    drop_overlapping_pairs,
    link_collision_meshes,
    robot_spheres,
    sphere_centers,
)

__all__ = [
    "CONTACT_REACH",
    "Clearance",
    "PairBlocks",
    "DistanceField",
    "RobotSpheres",
    "body_clearance",
    "build_distance_field",
    "contact_spheres",
    "drop_overlapping_pairs",
    "link_collision_meshes",
    "empty_field",
    "field_distance",
    "field_distances",
    "isolated_points",
    "pair_blocks",
    "reference_clearance",
    "robot_spheres",
    "self_slack",
    "sphere_centers",
    "sphere_centers_np",
    "sphere_slack",
    "tree_distances",
]
