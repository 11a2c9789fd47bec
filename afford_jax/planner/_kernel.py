"""Algorithms 2 and 3 as one jitted kernel per expansion frontier.

Leading batch axes are explicit: ``K`` paths in the frontier, ``S`` successor
slots per path (the observed successors of the path's last pose, padded with
-1), the four end effectors ``EE_NAMES`` and ``M`` support candidates per
contact end effector. Everything a sweep varies (``max_cand_dist``,
``ik_tol``, ``ik_damping``, ``ik_pace``, the contact-duration limits, the collision margin)
is traced; ``M``, the IK budget and whether the collision test runs are static.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax import _quat
from afford_jax._lanes import bucket
from afford_jax._lanes import map_compact as _map_compact
from afford_jax.affordance import GridIndex, ranked_query
from afford_jax.collision import DistanceField, PairBlocks, RobotSpheres, body_clearance
from afford_jax.ngram import NgramTables, score_next
from afford_jax.path import PathArrays, path_frame, segment_of
from afford_jax.robot import EE_NAMES, LimbChains, RobotArrays, solve_limb_chains
from afford_jax.terrain import TerrainMap, terrain_height

_N_EE = len(EE_NAMES)  # end effectors per pose: lane 4 * pose + ee
_HANDS = 2  # end effectors 0, 1 are hands (LH, RH); 2, 3 feet (LF, RF)


@jdc.pytree_dataclass
class KernelData:
    """Everything static for a scene and a pose model, as arrays."""

    robot: RobotArrays
    """Kinematic arrays of the robot."""
    chains: LimbChains
    """IK tables of every (configuration pose, end effector), row ``4 * pose + ee``, root-link frame."""
    contact_local: jax.Array
    """Contact points of each configuration pose in the root-link frame. Shape: (P, 4, 3)."""
    q: jax.Array
    """Joint vector of each configuration pose. Shape: (P, n_q)."""
    support: jax.Array
    """Contact end effectors of each configuration pose (EE_NAMES order). Shape: (P, 4)."""
    root_height: jax.Array
    """Root link height above the ground under its supporting feet, per configuration pose. Shape: (P,)."""
    successors: jax.Array
    """Successor poses considered after each pose, -1 padded; row P (``<s>``) holds the start pose. Shape: (P + 1, S)."""
    translation: jax.Array
    """Displacement along the path of each transition prev -> next, metres; row P is zero. Shape: (P + 1, P)."""
    tables: NgramTables
    """n-gram tables whose token ids 0..P-1 are the configuration poses."""
    hand_index: GridIndex
    """Support index for hands."""
    foot_index: GridIndex
    """Support index for feet."""
    start: jax.Array
    """Ground point below the root at distance 0. Shape: (3,)."""
    path: PathArrays
    """The task's path (afford_jax.path): poses sit at their arc length, facing its tangent."""
    path_quat: jax.Array
    """Root orientation (w, x, y, z) facing along each line segment of the path (arcs: unused).
    Shape: (N, 4)."""
    body_quat: jax.Array
    """Root orientation of the robot facing +x; a heading h turns it by h about +z. Shape: (4,)."""
    max_run: jax.Array
    """Longest run of consecutive poses keeping a hand contact, for LH and RH. Shape: (2,)."""
    spheres: RobotSpheres
    """The robot's collision spheres and self-collision pairs."""
    pairs: PairBlocks
    """The self-collision pairs as dense blocks."""
    field: DistanceField
    """Distance field of the scene (all points; points off horizontal support surfaces)."""
    ground: jax.Array
    """How far a swing foot's spheres may reach into the ground: the sphere model's tolerance
    plus the ground's noise in the cloud, metres. Shape: ()."""
    terrain: TerrainMap
    """Walkable heights of the task's region (afford_jax.terrain): where feet stand."""


@jdc.pytree_dataclass
class Frontier:
    """The paths one expansion-kernel call expands, padded to K lanes (numpy on the host)."""

    history: jax.Array | np.ndarray
    """n-gram token ids of each path's last n - 1 poses, oldest first (-1 = none). Shape: (K, n-1)."""
    last: jax.Array | np.ndarray
    """Last pose id of each path (P, the id of ``<s>``, expands the empty path into the start
    pose). Shape: (K,)."""
    distance: jax.Array | np.ndarray
    """Distance each path has travelled, metres. Shape: (K,)."""
    hand_run: jax.Array | np.ndarray
    """Consecutive poses with LH / RH contact at each path's end. Shape: (K, 2)."""
    path_ok: jax.Array | np.ndarray
    """Real paths (padding lanes False). Shape: (K,)."""


@jdc.pytree_dataclass
class KernelParams:
    """The planner parameters the kernels trace (float32 scalars): a sweep over them does not
    recompile (``PlannerParams.kernel_params`` builds them)."""

    max_cand_dist: jax.Array
    """Radius of the support search around each contact end effector, metres."""
    ik_tol: jax.Array
    """IK success: contact point within this distance of the support point, metres."""
    ik_damping: jax.Array
    """Damping of the damped-least-squares IK step."""
    ik_pace: jax.Array
    """IK give-up factor (0: off; robot.solve_limb_chains)."""
    margin: jax.Array
    """Collision margin, metres (>= 0; a negative PlannerParams margin compiles without the test)."""
    max_turn: jax.Array
    """Largest change of heading from one pose to the next along the path, radians."""


@jdc.pytree_dataclass
class Validation:
    """Result of validating a batch of placed configuration poses (Algorithm 3).

    JAX arrays from the kernel, numpy arrays after :func:`unpack` on the host.
    """

    valid: jax.Array | np.ndarray
    """Every contact end effector found a reachable support and the body is clear. Shape: (B,)."""
    collides: jax.Array | np.ndarray
    """Support and IK passed but the body collides (the reason the pose is not valid). Shape: (B,)."""
    clearance: jax.Array | np.ndarray
    """Smallest distance of the body (contacts apart) to the scene, metres; +inf unchecked. Shape: (B,)."""
    nearest: jax.Array | np.ndarray
    """Sphere that has ``clearance`` (-1 unchecked). Shape: (B,)."""
    worst: jax.Array | np.ndarray
    """Sphere that fails the collision test by the most (-1 unchecked). Shape: (B,)."""
    q: jax.Array | np.ndarray
    """Joint vector refined by IK. Shape: (B, n_q)."""
    contact: jax.Array | np.ndarray
    """Support point used by each end effector (NaN where not in contact). Shape: (B, 4, 3)."""
    belief: jax.Array | np.ndarray
    """E(Theta_Support) of the used support point (0 where not in contact). Shape: (B, 4)."""
    root: jax.Array | np.ndarray
    """Root pose (x, y, z, qw, qx, qy, qz). Shape: (B, 7)."""


@jdc.pytree_dataclass
class Expansion:
    """Successors of a frontier of K paths, S slots each.

    JAX arrays from the kernel, numpy arrays after :func:`unpack` on the host.
    """

    pose: jax.Array | np.ndarray
    """Successor pose id (-1 in empty slots). Shape: (K, S)."""
    checked: jax.Array | np.ndarray
    """Slot reached VALIDATEPOSE (counted as a validation). Shape: (K, S)."""
    valid: jax.Array | np.ndarray
    """Successor is valid (contact-duration rule and VALIDATEPOSE pass). Shape: (K, S)."""
    step_logp: jax.Array | np.ndarray
    """log10 P(pose | path history). Shape: (K, S)."""
    distance: jax.Array | np.ndarray
    """Travelled distance after the successor. Shape: (K, S)."""
    hand_run: jax.Array | np.ndarray
    """Consecutive poses with LH / RH contact after the successor. Shape: (K, S, 2)."""
    validation: Validation
    """Refined joints, contacts and beliefs, with batch shape (K * S,)."""


def _pack(ex: Expansion) -> tuple[jax.Array, jax.Array]:
    """An expansion as two arrays, (K*S, 8) int32 and (K*S, sum(_FLOAT_WIDTHS) + n_q) float32.

    The host reads a kernel's answer once per call; one transfer per array costs
    more than the packing, so the ten fields travel as two.
    """
    b = ex.pose.size
    v = ex.validation
    col = lambda a: a.reshape(b, -1)  # noqa: E731
    ints = jnp.concatenate(
        [
            col(ex.pose),
            col(ex.checked).astype(jnp.int32),
            col(ex.valid).astype(jnp.int32),
            col(ex.hand_run),
            col(v.collides).astype(jnp.int32),
            col(v.nearest),
            col(v.worst),
        ],
        axis=1,
    )
    floats = jnp.concatenate(
        [
            col(ex.step_logp),
            col(ex.distance),
            col(v.contact),
            col(v.belief),
            col(v.root),
            col(v.clearance),
            v.q,
        ],
        axis=1,
    )
    return ints, floats


# Column widths of the packed float array, in _pack's order; the joints fill the rest.
_FLOAT_WIDTHS = (1, 1, 12, 4, 7, 1)  # step_logp, distance, contact (4 x 3), belief, root, clearance


def unpack(ints: np.ndarray, floats: np.ndarray, k: int) -> Expansion:
    """The :class:`Expansion` (numpy arrays) of a packed kernel answer for K paths."""
    s = ints.shape[0] // k
    logp, dist, contact, belief, root, clear, q = np.split(floats, np.cumsum(_FLOAT_WIDTHS), axis=1)
    valid = ints[:, 2].astype(bool)
    return Expansion(
        pose=ints[:, 0].reshape(k, s),
        checked=ints[:, 1].astype(bool).reshape(k, s),
        valid=valid.reshape(k, s),
        step_logp=logp.reshape(k, s),
        distance=dist.reshape(k, s),
        hand_run=ints[:, 3:5].reshape(k, s, 2),
        validation=Validation(
            valid=valid,
            collides=ints[:, 5].astype(bool),
            clearance=clear[:, 0],
            nearest=ints[:, 6],
            worst=ints[:, 7],
            q=q,
            contact=contact.reshape(-1, _N_EE, 3),
            belief=belief,
            root=root,
        ),
    )


# Most contacts reach their support in a step or two; the few that take longer go on in
# buffers of this many lanes (robot.solve_limb_chains' ``stragglers``).
_IK_STRAGGLERS = 64

# Compaction capacities (afford_jax._lanes.bucket): a power of two, so a run compiles few shapes.
# About a sixteenth of the lanes per pass: typically a fraction of the slots hold a checked
# successor with a contact, and a pass over padding costs as much as one over real lanes.
_PASS_DIV = 16
_SEARCH_MIN = 16
_IK_MIN = 32


# How far a free hand is drawn in towards the body when the pose touches the scene, metres.
TUCK = 0.06

# The collision test runs on the poses that passed IK: about a quarter of the validated slots.
_CLEAR_DIV = 4
_CLEAR_MIN = 16


def _capacity(n: int, lo: int) -> int:
    return bucket(n // _PASS_DIV, lo)


def _ranked_candidates(
    index: GridIndex, queries: jax.Array, ask: jax.Array, radius: jax.Array, m: int
):
    """Algorithm 3, lines 13-18, for the ``ask``-ed queries: the ``m`` best support points.

    Every point within ``radius`` is scored E + (1 - dist / maxCandDist) and the
    best ``m`` come in the order (score descending, point index ascending);
    ``m = 1`` is a reduction, no top-k. Returns positions (Q, m, 3), beliefs
    (Q, m), validity (Q, m).
    """
    q = queries.shape[0]

    def search(lanes, valid):
        # Only indices leave the loop: the beliefs are gathered once after it (inside, the
        # result's belief lookup would copy the whole belief array on every pass).
        res = ranked_query(index, queries[lanes], radius, max_candidates=m)
        return res.idx, res.mask & valid[:, None]

    init = (jnp.full((q, m), -1, jnp.int32), jnp.zeros((q, m), bool))
    idx, ok = _map_compact(ask, _capacity(q, _SEARCH_MIN), search, init)
    if index.points.shape[0] == 0:  # a scene without support of this kind: nothing to gather
        return jnp.zeros((*idx.shape, 3), jnp.float32), jnp.zeros(idx.shape, jnp.float32), ok
    at = jnp.maximum(idx, 0)
    return index.points[at], jnp.where(ok, index.expectation[at], 0.0), ok


def _candidates(data: KernelData, ee_pos: jax.Array, ask: jax.Array, radius, m: int):
    """Ranked candidates of every (pose, end effector) lane that asks: (B*4, m, 3), (B*4, m), (B*4, m)."""
    b = ee_pos.shape[0]
    hand_pos, hand_e, hand_ok = _ranked_candidates(
        data.hand_index, ee_pos[:, :_HANDS].reshape(-1, 3), ask[:, :_HANDS].reshape(-1), radius, m
    )
    foot_pos, foot_e, foot_ok = _ranked_candidates(
        data.foot_index, ee_pos[:, _HANDS:].reshape(-1, 3), ask[:, _HANDS:].reshape(-1), radius, m
    )
    join = lambda hand, foot, *t: jnp.concatenate(  # noqa: E731
        [hand.reshape(b, _HANDS, m, *t), foot.reshape(b, _N_EE - _HANDS, m, *t)], axis=1
    ).reshape(b * _N_EE, m, *t)
    return join(hand_pos, foot_pos, 3), join(hand_e, foot_e), join(hand_ok, foot_ok)


def place_on_path(data: KernelData, distance: jax.Array):
    """Where poses at arc lengths ``distance (B,)`` stand: the path point under the root at
    the start's height (B, 3), the root orientation facing the path's tangent (B, 4) and the
    unit vector to the robot's left (B, 3). On a line segment the orientation is the segment's
    own (host-made, as a straight task always had it); on an arc it is the body's turned."""
    xy, heading = path_frame(data.path, distance)
    seg = segment_of(data.path, distance)
    line = (data.path.curvature[seg] == 0)[:, None]
    half = 0.5 * heading
    zero = jnp.zeros_like(half)
    yaw = jnp.stack([jnp.cos(half), zero, zero, jnp.sin(half)], axis=-1)
    quat = jnp.where(line, data.path_quat[seg], _quat.multiply(yaw, data.body_quat))
    d = jnp.where(
        line, data.path.direction[seg], jnp.stack([jnp.cos(heading), jnp.sin(heading)], axis=-1)
    )
    left = jnp.stack([-d[:, 1], d[:, 0], jnp.zeros_like(d[:, 0])], axis=-1)
    z = jnp.broadcast_to(data.start[2], distance.shape)[:, None]
    return jnp.concatenate([xy, z], axis=1), quat, left


def place_on_terrain(terrain: TerrainMap, base: jax.Array, foot_offset: jax.Array, foot_support):
    """Ground height a pose stands on: the highest ground under its feet.

    base: (B, 3) the point on the path under the root; foot_offset: (B, 2, 3) the feet's
    contact points relative to the root; foot_support: (B, 2). A supporting foot counts the
    walkable height under its contact point, a swing foot the highest walkable height within
    ``SWING_REACH`` of it (afford_jax.terrain), so that it clears the next tread. The root goes
    ``root_height`` above the returned height; a supporting foot on lower ground reaches down
    to it by leg IK (a tread below, the far end of a ramp). Returns that height (B,), the
    walkable height under each foot (B, 2; NaN where none) and whether every supporting foot
    has walkable ground under it (B,). A pose whose feet see no ground stands on the ground
    under its root.
    """
    foot_xy = base[:, None, :2] + foot_offset[..., :2]
    h_feet = terrain_height(terrain, foot_xy)  # (B, 2)
    h_swing = terrain_height(terrain, foot_xy, channel=1)
    h = jnp.where(foot_support, h_feet, h_swing)
    h_max = jnp.max(jnp.where(jnp.isfinite(h), h, -jnp.inf), axis=1)
    h_ref = jnp.where(jnp.isfinite(h_max), h_max, terrain_height(terrain, base[:, :2]))
    ok = jnp.isfinite(h_ref) & jnp.all(~foot_support | jnp.isfinite(h_feet), axis=1)
    return jnp.where(ok, h_ref, base[:, 2]), h_feet, ok


def validate_poses(
    data: KernelData,
    pose: jax.Array,
    distance: jax.Array,
    params: KernelParams,
    active: jax.Array,
    *,
    n_candidates: int,
    ik_iters: int,
    collide: bool = True,
) -> Validation:
    """VALIDATEPOSE (Algorithm 3) for B poses placed at their travelled distances, then (with
    ``collide``) the body's clearance (afford_jax.collision) of the poses that pass.

    pose: (B,) configuration pose ids (valid ids); distance: (B,); active: (B,)
    lanes to validate (others come back invalid at no IK cost).
    """
    b = pose.shape[0]
    q0 = data.q[pose]  # (B, n_q)
    base, root_quat, left = place_on_path(data, distance)
    # The pose's contact points relative to its root: the root is the pose's own frame turned
    # to the path's heading and moved, so FK of the placed pose is this offset moved.
    offset = _quat.rotate(root_quat[:, None, :], data.contact_local[pose])  # (B, 4, 3)
    h_ref, h_feet, ground_ok = place_on_terrain(
        data.terrain, base, offset[:, _HANDS:], data.support[pose][:, _HANDS:]
    )
    support = data.support[pose] & (active & ground_ok)[:, None]  # (B, _N_EE)
    root_pos = jnp.concatenate([base[:, :2], (h_ref + data.root_height[pose])[:, None]], axis=1)
    root = jnp.concatenate([root_pos, root_quat], axis=1)
    ee_pos = root_pos[:, None, :] + offset
    # A supporting foot looks for support on the ground under it (a tread below the one the
    # root stands over); the leg's IK takes up the difference.
    query = ee_pos.at[:, _HANDS:, 2].add(
        jnp.where(jnp.isfinite(h_feet), h_feet - h_ref[:, None], 0.0)
    )
    radius = jnp.asarray(params.max_cand_dist, jnp.float32)
    m = n_candidates
    # The best-ranked candidate of every contact first (a reduction); the full ranking only for
    # the contacts whose best candidate IK cannot reach.
    best_pos, best_e, best_ok = _candidates(data, query, support, radius, 1)
    # IK of the sorted loop (Algorithm 3, lines 21-28) in two passes over compacted lanes:
    # every contact tries its best-ranked candidate; contacts whose best failed try the
    # others. The answer is the best-ranked candidate whose IK converges, as in the loop.
    row = (_N_EE * pose[:, None] + jnp.arange(_N_EE, dtype=pose.dtype)[None]).reshape(-1)
    need = support.reshape(-1) & best_ok[:, 0]
    n_l = data.chains.q.shape[1]

    def ik(lane, target, valid):
        chains = data.chains.rows(row[lane])
        goal = _quat.rotate(
            _quat.conjugate(root_quat[lane // _N_EE]), target - root_pos[lane // _N_EE]
        )
        # Padding lanes of a compacted pass aim nowhere (a masked goal), so they take no steps.
        goal = jnp.where(valid[:, None], goal, jnp.nan)
        qc, _, conv = solve_limb_chains(
            chains,
            goal,
            params.ik_tol,
            params.ik_damping,
            pace=params.ik_pace,
            max_iters=ik_iters,
            stragglers=_IK_STRAGGLERS,
        )
        return conv & valid, qc

    chain_q0 = data.chains.q[row]  # (B*4, L)
    conv0, qc_0 = _map_compact(
        need,
        _capacity(b * _N_EE, _IK_MIN),
        lambda ln, ok: ik(ln, best_pos[ln, 0], ok),
        (jnp.zeros(b * _N_EE, bool), chain_q0),
    )
    retry = need & ~conv0
    if m > 1:
        cand_pos, cand_e, cand_ok = _candidates(data, query, retry.reshape(b, _N_EE), radius, m)
        # Rank 0 of the full ranking is the candidate already tried.
        cand_pos = cand_pos.at[:, 0].set(best_pos[:, 0])
        cand_e = cand_e.at[:, 0].set(best_e[:, 0])
    else:
        cand_pos, cand_e, cand_ok = best_pos, best_e, best_ok
    rest = (retry[:, None] & cand_ok[:, 1:]).reshape(-1)  # (B*4*(M-1),)
    convr, qc_r = (
        _map_compact(
            rest,
            _capacity(b * _N_EE, _IK_MIN),
            lambda ln, ok: ik(ln // (m - 1), cand_pos[ln // (m - 1), 1 + ln % (m - 1)], ok),
            (jnp.zeros(rest.shape[0], bool), jnp.repeat(chain_q0, m - 1, axis=0)),
        )
        if m > 1
        else (jnp.zeros((b * _N_EE, 0), bool), jnp.zeros((b * _N_EE, 0, n_l), q0.dtype))
    )
    hit = jnp.concatenate(
        [conv0[:, None], convr.reshape(b * _N_EE, m - 1)], axis=1
    )  # (B*4, M) by rank
    first = jnp.argmax(hit, axis=1)  # the best-ranked converged candidate (0 when none)
    found = jnp.any(hit, axis=1)
    qc_ranked = jnp.concatenate([qc_0[:, None], qc_r.reshape(b * _N_EE, m - 1, n_l)], axis=1)
    qc_sel = jnp.take_along_axis(qc_ranked, first[:, None, None], axis=1)[:, 0]
    c_sel = jnp.where(
        found[:, None], jnp.take_along_axis(cand_pos, first[:, None, None], axis=1)[:, 0], jnp.nan
    )
    e_sel = jnp.where(found, jnp.take_along_axis(cand_e, first[:, None], axis=1)[:, 0], 0.0)
    # Chains of different end effectors are disjoint: write each found chain into its pose's
    # joints (padded chain slots index n_q, a dropped column).
    slot = jnp.where(found[:, None], data.chains.slot[row], q0.shape[1])
    pose_of = jnp.repeat(jnp.arange(b), _N_EE)[:, None]
    q_ref = q0.at[pose_of, slot].set(qc_sel, mode="drop")
    found = found.reshape(b, _N_EE)
    reached = active & ground_ok & jnp.all(~support | found, axis=1)
    init = (
        jnp.ones(b, bool),
        jnp.full(b, jnp.inf, q0.dtype),
        jnp.full(b, -1, jnp.int32),
        jnp.full(b, -1, jnp.int32),
    )
    if collide:
        contact_pts = c_sel.reshape(b, _N_EE, 3)

        # Only the poses that passed support and IK: a compacted pass of FK and field lookups.
        def clear_with(qs):
            def clear(lane, ok):
                c = body_clearance(
                    data.robot, data.spheres, data.pairs, data.field, qs[lane], root[lane],
                    contact_pts[lane], support[lane], params.margin, data.ground,
                )  # fmt: skip
                return c.ok | ~ok, c.clearance, c.nearest, c.worst

            return clear

        capacity = bucket(b // _CLEAR_DIV, _CLEAR_MIN)
        free, clearance, nearest, worst = _map_compact(reached, capacity, clear_with(q_ref), init)
        # A pose whose body touches the scene gets its free hands drawn in towards the body by
        # TUCK (IK on each free arm), and is tested again: a hanging hand beside a table.
        side = jnp.sign(jnp.sum((ee_pos[:, :_HANDS] - root_pos[:, None, :]) * left[:, None], -1))
        tuck_goal = ee_pos[:, :_HANDS] - TUCK * side[..., None] * left[:, None]
        retry_pose = reached & ~free
        hand_lanes = retry_pose[:, None] & ~support[:, :_HANDS]  # (B, 2)
        lanes4 = jnp.zeros((b, _N_EE), bool).at[:, :_HANDS].set(hand_lanes).reshape(-1)
        goal4 = jnp.zeros((b, _N_EE, 3), ee_pos.dtype).at[:, :_HANDS].set(tuck_goal).reshape(-1, 3)
        conv_t, qc_t = _map_compact(
            lanes4,
            _capacity(b * _N_EE, _IK_MIN),
            lambda ln, ok: ik(ln, goal4[ln], ok),
            (jnp.zeros(b * _N_EE, bool), chain_q0),
        )
        moved = lanes4 & conv_t
        slot_t = jnp.where(moved[:, None], data.chains.slot[row], q0.shape[1])
        q_tuck = q_ref.at[pose_of, slot_t].set(qc_t, mode="drop")
        redo = retry_pose & jnp.any(moved.reshape(b, _N_EE), axis=1)
        free2, clear2, near2, worst2 = _map_compact(redo, capacity, clear_with(q_tuck), init)
        take = redo & free2
        q_ref = jnp.where(take[:, None], q_tuck, q_ref)
        free = free | take
        clearance = jnp.where(take, clear2, clearance)
        nearest = jnp.where(take, near2, nearest)
        worst = jnp.where(redo & ~free2, worst2, worst)
    else:
        free, clearance, nearest, worst = init
    return Validation(
        valid=reached & free,
        collides=reached & ~free,
        clearance=clearance,
        nearest=nearest,
        worst=worst,
        q=q_ref,
        contact=c_sel.reshape(b, _N_EE, 3),
        belief=e_sel.reshape(b, _N_EE),
        root=root,
    )


@functools.partial(jax.jit, static_argnames=("n_candidates", "ik_iters", "collide"))
def expand_kernel(
    data: KernelData,
    frontier: Frontier,
    params: KernelParams,
    *,
    n_candidates: int,
    ik_iters: int,
    collide: bool = True,
) -> tuple[jax.Array, jax.Array]:
    """EXPANDPATH (Algorithm 2) for a frontier of K paths, packed (:func:`unpack` reads it)."""
    f = frontier
    history, last, distance, hand_run, path_ok = (
        jnp.asarray(x) for x in (f.history, f.last, f.distance, f.hand_run, f.path_ok)
    )  # traced already: asarray only types them
    k = last.shape[0]
    succ = data.successors[last]  # (K, S)
    s = succ.shape[1]
    slot = (succ >= 0) & path_ok[:, None]
    pose = jnp.maximum(succ, 0)

    # MAXCONTACTDUREXCEEDED: a hand may keep its contact for at most max_run poses.
    hands = data.support[pose][..., :_HANDS]  # (K, S, 2)
    run = jnp.where(hands, hand_run[:, None, :] + 1, 0)
    duration_ok = jnp.all(run <= data.max_run[None, None, :], axis=-1)
    checked = slot & duration_ok

    new_distance = distance[:, None] + data.translation[last[:, None], pose]
    # A pose may turn by at most max_turn from the one before it (a corner's arc).
    _, h_before = path_frame(data.path, distance)
    _, h_after = path_frame(data.path, new_distance)
    checked = checked & (jnp.abs(h_after - h_before[:, None]) <= params.max_turn)
    val = validate_poses(
        data,
        pose.reshape(-1),
        new_distance.reshape(-1),
        params,
        checked.reshape(-1),
        n_candidates=n_candidates,
        ik_iters=ik_iters,
        collide=collide,
    )
    logp = jnp.take_along_axis(score_next(data.tables, history), pose, axis=1)  # (K, S)
    return _pack(
        Expansion(
            pose=jnp.where(slot, succ, -1),
            checked=checked,
            valid=checked & val.valid.reshape(k, s),
            step_logp=logp,
            distance=new_distance,
            hand_run=run,
            validation=val,
        )
    )
