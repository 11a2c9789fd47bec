"""A second humanoid from its profile alone: TALOS (example-robot-data's talos_reduced.urdf)."""

from __future__ import annotations

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

import afford_jax  # noqa: F401  (compilation cache)
from afford_jax import _quat
from afford_jax.robot import EE_NAMES, Robot
from afford_jax.robot._cli import fk_targets


@pytest.fixture(scope="module")
def talos():
    return Robot.load("talos")


def test_talos_profile_loads(talos):
    assert talos.name == "talos" and talos.root_link == "base_link"
    assert {ee: len(talos.limb_joints[ee]) for ee in EE_NAMES} == {
        "LH": 7,
        "RH": 7,
        "LF": 6,
        "RF": 6,
    }
    # Half-sitting: the SRDF puts the base 1.01927 m above the soles.
    assert abs(talos.neutral_root_height - 1.01927) < 1e-3
    root = talos.root_pose([0.0, 0.0, talos.neutral_root_height], 0.0)
    pts = talos.contact_points(talos.neutral[None], root[None])[0]
    np.testing.assert_allclose(pts[2:, 2], 0.0, atol=1e-4)  # soles on the floor
    assert pts[0, 1] > 0 > pts[1, 1] and pts[2, 1] > 0 > pts[3, 1]  # left is +y when facing +x


def test_talos_fk_matches_pytorch_kinematics(talos):
    chain = pk.build_chain_from_urdf(open(talos.urdf_path, "rb").read()).to(dtype=torch.float64)
    names = chain.get_joint_parameter_names()
    assert sorted(names) == sorted(talos.joint_names)
    q = np.random.default_rng(0).uniform(talos.lower, talos.upper, (8, talos.n_q))
    ref = chain.forward_kinematics(torch.tensor(q[:, [talos.joint_names.index(n) for n in names]]))
    m = ref[talos.root_link].get_matrix().numpy()[0]
    root = np.concatenate([m[:3, 3], _quat.from_matrix(m[:3, :3])])
    ours = talos.fk(q, np.tile(root, (8, 1)))
    for i, link in enumerate(talos.link_names):
        # float32 kernels over ~1.5 m of chain: well under 1e-5 m.
        np.testing.assert_allclose(
            ours[:, i, :3, 3], ref[link].get_matrix().numpy()[:, :3, 3], atol=1e-5
        )


@pytest.mark.slow
def test_talos_ik_reaches_fk_targets(talos):
    n = 256
    ee, targets, root = fk_targets(talos, n, seed=1)
    res = talos.ik(np.tile(talos.neutral, (n, 1)), [EE_NAMES[e] for e in ee], targets, root)
    # Uniformly random limb poses from the neutral start: the solver's arm/leg rate is ~95 %.
    assert res.converged.mean() >= 0.9
    assert np.all(res.q >= talos.lower - 1e-6) and np.all(res.q <= talos.upper + 1e-6)
    got = talos.contact_points(res.q, root)[np.arange(n), ee]
    ok = res.converged
    assert np.all(np.linalg.norm(got[ok] - targets[ok], axis=1) <= 1e-3 + 1e-5)
