"""A third humanoid from its profile alone: Unitree G1 (example-robot-data's g1_description)."""

from __future__ import annotations

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
import yaml

import afford_jax  # noqa: F401  (compilation cache)
from afford_jax import _quat
from afford_jax.robot import EE_NAMES, Robot, available_profiles
from afford_jax.robot._profile import PROFILE_DIR


@pytest.fixture(scope="module")
def g1():
    return Robot.load("g1")


def test_g1_profile_loads(g1):
    assert "g1" in available_profiles()
    assert g1.name == "g1" and g1.root_link == "pelvis" and g1.n_q == 29
    assert {ee: len(g1.limb_joints[ee]) for ee in EE_NAMES} == {"LH": 7, "RH": 7, "LF": 6, "RF": 6}
    # Knees bent 0.4 rad: the pelvis stands 0.78 m above the soles (0.79 m with straight legs).
    assert 0.75 < g1.neutral_root_height < 0.8
    root = g1.root_pose([0.0, 0.0, g1.neutral_root_height], 0.0)
    pts = g1.contact_points(g1.neutral[None], root[None])[0]
    np.testing.assert_allclose(pts[2:, 2], 0.0, atol=1e-4)  # soles on the floor
    assert pts[0, 1] > 0 > pts[1, 1] and pts[2, 1] > 0 > pts[3, 1]  # left is +y when facing +x
    # Level soles in the neutral pose: the ankle roll frames' z is up.
    t = g1.fk(g1.neutral[None], root[None])[0]
    for link in ("left_ankle_roll_link", "right_ankle_roll_link"):
        np.testing.assert_allclose(t[g1.link_names.index(link), :3, 2], [0, 0, 1], atol=1e-5)


def test_g1_fk_matches_pytorch_kinematics(g1):
    chain = pk.build_chain_from_urdf(open(g1.urdf_path, "rb").read()).to(dtype=torch.float64)
    names = chain.get_joint_parameter_names()
    assert sorted(names) == sorted(g1.joint_names)
    q = np.random.default_rng(0).uniform(g1.lower, g1.upper, (8, g1.n_q))
    ref = chain.forward_kinematics(torch.tensor(q[:, [g1.joint_names.index(n) for n in names]]))
    m = ref[g1.root_link].get_matrix().numpy()[0]
    root = np.concatenate([m[:3, 3], _quat.from_matrix(m[:3, :3])])
    ours = g1.fk(q, np.tile(root, (8, 1)))
    for i, link in enumerate(g1.link_names):
        # float32 kernels over ~1 m of chain: well under 1e-5 m.
        np.testing.assert_allclose(
            ours[:, i, :3, 3], ref[link].get_matrix().numpy()[:, :3, 3], atol=1e-5
        )


def _profile_with(tmp_path, **changes):
    data = yaml.safe_load((PROFILE_DIR / "g1.yaml").read_text())
    for path, value in changes.items():
        node = data
        *head, last = path.split(".")
        for k in head:
            node = node[k]
        node[last] = value
    out = tmp_path / "g1_edit.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def test_g1_profile_errors_are_clear(tmp_path):
    with pytest.raises(ValueError, match=r"unknown robot profile 'g2'.*'g1'"):
        Robot.load("g2")
    # A hand chain of leg joints does not move the hand.
    legs = yaml.safe_load((PROFILE_DIR / "g1.yaml").read_text())["end_effectors"]["LF"]["chain"]
    with pytest.raises(ValueError, match="LH"):
        Robot.load(_profile_with(tmp_path, **{"end_effectors.LH.chain": legs}))
    with pytest.raises(ValueError, match="no_such_link"):
        Robot.load(_profile_with(tmp_path, **{"end_effectors.LH.link": "no_such_link"}))


def test_demo_scales_are_the_neutral_root_heights_ratio(g1):
    # The pose model's walks are ARMAR-4's retargeted by demo_scale: the profiles state it as the
    # ratio of the neutral root heights (to 1 %), ARMAR-4's and Talos's being 1.
    armar, talos = Robot.load("armar4"), Robot.load("talos")
    assert armar.profile.demo_scale == 1.0 and talos.profile.demo_scale == 1.0
    ratio = g1.neutral_root_height / armar.neutral_root_height
    assert abs(g1.profile.demo_scale - ratio) < 0.01 * ratio
    assert abs(talos.neutral_root_height / armar.neutral_root_height - 1.0) < 0.02
