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

from afford_jax.affordance._belief import (
    belief,
    conjunction,
    dempster,
    expectation,
    masses,
    plausibility,
    soft_threshold,
    support_evidence,
    threshold_evidence,
    vacuous,
)
from afford_jax.affordance._functions import (
    fixed_belief,
    height_evidence,
    horizontal_belief,
    platform_belief,
    primitive_belief,
    support_belief,
)
from afford_jax.affordance._geometry import (
    PrimitiveArrays,
    pack_primitives,
    polygon_signed_distance,
    polygon_signed_distance_by_id,
)
from afford_jax.affordance._grid import (
    GridIndex,
    RadiusResult,
    build_index,
    radius_query,
    radius_query_jit,
)
from afford_jax.affordance._params import EFFECTORS, AffordanceParams, BeliefParams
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
    "GridIndex",
    "RadiusResult",
    "RankedResult",
    "build_index",
    "radius_query",
    "radius_query_jit",
    "ranked_query",
    "EFFECTORS",
    "AffordanceParams",
    "BeliefParams",
    "PrimitiveArrays",
    "SampleBeliefs",
    "SampleGrid",
    "SupportCloud",
    "belief",
    "conjunction",
    "dempster",
    "expectation",
    "filter_samples",
    "fixed_belief",
    "height_evidence",
    "horizontal_belief",
    "make_grid",
    "masses",
    "pack_primitives",
    "plausibility",
    "platform_belief",
    "polygon_signed_distance",
    "polygon_signed_distance_by_id",
    "primitive_belief",
    "sample_beliefs",
    "sampling_capacity",
    "soft_threshold",
    "support_affordances",
    "support_belief",
    "support_evidence",
    "threshold_evidence",
    "vacuous",
    "yaw_angles",
]
