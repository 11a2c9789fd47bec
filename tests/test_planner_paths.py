"""Paths that turn: L-shaped corridors drawn at random, a straight path through two waypoints,
routing round a crate to a goal, bad paths.

Checks are made against the scene's true geometry (the scenario's floor, table and boxes),
not against what the planner perceived.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from afford_jax import _quat
from afford_jax.collision import sphere_centers_np
from afford_jax.path import Path
from afford_jax.planner import (
    PlannerParams,
    load_plan,
    plan_in,
    plan_scenario,
    plan_scenario_path,
    scenario_environment,
)
from afford_jax.scene import load_scenario, parse_scenario

PARAMS = PlannerParams(frontier=8)
_SEEN = 0.01  # perception error of the true faces (tests/test_planner_collision.py)


def _rot(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def l_corridor(rng, side: float, theta: float | None = None, origin=None):
    """A random closed L-shaped corridor turning left (``side`` +1) or right (-1) by 90
    degrees, a table against the inside wall before the corner; rotated by ``theta`` and moved
    to ``origin``. Returns the scenario and its local-frame geometry."""
    a, b = rng.uniform(2.6, 3.4), rng.uniform(2.0, 2.8)  # legs along the centre line
    w = rng.uniform(1.7, 2.1)  # corridor width
    theta = rng.uniform(-math.pi, math.pi) if theta is None else theta
    origin = rng.uniform(-3, 3, 2) if origin is None else np.asarray(origin, float)
    back = 0.8  # room behind the start
    x0, x1 = -back, a + w / 2
    far = b + 0.6
    y0, y1 = (-w / 2, far) if side > 0 else (-far, w / 2)
    length_t, depth_t = rng.uniform(0.9, 1.2), 0.6
    xt = rng.uniform(a - w / 2 - 0.1 - length_t / 2 - 0.6, a - w / 2 - 0.1 - length_t / 2)
    yt = side * (w / 2 - depth_t / 2)  # against the inside wall
    height = rng.uniform(0.72, 0.82)
    to_world = lambda p: origin + _rot(theta) @ np.asarray(p, float)  # noqa: E731
    deg = math.degrees(theta)
    inner = ((x0 + a - w / 2) / 2, side * (w / 2 + far) / 2)
    sc = parse_scenario(
        {
            "name": f"l_corridor_{'left' if side > 0 else 'right'}",
            "floor_z": 0.0,
            "start": to_world([0.0, 0.0]).tolist(),
            "heading_deg": deg,
            "distances": [1.0],
            "path": [to_world([a, 0.0]).tolist(), to_world([a, side * b]).tolist()],
            "hallway": {
                "center": to_world([(x0 + x1) / 2, (y0 + y1) / 2]).tolist(),
                "length": x1 - x0,
                "width": y1 - y0,
                "yaw_deg": deg,
                "end_walls": True,
            },
            "boxes": [
                {
                    "center": [*to_world(inner).tolist(), 1.2],
                    "size": [a - w / 2 - x0, far - w / 2, 2.4],
                    "yaw_deg": deg,
                }
            ],
            "tables": [
                {
                    "name": "corner_table",
                    "center": to_world([xt, yt]).tolist(),
                    "size": [length_t, depth_t],
                    "height": height,
                    "yaw_deg": deg,
                }
            ],
        }
    )
    geo = dict(a=a, b=b, w=w, theta=theta, origin=origin, side=side, x0=x0, far=far,
               table=(xt, yt, length_t, depth_t, height))  # fmt: skip
    return sc, geo


def _local(geo, p) -> np.ndarray:
    return (_rot(geo["theta"]).T @ (np.asarray(p, float)[:2] - geo["origin"])).ravel()


def _in_corridor(geo, xy) -> bool:
    x, y = _local(geo, xy)
    a, w, s = geo["a"], geo["w"], geo["side"]
    first = geo["x0"] <= x <= a + w / 2 and abs(y) <= w / 2
    second = abs(x - a) <= w / 2 and -w / 2 <= s * y <= geo["far"]
    return bool(first or second)


def _yaw_of(model, root) -> float:
    """Heading of a root pose: its orientation with the robot's own facing-+x one taken out."""
    body = model.robot.root_pose(np.zeros(3), 0.0)[3:]
    q = _quat.multiply(np.asarray(root[3:], float), _quat.conjugate(body))
    return 2.0 * math.atan2(q[3], q[0])


def _box_distance(p: np.ndarray, box) -> np.ndarray:
    a = math.radians(box.yaw_deg)
    rot = np.array([[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0], [0, 0, 1]])
    local = (p - np.asarray(box.center)) @ rot.T
    return np.linalg.norm(np.maximum(np.abs(local) - np.asarray(box.size) / 2, 0.0), axis=1)


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "side"), [(1, 1.0), (2, -1.0), (3, 1.0)])
def test_l_corridor_plans_round_the_corner(seed, side, planner_model, planner_spheres):
    rng = np.random.default_rng(seed)
    sc, geo = l_corridor(rng, side)
    plan = plan_scenario(sc, params=PARAMS)
    assert plan.found, plan.reason
    course = plan.task.course
    assert not course.is_straight
    end = np.asarray(sc.waypoints()[-1])
    # The plan ends at the last waypoint.
    assert np.linalg.norm(np.asarray(plan.poses[-1].root[:2]) - end) <= 0.2
    yaws = np.unwrap([_yaw_of(planner_model, p.root) for p in plan.poses])
    assert np.max(np.abs(np.diff(yaws))) <= math.radians(PARAMS.max_turn_deg) + 1e-5
    assert yaws[-1] - yaws[0] == pytest.approx(side * math.pi / 2, abs=1e-3)  # it turned
    recorded = np.array([p.heading for p in plan.poses])
    np.testing.assert_allclose(np.angle(np.exp(1j * (recorded - yaws))), 0.0, atol=1e-4)
    xt, yt, lt, dt, ht = geo["table"]
    feet = hands = 0
    for pose in plan.poses:
        assert _in_corridor(geo, pose.root)
        for ee, (pos, _) in pose.contacts.items():
            if ee in ("LF", "RF"):
                feet += 1
                assert abs(pos[2] - sc.floor_z) < 0.02 and _in_corridor(geo, pos), (ee, pos)
            else:
                hands += 1
                x, y = _local(geo, pos)
                assert abs(x - xt) <= lt / 2 + 0.01 and abs(y - yt) <= dt / 2 + 0.01, (ee, pos)
                assert abs(pos[2] - ht) < 0.02
        # Collision-free against the true inside block of the L (the wall a corner cuts).
        c = sphere_centers_np(planner_model.robot, planner_spheres, pose.joints, pose.root)
        gap = np.min(_box_distance(c, sc.boxes[0]) - np.asarray(planner_spheres.radius))
        assert gap >= PARAMS.collision_margin - _SEEN, (pose.name, gap)
    assert feet > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["scenario_1a", "scenario_4"])
def test_straight_two_point_path_gives_the_straight_plan(name):
    sc = load_scenario(name)
    env = scenario_environment(sc)
    d = 2.0
    straight = plan_in(env, sc.start, math.radians(sc.heading_deg), d, PlannerParams())
    end = np.asarray(sc.start) + d * sc.direction[:2]
    through = plan_in(env, None, 0.0, None, PlannerParams(), waypoints=[sc.start, end])
    assert straight.found and through.found
    assert through.names == straight.names
    for a, b in zip(straight.poses, through.poses, strict=True):
        assert a.joints == b.joints and a.root == b.root
        assert a.contacts == b.contacts


@pytest.mark.slow
def test_goal_behind_a_crate_is_routed_round_it(planner_model, planner_spheres):
    rng = np.random.default_rng(11)
    width = rng.uniform(3.0, 3.6)  # a passage of 1.0-1.3 m beside the crate: the body is 0.8 m wide
    x = rng.uniform(2.4, 3.0)
    crate = {"center": [x, rng.uniform(-0.1, 0.1), 0.45], "size": [0.6, 0.8, 0.9]}
    sc = parse_scenario(
        {
            "name": "crate_goal",
            "start": [0.5, 0.0],
            "distances": [5.0],
            "hallway": {"center": [3.0, 0.0], "length": 7.0, "width": width, "end_walls": True},
            "boxes": [crate],
        }
    )
    goal = (x + 2.0, 0.0)
    plan = plan_scenario_path(sc, goal=goal, params=PARAMS)
    assert plan.found, plan.reason
    assert plan.route is not None and len(plan.route["waypoints"]) >= 3  # it turned
    assert np.linalg.norm(np.asarray(plan.poses[-1].root[:2]) - goal) <= 0.2
    for pose in plan.poses:
        c = sphere_centers_np(planner_model.robot, planner_spheres, pose.joints, pose.root)
        gap = np.min(_box_distance(c, sc.boxes[0]) - np.asarray(planner_spheres.radius))
        assert gap >= PARAMS.collision_margin - _SEEN, (pose.name, gap)
    # A wall across the hallway between the start and the goal: no route, and a reason.
    wall = {"center": [x, 0.0, 1.2], "size": [0.1, width, 2.4]}
    closed = parse_scenario(dict(sc.model_dump(), name="closed_goal", boxes=[wall]))
    none = plan_scenario_path(closed, goal=goal, params=PARAMS)
    assert not none.found and none.reason.startswith("no route to the goal"), none.reason


@pytest.mark.slow
def test_plan_json_records_the_path_and_headings(tmp_path):
    plan = plan_scenario("scenario_corner", params=PARAMS)
    assert plan.found, plan.reason
    out = tmp_path / "plan.json"
    plan.save(out)
    data = load_plan(out)
    path = data["path"]
    assert path["waypoints"] == np.asarray(load_scenario("scenario_corner").waypoints()).tolist()
    assert path["length"] == pytest.approx(plan.task.course.length)
    course = Path.through(path["waypoints"], path["corner_radius"])
    _, h = course.frame(np.array([p["distance"] for p in data["poses"]]))
    np.testing.assert_allclose([p["heading"] for p in data["poses"]], h, atol=1e-9)
    assert json.loads(out.read_text())["schema"] == "afford_jax.plan/1"


def test_scenario_path_must_follow_its_heading():
    base = load_scenario("scenario_corner").model_dump()
    with pytest.raises(ValueError, match="first leg"):
        parse_scenario(dict(base, heading_deg=30.0))
    with pytest.raises(ValueError, match="repeat"):
        parse_scenario(dict(base, path=[base["start"], [4.5, 2.8]]))
    assert "path" not in load_scenario("scenario_1a").model_dump()  # hashes of old files stay


@pytest.mark.parametrize(
    ("waypoints", "match"),
    [
        ([[0.5, 0.0]], "at least two"),
        ([[0.5, 0.0], [0.5, 0.0]], "repeat"),
        ([[0.5, 0.0], [float("nan"), 1.0]], "not finite"),
    ],
)
def test_bad_waypoints_are_refused_before_planning(waypoints, match):
    with pytest.raises(ValueError, match=match):
        plan_in(None, None, 0.0, None, PARAMS, waypoints=waypoints)  # type: ignore[arg-type]


@pytest.mark.slow
def test_a_waypoint_off_the_floor_ends_with_a_reason():
    sc = load_scenario("scenario_1a")
    env = scenario_environment(sc)
    start = np.asarray(sc.start)
    plan = plan_in(
        env, None, 0.0, None, PARAMS, waypoints=[start, start + [2.0, 0.0], [40.0, 30.0]]
    )
    assert (
        not plan.found and "waypoint 2" in plan.reason and "off the walkable ground" in plan.reason
    )


@pytest.mark.slow
def test_exact_mode_on_a_turning_path_matches_the_sequential_reference(planner_model):
    # Round the corner of scenario_corner, 0.35 m right of its centre line (the start clear of
    # the table), from 1.6 m before it to 1.55 m after: the kernel's
    # placement on the arc (orientation, contact offsets, IK goals, turn bound) against the
    # sequential planner's own.
    from afford_jax.planner import ReferencePlanner

    sc = load_scenario("scenario_corner")
    env = scenario_environment(sc)
    fast = plan_in(
        env, None, 0.0, None, PlannerParams(), waypoints=[(2.9, -0.35), (4.5, -0.35), (4.5, 1.2)]
    )
    assert fast.found, fast.reason
    assert not fast.task.course.is_straight
    ref = ReferencePlanner(env, planner_model, PlannerParams()).plan(fast.task)
    assert ref.found, ref.reason
    assert fast.names == ref.names
    assert fast.stats["iterations"] == ref.stats["iterations"]
    assert fast.stats["validations"] == ref.stats["validations"]
    for a, b in zip(fast.poses, ref.poses, strict=True):
        assert a.contacts.keys() == b.contacts.keys()
        for ee in a.contacts:
            gap = np.linalg.norm(np.subtract(a.contacts[ee][0], b.contacts[ee][0]))
            assert gap <= PlannerParams().ik_tol, (a.name, ee, gap)
        np.testing.assert_allclose(a.root, b.root, atol=1e-5)


@pytest.mark.slow
def test_a_step_round_the_corner(planner_model):
    # Uneven ground on a turning path: a random step up across the L's second leg. The feet
    # stand on the true floor or the true platform, and the root rises by the step.
    rng = np.random.default_rng(21)
    sc, geo = l_corridor(rng, 1.0, theta=0.0, origin=(0.0, 0.0))
    rise = float(rng.uniform(0.08, 0.14))
    at = float(rng.uniform(0.8, 1.2))  # the riser, metres along the second leg
    a, w = geo["a"], geo["w"]
    step = {"start": [a, at], "yaw_deg": 90.0, "width": w, "rise": rise, "steps": 1,
            "run": 0.3, "landing": geo["far"] - at}  # fmt: skip
    sc = parse_scenario(dict(sc.model_dump(), name="l_corridor_step", stairs=[step]))
    plan = plan_scenario(sc, params=PARAMS)
    assert plan.found, plan.reason
    for pose in plan.poses:
        for ee, (pos, _) in pose.contacts.items():
            if ee in ("LF", "RF"):
                truth = float(sc.ground_height(np.asarray(pos[:2])))
                assert abs(pos[2] - truth) < 0.02, (pose.name, ee, pos, truth)
    z = [p.root[2] - float(sc.ground_height(np.asarray(p.root[:2]))) for p in plan.poses]
    assert plan.poses[-1].root[2] - plan.poses[0].root[2] == pytest.approx(rise, abs=0.03)
    assert max(z) - min(z) < 0.3  # the root stays at a standing height over the ground under it


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 3])
def test_goal_across_a_cluttered_room(seed, planner_model, planner_spheres):
    # A closed room of random size with four crates at random places and yaws, a goal at its
    # far end: routed and planned, collision-free against every true crate, ending at the goal.
    rng = np.random.default_rng(seed)
    length, width = rng.uniform(6, 8), rng.uniform(4, 6)
    boxes = [
        {
            "center": [
                rng.uniform(1.5, length - 1.5),
                rng.uniform(-width / 2 + 0.8, width / 2 - 0.8),
                0.4,
            ],
            "size": [rng.uniform(0.4, 0.9), rng.uniform(0.4, 0.9), 0.8],
            "yaw_deg": rng.uniform(0, 90),
        }
        for _ in range(4)
    ]
    sc = parse_scenario(
        {
            "name": f"clutter_{seed}",
            "start": [0.6, 0.0],
            "distances": [length - 1.0],  # the capture's stations cover the room
            "hallway": {
                "center": [length / 2, 0.0],
                "length": length,
                "width": width,
                "end_walls": True,
            },
            "boxes": boxes,
            "sensor": {"station_spacing": 1.0},
        }
    )
    goal = (length - 0.8, rng.uniform(-width / 2 + 1, width / 2 - 1))
    plan = plan_scenario_path(sc, goal=goal, params=PARAMS)
    assert plan.found, plan.reason
    assert np.linalg.norm(np.asarray(plan.poses[-1].root[:2]) - goal) <= 0.2
    for pose in plan.poses:
        c = sphere_centers_np(planner_model.robot, planner_spheres, pose.joints, pose.root)
        for box in sc.boxes:
            gap = np.min(_box_distance(c, box) - np.asarray(planner_spheres.radius))
            assert gap >= PARAMS.collision_margin - _SEEN, (pose.name, gap)
