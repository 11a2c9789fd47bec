"""The planner on user clouds (any floor height, any heading) and on degenerate inputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from afford_jax.cli import main
from afford_jax.planner import PlannerParams, plan_cloud, plan_scenario, scenario_environment
from afford_jax.scene import capture, load_scenario, parse_scenario, save_cloud, scenario_path


@pytest.fixture(scope="module")
def cloud_1b(shipped):
    return shipped.points("scenario_1b")


def _rotate(points, deg, lift):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return points @ r.T + np.array([0.0, 0.0, lift])


@pytest.mark.slow
def test_cloud_with_other_heading_and_floor_height(cloud_1b):
    # The same room turned by 60 degrees and lifted by 0.4 m: the floor is found, the start takes its
    # height and the plan walks along the turned path.
    sc = load_scenario("scenario_1b")
    turned = _rotate(cloud_1b, 60.0, 0.4)
    start = _rotate(np.array([[*sc.start, 0.0]]), 60.0, 0.0)[0, :2]
    plan = plan_cloud(turned, start, 1.0, heading_deg=60.0)
    assert plan.found, plan.reason
    assert abs(plan.task.start[2] - 0.4) < 0.03  # the floor plane's height, within its noise
    last = np.asarray(plan.poses[-1].root[:3])
    along = (last[:2] - start) @ np.array([math.cos(math.radians(60)), math.sin(math.radians(60))])
    assert along > 0.8
    for p in plan.poses:
        for ee in ("LF", "RF"):
            if ee in p.contacts:
                assert abs(p.contacts[ee][0][2] - 0.4) < 0.03


@pytest.mark.slow
def test_noisy_sensor_cloud_plans_with_its_table(tmp_path):
    # Scenario 2 seen by a sensor with four times the default depth noise and 15 % dropouts, turned
    # by 90 degrees: the floor still carries the start, and the hands lean on the table tops only.
    sc = load_scenario("scenario_2")
    noisy = parse_scenario(
        dict(sc.model_dump(), sensor=dict(sc.sensor.model_dump(), noise_k=6e-3, dropout_base=0.15))
    )
    turned = _rotate(capture(noisy, seed=1), 90.0, 0.0)
    start = _rotate(np.array([[*sc.start, 0.0]]), 90.0, 0.0)[0, :2]
    plan = plan_cloud(turned, start, 2.0, heading_deg=90.0)
    assert plan.found, plan.reason
    hands = [c[0] for p in plan.poses for ee, c in p.contacts.items() if ee in ("LH", "RH")]
    assert hands  # the tables start 1.2 m ahead, beside the path
    for pos in hands:
        local = _rotate(np.array([pos]), -90.0, 0.0)[0]  # back into the scenario's frame
        on = [
            abs(local[0] - t.center[0]) <= t.size[0] / 2 + 0.02
            and abs(local[1] - t.center[1]) <= t.size[1] / 2 + 0.02
            and abs(local[2] - t.height) < 0.05
            for t in sc.tables
        ]
        assert any(on), local


@pytest.mark.slow
def test_cli_plans_a_cloud_file(tmp_path, cloud_1b):
    sc = load_scenario("scenario_1b")
    path = tmp_path / "room.ply"
    save_cloud(path, cloud_1b)
    out = tmp_path / "plan.json"
    code = main(
        [
            "plan",
            "--cloud",
            str(path),
            "--start",
            str(sc.start[0]),
            str(sc.start[1]),
            "--distance",
            "1.0",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert json.loads(out.read_text())["found"] is True


def test_cli_not_found_writes_the_reason(tmp_path):
    out = tmp_path / "plan.json"
    assert (
        main(["plan", "scenario_1b", "--distance", "2", "--max-iterations", "2", "--out", str(out)])
        == 1
    )
    data = json.loads(out.read_text())
    assert data["found"] is False and "iteration cap" in data["reason"]


@pytest.mark.parametrize(
    "args",
    [
        ["--distance", "0"],
        ["--prune-period", "0"],
        ["--prune-thresh", "-1"],
        ["--cloud", "missing.ply", "--start", "0", "0", "--distance", "1"],
    ],
)
def test_cli_bad_input_exit_code(args, capsys):
    assert main(["plan", *args]) == 2
    assert "error" in capsys.readouterr().err


def test_cloud_without_floor_is_a_clear_error():
    rng = np.random.default_rng(0)
    wall = np.c_[rng.uniform(0, 4, 5000), np.full(5000, 1.0), rng.uniform(0, 2, 5000)]
    with pytest.raises(ValueError, match="floor"):
        plan_cloud(wall, (1.0, 0.0), 1.0)


@pytest.mark.slow
def test_scene_without_support_affordances_is_not_found():
    # lambda above every belief leaves no support points at all.
    plan = plan_scenario("scenario_1b", 1.0, params=PlannerParams(lam=0.999))
    assert not plan.found and "support" in plan.reason


@pytest.mark.slow
def test_radius_beyond_the_index_is_rebuilt():
    plan = plan_scenario("scenario_1b", 1.0, params=PlannerParams(max_cand_dist=0.3))
    assert plan.found, plan.reason
    assert plan.params.max_cand_dist == 0.3


@pytest.mark.slow
def test_scenario_object_and_edited_yaml(tmp_path):
    # plan_scenario takes a Scenario built in code as well as a name or a file, and the capture is
    # cached by the scenario's content: a YAML file edited in place is captured again.
    path = tmp_path / "room.yaml"
    text = scenario_path("scenario_1b").read_text()
    path.write_text(text)
    far = scenario_environment(path)
    assert "center: [2.7, 1.35]" in text
    path.write_text(text.replace("center: [2.7, 1.35]", "center: [2.7, 0.75]"))  # beside the path
    near = scenario_environment(path)

    def table_top_y(env):
        p = env.hand.points
        return p[np.abs(p[:, 2] - 0.75) < 0.05, 1]

    assert table_top_y(far).min() > 1.0 and table_top_y(near).min() < 0.6  # near edge at 0.45 m
    sc = load_scenario(path)
    plan = plan_scenario(sc, 2.0)
    assert plan.found, plan.reason
    assert plan.names == plan_scenario(path, 2.0).names


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_rooms_nobody_described(seed):
    # Rooms drawn at random: tables of any height, depth and yaw on either side of the path, seen
    # by a noisier sensor, the capture turned to any heading, lifted and shifted. A plan is found,
    # every hand contact lies on a table top and every foot contact on the floor.
    rng = np.random.default_rng(seed)
    base = load_scenario("scenario_2").model_dump()
    tables, x = [], 1.0 + rng.uniform(0.0, 0.5)
    while x < 4.5:
        length = float(rng.uniform(0.6, 1.6))
        depth = float(rng.uniform(0.4, 0.7))
        side = float(rng.choice([-1.0, 1.0]))
        yaw = float(rng.uniform(-15.0, 15.0))
        # Beside the path, not in the body's column: the near corner at least 0.45 m from the
        # path line (the hanging arms reach 0.42 m), so the body can pass.
        a = math.radians(abs(yaw))
        half = 0.5 * (length * math.sin(a) + depth * math.cos(a))
        lateral = half + float(rng.uniform(0.45, 0.7))
        tables.append(
            dict(
                name=f"table_{len(tables)}",
                center=[x + length / 2, side * lateral],
                size=[length, depth],
                height=float(rng.uniform(0.6, 1.1)),
                yaw_deg=yaw,
            )
        )
        x += length + float(rng.uniform(0.2, 1.0))
    sensor = dict(
        base["sensor"],
        noise_k=float(rng.uniform(1e-3, 5e-3)),
        dropout_base=float(rng.uniform(0.0, 0.15)),
    )
    sc = parse_scenario(dict(base, name=f"room_{seed}", tables=tables, sensor=sensor))
    deg, lift = float(rng.uniform(-180.0, 180.0)), float(rng.uniform(-1.0, 1.0))
    shift = np.array([*rng.uniform(-5.0, 5.0, 2), 0.0])
    cloud = _rotate(capture(sc, seed=seed), deg, lift) + shift
    start = (_rotate(np.array([[*sc.start, 0.0]]), deg, 0.0)[0] + shift)[:2]
    plan = plan_cloud(cloud, start, 3.0, heading_deg=deg)
    assert plan.found, plan.reason

    def on_a_table(local):
        for t in sc.tables:
            c, s = math.cos(math.radians(t.yaw_deg)), math.sin(math.radians(t.yaw_deg))
            dx, dy = local[0] - t.center[0], local[1] - t.center[1]
            along, across = c * dx + s * dy, -s * dx + c * dy
            if (
                abs(along) <= t.size[0] / 2 + 0.02
                and abs(across) <= t.size[1] / 2 + 0.02
                and abs(local[2] - t.height) < 0.05
            ):
                return True
        return False

    for pose in plan.poses:
        for ee, contact in pose.contacts.items():
            # back into the room's own frame
            local = _rotate(np.array([np.asarray(contact[0]) - shift]), -deg, -lift)[0]
            if ee in ("LF", "RF"):
                assert abs(local[2]) < 0.03, (ee, local)
            else:
                assert on_a_table(local), (ee, local)
