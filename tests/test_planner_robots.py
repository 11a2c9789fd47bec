"""Every humanoid with a profile and a pose model plans: Unitree G1 and Talos beside ARMAR-4.

Their plans are checked against references the planner does not use: forward kinematics of
pytorch-kinematics on the robot's own URDF, the URDF's joint limits, and the scenario's true
geometry (the table as a solid box, the hallway's walls and floor) for the robot's own
collision spheres.
"""

from __future__ import annotations

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
import yaml

from afford_jax import _quat
from afford_jax.planner import PlannerParams, check_robot, plan_scenario, pose_model, pose_spheres
from afford_jax.planner._problem import robot_affordance
from afford_jax.robot import EE_NAMES
from afford_jax.robot._profile import PROFILE_DIR, load_profile
from afford_jax.scene import ROBOT_SCENARIOS, load_scenario, parse_scenario

# The sensor's depth noise and the field's interpolation between the true surfaces and those the
# planner sees (tests/test_planner_collision.py): a sphere may come this near a true face.
_SEEN = 0.01


def test_default_robot_is_armar4_with_the_shipped_affordances():
    assert PlannerParams().robot == "armar4"
    assert robot_affordance("armar4") is None  # the shipped params.yaml, as before
    g1 = robot_affordance("g1")
    assert g1 is not None
    assert g1.half_size("foot").tolist() == [0.104, 0.037]  # the G1's sole, from its profile
    assert g1.raw["effectors"]["hand"]["height_band"] == [0.23, 0.39, 1.01, 1.24]
    assert ROBOT_SCENARIOS["g1"] == ("scenario_g1",)


def test_bad_robot_names_the_profiles():
    with pytest.raises(ValueError, match=r"unknown robot profile 'nobody'.*'armar4'.*'g1'"):
        check_robot("nobody")
    with pytest.raises(ValueError, match="invalid planner parameter"):
        PlannerParams(robot="")


def test_robot_without_a_pose_model_names_the_command(tmp_path):
    profile = yaml.safe_load((PROFILE_DIR / "g1.yaml").read_text())
    profile["name"] = "g1_copy"
    profile["urdf"] = {"path": str(load_profile("g1").urdf_path)}
    path = tmp_path / "g1_copy.yaml"
    path.write_text(yaml.safe_dump(profile))
    with pytest.raises(ValueError, match=r"g1_copy.*`afford-jax poses --robot .*g1_copy.yaml`"):
        check_robot(str(path))
    with pytest.raises(ValueError, match=r"afford-jax poses --robot"):
        plan_scenario("scenario_g1", 2.0, PlannerParams(robot=str(path)))
    check_robot("g1")  # shipped: no error
    from afford_jax.cli import main

    assert main(["plan", "scenario_g1", "--robot", str(path)]) == 2  # before any perception


@pytest.mark.slow
@pytest.mark.parametrize("name, agreement", [("g1", 0.99), ("talos", 0.97)])
def test_pose_model_regenerates_byte_for_byte(tmp_path, name, agreement):
    from afford_jax.posemodel import regenerate
    from afford_jax.posemodel._vocabulary import DATA_DIR

    report = regenerate(name, out_dir=tmp_path)
    assert report["segmentation_agreement"] > agreement and report["max_ik_err_m"] < 2e-3
    for f in sorted(DATA_DIR.glob(f"{name}_*")):
        assert (tmp_path / f.name).read_bytes() == f.read_bytes(), f.name


# Table heights and near-edge distances from the path each robot's demonstrations lean on
# (G1: ARMAR-4's 0.65-0.95 m and 0.3-0.5 m scaled by its demo_scale 0.777; Talos, ARMAR-4's
# size: the paper's tables), kept inside those ranges.
_REACH = {"g1": ((0.52, 0.64), (0.28, 0.34)), "talos": ((0.72, 0.80), (0.36, 0.42))}


def _hallway(robot: str, rng) -> tuple:
    """scenario_g1's hallway with one table on the left at a random height and place
    ``robot`` reaches."""
    base = load_scenario("scenario_g1").model_dump()
    heights, edges = _REACH[robot]
    height = float(rng.uniform(*heights))
    edge = float(rng.uniform(*edges))  # its near edge from the path
    x0 = float(rng.uniform(1.1, 1.5))
    table = dict(name="table", center=[x0 + 0.9, edge + 0.3], size=[1.8, 0.6], height=height)
    return parse_scenario(
        dict(base, name=f"{robot}_random", tables=[table], distances=[3.0])
    ), table


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", [("g1", 3), ("g1", 4), ("talos", 3)])
def test_robot_plans_a_hallway_with_a_table(name, seed):
    sc, table = _hallway(name, np.random.default_rng(seed))
    params = PlannerParams(robot=name)
    plan = plan_scenario(sc, 3.0, params)
    assert plan.found, plan.reason
    model = pose_model(name)
    robot = model.robot
    assert plan.to_json()["robot"]["name"] == name
    assert plan.hand_contacts > 0  # the left hand leans on the table

    # Contacts: feet on the floor, hands on the table top (within its footprint).
    lo_xy = np.asarray(table["center"]) - np.asarray(table["size"]) / 2
    hi_xy = np.asarray(table["center"]) + np.asarray(table["size"]) / 2
    for pose in plan.poses:
        for ee, (pos, _belief) in pose.contacts.items():
            pos = np.asarray(pos)
            if ee in ("LF", "RF"):
                assert abs(pos[2]) < 0.02, (pose.name, ee, pos)  # the capture's floor noise
            else:
                assert abs(pos[2] - table["height"]) < 0.02, (pose.name, ee, pos)
                assert np.all(pos[:2] >= lo_xy - 0.02) and np.all(pos[:2] <= hi_xy + 0.02)

    # FK of pytorch-kinematics on the robot's URDF puts every contact where the plan says.
    chain = pk.build_chain_from_urdf(open(robot.urdf_path, "rb").read()).to(dtype=torch.float64)
    order = [robot.joint_names.index(n) for n in chain.get_joint_parameter_names()]
    q = np.asarray([p.joints for p in plan.poses], np.float64)
    roots = np.asarray([p.root for p in plan.poses], np.float64)
    assert np.all(q >= robot.lower - 1e-6) and np.all(q <= robot.upper + 1e-6)  # URDF limits
    fk = chain.forward_kinematics(torch.tensor(q[:, order]))
    base = np.zeros((len(q), 4, 4))  # world <- root link
    for i, r in enumerate(roots):
        base[i, :3, :3] = _quat.to_matrix(r[3:] / np.linalg.norm(r[3:]))
        base[i, :3, 3] = r[:3]
        base[i, 3, 3] = 1.0
    root_m = fk[robot.root_link].get_matrix().numpy()
    inv_root = np.linalg.inv(root_m)
    worst = 0.0
    for ee in EE_NAMES:
        link = base @ inv_root @ fk[robot.ee_link[ee]].get_matrix().numpy()
        pts = link[:, :3, :3] @ robot.ee_offset[ee] + link[:, :3, 3]
        for i, pose in enumerate(plan.poses):
            if ee in pose.contacts:
                worst = max(worst, float(np.linalg.norm(pts[i] - pose.contacts[ee][0])))
    assert worst <= 1e-3, worst  # the IK tolerance (1 mm)

    # Collision-free against the true geometry, for the robot's own collision spheres (centres by
    # pytorch-kinematics): the walls and the table (a solid box down to the floor) for every
    # sphere but those of a hand on the table; the floor for every sphere above the legs.
    spheres = pose_spheres(model)
    group, radius = np.asarray(spheres.group), np.asarray(spheres.radius)
    names = robot.link_names
    half_width = sc.hallway.width / 2
    lo = np.array([*lo_xy, 0.0])
    hi = np.array([*hi_xy, table["height"]])
    for i, pose in enumerate(plan.poses):
        t = np.stack(
            [base[i] @ inv_root[i] @ fk[n].get_matrix().numpy()[i] for n in names]
        )  # (n_links, 4, 4)
        link = np.asarray(spheres.link)
        c = np.einsum("sij,sj->si", t[link, :3, :3], np.asarray(spheres.center)) + t[link, :3, 3]
        wall = half_width - np.abs(c[:, 1]) - radius
        assert wall.min() > -_SEEN, (pose.name, wall.min())
        hands = {1: "LH", 2: "RH"}
        free = np.array([hands.get(int(g)) not in pose.contacts for g in group])
        gap = _box_distance(c, lo, hi) - radius
        assert gap[free].min(initial=1.0) > -_SEEN, (pose.name, gap[free].min())
        body = group < 3
        assert (c[body, 2] - radius[body]).min() > -_SEEN, pose.name


@pytest.mark.slow
def test_armar4_plans_unchanged():
    """ARMAR-4 with the robot named plans exactly as with the default (the same poses)."""
    a = plan_scenario("scenario_1a", 2.0)
    b = plan_scenario("scenario_1a", 2.0, PlannerParams(robot="armar4"))
    assert a.found and a.names == b.names
    assert a.stats["iterations"] == b.stats["iterations"]
    for p, r in zip(a.poses, b.poses, strict=True):
        assert p.joints == r.joints and p.root == r.root


@pytest.mark.slow
def test_table1_for_g1_plans_its_own_scenario(tmp_path, capsys):
    from afford_jax.cli import main

    assert main(["table1", "--robot", "g1", "--distances", "2", "--out", str(tmp_path)]) == 0
    table = (tmp_path / "table1.csv").read_text()
    assert "scenario_g1" in table and "scenario_1a" not in table  # G1's default scenarios
