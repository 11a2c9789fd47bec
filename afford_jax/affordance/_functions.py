"""Affordance belief functions over end-effector poses (Fig. 2 of the paper).

``Theta_Support(x) = Theta_G-Platform(x) AND Theta_Horizontal(p) AND Theta_Fixed(p)``
for a pose ``x`` on primitive ``p``, each a Dempster-Shafer mass triple (see
``_belief.py``). All functions take explicit leading batch axes ``(B, ...)``.

Choices (grounded in Kaiser et al.'s property and affordance belief functions):

- Theta_Horizontal(p): soft threshold on the tilt of the primitive normal
  against gravity, ``cos tilt = n . z`` (a normal facing down is not horizontal).
- Theta_Fixed(p): immobility is an assumption from geometry only, so the
  evidence confirms or stays ignorant, never refutes: a size source (area) and a
  structure source (longest extent: floors, walls) fused by Dempster's rule.
  Small patches keep most mass on ignorance.
- Theta_G-Platform(x): conjunction of the sources: the effector's rectangular
  footprint fits on the polygon at ``x`` (clearance = signed distance to the
  boundary minus the footprint's support function along the nearest edge's
  outward normal, soft threshold 0 -> ``margin_full``), the effector's contact
  axis (its z column) against the surface normal, and contact (distance of
  ``t(x)`` from the plane); and, for the hand only, its working height above
  the floor (a reach prior: hands support on furniture, not on the floor; the
  foot has no height rule, ``height_band: null``).
- The pose frame: columns ``x_e, y_e`` span the footprint (half-sizes along
  them), ``z_e`` points out of the palm or sole, i.e. along the surface normal
  in contact.
- An invalid primitive (padding, non-finite geometry) yields ``(0, 1, 0)``: no
  affordance, E = 0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from afford_jax.affordance._belief import (
    conjunction,
    dempster,
    masses,
    soft_threshold,
    support_evidence,
    threshold_evidence,
)
from afford_jax.affordance._geometry import PrimitiveArrays, polygon_signed_distance_by_id
from afford_jax.affordance._params import BeliefParams


def horizontal_belief(prims: PrimitiveArrays, params: BeliefParams) -> jax.Array:
    """Theta_Horizontal for every primitive. Shape: (K, 3)."""
    return threshold_evidence(
        prims.normal[:, 2], params.cos_tilt_lo, params.cos_tilt_hi, params.horizontal_certainty
    )


def fixed_belief(prims: PrimitiveArrays, params: BeliefParams) -> jax.Array:
    """Theta_Fixed for every primitive: size and structure evidence, Dempster-combined. Shape: (K, 3)."""
    size = support_evidence(prims.area, params.area_lo, params.area_hi, params.area_certainty)
    structure = support_evidence(
        prims.extent, params.extent_lo, params.extent_hi, params.extent_certainty
    )
    return dempster(size, structure)


def primitive_belief(prims: PrimitiveArrays, params: BeliefParams) -> jax.Array:
    """Theta_Horizontal AND Theta_Fixed per primitive, invalid ones set to (0, 1, 0). Shape: (K, 3)."""
    m = conjunction(horizontal_belief(prims, params), fixed_belief(prims, params))
    return jnp.where(prims.valid[:, None], m, jnp.array([0.0, 1.0, 0.0], m.dtype))


def footprint_support(
    half_size: jax.Array, direction: jax.Array, ax: jax.Array, ay: jax.Array
) -> jax.Array:
    """Reach of a rectangular footprint (axes ``ax``, ``ay``) along a unit in-plane ``direction``. Shape: (...)."""
    return half_size[0] * jnp.abs(jnp.sum(direction * ax, axis=-1)) + half_size[1] * jnp.abs(
        jnp.sum(direction * ay, axis=-1)
    )


def height_evidence(z: jax.Array, floor_z: jax.Array, params: BeliefParams) -> jax.Array:
    """Evidence that height ``z`` above the floor is in the effector's working band. Shape: (..., 3)."""
    h = z - floor_z
    b = params.height_band
    s = jnp.minimum(soft_threshold(h, b[0], b[1]), soft_threshold(h, b[3], b[2]))
    c = jnp.clip(params.height_certainty, 0.0, 1.0)
    return masses(c * s * s, c * (1.0 - s) * (1.0 - s))


def fit_evidence(clearance: jax.Array, params: BeliefParams) -> jax.Array:
    """Evidence that the footprint fits, from its clearance to the boundary. Shape: (..., 3)."""
    return threshold_evidence(clearance, 0.0, params.margin_full, params.fit_certainty)


def platform_belief(
    prims: PrimitiveArrays,
    pid: jax.Array,
    position: jax.Array,
    rotation: jax.Array,
    params: BeliefParams,
) -> jax.Array:
    """Theta_G-Platform of poses ``(position (B,3), rotation (B,3,3))`` on primitives ``pid (B,)``. Shape: (B, 3)."""
    k = jnp.clip(pid, 0, prims.normal.shape[0] - 1)
    n = prims.normal[k]
    basis = prims.basis[k]
    pos = jnp.where(jnp.isfinite(position), position, 0.0)
    rot = jnp.where(jnp.isfinite(rotation), rotation, 0.0)
    local = pos - prims.centroid[k]
    uv = jnp.einsum("bij,bj->bi", basis, local)
    height = jnp.sum(local * n, axis=-1)
    sd, edge_n = polygon_signed_distance_by_id(uv, k, prims.vertices, prims.edge_mask)
    # Footprint axes projected into the plane (exact for poses flat on the surface).
    ax = jnp.einsum("bij,bj->bi", basis, rot[:, :, 0])
    ay = jnp.einsum("bij,bj->bi", basis, rot[:, :, 1])
    clearance = sd - footprint_support(params.half_size, edge_n, ax, ay)
    fit = fit_evidence(clearance, params)
    cos_tilt = jnp.sum(rot[:, :, 2] * n, axis=-1)
    orient = threshold_evidence(
        cos_tilt, params.cos_ee_tilt_lo, params.cos_ee_tilt_hi, params.ee_tilt_certainty
    )
    contact = threshold_evidence(
        jnp.abs(height), params.contact_lo, params.contact_hi, params.contact_certainty
    )
    reach = height_evidence(pos[:, 2], prims.ground_z[k], params)
    m = conjunction(conjunction(fit, reach), conjunction(orient, contact))
    finite = jnp.all(jnp.isfinite(position), axis=-1) & jnp.all(
        jnp.isfinite(rotation), axis=(-2, -1)
    )
    ok = finite & (pid >= 0) & (pid < prims.normal.shape[0])
    return jnp.where(ok[:, None], m, masses(jnp.zeros_like(sd), jnp.ones_like(sd)))


def support_belief(
    prims: PrimitiveArrays,
    pid: jax.Array,
    position: jax.Array,
    rotation: jax.Array,
    params: BeliefParams,
) -> jax.Array:
    """Theta_Support of poses on primitives ``pid``: platform AND horizontal AND fixed. Shape: (B, 3)."""
    k = jnp.clip(pid, 0, prims.normal.shape[0] - 1)
    per_prim = primitive_belief(prims, params)[k]
    return conjunction(platform_belief(prims, pid, position, rotation, params), per_prim)
