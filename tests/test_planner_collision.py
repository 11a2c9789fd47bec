"""Collision-free plans: crates, doorways and shelf boards in hallways drawn at random.

Every check is made against the scene's true geometry (the boxes of the scenario), not against
the perceived cloud or the distance field the planner used.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from afford_jax.collision import (
    body_clearance,
    pair_blocks,
    reference_clearance,
    sphere_centers_np,
    tree_distances,
)
from afford_jax.planner import PlannerParams, ReferencePlanner, plan_scenario
from afford_jax.scene import load_scenario, parse_scenario

PARAMS = PlannerParams()
# Perception error between the true box faces and the surfaces the field sees: the simulated
# sensor's depth noise at 1-3 m (sigma = 1.5e-3 d^2: up to 1.4 cm at 3 m, averaged by the 3 cm
# voxel means) plus the field's interpolation near a plane (a few mm).
_SEEN = 0.01

pytestmark = pytest.mark.slow  # every test here plans whole scenes


@pytest.fixture(scope="module")
def model(planner_model):
    return planner_model


@pytest.fixture(scope="module")
def spheres(planner_spheres):
    return planner_spheres


def _hallway(name, width, boxes, length=9.5):
    base = load_scenario("scenario_1b").model_dump()
    return parse_scenario(
        dict(
            base,
            name=name,
            tables=[],
            boxes=boxes,
            hallway=dict(base["hallway"], width=width, length=length),
        )
    )


def _box_distance(p: np.ndarray, box) -> np.ndarray:
    """Distance from points (N, 3) to a scenario box (0 inside)."""
    a = math.radians(box.yaw_deg)
    rot = np.array([[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0], [0, 0, 1]])
    local = (p - np.asarray(box.center)) @ rot.T
    excess = np.maximum(np.abs(local) - np.asarray(box.size) / 2, 0.0)
    return np.linalg.norm(excess, axis=1)


def _body_gaps(model, spheres, plan, box):
    """Per pose, the smallest gap between a sphere and the box (the whole body, contacts too)."""
    out = []
    for pose in plan.poses:
        c = sphere_centers_np(model.robot, spheres, pose.joints, pose.root)
        out.append(float(np.min(_box_distance(c, box) - np.asarray(spheres.radius))))
    return np.array(out)


@pytest.mark.parametrize("seed", [1, 2])
def test_crate_on_the_path_blocks_it(seed, model, spheres):
    rng = np.random.default_rng(seed)
    x0 = 0.5 + float(rng.uniform(1.2, 2.0))  # near face of the crate, metres from the start
    size = [
        float(rng.uniform(0.4, 0.6)),
        float(rng.uniform(0.5, 0.8)),
        float(rng.uniform(0.4, 0.7)),
    ]
    crate = dict(center=[x0 + size[0] / 2, float(rng.uniform(-0.08, 0.08)), size[2] / 2], size=size)
    sc = _hallway(f"crate_{seed}", float(rng.uniform(2.2, 2.8)), [crate])
    plan = plan_scenario(sc, 4.0)
    assert not plan.found
    m = re.search(r"blocked at (\d+\.\d+) m", plan.reason or "")
    assert m, plan.reason
    blocked = float(m.group(1)) + 0.5  # the path starts at x = 0.5
    # Progress stops where the body meets the crate: within a stride before its near face
    # (the legs reach about 0.25 m ahead of the root), not beyond its far face.
    assert x0 - 0.8 <= blocked <= x0 + size[0], (blocked, x0, plan.reason)
    assert re.search(r"link \w+", plan.reason), plan.reason
    assert "cap reached" not in plan.reason  # ended by the search itself, not by a cap
    # The check is what stops it: with the collision test off the same task walks through.
    free = plan_scenario(sc, 4.0, params=PARAMS.replace(collision_margin=-1.0))
    if free.found:
        assert _body_gaps(model, spheres, free, sc.boxes[0]).min() < 0.0


@pytest.mark.parametrize("seed", [3, 4])
def test_doorway_is_passed_with_clearance(seed, model, spheres):
    rng = np.random.default_rng(seed)
    width = float(rng.uniform(2.0, 2.6))
    door = float(rng.uniform(1.05, 1.2))
    x = 0.5 + float(rng.uniform(1.5, 2.2))
    t = float(rng.uniform(0.1, 0.2))
    centre = float(rng.uniform(-0.05, 0.05))
    side = lambda lo, hi: dict(  # noqa: E731
        center=[x, (lo + hi) / 2, 1.1], size=[t, hi - lo, 2.2]
    )
    boxes = [side(centre + door / 2, width / 2), side(-width / 2, centre - door / 2)]
    sc = _hallway(f"door_{seed}", width, boxes)
    plan = plan_scenario(sc, 3.5)
    assert plan.found, plan.reason
    assert plan.poses[-1].distance > (x - 0.5) + 0.5  # through the doorway
    for pose in plan.poses:
        assert pose.clearance is not None and pose.clearance >= PARAMS.collision_margin - 1e-6
    for box in sc.boxes:
        gaps = _body_gaps(model, spheres, plan, box)
        assert gaps.min() >= PARAMS.collision_margin - _SEEN, gaps.min()
    assert plan.stats["collision_checks"] > 0


@pytest.mark.parametrize("seed", [5, 6])
def test_shelf_board_at_shoulder_height(seed, model, spheres):
    # A 4 cm board out of the left wall at shoulder height, reaching into the upper arm's column
    # (the shoulder and upper arm hang 0.14-0.26 m left of the path line).
    rng = np.random.default_rng(seed)
    width = float(rng.uniform(1.4, 1.8))
    reach = float(rng.uniform(0.17, 0.22))  # the board's edge, metres from the path line
    z = float(rng.uniform(1.22, 1.32))
    x = 0.5 + float(rng.uniform(1.2, 2.0))
    board = dict(
        center=[x, (width / 2 + reach) / 2, z],
        size=[float(rng.uniform(0.6, 1.0)), width / 2 - reach, 0.04],
    )
    sc = _hallway(f"shelf_{seed}", width, [board])
    box = sc.boxes[0]
    free = plan_scenario(sc, 3.0, params=PARAMS.replace(collision_margin=-1.0))
    # Without the test the plan walks the arm through the board: the scene is a real obstacle.
    assert free.found and _body_gaps(model, spheres, free, box).min() < 0.0
    plan = plan_scenario(sc, 3.0)
    if plan.found:
        assert _body_gaps(model, spheres, plan, box).min() >= PARAMS.collision_margin - _SEEN
    else:
        assert "blocked at" in plan.reason and re.search(r"link \w+", plan.reason), plan.reason


def test_kernel_clearance_agrees_with_the_exact_reference(model, spheres):
    # The jitted test (distance field) against the float64 one (cKDTree over the points) on
    # vocabulary poses placed at random in scenario_2: the same verdict wherever the margin is
    # not within the field's error of a sphere's distance, and clearances within that error.
    from afford_jax.bench._collision import _poses
    from afford_jax.planner import scenario_environment

    env = scenario_environment("scenario_2", 0, PARAMS.lam)
    sc = load_scenario("scenario_2")
    q, root, contact, points = _poses(model, sc, 512, seed=7)
    ground = float(np.float32(spheres.tolerance + env.ground_noise))
    out = body_clearance(
        model.robot.arrays,
        spheres,
        pair_blocks(spheres),
        env.distance,
        q,
        root,
        points,
        contact,
        np.float32(PARAMS.collision_margin),
        np.float32(ground),
    )
    trees = tree_distances(env.field_points, env.field_off_support)
    ok = np.asarray(out.ok)
    clear = np.asarray(out.clearance)
    r_max, trunc = float(np.max(spheres.radius)), float(env.distance.trunc)
    # The field's bound (afford_jax.collision._field): trilinear interpolation of exact node
    # distances is within cell * sqrt(3) / 2 of the exact distance anywhere.
    bound = env.stats["field_cell"] * math.sqrt(3) / 2
    diff, flips = [], 0
    for i in range(len(q)):
        r_ok, r_clear, _, _, r_slack = reference_clearance(
            model.robot, spheres, trees, q[i], root[i], points[i], contact[i],
            PARAMS.collision_margin, ground,
        )  # fmt: skip
        if r_ok != ok[i]:
            flips += 1
            # A verdict may differ only where the exact slack lies within the field's error.
            assert abs(r_slack) <= bound, (i, r_ok, r_slack)
        if r_clear + r_max < trunc - 0.01:  # both read the true distance, not the truncation
            diff.append(abs(r_clear - clear[i]))
    diff = np.array(diff)
    assert len(diff) > 100
    assert diff.max() <= bound, diff.max()
    # Half the poses or more have planes (floor, walls, table tops) as their nearest surfaces,
    # where the interpolation is near exact.
    assert np.median(diff) <= 0.003, np.median(diff)
    assert flips < 0.1 * len(q), flips
    assert 0.05 < ok.mean() < 0.95  # the poses test both verdicts


def test_collision_test_off_keeps_the_old_plans(model):
    # A negative margin compiles the kernel without the test and plans as before it existed:
    # the reference agrees, and no pose carries a clearance.
    params = PARAMS.replace(collision_margin=-1.0)
    plan = plan_scenario("scenario_1a", 2.0, params=params)
    assert plan.found and all(p.clearance is None for p in plan.poses)
    assert plan.stats["collision_checks"] == 0
    from afford_jax.planner import scenario_environment

    env = scenario_environment("scenario_1a", 0, params.lam)
    ref = ReferencePlanner(env, model, params).plan(plan.task)
    assert ref.names == plan.names


@pytest.mark.parametrize("margin", [PARAMS.collision_margin, -1.0])
def test_scattered_outliers_do_not_block_the_start(margin):
    # A cheap sensor's stray points, a few percent of the cloud spread through the room, are
    # dropped before the body is tested (and before the start's body-column count when the
    # collision test is off): the start is not refused as inside an obstacle.
    from afford_jax.planner import plan_cloud
    from afford_jax.scene import capture

    rng = np.random.default_rng(21)
    sc = load_scenario("scenario_1b")
    cloud = capture(sc, seed=0)
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    stray = rng.uniform(lo, hi, size=(int(0.03 * len(cloud)), 3))
    stray[:8] = [sc.start[0], sc.start[1], 0.0] + rng.uniform(-0.15, 0.15, (8, 3)) + [0, 0, 1.0]
    plan = plan_cloud(
        np.concatenate([cloud, stray]),
        sc.start,
        2.0,
        params=PARAMS.replace(collision_margin=margin),
    )
    assert plan.found, plan.reason
    # Most strays are dropped; the ones kept lie on or beside a seen surface.
    assert plan.stats["field_outliers"] >= 0.5 * len(stray)
