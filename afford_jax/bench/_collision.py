"""Collision benchmarks: the body's clearance test and the scene's distance field.

Records: ``clearance`` (FK of the spheres, field lookups, the rules and the self-collision
pairs for a batch of poses, jitted, warm; poses per second), side by side with the float64
reference (``reference_clearance``: FK, scipy cKDTree over the scene points, one pose at a
time) on a slice of the same poses, with the share of poses on which both agree; and
``distance_field`` per scenario (seconds and MB of the field built at perception time).
"""

from __future__ import annotations

import math
import time

import jax
import numpy as np

from afford_jax.bench import time_jitted
from afford_jax.collision import body_clearance, pair_blocks, reference_clearance, tree_distances
from afford_jax.planner import PlannerParams, pose_model, pose_spheres, scenario_environment
from afford_jax.scene import ROBOT_SCENARIOS, SCENARIO_NAMES, load_scenario

BATCH = 16384
_REFERENCE_POSES = 256

_clearance_jit = jax.jit(body_clearance)


def _poses(model, sc, n: int, seed: int = 0):
    """``n`` vocabulary poses placed along the scenario's path with random lateral offsets:
    joints (n, n_q), roots (n, 7), contact end effectors (n, 4), contact points (n, 4, 3)."""
    rng = np.random.default_rng(seed)
    vocab, robot = model.vocab, model.robot
    ids = rng.integers(0, len(vocab.names), n)
    h = math.radians(sc.heading_deg)
    d = np.array([math.cos(h), math.sin(h), 0.0])
    left = np.array([-d[1], d[0], 0.0])
    along = rng.uniform(0.0, max(sc.distances), n)
    side = rng.uniform(-0.3, 0.3, n)
    base = sc.start_point[None] + along[:, None] * d + side[:, None] * left
    root = np.stack(
        [
            robot.root_pose(b + np.array([0.0, 0.0, vocab.root_height[i]]), h)
            for b, i in zip(base, ids, strict=True)
        ]
    )
    q = np.asarray(vocab.q[ids], np.float32)
    points = np.asarray(robot.contact_points(q, root), np.float32)  # contacts where FK puts them
    return q, root.astype(np.float32), np.asarray(vocab.support[ids], bool), points


def _clearance_records(quick: bool, robot: str = "armar4") -> list[dict]:
    params = PlannerParams(robot=robot)
    model = pose_model(robot)
    name = ROBOT_SCENARIOS.get(robot, ("scenario_2",))[0]
    sc = load_scenario(name)
    env = scenario_environment(name, 0, params.lam, robot=robot)
    spheres = pose_spheres(model)
    batch = 1024 if quick else BATCH
    q, root, contact, points = _poses(model, sc, batch)
    margin = np.float32(params.collision_margin)
    blocks = pair_blocks(spheres)
    ground = np.float32(spheres.tolerance + env.ground_noise)
    args = (
        model.robot.arrays, spheres, blocks, env.distance, q, root, points, contact, margin,
        ground,
    )  # fmt: skip
    compile_s, run_s, out = time_jitted(_clearance_jit, *args)
    ok = np.asarray(out.ok)
    trees = tree_distances(env.field_points, env.field_off_support)
    n_ref = min(_REFERENCE_POSES, batch)
    t0 = time.perf_counter()
    ref = [
        reference_clearance(
            model.robot,
            spheres,
            trees,
            q[i],
            root[i],
            points[i],
            contact[i],
            float(margin),
            float(ground),
        )[0]
        for i in range(n_ref)
    ]
    ref_s = (time.perf_counter() - t0) / n_ref
    agree = float(np.mean(np.asarray(ref) == ok[:n_ref]))
    common = {"scenario": name, "spheres": int(spheres.radius.shape[0])}
    return [
        {
            "benchmark": "clearance",
            "impl": "afford_jax",
            "batch": batch,
            "per_s": batch / run_s,
            "success": agree,
            "compile_s": compile_s,
            "run_s": run_s,
            "clear_share": float(ok.mean()),
            "speedup_vs_reference": ref_s * batch / run_s,
            **common,
        },
        {
            "benchmark": "clearance",
            "impl": "reference",
            "batch": n_ref,
            "per_s": 1.0 / ref_s,
            "success": 1.0,
            "compile_s": 0.0,
            "run_s": ref_s * n_ref,
            **common,
        },
    ]


def _field_records(quick: bool) -> list[dict]:
    out = []
    for name in SCENARIO_NAMES[:1] if quick else SCENARIO_NAMES:
        env = scenario_environment(name, 0, PlannerParams().lam)
        s = env.stats
        out.append(
            {
                "benchmark": "distance_field",
                "impl": "afford_jax",
                "batch": int(len(env.points)),
                "per_s": 1.0 / max(s["field_s"], 1e-9),
                "success": 1.0,
                "compile_s": 0.0,
                "run_s": s["field_s"],
                "scenario": name,
                "field_mb": s["field_mb"],
                "field_cell": s["field_cell"],
            }
        )
    return out


def run(quick: bool, robot: str = "armar4") -> list[dict]:
    if robot != "armar4":  # the distance field does not depend on the robot
        return _clearance_records(quick, robot)
    return _clearance_records(quick) + _field_records(quick)
