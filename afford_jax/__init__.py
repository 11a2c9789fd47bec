"""afford_jax: affordance-based multi-contact whole-body pose sequence planning in JAX.

Stages (one sub-package each): ``robot`` (URDF as arrays, FK, batched IK),
``scene`` (scenarios, simulated capture, primitive extraction), ``affordance``
(Dempster-Shafer belief functions, support point cloud, grid index),
``posemodel`` (pose vocabulary, demonstrations, n-gram model) and ``planner``
(Algorithms 1-3).

Importing the package changes no process-wide setting: JAX keeps its defaults and no
folder is created. :func:`configure` applies the settings the planner is tuned for
(inline CPU dispatch, a persistent compilation cache); the ``afford-jax`` command calls it,
and a notebook or program calls it first, before any JAX computation. :func:`clear_caches`
drops the compiled kernels a long-running process holds.
"""

from __future__ import annotations

from afford_jax._jax_setup import clear_caches, configure

__all__ = ["__version__", "clear_caches", "configure"]


def __getattr__(name: str) -> str:
    # The version lives in pyproject.toml alone; read from the installed metadata when asked.
    if name == "__version__":
        import importlib.metadata

        try:
            version = importlib.metadata.version("afford-jax")
        except importlib.metadata.PackageNotFoundError:  # a source tree that is not installed
            version = "0+unknown"
        globals()["__version__"] = version
        return version
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
