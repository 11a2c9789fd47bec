"""Robot model: URDF as arrays, forward kinematics, limb Jacobians and batched IK.

``Robot.load("armar4")`` reads a profile (``robot/profiles/*.yaml``) and its
URDF; ``robot.arrays`` is the :class:`RobotArrays` pytree that every kernel
takes first. The ARMAR-4 URDF comes from the ``armar`` package (CC BY-NC 4.0)
and is never copied into this repository.
"""

from afford_jax.robot._arrays import RobotArrays, build_arrays
from afford_jax.robot._chain import limb_jacobian
from afford_jax.robot._fk import contact_points, fk_links
from afford_jax.robot._ik import (
    IK_DAMPING,
    IK_MAX_STEP,
    IKResult,
    LimbChains,
    limb_chains,
    solve_ik,
    solve_limb_chains,
)
from afford_jax.robot._profile import EE_NAMES, RobotProfile, available_profiles, load_profile
from afford_jax.robot._robot import Robot
from afford_jax.robot._urdf import UrdfTree, parse_urdf

__all__ = [
    "EE_NAMES",
    "IK_DAMPING",
    "IK_MAX_STEP",
    "IKResult",
    "LimbChains",
    "Robot",
    "RobotArrays",
    "RobotProfile",
    "UrdfTree",
    "available_profiles",
    "build_arrays",
    "contact_points",
    "fk_links",
    "limb_chains",
    "limb_jacobian",
    "load_profile",
    "parse_urdf",
    "solve_ik",
    "solve_limb_chains",
]
