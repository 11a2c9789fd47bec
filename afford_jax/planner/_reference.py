"""Sequential reference of Algorithms 1-3: one path, one pose, one candidate at a time.

It shares only the models and data with the vectorized planner (robot, pose
vocabulary, n-gram model, translation table, support clouds) and reads as the
pseudocode does: a ``heapq`` of paths, a Python loop over successor poses,
scipy's ``cKDTree.query_ball_point`` for the radius search, a Python
``sorted`` of the scored candidates, the n-gram model's own ``logprob`` and
the scalar IK (batch of one) per candidate. Poses stand on the task's terrain by the
kernel's rule (the highest ground under the feet, read from the same cells) and feet rank
the task's footing (afford_jax.planner._footing), as in the kernel. It is the oracle for the exact
mode of :func:`afford_jax.planner.plan_path` and the baseline of its speed-up.

Like the kernel, it ranks every support point within ``maxCandDist`` by
E + (1 - dist / maxCandDist) and tries IK on the best ``max_candidates`` (the
kernel's static capacity) in that order. A pose that passes is then checked for
collisions with the same spheres and rules as the kernel, in float64 with exact
distances to the scene points (``afford_jax.collision.reference_clearance``).
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
from scipy.spatial import cKDTree

from afford_jax import _quat
from afford_jax.affordance import SupportCloud
from afford_jax.collision import field_distances, reference_clearance
from afford_jax.path import path_frame, segment_of
from afford_jax.planner._footing import task_footing
from afford_jax.planner._kernel import TUCK
from afford_jax.planner._params import PlannerParams
from afford_jax.planner._plan import Plan, PlanPose, Task, set_headings
from afford_jax.planner._problem import Environment, PoseModel
from afford_jax.planner._search import _model_arrays, heap_key, pose_spheres
from afford_jax.robot import EE_NAMES


class _Cloud:
    __slots__ = ("points", "expectation")

    def __init__(self, points, expectation):
        self.points, self.expectation = points, expectation


class _Path:
    __slots__ = ("poses", "distance", "logp", "run", "q", "contacts", "beliefs", "roots", "clear")

    def __init__(self, poses, distance, logp, run, q, contacts, beliefs, roots, clear):
        self.poses, self.distance, self.logp, self.run = poses, distance, logp, run
        self.q, self.contacts, self.beliefs, self.roots = q, contacts, beliefs, roots
        self.clear = clear  # per pose: (clearance, sphere) or None


class ReferencePlanner:
    """Algorithm 1 with EXPANDPATH (Algorithm 2) and VALIDATEPOSE (Algorithm 3), sequentially."""

    def __init__(self, env: Environment, model: PoseModel, params: PlannerParams | None = None):
        self.env, self.model, self.params = env, model, params or PlannerParams()
        self.trees = {"hand": cKDTree(env.hand.points), "foot": cKDTree(env.foot.points)}
        self.clouds: dict[str, SupportCloud | _Cloud] = {"hand": env.hand, "foot": env.foot}
        self.names = model.names
        self.trans = np.asarray(model.translation.table, np.float32)
        self.validations = 0
        self.collide = self.params.collision_margin >= 0
        if self.collide:
            self.spheres = pose_spheres(model)
            # The kernel's distance field, read in float64: the same verdicts, so the same plan.
            self.scene = field_distances(env.distance)
            self.ground = float(np.float32(self.spheres.tolerance + env.ground_noise))
        self.collision_checks = self.collision_rejected = 0

    def _use_task(self, task: Task) -> None:
        """The task's terrain, foot support and the kernel's contact offsets (float32)."""
        from afford_jax.planner._search import _terrain_map

        self._task = task
        self._terrain = _terrain_map(self.env, task)
        from afford_jax.planner._search import path_orientations

        footing = task_footing(self.env, self.model, task.course, self.params.collision_margin)
        self.clouds["foot"] = _Cloud(footing.points, footing.expectation)
        self.trees["foot"] = cKDTree(footing.points)
        arrays = _model_arrays(self.model, self.params.successors)
        self._path = task.course.arrays()
        quats = path_orientations(self.model, task.course, self._path.s0.shape[0])
        self._quats = {k: np.asarray(v, np.float32) for k, v in quats.items()}
        self._contact_root = np.asarray(arrays["contact_local"], np.float32)

    def _facing(self, distance: float):
        """The kernel's placement along the path (``place_on_path``) in float32 numpy: the
        path point under the root (2,), its heading, the root orientation (4,) and the
        robot's left (3,)."""
        f32 = np.float32
        s = np.asarray([distance], f32)
        xy, heading = path_frame(self._path, s)
        seg = int(segment_of(self._path, s)[0])
        h = f32(heading[0])
        quat: np.ndarray
        if self._path.curvature[seg] == 0:
            quat = self._quats["path_quat"][seg]
            d = self._path.direction[seg]
        else:
            half = f32(0.5) * h
            yaw = np.array([np.cos(half), 0.0, 0.0, np.sin(half)], f32)
            quat = _quat.multiply(yaw, self._quats["body_quat"]).astype(f32)
            d = np.array([np.cos(h), np.sin(h)], f32)
        return xy[0].astype(f32), h, quat, np.array([-d[1], d[0], 0.0])

    # -- Algorithm 3 -------------------------------------------------------------------------
    def validate_pose(self, pose: int, distance: float, task: Task):
        robot, vocab, p = self.model.robot, self.model.vocab, self.params
        if getattr(self, "_task", None) is not task:
            self._use_task(task)
        placed = self._place(pose, distance, task)
        if placed is None:
            return None  # a supporting foot has no walkable ground under it
        base, h_ref, h_feet, quat, left = placed
        root = np.concatenate(
            [[base[0], base[1], h_ref + float(vocab.root_height[pose])], quat.astype(float)]
        )
        q = np.asarray(vocab.q[pose], np.float32).copy()
        ee_pos = robot.contact_points(q[None], root[None])[0]  # forward kinematics, (4, 3)
        query = ee_pos.copy()
        for f in range(2):  # a supporting foot looks for support on the ground under it
            if np.isfinite(h_feet[f]):
                query[2 + f, 2] += h_feet[f] - h_ref
        contacts, beliefs = {}, {}
        for e, ee in enumerate(EE_NAMES):
            if not vocab.support[pose, e]:
                continue
            kind = "hand" if e < 2 else "foot"
            cloud, tree = self.clouds[kind], self.trees[kind]
            near = tree.query_ball_point(query[e], p.max_cand_dist)
            if not near:
                return None  # no support affordance found
            near = np.asarray(sorted(near))
            d = np.linalg.norm(
                cloud.points[near].astype(np.float32) - query[e].astype(np.float32), axis=1
            )
            keep = d <= np.float32(p.max_cand_dist)
            near, d = near[keep], d[keep]
            if near.size == 0:
                return None
            # Algorithm 3's ranking of every candidate within maxCandDist, best first (ties by
            # point index); the first max_candidates are tried, as in the kernel.
            scored = sorted(
                (
                    -(float(cloud.expectation[i]) + (1.0 - float(di) / p.max_cand_dist)),
                    int(i),
                )
                for i, di in zip(near, d, strict=True)
            )[: p.max_candidates]
            for _, idx in scored:
                target = cloud.points[idx]
                res = robot.ik(
                    q[None],
                    [ee],
                    target[None],
                    root[None],
                    tol=p.ik_tol,
                    damping=p.ik_damping,
                    pace=p.ik_pace,
                    max_iters=p.ik_iters,
                )
                if bool(res.converged[0]):
                    q = np.asarray(res.q[0], np.float32)
                    contacts[ee] = np.asarray(target, float)
                    beliefs[ee] = float(cloud.expectation[idx])
                    break
            else:
                return None  # no joint angles found
        clear = None
        if self.collide:
            self.collision_checks += 1
            in_contact = np.asarray(vocab.support[pose], bool)
            contact = np.zeros((len(EE_NAMES), 3))
            for e, ee in enumerate(EE_NAMES):
                if ee in contacts:
                    contact[e] = contacts[ee]
            ok, body, nearest, *_ = reference_clearance(
                robot, self.spheres, self.scene, q, root, contact, in_contact,
                p.collision_margin, self.ground,
            )  # fmt: skip
            if not ok:  # draw the free hands in towards the body, as the kernel does
                tucked = self._tuck(q, root, ee_pos, in_contact, left)
                if tucked is not None:
                    ok, body, nearest, *_ = reference_clearance(
                        robot, self.spheres, self.scene, tucked, root, contact, in_contact,
                        p.collision_margin, self.ground,
                    )  # fmt: skip
                    q = tucked if ok else q
            if not ok:
                self.collision_rejected += 1
                return None  # the body collides
            clear = (body, nearest)
        return q, contacts, beliefs, root, clear

    def _place(self, pose: int, distance: float, task: Task):
        """The kernel's placement (``place_on_terrain``) in float32 numpy: the path point
        under the root, the ground height the pose stands on and the walkable height under
        each foot; None when a supporting foot has none."""
        from afford_jax.terrain import terrain_height_np

        f32 = np.float32
        xy, _, quat, left = self._facing(distance)
        base = np.array([xy[0], xy[1], f32(task.start[2])], f32)
        off = _quat.rotate(quat, self._contact_root[pose, 2:]).astype(f32)  # (2, 3) feet
        xy = base[None, :2] + off[:, :2]
        h_feet = terrain_height_np(self._terrain, xy, 0)
        h_swing = terrain_height_np(self._terrain, xy, 1)
        sup = np.asarray(self.model.vocab.support[pose, 2:], bool)
        h = np.where(sup, h_feet, h_swing)
        if np.isfinite(h).any():
            h_ref = float(np.max(h[np.isfinite(h)]))
        else:
            h_ref = float(terrain_height_np(self._terrain, base[None, :2], 0)[0])
        if not np.isfinite(h_ref) or np.any(sup & ~np.isfinite(h_feet)):
            return None
        return base.astype(float), float(f32(h_ref)), h_feet.astype(float), quat, left

    def _tuck(self, q, root, ee_pos, in_contact, left):
        """``q`` with each free hand moved ``TUCK`` towards the body by IK (None: none moved)."""
        robot, p = self.model.robot, self.params
        out, moved = q.copy(), False
        for e in range(2):
            if in_contact[e]:
                continue
            side = np.sign(float((ee_pos[e] - root[:3]) @ left))
            target = ee_pos[e] - TUCK * side * left
            res = robot.ik(
                q[None], [EE_NAMES[e]], target[None], root[None],
                tol=p.ik_tol, damping=p.ik_damping, pace=p.ik_pace, max_iters=p.ik_iters,
            )  # fmt: skip
            if bool(res.converged[0]):
                limb = robot.limb_joints[EE_NAMES[e]]
                out[limb] = np.asarray(res.q[0], np.float32)[limb]
                moved = True
        return out if moved else None

    # -- Algorithm 2 -------------------------------------------------------------------------
    def expand_path(self, path: _Path, task: Task) -> list[_Path]:
        vocab, model = self.model.vocab, self.model
        out = []
        last = path.poses[-1]
        h_last = self._facing(path.distance)[1]
        max_turn = np.float32(math.radians(self.params.max_turn_deg))
        for cp in model.successors(self.params.successors)[last]:
            if cp < 0:
                continue
            cp = int(cp)
            run = tuple((path.run[h] + 1) if vocab.support[cp, h] else 0 for h in range(2))
            if run[0] > vocab.max_contact_run["LH"] or run[1] > vocab.max_contact_run["RH"]:
                continue  # MAXCONTACTDUREXCEEDED
            distance = path.distance + float(self.trans[last, cp])
            if abs(self._facing(distance)[1] - h_last) > max_turn:
                continue  # the path turns more than max_turn_deg over this step
            self.validations += 1
            # The kernel places the root with float32 distances: do the same.
            checked = self.validate_pose(cp, float(np.float32(distance)), task)
            if checked is None:
                continue
            q, contacts, beliefs, root, clear = checked
            context = ["<s>"] + [self.names[i] for i in path.poses]
            logp = path.logp + model.ngram.logprob(
                context[-(model.tables.order - 1) :], self.names[cp]
            )
            out.append(
                _Path(
                    path.poses + [cp],
                    distance,
                    logp,
                    run,
                    path.q + [q],
                    path.contacts + [contacts],
                    path.beliefs + [beliefs],
                    path.roots + [root],
                    path.clear + [clear],
                )
            )
        return out

    # -- Algorithm 1 -------------------------------------------------------------------------
    def plan(self, task: Task) -> Plan:
        p, model = self.params, self.model
        if not (math.isfinite(task.distance) and task.distance > 0):
            raise ValueError(f"distance must be a positive number of metres, got {task.distance!r}")
        t0 = time.perf_counter()
        self._use_task(task)
        stats = dict(self.env.stats, iterations=0, validations=0)
        self.validations = 0

        def done(found, reason, path):
            stats["planning_s"] = time.perf_counter() - t0
            stats["validations"] = self.validations
            stats["collision_checks"] = self.collision_checks
            stats["collision_rejected"] = self.collision_rejected
            return Plan(
                task=task,
                env_name=self.env.name,
                model=model,
                params=p,
                found=found,
                reason=reason,
                log10_prob=path.logp if path else None,
                poses=set_headings(self._poses(path), task) if path else [],
                stats=stats,
            )

        start = self.validate_pose(model.start_id, 0.0, task)
        if start is None:
            return done(False, "start pose LFRF_1 has no reachable support for both feet", None)
        q, contacts, beliefs, root, clear = start
        lp0 = model.ngram.logprob(["<s>"], self.names[model.start_id])
        seq = 0
        heap = [
            (
                heap_key(lp0),
                seq,
                _Path(
                    [model.start_id], 0.0, lp0, (0, 0), [q], [contacts], [beliefs], [root], [clear]
                ),
            )
        ]
        i = 0
        far, far_i = 0.0, 0  # farthest path distance so far, and the iteration that reached it
        while True:
            if not heap:
                return done(False, "search space exhausted", None)
            if i >= p.max_iterations:
                return done(False, f"iteration cap reached ({p.max_iterations})", None)
            if i - far_i >= p.stall_iterations:
                return done(False, f"no progress in {p.stall_iterations} iterations", None)
            i += 1
            stats["iterations"] = i
            _, _, best = heapq.heappop(heap)
            if i % p.prune_period == 0:
                prune_dist = min(best.distance, task.distance) - p.prune_thresh
                heap = [e for e in heap if e[2].distance >= prune_dist]
                heapq.heapify(heap)
            if (
                len(best.poses) > 1
                and best.distance > task.distance
                and best.poses[-1] == model.start_id
            ):
                return done(True, None, best)
            for new in self.expand_path(best, task):
                if new.distance > far + 1e-9:
                    far, far_i = new.distance, i
                seq += 1
                heapq.heappush(heap, (heap_key(new.logp), seq, new))

    def _poses(self, path: _Path) -> list[PlanPose]:
        out = []
        dist = 0.0
        for j, pose in enumerate(path.poses):
            if j:
                dist += float(self.trans[path.poses[j - 1], pose])
            out.append(
                PlanPose(
                    name=self.names[pose],
                    support=[
                        ee for e, ee in enumerate(EE_NAMES) if self.model.vocab.support[pose, e]
                    ],
                    distance=dist,
                    root=np.asarray(path.roots[j], float).tolist(),
                    joints=np.asarray(path.q[j], float).tolist(),
                    contacts={
                        ee: (path.contacts[j][ee].tolist(), path.beliefs[j][ee])
                        for ee in path.contacts[j]
                    },
                    clearance=None if path.clear[j] is None else path.clear[j][0],
                    clearance_link=(
                        None if path.clear[j] is None else self.spheres.link_names[path.clear[j][1]]
                    ),
                )
            )
        return out
