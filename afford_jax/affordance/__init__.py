"""Support affordances: Dempster-Shafer belief functions, pose samplings, the support cloud and its index.

The paper's Section III-A and III-C (eqs. 1, 4-6): primitives -> pose samplings
S_p -> Theta_Support = G-Platform AND Horizontal AND Fixed -> the support point
cloud P = {t(x) : E(Theta_Support(x)) > lam} -> a uniform-grid index for radius
queries inside jitted kernels. Every modelling choice is documented in the
module that makes it: ``_belief.py`` (mass functions, Dempster's rule,
conjunction, pignistic E), ``_functions.py`` (Theta_Horizontal, Theta_Fixed,
Theta_G-Platform, Theta_Support), ``_sampling.py`` (S_p and P), ``_grid.py``
(index, capacity, ties); parameters in ``params.yaml``. The support figure is
``afford_jax.report.plot_support``.
"""

from afford_jax.affordance._belief import expectation
from afford_jax.affordance._functions import support_belief
from afford_jax.affordance._geometry import PrimitiveArrays, pack_primitives
from afford_jax.affordance._grid import (
    GridIndex,
    RadiusResult,
    build_index,
    radius_query,
    radius_query_jit,
)
from afford_jax.affordance._params import AffordanceParams, BeliefParams
from afford_jax.affordance._ranked import RankedResult, ranked_query
from afford_jax.affordance._sampling import (
    SampleBeliefs,
    SampleGrid,
    SupportCloud,
    filter_samples,
    make_grid,
    sample_beliefs,
    sampling_capacity,
    support_affordances,
    yaw_angles,
)

__all__ = [
    "AffordanceParams",
    "BeliefParams",
    "GridIndex",
    "PrimitiveArrays",
    "RadiusResult",
    "RankedResult",
    "SampleBeliefs",
    "SampleGrid",
    "SupportCloud",
    "build_index",
    "expectation",
    "filter_samples",
    "make_grid",
    "pack_primitives",
    "radius_query",
    "radius_query_jit",
    "ranked_query",
    "sample_beliefs",
    "sampling_capacity",
    "support_affordances",
    "support_belief",
    "yaw_angles",
]
