"""Fixtures shared by the test modules: the ARMAR-4 model and its pytorch-kinematics reference chain."""

from __future__ import annotations

import pytest

import afford_jax

# The settings the command line runs with (inline CPU dispatch, the compilation cache), before
# any test starts JAX's CPU backend.
afford_jax.configure()


@pytest.fixture(scope="session")
def robot():
    from afford_jax.robot import Robot

    return Robot.load("armar4")


@pytest.fixture(scope="session")
def pk_chain(robot):
    """float64 pytorch-kinematics chain of the same URDF: the trusted FK/IK reference."""
    import pytorch_kinematics as pk
    import torch

    return pk.build_chain_from_urdf(open(robot.urdf_path, "rb").read()).to(dtype=torch.float64)
