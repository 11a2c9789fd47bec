"""Pose samplings S_p on the primitives (eq. 5) and the support point cloud P (eq. 6).

Sampling: on each primitive a grid of positions over its boundary polygon's
bounding box in plane coordinates, ``spacing`` apart and centred in the box,
times ``n_yaw`` orientations about the surface normal (yaw in [0, pi): the
footprints are symmetric under a half turn). Every pose lies flat on the
surface (``z_e`` = normal). Positions of all primitives are laid out in one
flat array of static, power-of-two capacity ``N`` (primitive ``k`` owns slots
``offsets[k]:offsets[k+1]``) with a mask; a position is a sample when it lies
inside or on its polygon. The sampling size is ``#samples = #positions x n_yaw``.

Point cloud: orientations are neglected (as in the paper), so ``P`` holds one
point per position, ``t(x)``, with ``E = max over yaw of E(Theta_Support(x))``,
kept where ``E > lam`` (strict, eq. 6).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax.affordance._belief import conjunction, expectation, threshold_evidence
from afford_jax.affordance._functions import (
    fit_evidence,
    footprint_support,
    height_evidence,
    primitive_belief,
)
from afford_jax.affordance._geometry import (
    PrimitiveArrays,
    next_pow2,
    pack_primitives,
    polygon_signed_distance_by_id,
)
from afford_jax.affordance._params import EFFECTORS, AffordanceParams, BeliefParams
from afford_jax.scene._primitive import Primitive


@jdc.pytree_dataclass
class SampleGrid:
    """Layout of the position grids of all primitives in one flat array."""

    origin: jax.Array
    """Plane coordinates (u, v) of each primitive's first grid position. Shape: (K, 2)."""
    n_u: jax.Array
    """Grid positions along u per primitive. Shape: (K,)."""
    offsets: jax.Array
    """First flat slot of each primitive; the last entry is the number of positions. Shape: (K + 1,)."""
    spacing: jax.Array
    """Grid step, m. Shape: ()."""


@jdc.pytree_dataclass
class SampleBeliefs:
    """Kernel output: every position slot with its best orientation's belief."""

    position: jax.Array
    """World position t(x) of each slot. Shape: (N, 3)."""
    primitive: jax.Array
    """Primitive of each slot (-1 for padding). Shape: (N,)."""
    expectation: jax.Array
    """max over yaw of E(Theta_Support), 0 where not a sample. Shape: (N,)."""
    best_yaw: jax.Array
    """Index of the yaw reaching that maximum. Shape: (N,)."""
    sample: jax.Array
    """True where the slot is a sample (inside its polygon, valid primitive). Shape: (N,)."""


def yaw_angles(n_yaw: int) -> np.ndarray:
    """The sampled orientations about the surface normal, radians. Shape: (n_yaw,)."""
    return (np.arange(n_yaw) * (math.pi / n_yaw)).astype(np.float32)


def sampling_capacity(n_positions: int) -> int:
    """Slots of the sampling kernel for ``n_positions`` grid positions: a power of two, at least 1024."""
    return next_pow2(n_positions, 1024)


def make_grid(prims: PrimitiveArrays, n_real: int, spacing: float) -> tuple[SampleGrid, int]:
    """Host: grid layout for the first ``n_real`` primitives; returns it and the number of positions."""
    verts = np.asarray(prims.vertices)
    emask = np.asarray(prims.edge_mask)
    valid = np.asarray(prims.valid)
    k = verts.shape[0]
    origin = np.zeros((k, 2), np.float32)
    n_u = np.ones(k, np.int32)
    counts = np.zeros(k, np.int64)
    for i in range(min(n_real, k)):
        m = int(emask[i].sum())
        if not valid[i] or m < 3:
            continue  # no polygon to sample: zero positions
        poly = verts[i, :m].astype(np.float64)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        ext = hi - lo
        n = np.floor(ext / spacing + 1e-6).astype(np.int64) + 1
        origin[i] = lo + 0.5 * (ext - (n - 1) * spacing)  # centre the grid in the box
        n_u[i] = n[0]
        counts[i] = n[0] * n[1]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    if offsets[-1] >= 2**31 - 1:
        raise ValueError(
            f"sampling grid of {offsets[-1]} positions is too large; raise the spacing"
        )
    grid = SampleGrid(
        origin=jnp.asarray(origin),
        n_u=jnp.asarray(n_u),
        offsets=jnp.asarray(offsets.astype(np.int32)),
        spacing=jnp.asarray(spacing, jnp.float32),
    )
    return grid, int(offsets[-1])


def _sample_beliefs(
    prims: PrimitiveArrays, grid: SampleGrid, yaws: jax.Array, params: BeliefParams, capacity: int
) -> SampleBeliefs:
    """Kernel: sample positions x yaws on all primitives and evaluate E(Theta_Support)."""
    slot = jnp.arange(capacity, dtype=jnp.int32)
    k_max = prims.normal.shape[0] - 1
    pid = jnp.clip(jnp.searchsorted(grid.offsets[1:], slot, side="right"), 0, k_max)
    in_range = slot < grid.offsets[-1]
    local = slot - grid.offsets[pid]
    nu = jnp.maximum(grid.n_u[pid], 1)
    iu, iv = local % nu, local // nu
    uv = grid.origin[pid] + grid.spacing * jnp.stack([iu, iv], axis=-1).astype(jnp.float32)
    world = prims.centroid[pid] + jnp.einsum("bi,bij->bj", uv, prims.basis[pid])
    sd, edge_n = polygon_signed_distance_by_id(uv, pid, prims.vertices, prims.edge_mask)
    sample = in_range & prims.valid[pid] & (sd >= 0.0)
    # Flat poses: the footprint axes are the yawed plane axes, contact and tilt are perfect.
    ax = jnp.stack([jnp.cos(yaws), jnp.sin(yaws)], axis=-1)
    ay = jnp.stack([-jnp.sin(yaws), jnp.cos(yaws)], axis=-1)
    reach = footprint_support(params.half_size, edge_n[:, None, :], ax[None], ay[None])
    fit = fit_evidence(sd[:, None] - reach, params)
    orient = threshold_evidence(
        jnp.float32(1.0), params.cos_ee_tilt_lo, params.cos_ee_tilt_hi, params.ee_tilt_certainty
    )
    contact = threshold_evidence(
        jnp.float32(0.0), params.contact_lo, params.contact_hi, params.contact_certainty
    )
    reach = height_evidence(world[:, 2], prims.ground_z[pid], params)[:, None, :]
    platform = conjunction(conjunction(fit, reach), conjunction(orient, contact))
    support = conjunction(platform, primitive_belief(prims, params)[pid][:, None, :])
    e = expectation(support)
    best = jnp.argmax(e, axis=-1).astype(jnp.int32)
    e_best = jnp.where(sample, jnp.max(e, axis=-1), 0.0)
    return SampleBeliefs(
        position=world,
        primitive=jnp.where(in_range, pid, -1),
        expectation=e_best,
        best_yaw=best,
        sample=sample,
    )


def _filter(beliefs: SampleBeliefs, lam: jax.Array) -> jax.Array:
    """Kernel: eq. 6's test, ``E > lam`` on samples. Shape: (N,)."""
    return beliefs.sample & (beliefs.expectation > lam)


sample_beliefs = jax.jit(_sample_beliefs, static_argnames=("capacity",))
filter_samples = jax.jit(_filter)


@dataclass
class SupportCloud:
    """The support point cloud P of one effector (host, numpy)."""

    points: np.ndarray
    """t(x) of the kept positions, world frame. Shape: (N, 3)."""
    expectation: np.ndarray
    """E(Theta_Support) at each point (max over yaw). Shape: (N,)."""
    primitive: np.ndarray
    """Index into the input primitive list. Shape: (N,)."""
    yaw: np.ndarray
    """Best yaw about the surface normal, radians. Shape: (N,)."""
    effector: str
    lam: float
    stats: dict[str, Any] = field(default_factory=dict)
    """Timings and sizes: affordance_s, sampling_size, point_cloud_s (Table I), n_points, ..."""


def resolve_params(params: AffordanceParams | str | Path | None) -> AffordanceParams:
    """``None`` -> the shipped parameters; a path -> that file; an AffordanceParams as is."""
    if params is None or isinstance(params, (str, Path)):
        return AffordanceParams.load(params)
    if isinstance(params, AffordanceParams):
        return params
    raise ValueError(
        f"params must be None, a path or AffordanceParams, not {type(params).__name__}"
    )


_COMPILED: dict[tuple, Any] = {}


def _compiled(
    prims: PrimitiveArrays, grid: SampleGrid, yaws: jax.Array, bp: BeliefParams, cap: int
):
    key = (prims.vertices.shape, yaws.shape, cap)
    if key not in _COMPILED:
        _COMPILED[key] = sample_beliefs.lower(prims, grid, yaws, bp, capacity=cap).compile()
    return _COMPILED[key]


def support_affordances(
    primitives: Sequence[Primitive],
    effector: str = "hand",
    lam: float | None = None,
    params: AffordanceParams | str | Path | None = None,
    ground_z: Sequence[float] | np.ndarray | None = None,
) -> SupportCloud:
    """Support affordances of ``effector`` ("hand" or "foot") on ``primitives``: the point cloud P (eq. 6).

    ``ground_z`` (one height per primitive) is the ground a robot using each primitive stands
    on, from which the effector's working height band is measured (default: the floor).

    ``lam`` defaults to the parameter file's ``lam``. Stats (Table I columns):
    ``affordance_s`` (packing, sampling and belief evaluation, compilation
    excluded, see ``compile_s``), ``sampling_size`` (poses evaluated),
    ``point_cloud_s`` (the filter of eq. 6 and the compaction).
    """
    if effector not in EFFECTORS:
        raise ValueError(f"unknown effector {effector!r}; available: {list(EFFECTORS)}")
    ap = resolve_params(params)
    lam = ap.lam if lam is None else lam
    try:
        lam = float(lam)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"lam must be a number, got {lam!r}") from exc
    if not math.isfinite(lam):
        raise ValueError(f"lam must be finite, got {lam}")
    prims_list = list(primitives)
    bp = ap.belief_params(effector)
    yaws = jnp.asarray(yaw_angles(ap.n_yaw))

    t0 = time.perf_counter()
    prims = pack_primitives(prims_list, max_edges=ap.max_edges, ground_z=ground_z)
    grid, n_pos = make_grid(prims, len(prims_list), ap.spacing)
    cap = sampling_capacity(n_pos)
    t_pack = time.perf_counter() - t0
    tc = time.perf_counter()
    kernel = _compiled(prims, grid, yaws, bp, cap)
    compile_s = time.perf_counter() - tc
    t1 = time.perf_counter()
    beliefs = jax.block_until_ready(kernel(prims, grid, yaws, bp))
    affordance_s = t_pack + time.perf_counter() - t1

    t2 = time.perf_counter()
    keep = np.asarray(filter_samples(beliefs, jnp.float32(lam)))
    sel = np.nonzero(keep)[0]
    points = np.asarray(beliefs.position)[sel]
    e = np.asarray(beliefs.expectation)[sel]
    pid = np.asarray(beliefs.primitive)[sel].astype(np.int64)
    yaw = np.asarray(yaws)[np.asarray(beliefs.best_yaw)[sel]]
    point_cloud_s = time.perf_counter() - t2
    n_samples = int(np.asarray(beliefs.sample).sum())
    stats = {
        "affordance_s": affordance_s,
        "sampling_size": n_samples * ap.n_yaw,
        "point_cloud_s": point_cloud_s,
        "compile_s": compile_s,
        "n_positions": n_samples,
        "n_points": int(len(sel)),
        "n_primitives": len(prims_list),
        "capacity": cap,
    }
    return SupportCloud(
        points=points.astype(np.float32),
        expectation=e.astype(np.float32),
        primitive=pid,
        yaw=yaw.astype(np.float32),
        effector=effector,
        lam=lam,
        stats=stats,
    )
