"""Fixtures shared by the test modules: the ARMAR-4 model and its pytorch-kinematics reference
chain, and the shipped scenarios as the simulated sensor sees them (captured once per session)."""

from __future__ import annotations

import jax
import pytest

import afford_jax

# The settings the command line runs with (inline CPU dispatch, the compilation cache), before
# any test starts JAX's CPU backend.
afford_jax.configure()
# Tests also keep the quickest compiles (op-by-op dispatch compiles hundreds of tiny programs), so
# that a warm run reads them back instead of compiling them again.
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

# Compiled executables map their code into the process and stay cached; the suite compiles
# kernels for many scene sizes and robots, past the kernel's default memory-map limit (65530)
# in one process. After a module, when the maps pass this, the caches are dropped.
_MAX_MAPS = 30_000


def _map_count() -> int:
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux: no such limit to watch
        return 0


@pytest.fixture(autouse=True, scope="module")
def _bounded_code_maps():
    yield
    if _map_count() > _MAX_MAPS:
        afford_jax.clear_caches()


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


class ShippedScenes:
    """The shipped scenarios captured with seed 0 and their primitives (extracted with seed 0),
    each made once per session on first use: ``shipped["scenario_1a"]`` is
    ``(scenario, points, primitives)``. Every call gives a fresh copy of the points; the
    primitives are shared by every test (do not change them)."""

    def __init__(self):
        self._points: dict = {}
        self._primitives: dict = {}

    def scenario(self, name: str):
        from afford_jax.scene import load_scenario

        return load_scenario(name)

    def points(self, name: str):
        return self._points_of(name).copy()

    def _points_of(self, name: str):
        if name not in self._points:
            from afford_jax.scene import capture

            self._points[name] = capture(self.scenario(name), seed=0)
        return self._points[name]

    def primitives(self, name: str) -> list:
        if name not in self._primitives:
            from afford_jax.scene import extract_primitives

            self._primitives[name] = extract_primitives(self._points_of(name), seed=0)
        return self._primitives[name]

    def __getitem__(self, name: str) -> tuple:
        return self.scenario(name), self.points(name), self.primitives(name)


@pytest.fixture(scope="session")
def shipped() -> ShippedScenes:
    """Captures and primitives of the shipped scenarios, shared by the whole session."""
    return ShippedScenes()


@pytest.fixture(scope="session")
def planner_model():
    """The shipped ARMAR-4 pose model (the planner's own, cached per process)."""
    from afford_jax.planner import pose_model

    return pose_model()


@pytest.fixture(scope="session")
def planner_spheres(planner_model):
    """The collision spheres and self-collision pairs the planner checks with."""
    from afford_jax.planner import pose_spheres

    return pose_spheres(planner_model)
