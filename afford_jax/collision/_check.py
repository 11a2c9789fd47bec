"""Body clearance of placed poses: the robot's spheres against the scene and against each other.

Leading batch axis ``B`` (poses), then the robot's ``Ns`` spheres. The scene is a
:class:`~afford_jax.collision._field.DistanceField` of two channels: channel 0 holds the
distance to every scene point, channel 1 the distance to the points that lie off the
horizontal support surfaces (floor, table tops, treads). A pose is clear when every sphere
passes its rule (``d`` a channel's distance at the sphere centre, ``r`` its radius):

- a sphere of a hand or foot in contact (its end-effector link, a link below it, or a link of
  the same limb within ``CONTACT_REACH`` of the contact point, such as the forearm of a hand
  that leans on a table) may touch the support surfaces it stands or leans on, but nothing
  else: ``d_off - r >= margin``. Its support point is on such a surface by construction, and
  the sphere model reaches up to its tolerance beyond the mesh, so these spheres sit in the
  surface they touch;
- a sphere of a foot that is not in contact (the swing foot) may come close to the ground
  but not enter it: ``d_off - r >= margin`` and ``d_all - r >= -ground``, where ``ground``
  is the sphere model's tolerance (a sphere reaches that far beyond the mesh) plus the
  ground's noise in the cloud (points scattered about the floor plane): a sole that skims
  the floor passes, one that enters it by more does not;
- every other sphere clears the whole scene: ``d_all - r >= margin``;
- no self-collision pair overlaps: ``|c_i - c_j| - r_i - r_j >= 0``.

The pose's reported clearance is the smallest ``d_all - r`` over the spheres that are not in
contact (``d_off - r`` for the swing foot), with the sphere that has it: the body's distance
to the scene, apart from the hands and feet on or over the surfaces they use. It is at least
``margin`` for a pose that passes; distances beyond the field's truncation read as the
truncation, so a clearance near ``trunc - r`` is a lower bound.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax.collision._field import DistanceField, field_distance
from afford_jax.collision._spheres import RobotSpheres, sphere_centers
from afford_jax.robot import EE_NAMES, RobotArrays

_FEET = (EE_NAMES.index("LF"), EE_NAMES.index("RF"))
# Spheres of a contacting limb this close to its contact point count as the contact's own.
CONTACT_REACH = 0.25


@jdc.pytree_dataclass
class Clearance:
    """Collision test of a batch of poses."""

    ok: jax.Array
    """Every sphere passes its rule and no self-collision pair overlaps. Shape: (B,)."""
    clearance: jax.Array
    """Smallest distance from a sphere not in contact to the scene, metres. Shape: (B,)."""
    nearest: jax.Array
    """Sphere that has ``clearance``. Shape: (B,)."""
    worst: jax.Array
    """Sphere (scene rules) or first sphere of the pair (self-collision) that fails by the
    most, or has the least slack when none fails. Shape: (B,)."""
    self_ok: jax.Array
    """No self-collision pair overlaps. Shape: (B,)."""


def contact_spheres(
    spheres: RobotSpheres, centers: jax.Array, contact: jax.Array, in_contact: jax.Array
) -> jax.Array:
    """Which spheres belong to a contact (module docstring). Shape: (B, Ns).

    centers: (B, Ns, 3); contact: (B, 4, 3) contact points; in_contact: (B, 4).
    """
    limb = spheres.group[:, None] == jnp.arange(1, 5, dtype=spheres.group.dtype)[None, :]
    gap = centers[:, :, None, :] - jnp.where(in_contact[..., None], contact, 0.0)[:, None]
    near = jnp.sum(gap * gap, axis=-1) <= CONTACT_REACH**2  # (B, Ns, 4)
    own = spheres.distal[None] | (limb[None] & near)
    return jnp.any(own & in_contact[:, None, :], axis=-1)


def sphere_slack(
    spheres: RobotSpheres,
    distance: jax.Array,
    contact: jax.Array,
    in_contact: jax.Array,
    margin: jax.Array,
    ground: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Slack of every sphere's scene rule (>= 0: it passes) and its body clearance.

    distance: (B, Ns, 2) field channels at the centres; contact: (B, Ns) the spheres of a
    contact (:func:`contact_spheres`); in_contact: (B, 4) end effectors in contact. Returns
    (slack (B, Ns), body (B, Ns)) where ``body`` is ``d_all - r`` for spheres not in contact
    (``d_off - r`` for a swing foot: its distance to the ground is not a clearance) and +inf
    for contact spheres.
    """
    r = spheres.radius[None, :]
    d_all = distance[..., 0] - r
    d_off = distance[..., 1] - r
    foot = jnp.zeros(len(EE_NAMES), bool).at[jnp.array(_FEET)].set(True)
    swing = jnp.any(spheres.distal[None] & (foot & ~in_contact)[:, None, :], axis=-1) & ~contact
    slack = jnp.where(
        contact,
        d_off - margin,
        jnp.where(swing, jnp.minimum(d_off - margin, d_all + ground), d_all - margin),
    )
    return slack, jnp.where(contact, jnp.inf, jnp.where(swing, d_off, d_all))


@jdc.pytree_dataclass
class PairBlocks:
    """Self-collision pairs as dense blocks: the spheres of one body part against those of the
    parts after it, with a mask of the pairs checked. Dense products beat a gather per pair
    on CPU (XLA's gathers cost tens of nanoseconds an element)."""

    rows: tuple[jax.Array, ...]
    """Per block, the row spheres. Shapes: (R_k,)."""
    cols: tuple[jax.Array, ...]
    """Per block, the column spheres. Shapes: (C_k,)."""
    mask: tuple[jax.Array, ...]
    """Per block, which (row, column) pairs are checked. Shapes: (R_k, C_k)."""


def pair_blocks(spheres: RobotSpheres) -> PairBlocks:
    """The self-collision pairs of ``spheres`` grouped by the body part of their first sphere."""
    pairs = np.asarray(spheres.pairs)
    group = np.asarray(spheres.group)
    rows, cols, mask = [], [], []
    if len(pairs):
        pairs = np.sort(pairs, axis=1)
        flip = group[pairs[:, 0]] > group[pairs[:, 1]]  # row: the sphere of the earlier part
        pairs[flip] = pairs[flip][:, ::-1]
        for g in np.unique(group[pairs[:, 0]]):
            sel = pairs[group[pairs[:, 0]] == g]
            r, ri = np.unique(sel[:, 0], return_inverse=True)
            c, ci = np.unique(sel[:, 1], return_inverse=True)
            m = np.zeros((len(r), len(c)), bool)
            m[ri, ci] = True
            rows.append(jnp.asarray(r, jnp.int32))
            cols.append(jnp.asarray(c, jnp.int32))
            mask.append(jnp.asarray(m))
    return PairBlocks(rows=tuple(rows), cols=tuple(cols), mask=tuple(mask))


def self_slack(
    spheres: RobotSpheres, blocks: PairBlocks, centers: jax.Array, origin: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Smallest ``|c_i - c_j| - r_i - r_j`` over the self-collision pairs, and the first sphere
    of that pair. Shapes: (B,), (B,).

    ``origin (B, 3)``: a point near each body (its root), subtracted first so that the dot
    products of the squared distances stay exact in float32.
    """
    b = centers.shape[0]
    best = jnp.full(b, jnp.inf, centers.dtype)
    arg = jnp.zeros(b, jnp.int32)
    local = centers - origin[:, None, :]
    for rows, cols, mask in zip(blocks.rows, blocks.cols, blocks.mask, strict=True):
        a, c = local[:, rows], local[:, cols]  # (B, R, 3), (B, C, 3)
        d2 = (
            jnp.sum(a * a, -1)[:, :, None]
            + jnp.sum(c * c, -1)[:, None, :]
            - 2.0 * jnp.einsum("brk,bck->brc", a, c)
        )
        gap = jnp.sqrt(jnp.maximum(d2, 1e-12)) - (
            spheres.radius[rows][:, None] + spheres.radius[cols][None, :]
        )
        gap = jnp.where(mask[None], gap, jnp.inf).reshape(b, -1)
        low = jnp.min(gap, axis=1)
        at = rows[jnp.argmin(gap, axis=1) // cols.shape[0]]
        arg = jnp.where(low < best, at, arg)
        best = jnp.minimum(best, low)
    return best, arg


def body_clearance(
    arrays: RobotArrays,
    spheres: RobotSpheres,
    blocks: PairBlocks,
    field: DistanceField,
    q: jax.Array,
    root: jax.Array,
    contact: jax.Array,
    in_contact: jax.Array,
    margin: jax.Array,
    ground: jax.Array,
) -> Clearance:
    """The collision test (module docstring) of poses ``q (B, n_q)`` at roots ``root (B, 7)``.

    contact: (B, 4, 3) contact points; in_contact: (B, 4) end effectors in contact (EE_NAMES
    order). ``margin`` and ``ground`` are traced scalars, metres.
    """
    centers = sphere_centers(arrays, spheres, q, root)  # (B, Ns, 3)
    own = contact_spheres(spheres, centers, contact, in_contact)
    distance = field_distance(field, centers)
    slack, body = sphere_slack(spheres, distance, own, in_contact, margin, ground)
    pair_min, pair_arg = self_slack(spheres, blocks, centers, root[:, :3])
    self_ok = pair_min >= 0.0
    scene_min = jnp.min(slack, axis=1)
    scene_arg = jnp.argmin(slack, axis=1).astype(jnp.int32)
    worst = jnp.where(pair_min < scene_min, pair_arg, scene_arg)
    return Clearance(
        ok=(scene_min >= 0.0) & self_ok,
        clearance=jnp.min(body, axis=1),
        nearest=jnp.argmin(body, axis=1).astype(jnp.int32),
        worst=worst,
        self_ok=self_ok,
    )
