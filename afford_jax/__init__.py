"""afford_jax: affordance-based multi-contact whole-body pose sequence planning in JAX.

Stages (one sub-package each): ``robot`` (URDF as arrays, FK, batched IK),
``scene`` (scenarios, simulated capture, primitive extraction), ``affordance``
(Dempster-Shafer belief functions, support point cloud, grid index),
``posemodel`` (pose vocabulary, demonstrations, n-gram model) and ``planner``
(Algorithms 1-3).
"""

from afford_jax._jax_setup import configure as _configure

_configure()

__version__ = "0.1.0"
