"""The planner: exact mode against the sequential reference, plan properties, bad input, caps."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import torch

from afford_jax import _quat
from afford_jax.planner import (
    PlannerParams,
    ReferencePlanner,
    load_plan,
    plan_in,
    plan_scenario,
    pose_model,
    scenario_environment,
)
from afford_jax.scene import SCENARIO_NAMES, load_scenario

PARAMS = PlannerParams()


@pytest.fixture(scope="module")
def model():
    return pose_model()


def _plan(name, distance, params=PARAMS):
    sc = load_scenario(name)
    env = scenario_environment(name, 0, params.lam)
    return env, sc, plan_in(env, sc.start, math.radians(sc.heading_deg), distance, params)


@pytest.fixture(scope="module")
def plans_2m():
    return {name: _plan(name, 2.0) for name in SCENARIO_NAMES}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_exact_mode_matches_sequential_reference(name, plans_2m, model):
    env, sc, fast = plans_2m[name]
    ref = ReferencePlanner(env, model, PARAMS).plan(fast.task)
    assert fast.found and ref.found, (fast.reason, ref.reason)
    assert fast.names == ref.names
    assert fast.stats["iterations"] == ref.stats["iterations"]
    assert fast.stats["validations"] == ref.stats["validations"]
    for a, b in zip(fast.poses, ref.poses, strict=False):
        assert a.contacts.keys() == b.contacts.keys()
        for ee in a.contacts:
            # Both pick the same support point; IK lands within its tolerance of it.
            assert (
                np.linalg.norm(np.subtract(a.contacts[ee][0], b.contacts[ee][0])) <= PARAMS.ik_tol
            )


@pytest.mark.slow
def test_lookahead_changes_the_calls_not_the_search(plans_2m):
    # Exact mode validates the next best paths ahead in the same kernel call; the search, its
    # statistics and its plan must be those of one path per call.
    _, _, ahead = plans_2m["scenario_4"]
    _, _, one = _plan("scenario_4", 2.0, PARAMS.replace(lookahead=1))
    assert ahead.names == one.names and ahead.log10_prob == one.log10_prob
    for key in ("iterations", "validations"):
        assert ahead.stats[key] == one.stats[key]
    # one call per iteration: the empty path's call counts no iteration, the goal's pop needs none
    assert one.stats["kernel_calls"] == one.stats["iterations"]
    assert ahead.stats["kernel_calls"] < one.stats["kernel_calls"]
    assert ahead.stats["expanded_ahead"] > 0
    for a, b in zip(ahead.poses, one.poses, strict=True):
        np.testing.assert_array_equal(a.joints, b.joints)


@pytest.mark.slow
def test_single_candidate_exact_mode_matches_reference(model):
    # max_candidates=1: every contact tries only its best-ranked support point.
    params = PARAMS.replace(max_candidates=1)
    env, sc, fast = _plan("scenario_2", 2.0, params)
    ref = ReferencePlanner(env, model, params).plan(fast.task)
    assert fast.found == ref.found and fast.names == ref.names, (fast.reason, ref.reason)
    assert fast.stats["validations"] == ref.stats["validations"]


def _pk_contact_points(model, q, root):
    """Contact points by pytorch-kinematics FK (the reference), world frame."""
    robot = model.robot
    chain = _pk_chain(str(robot.urdf_path))
    th = {n: float(v) for n, v in zip(robot.joint_names, q, strict=False)}
    fk = chain.forward_kinematics(
        torch.tensor([[th[n] for n in chain.get_joint_parameter_names()]], dtype=torch.float64)
    )
    pos, world_r_root = np.asarray(root[:3]), _quat.to_matrix(np.asarray(root[3:], float))
    base_t_root = fk[robot.root_link].get_matrix()[0].numpy()
    out = {}
    for ee, link in robot.ee_link.items():
        base_t_link = fk[link].get_matrix()[0].numpy()
        root_t_link = np.linalg.inv(base_t_root) @ base_t_link
        p_root = root_t_link[:3, :3] @ robot.ee_offset[ee] + root_t_link[:3, 3]
        out[ee] = world_r_root @ p_root + pos
    return out


_CHAINS: dict = {}


def _pk_chain(path):
    import pytorch_kinematics as pk

    if path not in _CHAINS:
        _CHAINS[path] = pk.build_chain_from_urdf(open(path, "rb").read()).to(dtype=torch.float64)
    return _CHAINS[path]


def _on_table(sc, pos, margin=0.03):
    for t in sc.ground_truth_tops():
        c, size, height = np.asarray(t["center"]), np.asarray(t["size"]), float(t["height"])
        if abs(pos[2] - height) < 0.03 and np.all(np.abs(pos[:2] - c[:2]) <= size / 2 + margin):
            return True
    return False


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_plan_properties(name, plans_2m, model):
    env, sc, plan = plans_2m[name]
    assert plan.found, plan.reason
    assert plan.names[0] == "LFRF_1" and plan.names[-1] == "LFRF_1"
    assert plan.poses[-1].distance > 2.0
    robot = model.robot
    for pose in plan.poses:
        q = np.asarray(pose.joints)
        # Joint limits hold (float32 kernels: a rounding's slack).
        assert np.all(q >= robot.lower - 1e-5) and np.all(q <= robot.upper + 1e-5)
        fk = _pk_contact_points(model, q, np.asarray(pose.root))
        for ee, (position, belief) in pose.contacts.items():
            position = np.asarray(position)
            # The contact point by pytorch-kinematics FK lies within the IK tolerance (+ float32 FK error).
            assert np.linalg.norm(fk[ee] - position) <= PARAMS.ik_tol + 1e-4
            assert belief > PARAMS.lam
            cloud = env.hand if ee in ("LH", "RH") else env.foot
            # The contact is a point of the support cloud.
            assert np.min(np.linalg.norm(cloud.points - position, axis=1)) < 1e-6
            if ee in ("LH", "RH"):
                assert _on_table(sc, position), f"{ee} contact {position} is not on a table top"
            else:
                assert abs(position[2] - env.floor_z) < 0.03


@pytest.mark.slow
def test_scenario_1b_never_uses_hands(plans_2m):
    _, _, plan = plans_2m["scenario_1b"]
    assert plan.found
    assert not any(ee in ("LH", "RH") for p in plan.poses for ee in p.contacts)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "scenario_1a",
        pytest.param(
            "scenario_3",
            marks=pytest.mark.xfail(
                strict=True,
                reason="with the stair demonstrations in the pose model, scenario 3's 2 m plan "
                "walks past its table (a likelihood-maximising plan; at 4 and 6 m it leans "
                "on it, Table I)",
            ),
        ),
        "scenario_4",
    ],
)
def test_hand_contacts_appear_where_tables_are(name, plans_2m):
    # Tables within reach along the first metres: the plan leans on them (test_plan_properties
    # checks that every hand contact lies on a table top).
    _, _, plan = plans_2m[name]
    assert any(ee in ("LH", "RH") for p in plan.poses for ee in p.contacts)


@pytest.mark.slow
def test_plan_json_contract(tmp_path, plans_2m, model):
    _, _, plan = plans_2m["scenario_1a"]
    path = tmp_path / "plan.json"
    plan.save(path)
    data = load_plan(path)
    assert data["found"] is True and data["reason"] is None
    assert data["robot"]["joint_names"] == list(model.robot.joint_names)
    assert set(data["robot"]["end_effectors"]) == {"LH", "RH", "LF", "RF"}
    first = data["poses"][0]
    assert first["name"] == "LFRF_1" and len(first["joints"]) == len(model.robot.joint_names)
    assert len(first["root"]) == 7 and abs(np.linalg.norm(first["root"][3:]) - 1) < 1e-6
    for key in (
        "iterations",
        "validations",
        "expansion_ms_mean",
        "planning_s",
        "affordance_s",
        "sampling_size",
        "support_points",
        "index_s",
    ):
        assert key in data["stats"]
    json.dumps(data, allow_nan=False)


# -- bad input and bounds ------------------------------------------------------------------


@pytest.mark.parametrize(
    "change",
    [{"prune_period": 0}, {"prune_thresh": -0.1}, {"max_cand_dist": 0.0}, {"threads": -1}],
)
def test_bad_parameters_raise(change):
    with pytest.raises(ValueError, match=next(iter(change))):
        PlannerParams(**change)


@pytest.mark.slow
@pytest.mark.parametrize("distance", [0.0, -1.0, float("nan")])
def test_bad_distance_raises(distance):
    with pytest.raises(ValueError, match="distance"):
        _plan("scenario_1a", distance)


@pytest.mark.slow
def test_start_off_the_floor_is_not_found():
    env = scenario_environment("scenario_1a", 0, PARAMS.lam)
    plan = plan_in(env, (50.0, 50.0), 0.0, 2.0, PARAMS)
    assert not plan.found and "start" in plan.reason
    # the hint names the distance to the nearest foot support (the hallway lies 40-50 m away)
    near = float(re.search(r"nearest foot support point is ([\d.]+) m", plan.reason).group(1))
    d = np.linalg.norm(env.foot.points[:, :2] - [50.0, 50.0], axis=1).min()
    assert near == pytest.approx(d, abs=0.01) and near > 40


@pytest.mark.slow
def test_start_inside_an_obstacle_is_not_found():
    sc = load_scenario("scenario_1a")
    env = scenario_environment("scenario_1a", 0, PARAMS.lam)
    top = sc.ground_truth_tops()[0]
    plan = plan_in(env, np.asarray(top["center"])[:2], 0.0, 2.0, PARAMS)
    assert not plan.found and "obstacle" in plan.reason


@pytest.mark.slow
def test_iteration_cap_ends_search():
    _, _, plan = _plan("scenario_1a", 2.0, PARAMS.replace(max_iterations=3))
    assert not plan.found and "iteration cap" in plan.reason


def test_vocabulary_mismatch_is_a_clear_error(model):
    from afford_jax.ngram import train_ngram
    from afford_jax.planner import load_pose_model

    small = train_ngram([["LFRF_1", "LF_1", "LFRF_1"]], order=2)
    with pytest.raises(ValueError, match="LFRF"):
        load_pose_model(model.robot, small)


@pytest.mark.slow
def test_frontier_mode_plans(plans_2m):
    _, _, plan = _plan("scenario_3", 2.0, PARAMS.replace(frontier=16))
    assert plan.found, plan.reason
    assert plan.names[-1] == "LFRF_1"


@pytest.mark.slow
def test_frontier_shards_change_the_calls_not_the_plan():
    # Two shards of 8 paths run at once in threads; the search and its plan are those of one
    # call per frontier, bit for bit.
    _, _, one = _plan("scenario_3", 2.0, PARAMS.replace(frontier=16, threads=1))
    _, _, two = _plan("scenario_3", 2.0, PARAMS.replace(frontier=16, threads=2))
    assert one.names == two.names and one.log10_prob == two.log10_prob
    for key in ("iterations", "validations", "expansions"):
        assert one.stats[key] == two.stats[key]
    assert one.stats["kernel_calls"] == one.stats["expansions"]
    assert two.stats["expansions"] < two.stats["kernel_calls"] <= 2 * two.stats["expansions"]
    for a, b in zip(one.poses, two.poses, strict=True):
        np.testing.assert_array_equal(a.joints, b.joints)
        np.testing.assert_array_equal(a.root, b.root)
        assert a.contacts == b.contacts


@pytest.mark.slow
def test_plan_scenario_default_is_deterministic():
    a = plan_scenario("scenario_4", 2.0)
    b = plan_scenario("scenario_4", 2.0)
    assert a.names == b.names and a.log10_prob == b.log10_prob
