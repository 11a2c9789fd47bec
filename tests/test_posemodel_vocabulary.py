"""The shipped ARMAR-4 vocabulary and models: counts, symmetry, neutral pose, FK consistency.

FK is checked against pytorch-kinematics (the reference), not against afford_jax.robot.
"""

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

from afford_jax import _quat
from afford_jax.posemodel import (
    SUPPORT_POSES,
    load_default_model,
    load_translation_model,
    load_vocabulary,
    synthetic_token_corpus,
)
from afford_jax.posemodel._support import NEUTRAL_POSE, mirror_points, mirror_support
from afford_jax.posemodel._vocabulary import STAIR_COUNTS
from afford_jax.robot import EE_NAMES


@pytest.fixture(scope="module")
def vocab(robot):
    return load_vocabulary("armar4", robot)


def test_counts_per_support_pose(vocab):
    stairs = vocab.stair_mask()
    for s in SUPPORT_POSES:
        idx = vocab.of_support(s)
        assert 8 <= int((~stairs[idx]).sum()) <= 16, s
        assert int(stairs[idx].sum()) <= STAIR_COUNTS[s] - (s == "LFRF"), s  # LFRF_1 aside
    assert 100 <= int((~stairs).sum()) <= 120  # "about 111" level poses, as in the paper
    assert stairs.any()  # and poses learned on stairs, numbered after the level ones
    for s in SUPPORT_POSES:
        k = [int(n.split("_")[1]) for n in vocab.names[vocab.of_support(s)]]
        level_k = [kk for kk, st in zip(k, stairs[vocab.of_support(s)], strict=True) if not st]
        stair_k = [kk for kk, st in zip(k, stairs[vocab.of_support(s)], strict=True) if st]
        assert not stair_k or min(stair_k) > max(level_k), s


def test_neutral_pose(vocab, robot):
    i = vocab.index(NEUTRAL_POSE)
    np.testing.assert_allclose(vocab.q[i], robot.neutral, atol=1e-6)  # float32 file
    assert vocab.root_height[i] == pytest.approx(
        robot.neutral_root_height, abs=1e-6
    )  # float32 file
    assert vocab.support[i].tolist() == [e in ("LF", "RF") for e in EE_NAMES]


def test_left_right_symmetry(vocab):
    # Both sides are solved by IK apart (2 x IK error), stored in float32 (1e-4), on a robot whose
    # URDF is itself not exactly symmetric: its neutral pose (LFRF_1, no IK) shows that asymmetry.
    k = list(vocab.names).index("LFRF_1")
    asymmetry = np.abs(mirror_points(vocab.ee_rel[k]) - vocab.ee_rel[k]).max()
    assert asymmetry < 5e-3  # the URDF's left/right difference is millimetres, not a mirroring bug
    tol = 2 * vocab.ik_err.max() + asymmetry + 1e-4
    for i, name in enumerate(vocab.names):
        j = vocab.mirror[i]
        assert vocab.mirror[j] == i
        assert mirror_support(name).split("_")[0] == vocab.names[j].split("_")[0]
        if name.split("_")[0] != mirror_support(name).split("_")[0]:
            assert vocab.names[j] == mirror_support(name)  # matching indices across supports
        np.testing.assert_allclose(mirror_points(vocab.ee_rel[i]), vocab.ee_rel[j], atol=tol)


def test_contact_points_fk_consistent_with_pytorch_kinematics(vocab, robot):
    chain = pk.build_chain_from_urdf(open(robot.urdf_path, "rb").read()).to(dtype=torch.float64)
    order = [list(robot.joint_names).index(n) for n in chain.get_joint_parameter_names()]
    fk = chain.forward_kinematics(torch.as_tensor(vocab.q[:, order]))
    # Root poses give the root link's world pose: express links relative to that link.
    base_root = np.linalg.inv(fk[robot.root_link].get_matrix().numpy())
    for e, ee in enumerate(EE_NAMES):
        m = base_root @ fk[robot.ee_link[ee]].get_matrix().numpy()
        local = m[:, :3, :3] @ robot.ee_offset[ee] + m[:, :3, 3]
        for i in range(len(vocab.names)):
            root = robot.root_pose(np.array([0.0, 0.0, vocab.root_height[i]]), 0.0)
            world = _quat.to_matrix(root[3:]) @ local[i] + root[:3]
            np.testing.assert_allclose(
                world, vocab.ee_rel[i, e], atol=1e-4
            )  # float32 kernels/files


def test_contact_feet_on_the_floor_and_hands_at_table_height(vocab, robot):
    foot_z = vocab.ee_rel[
        vocab.index(NEUTRAL_POSE), [EE_NAMES.index("LF"), EE_NAMES.index("RF")], 2
    ]
    for e, ee in enumerate(EE_NAMES):
        on = vocab.support[:, e]
        if ee in ("LF", "RF"):
            np.testing.assert_allclose(
                vocab.ee_rel[on, e, 2], foot_z[e - 2], atol=5e-3
            )  # IK tolerance
        else:
            z = vocab.ee_rel[on, e, 2]
            assert (z > 0.6).all() and (z < 1.05).all()  # on tables/rails of 0.65-1.0 m


def test_models_ship_and_agree_with_the_vocabulary(vocab):
    translation = load_translation_model("armar4")
    assert list(translation.names) == list(vocab.names)
    assert translation.table.dtype == np.float32 and np.isfinite(translation.table).all()
    corpus = synthetic_token_corpus()
    assert len(corpus) == 137 + 40  # hallway walks, then walks over a step or stairs
    # The stair poses are used on the stairs, not in the hallways.
    stair = {str(n) for n in vocab.names[vocab.stair_mask()]}
    assert not any(t in stair for s in corpus[:137] for t in s)
    assert sum(t in stair for s in corpus[137:] for t in s) > 40
    # The translation model's vertical displacement follows the stairs: up and down.
    assert translation.rise is not None
    seen = translation.source == 2
    assert translation.rise[seen].max() > 0.05 and translation.rise[seen].min() < -0.05
    assert all(s[0] == NEUTRAL_POSE and s[-1] == NEUTRAL_POSE for s in corpus)
    model = load_default_model()
    assert model.order == 5
    assert set(vocab.names) >= {t for s in corpus for t in s}
    with pytest.raises(ValueError, match="available"):
        load_vocabulary("nobody")
    with pytest.raises(ValueError, match="available"):
        load_translation_model("nobody")
