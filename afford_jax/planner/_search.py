"""Algorithm 1 on the host: a max-heap of paths scored by n-gram log-likelihood.

The host owns the heap, pruning, caps and bookkeeping; every extraction of a
frontier (one path in exact mode, the best K in frontier mode) is one call of
the jitted expansion kernel. Scores are compared at 1e-5 log10 resolution and
ties break by creation order, so the float32 kernel and the float64 reference
rank paths identically.
"""

from __future__ import annotations

import heapq
import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax._identity_cache import derived
from afford_jax._jit import CPU_OPTIONS, KernelJit
from afford_jax.collision import drop_overlapping_pairs, pair_blocks, robot_spheres
from afford_jax.planner._footing import task_footing
from afford_jax.planner._kernel import Frontier, KernelData, KernelParams, expand_kernel, unpack
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._plan import Plan, PlanPose, Task, set_headings
from afford_jax.planner._problem import Environment, PoseModel
from afford_jax.robot import EE_NAMES, limb_chains

_SCORE_DECIMALS = 5

# Compiled kernels by (name, static arguments, argument shapes): a run compiles a handful.
_COMPILED: dict[tuple, object] = {}
_COMPILE_LOCK = threading.Lock()


def compile_count() -> int:
    """How many kernel executables this process has compiled (for recompilation tests)."""
    return len(_COMPILED)


def _signature(args) -> tuple:
    leaves, tree = jax.tree.flatten(args)
    return (
        tree,
        tuple(
            (np.shape(x), np.asarray(x).dtype.str if not hasattr(x, "dtype") else str(x.dtype))
            for x in leaves
        ),
    )


def compiled(fn, name: str, statics: dict, *args):
    """AOT-compile ``fn`` for these argument shapes once; returns (executable, compile seconds).

    Thread-safe: searches planned in threads (a local sweep) compile each executable once.
    """
    key = (name, tuple(sorted(statics.items())), _signature(args))
    exe = _COMPILED.get(key)
    if exe is not None:
        return exe, 0.0
    with _COMPILE_LOCK:
        exe = _COMPILED.get(key)
        if exe is not None:
            return exe, 0.0
        t0 = time.perf_counter()
        # XLA CPU's classic loop emitters: faster expansion calls, results equal to the fusion
        # emitters' within 1e-7 (figures: docs/measurements.md, "Against the issue targets").
        options = CPU_OPTIONS if jax.default_backend() == "cpu" else None
        exe = fn.lower(*args, **statics).compile(compiler_options=options)
        _COMPILED[key] = exe
        return exe, time.perf_counter() - t0


def heap_key(logp: float) -> float:
    return -round(logp, _SCORE_DECIMALS)


def _f32(a) -> jax.Array:
    return jnp.asarray(np.asarray(a, dtype=np.float32))


def _model_arrays(model: PoseModel, successors: str) -> dict:
    """Kernel arrays of a pose model, built once per (model, successor mode).

    Chain tables and contact points of every configuration pose, successor and
    translation tables: none depends on the scene or the task.
    """
    build = lambda: _build_model_arrays(model, successors)  # noqa: E731
    return derived(model, ("kernel_arrays", successors), build)


def _build_model_arrays(model: PoseModel, successors: str) -> dict:
    vocab = model.vocab
    succ = model.successors(successors)
    p = len(vocab.names)
    # Row P stands for <s>: the empty path's only successor is the start pose, at no displacement.
    start_row = np.full((1, succ.shape[1]), -1, np.int32)
    start_row[0, 0] = model.start_id
    trans = np.concatenate(
        [np.asarray(model.translation.table, np.float32), np.zeros((1, p), np.float32)]
    )
    chains, contact = _pose_chains(model.robot.arrays, vocab.q)
    return {
        "spheres": pose_spheres(model),
        "pairs": pair_blocks(pose_spheres(model)),
        "robot": model.robot.arrays,
        "chains": chains,
        "contact_local": contact.reshape(p, len(EE_NAMES), 3),
        "q": _f32(vocab.q),
        "support": jnp.asarray(np.asarray(vocab.support, dtype=bool)),
        "root_height": _f32(vocab.root_height),
        "successors": jnp.asarray(np.concatenate([succ, start_row])),
        "translation": _f32(trans),
        "tables": model.tables,
        "max_run": jnp.asarray(
            np.array([vocab.max_contact_run["LH"], vocab.max_contact_run["RH"]], dtype=np.int32)
        ),
    }


# Self-collision pairs closer than this in a configuration pose of the vocabulary are left out:
# IK moves a contact limb by a few centimetres, and a pair that nearly touches in a pose the
# demonstrations hold (a thigh beside the pelvis) is in contact by design, not by accident.
_PAIR_SLACK = 0.03
# Pairs farther apart than this in every configuration pose are not checked either: IK moves
# only the limbs in contact, each towards a support point within max_cand_dist (0.25 m by
# default) of where the pose holds it, so such a pair cannot close. A planner run with a much
# larger max_cand_dist should raise it.
SELF_REACH = 0.35


def pose_spheres(model: PoseModel):
    """The robot's spheres and its self-collision pairs, less those within ``_PAIR_SLACK`` of
    each other in a configuration pose of the vocabulary (collision-free by definition) and
    those farther apart than ``SELF_REACH`` in all of them."""

    def build():
        spheres = robot_spheres(model.robot)
        q = np.asarray(model.vocab.q, np.float64)
        grown = jdc.replace(spheres, radius=spheres.radius + _PAIR_SLACK / 2)
        kept = drop_overlapping_pairs(model.robot.arrays, grown, q)
        # Pairs that overlap in some pose once grown by SELF_REACH are the ones that can close.
        far = jdc.replace(kept, radius=spheres.radius + SELF_REACH / 2)
        near = np.asarray(kept.pairs)
        loose = {
            tuple(p) for p in np.asarray(drop_overlapping_pairs(model.robot.arrays, far, q).pairs)
        }
        pairs = np.array([p for p in near if tuple(p) not in loose], np.int32).reshape(-1, 2)
        return jdc.replace(spheres, pairs=jnp.asarray(pairs))

    return derived(model, "spheres", build)


def kernel_data(
    env: Environment, model: PoseModel, task: Task, params: PlannerParams
) -> KernelData:
    """Arrays of the scene, the pose model and the task for the kernels."""
    course = task.course
    path = course.arrays()
    return KernelData(
        **_model_arrays(model, params.successors),
        field=env.distance,
        terrain=_terrain_map(env, task),
        ground=_f32(pose_spheres(model).tolerance + env.ground_noise),
        hand_index=env.hand_index,
        foot_index=task_footing(env, model, course, params.collision_margin).index,
        start=_f32(task.start),
        path=path,
        **path_orientations(model, course, path.s0.shape[0]),
    )


def path_orientations(model: PoseModel, course, slots: int) -> dict:
    """The kernel's root orientations of a path in ``slots`` segment slots (KernelData.path_quat,
    body_quat): the robot's own ``root_pose`` along each segment's start heading, and facing +x."""
    robot = model.robot
    h0 = np.zeros(slots)
    h0[: len(course.heading0)] = course.heading0  # float64, as a straight task always had it
    quat = np.stack([robot.root_pose(np.zeros(3), float(h))[3:] for h in h0])
    return {"path_quat": _f32(quat), "body_quat": _f32(robot.root_pose(np.zeros(3), 0.0)[3:])}


def _terrain_map(env: Environment, task: Task):
    from afford_jax.terrain import empty_terrain

    if env.terrain is None:
        return empty_terrain()
    return env.task_terrain(task.start[:2]).map


def _limb_chains_impl(arrays, q, ee):
    chains = limb_chains(arrays, q, ee)
    return chains, chains.contact()  # one jit: the contact points op by op are slow


# Once per pose model: XLA CPU's classic emitters compile it faster, with bitwise the same
# tables (docs/measurements.md, "Figures moved from the code").
_limb_chains_jit = KernelJit(_limb_chains_impl)


def _pose_chains(arrays, q_poses: np.ndarray):
    """IK tables and contact points of every (configuration pose, end effector): row ``4 * pose + ee``."""
    p = q_poses.shape[0]
    q = np.repeat(np.asarray(q_poses, np.float32), len(EE_NAMES), axis=0)
    ee = np.tile(np.arange(len(EE_NAMES), dtype=np.int32), p)
    return _limb_chains_jit(arrays, q, ee)


@dataclass
class _Nodes:
    """Search tree in flat lists, one entry per node (a path: its last pose); node 0 is the
    empty path (<s>)."""

    parent: list[int] = field(default_factory=list)
    """The path this one extends by one pose (-1 for node 0)."""
    pose: list[int] = field(default_factory=list)
    """Configuration pose id of the path's last pose."""
    distance: list[float] = field(default_factory=list)
    """Distance travelled along the path direction, metres."""
    logp: list[float] = field(default_factory=list)
    """Log-probability of the path under the n-gram model."""
    run: list[tuple[int, int]] = field(default_factory=list)
    """Consecutive poses each hand (LH, RH) has been in contact."""
    history: list[tuple[int, ...]] = field(default_factory=list)
    """The n-gram context: the last n - 1 pose ids (padded with -1)."""
    q: list[np.ndarray | None] = field(default_factory=list)
    """Joint vector of the validated pose (None for node 0)."""
    contact: list[np.ndarray | None] = field(default_factory=list)
    """Support point of each end effector (EE_NAMES order), world frame."""
    belief: list[np.ndarray | None] = field(default_factory=list)
    """E(Theta_Support) of each end effector's support point."""
    root: list[np.ndarray | None] = field(default_factory=list)
    """World root pose (x, y, z, qw, qx, qy, qz)."""
    clearance: list[tuple[float, int] | None] = field(default_factory=list)
    """(clearance, nearest sphere) of the pose, or None."""

    def add(
        self,
        *,
        parent: int,
        pose: int,
        distance: float,
        logp: float,
        run: tuple[int, int],
        history: tuple[int, ...],
        q: np.ndarray | None = None,
        contact: np.ndarray | None = None,
        belief: np.ndarray | None = None,
        root: np.ndarray | None = None,
        clearance: tuple[float, int] | None = None,
    ) -> int:
        """Append a node; returns its id."""
        self.parent.append(parent)
        self.pose.append(pose)
        self.distance.append(distance)
        self.logp.append(logp)
        self.run.append(run)
        self.history.append(history)
        self.q.append(q)
        self.contact.append(contact)
        self.belief.append(belief)
        self.root.append(root)
        self.clearance.append(clearance)
        return len(self.pose) - 1


def _stop_reason(
    heap: list, iterations: int, params: PlannerParams, elapsed_s: float
) -> str | None:
    """Why the search must end without a plan (an empty heap or a cap), or None."""
    if not heap:
        return "search space exhausted: no valid pose sequence reaches the goal"
    if iterations >= params.max_iterations:
        return f"iteration cap reached ({params.max_iterations})"
    if len(heap) > params.max_heap:
        return f"heap cap reached ({params.max_heap} active paths)"
    if elapsed_s > params.max_time_s:
        return f"wall-time cap reached ({params.max_time_s} s)"
    return None


def _validate_task(task: Task) -> None:
    if not (math.isfinite(task.distance) and task.distance > 0):
        raise ValueError(f"distance must be a positive number of metres, got {task.distance!r}")
    if not np.all(np.isfinite(task.start)):
        raise ValueError(f"start must be finite, got {task.start!r}")


def plan_path(
    env: Environment, model: PoseModel, task: Task, params: PlannerParams | None = None
) -> Plan:
    """Best-first search (Algorithm 1); exact mode for ``params.frontier == 1``, a beam otherwise."""
    params = params or PlannerParams()
    _validate_task(task)
    limit = min(
        float(env.hand_index.reach * env.hand_index.cell_size),
        float(env.foot_index.reach * env.foot_index.cell_size),
    )
    if params.max_cand_dist > limit * (1 + 1e-6):
        raise ValueError(
            f"max_cand_dist={params.max_cand_dist} exceeds the support index's reach {limit:g} m; "
            "perceive the scene with cell_size >= max_cand_dist"
        )
    t_begin = time.perf_counter()
    data = kernel_data(env, model, task, params)
    order = model.tables.order
    n_hist = order - 1
    bos = len(model.names)  # token id of <s> in the tables
    collide = params.collision_margin >= 0
    statics = {
        "n_candidates": params.max_candidates,
        "ik_iters": params.ik_iters,
        "collide": collide,
    }
    traced = params.kernel_params()
    stats = dict(env.stats)
    stats.update(
        iterations=0,
        validations=0,
        kernel_calls=0,
        expansions=0,
        expanded_ahead=0,
        compile_s=0.0,
        collision_checks=0,
        collision_rejected=0,
    )
    progress = _Progress()

    def finish(
        found: bool,
        reason: str | None,
        node: int | None,
        nodes: _Nodes | None,
        kernel_s=0.0,
        host_s=0.0,
    ):
        stats["planning_s"] = time.perf_counter() - t_begin
        # Per expansion step: the kernel calls of a frontier's shards run at once.
        stats["expansion_ms_mean"] = 1e3 * kernel_s / max(stats["expansions"], 1)
        stats["host_ms_per_iter"] = 1e3 * host_s / max(stats["iterations"], 1)
        stats["validations_per_s"] = stats["validations"] / kernel_s if kernel_s > 0 else 0.0
        stats["collision_links"] = progress.by_link(data.spheres)
        poses = _trace(nodes, node, model, data.spheres) if nodes and node is not None else []
        set_headings(poses, task)
        logp = nodes.logp[node] if nodes and node is not None else None
        if not found and nodes is not None and reason is not None:
            reason = progress.explain(reason, env, model, data.spheres, task)
        return Plan(
            task=task,
            env_name=env.name,
            model=model,
            params=params,
            found=found,
            reason=reason,
            log10_prob=logp,
            poses=poses,
            stats=stats,
        )

    if len(env.foot.points) == 0:
        return finish(
            False,
            f"the scene has no support affordances for the feet (lambda={env.lam})",
            None,
            None,
        )
    # Node 0 is the empty path (<s>); its expansion validates the start pose.
    nodes = _Nodes()
    nodes.add(
        parent=-1, pose=bos, distance=0.0, logp=0.0, run=(0, 0),
        history=(-1,) * (n_hist - 1) + (bos,),
    )  # fmt: skip
    heap: list[tuple[float, int]] = [(0.0, 0)]
    k = params.frontier
    trans = np.asarray(
        model.translation.table, np.float32
    )  # distances add up on the host, in float64
    kernel_s = host_s = 0.0
    since_prune = 0  # iterations since the last pruning (Algorithm 1 prunes every prunePeriod)
    exe = None
    # Exact mode expands one path per iteration, but a kernel call validates the successors of
    # up to `lookahead` paths: the popped one and the next best in the heap, whose expansions are
    # kept until they are popped (an expansion depends only on its path). The search, its
    # statistics and its plan are those of one path per call; only the calls are fewer.
    width = k if k > 1 else params.lookahead
    # Frontier mode splits a frontier into `shards` calls of `width` paths that run at once in
    # threads (each call runs in its calling thread and releases the GIL); an expansion depends
    # only on its path, so the split does not change the search.
    shards = stats["shards"] = _shards(params) if k > 1 else 1
    width = -(-width // shards)
    ahead: dict[int, tuple] = {}  # path -> (its kernel call's Expansion, its lane)
    while True:
        t_host = time.perf_counter()
        reason = _stop_reason(heap, stats["iterations"], params, time.perf_counter() - t_begin)
        if reason is None and stats["iterations"] - progress.iteration >= params.stall_iterations:
            reason = (
                f"no progress along the path in {params.stall_iterations} iterations "
                "(stall_iterations)"
            )
        if reason is not None:
            return finish(False, reason, None, nodes, kernel_s, host_s)
        frontier = [heapq.heappop(heap)[1] for _ in range(min(k, len(heap)))]
        stats["iterations"] += len(frontier)
        since_prune += len(frontier)
        if since_prune >= params.prune_period:  # a frontier of K paths counts K iterations
            since_prune = 0
            prune_dist = min(nodes.distance[frontier[0]], task.distance) - params.prune_thresh
            heap = [e for e in heap if nodes.distance[e[1]] >= prune_dist]
            heapq.heapify(heap)
        for nid in frontier:
            if (
                nid > 1
                and nodes.distance[nid] > task.distance
                and nodes.pose[nid] == model.start_id
            ):
                host_s += time.perf_counter() - t_host
                return finish(True, None, nid, nodes, kernel_s, host_s)
        if frontier == [0]:
            since_prune = 0  # the empty path is no iteration of Algorithm 1
            stats["iterations"] = 0
        lanes = {nid: ahead.pop(nid) for nid in frontier if nid in ahead}
        stats["expanded_ahead"] += len(lanes)
        todo = [nid for nid in frontier if nid not in lanes]
        if todo:
            now = set(todo)
            if k == 1 and width > 1:  # exact mode: fill the call with the next best paths
                todo += _next_best(heap, width - 1, ahead, nodes, task.distance, model.start_id)
            calls = [_call_arrays(nodes, todo[i : i + width], width, n_hist)
                     for i in range(0, len(todo), width)]  # fmt: skip
            if exe is None:  # shapes are fixed for the whole search: one lookup, not one per call
                exe, c_s = compiled(expand_kernel, "expand", statics, data, calls[0], traced)
                stats["compile_s"] += c_s
            host_s += time.perf_counter() - t_host
            t_kernel = time.perf_counter()
            pending = [_pool().submit(_expand, exe, data, c, traced, width) for c in calls[1:]]
            exs = [_expand(exe, data, calls[0], traced, width)] + [f.result() for f in pending]
            kernel_s += time.perf_counter() - t_kernel
            t_host = time.perf_counter()
            stats["kernel_calls"] += len(calls)
            stats["expansions"] += 1
            for j, nid in enumerate(todo):
                (lanes if nid in now else ahead)[nid] = (exs[j // width], j % width)
        for parent in frontier:
            ex, j = lanes[parent]
            s = ex.pose.shape[1]
            val = ex.validation
            row = slice(j * s, (j + 1) * s)
            if parent == 0:
                if val.collides[j * s]:
                    return finish(
                        False,
                        "start pose LFRF_1 collides with the scene (the start is inside an "
                        "obstacle or too close to one): "
                        + _collision_text(
                            env,
                            model,
                            data.spheres,
                            val.q[j * s],
                            val.root[j * s],
                            int(val.worst[j * s]),
                        ),  # fmt: skip
                        None,
                        None,
                        kernel_s,
                        host_s,
                    )
                if not ex.valid[j, 0]:
                    return finish(
                        False,
                        "start pose LFRF_1 has no reachable support for both feet within "
                        f"max_cand_dist={params.max_cand_dist} m of the start; "
                        + _nearest_support(env.foot.points, task.start),
                        None,
                        nodes,
                        kernel_s,
                        host_s,
                    )
            else:
                stats["validations"] += int(ex.checked[j].sum())
                collided = val.collides[row]
                stats["collision_rejected"] += int(collided.sum())
                if collide:
                    stats["collision_checks"] += int(collided.sum() + ex.valid[j].sum())
                for si in np.nonzero(collided)[0]:
                    progress.rejected(
                        float(ex.distance[j, si]), int(ex.pose[j, si]), val.q[j * s + si],
                        val.root[j * s + si], int(val.worst[j * s + si]),
                    )  # fmt: skip
            for si in np.nonzero(ex.valid[j])[0]:
                pose = int(ex.pose[j, si])
                flat = j * s + si
                logp = nodes.logp[parent] + float(ex.step_logp[j, si])
                step = float(trans[nodes.pose[parent], pose]) if parent else 0.0
                nid = nodes.add(
                    parent=parent,
                    pose=pose,
                    distance=nodes.distance[parent] + step,
                    logp=logp,
                    run=(int(ex.hand_run[j, si, 0]), int(ex.hand_run[j, si, 1])),
                    history=nodes.history[parent][1:] + (pose,),
                    q=val.q[flat],
                    contact=val.contact[flat],
                    belief=val.belief[flat],
                    root=val.root[flat],
                    clearance=(float(val.clearance[flat]), int(val.nearest[flat])),
                )
                progress.reached(nodes.distance[nid], stats["iterations"])
                heapq.heappush(heap, (heap_key(logp), nid))
        host_s += time.perf_counter() - t_host


# Frontier shards run in these threads (the calling thread runs the first shard), started by
# the first search that splits a frontier, not at import.
_POOL_THREADS = max(1, (os.cpu_count() or 1) - 1)
_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    """The shard threads, made on first use (searches in several threads share one pool)."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(max_workers=_POOL_THREADS, thread_name_prefix="shard")
        return _POOL


# A shard of fewer paths costs nearly as much as a call of the whole frontier: two halves at
# once gain nothing over the whole call for frontiers of 8 paths, more for larger ones
# (benchmarks/replay_frontier.py --halves; docs/measurements.md, "Frontier shards").
_MIN_SHARD = 8


def _shards(params: PlannerParams) -> int:
    """How many kernel calls a frontier of ``params.frontier`` paths is split into."""
    threads = params.threads or (os.cpu_count() or 1)
    return max(1, min(threads, _POOL_THREADS + 1, params.frontier // _MIN_SHARD))


def _call_arrays(nodes: _Nodes, paths: list[int], width: int, n_hist: int) -> Frontier:
    """A kernel call's :class:`Frontier` of ``paths``, padded to ``width``."""
    hist = np.full((width, n_hist), -1, np.int32)
    last = np.zeros(width, np.int32)
    dist = np.zeros(width, np.float32)
    run = np.zeros((width, 2), np.int32)
    ok = np.zeros(width, bool)
    for j, nid in enumerate(paths):
        hist[j], last[j], dist[j], run[j], ok[j] = (
            nodes.history[nid],
            nodes.pose[nid],
            nodes.distance[nid],
            nodes.run[nid],
            True,
        )
    return Frontier(history=hist, last=last, distance=dist, hand_run=run, path_ok=ok)


def _expand(exe, data: KernelData, frontier: Frontier, traced: KernelParams, width: int):
    """One kernel call's :class:`Expansion` (numpy arrays)."""
    # np.asarray, not jax.device_get: on CPU the latter costs several times more per call
    # (docs/measurements.md, "Figures moved from the code").
    ints, floats = (np.asarray(a) for a in exe(data, frontier, traced))
    return unpack(ints, floats, width)


def _nearest_support(points: np.ndarray, start: np.ndarray) -> str:
    """The start failure's hint: how far the nearest foot support lies, horizontally."""
    if len(points) == 0:
        return "the scene has no foot support at all"
    d = float(np.min(np.linalg.norm(points[:, :2] - np.asarray(start)[:2], axis=1)))
    return (
        f"the nearest foot support point is {d:.2f} m away "
        "(start off the floor, or the floor under it not seen?)"
    )


def _next_best(heap: list, n: int, ahead: dict, nodes: _Nodes, goal: float, start_id: int):
    """Up to ``n`` of the best paths in the heap whose expansion is not known yet (exact mode).

    Looks at the heap's first 8 levels only (the 8 best entries lie there): a guess at the
    next pops needs no more. Paths that end the search when popped need no expansion.
    """
    out = []
    for _, nid in sorted(heap[:255]):
        if nid in ahead or (nodes.distance[nid] > goal and nodes.pose[nid] == start_id):
            continue
        out.append(nid)
        if len(out) == n:
            break
    return out


def _trace(nodes: _Nodes, node: int, model: PoseModel, spheres) -> list[PlanPose]:
    chain = []
    while node > 0:  # node 0 is the empty path
        chain.append(node)
        node = nodes.parent[node]
    out = []
    for nid in reversed(chain):
        pose = nodes.pose[nid]
        support = [ee for e, ee in enumerate(EE_NAMES) if model.vocab.support[pose, e]]
        contact, belief, clearance = nodes.contact[nid], nodes.belief[nid], nodes.clearance[nid]
        assert contact is not None and belief is not None and clearance is not None  # not node 0
        contacts = {
            ee: (contact[e].tolist(), float(belief[e]))
            for e, ee in enumerate(EE_NAMES)
            if model.vocab.support[pose, e]
        }
        clear, sphere = clearance
        out.append(
            PlanPose(
                name=model.names[pose],
                support=support,
                distance=nodes.distance[nid],
                root=np.asarray(nodes.root[nid], float).tolist(),
                joints=np.asarray(nodes.q[nid], float).tolist(),
                contacts=contacts,
                clearance=clear if sphere >= 0 and math.isfinite(clear) else None,
                clearance_link=spheres.link_names[sphere] if sphere >= 0 else None,
            )
        )
    return out


# A terrain blockage explains a failed search when it lies at most this far beyond the
# farthest valid pose (the feet reach about half a stride ahead of the root), metres.
_BLOCK_AHEAD = 0.8


class _Progress:
    """How far the search got along the path, and the farthest pose the collision test refused."""

    def __init__(self):
        self.distance = 0.0  # farthest valid pose
        self.iteration = 0  # when it was reached
        self.blocked: tuple | None = None  # (distance, pose, q, root, sphere) farthest refused
        self.spheres: dict[int, int] = {}  # refused poses by the sphere that failed most

    def reached(self, distance: float, iteration: int) -> None:
        if distance > self.distance + 1e-9:
            self.distance, self.iteration = distance, iteration

    def rejected(self, distance, pose, q, root, sphere) -> None:
        self.spheres[sphere] = self.spheres.get(sphere, 0) + 1
        if self.blocked is None or distance > self.blocked[0]:
            self.blocked = (distance, pose, q.copy(), root.copy(), sphere)

    def by_link(self, spheres, top: int = 5) -> dict[str, int]:
        """The links whose spheres refused the most poses, most first."""
        count: dict[str, int] = {}
        for s, n in self.spheres.items():
            count[spheres.link_names[s]] = count.get(spheres.link_names[s], 0) + n
        return dict(sorted(count.items(), key=lambda kv: -kv[1])[:top])

    def explain(self, reason: str, env, model, spheres, task) -> str:
        """``reason`` with where progress stopped and, when collisions stopped it, what blocked."""
        out = f"{reason}; the farthest valid pose is {self.distance:.2f} m along the path"
        if self.blocked is not None and self.blocked[0] > self.distance - 0.05:
            d, pose, q, root, sphere = self.blocked
            out += f"; blocked at {d:.2f} m: pose {model.names[pose]} collides, " + _collision_text(
                env, model, spheres, q, root, sphere
            )
        if env.terrain is not None:
            from afford_jax.terrain import blockage

            # Where the walkable ground ends within a stride of the farthest pose, and why.
            ahead = blockage(env.task_terrain(task.start[:2]), task.course, task.distance)
            if ahead is not None and ahead[0] <= self.distance + _BLOCK_AHEAD:
                out += "; " + ahead[2]
        return out


def _collision_text(env, model, spheres, q, root, sphere: int) -> str:
    """Which link hits the scene (or the body) and the nearest scene points, for a reason."""
    from afford_jax.collision import sphere_centers_np

    centers = sphere_centers_np(model.robot, spheres, q, root)
    c, r = centers[sphere], float(spheres.radius[sphere])
    link = spheres.link_names[sphere]
    pairs = np.asarray(spheres.pairs)
    radius = np.asarray(spheres.radius, np.float64)
    if len(pairs):
        gap = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1) - (
            radius[pairs[:, 0]] + radius[pairs[:, 1]]
        )
        mine = np.flatnonzero((pairs[:, 0] == sphere) & (gap < 0))
        if len(mine):
            other = spheres.link_names[pairs[mine[np.argmin(gap[mine])], 1]]
            return f"self-collision of link {link} with link {other} ({gap[mine].min():+.3f} m)"
    pts = env.field_points
    if len(pts) == 0:
        return f"link {link}"
    d, i = derived(env, "field_tree", lambda: _tree(pts)).query(c, k=3)
    near = "; ".join(f"({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})" for p in pts[np.atleast_1d(i)])
    return (
        f"link {link} (sphere r={r:.3f} m at ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})) is "
        f"{float(np.min(d)) - r:+.3f} m from the nearest scene points {near}"
    )


def _tree(points):
    from scipy.spatial import cKDTree

    return cKDTree(points)
