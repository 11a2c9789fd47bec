"""Synthetic demonstrations, segmentation, MMM reader and the learning pipeline on ARMAR-4.

A handful of short motions only (the full 137-motion corpus is built by `afford-jax poses`).
"""

import numpy as np
import pytest

from afford_jax.posemodel import analyse_motion, read_mmm, tokens_from_mmm_folder
from afford_jax.posemodel._demonstrations import demonstration_targets, retarget
from afford_jax.posemodel._kinematics import body_model
from afford_jax.posemodel._mmm import write_mmm
from afford_jax.posemodel._pipeline import build_pose_models
from afford_jax.posemodel._segment import detect_contacts
from afford_jax.posemodel._support import NEUTRAL_POSE


@pytest.fixture(scope="module")
def body(robot):
    return body_model(robot)


@pytest.fixture(scope="module")
def motions(robot, body):
    return retarget(robot, demonstration_targets(body, n_motions=4, seed=3, length=3.0))


@pytest.fixture(scope="module")
def analyses(robot, motions):
    return [analyse_motion(robot, m) for m in motions]


@pytest.mark.slow
def test_demonstrations_are_deterministic_and_mirrored(body):
    a = demonstration_targets(body, n_motions=3, seed=7, length=3.0)
    b = demonstration_targets(body, n_motions=3, seed=7, length=3.0)
    assert [d.name for d in a] == ["synthetic_000", "synthetic_001", "synthetic_000_mirror"]
    for x, y in zip(a, b, strict=False):
        np.testing.assert_array_equal(x.ee, y.ee)
        np.testing.assert_array_equal(x.contact, y.contact)
    np.testing.assert_array_equal(a[2].root_pos[:, 1], -a[0].root_pos[:, 1])
    with pytest.raises(ValueError, match="n_motions"):
        demonstration_targets(body, n_motions=0)


@pytest.mark.slow
def test_demonstrator_leans_on_reachable_surfaces(body):
    demos = demonstration_targets(body, n_motions=12, seed=5)
    h0 = body.neutral_root_height
    hand_frames = frames = 0
    for d in demos:
        frames += len(d.t)
        hand_frames += int(d.contact[:, :2].any(axis=1).sum())
        assert (d.root_pos[:, 2] >= h0 - 0.24 - 1e-9).all()  # a moderate crouch only
        for i in (0, 1):
            held = d.contact[:, i]
            if not held.any():
                continue
            # Every held hand point is on a surface of its side and, in the generated walks
            # (mirrors rely on the robot's symmetry), within the arm's reach.
            if not d.name.endswith("_mirror"):
                assert body.reachable(i, d.ee[held, i] - d.root_pos[held]).all()
            side = 1 if i == 0 else -1
            tops = {round(s.z, 9) for s in d.hallway.surfaces if s.side == side}
            assert {round(z, 9) for z in d.ee[held, i, 2]} <= tops
    # Support is used much of the time (the surfaces cover only part of each walk).
    assert hand_frames / frames > 0.2


@pytest.mark.slow
def test_hand_grasps_are_coupled_to_the_gait(body):
    """Hands touch down as a foot lands and let go as a foot lifts; every walk has support."""
    demos = demonstration_targets(body, n_motions=16, seed=2)
    for d in demos:
        feet = d.contact[:, 2:]
        # As in the paper's recordings: support beside the path from right after the start.
        assert d.hallway.surfaces
        assert min(s.x0 for s in d.hallway.surfaces) <= 0.5
        for i, side in ((0, 1), (1, -1)):
            if not any(s.side == side for s in d.hallway.surfaces):
                assert not d.contact[:, i].any()  # no surface on that side, no hand there
        heights = [s.z for s in d.hallway.surfaces if s.kind == "table"]
        assert all(0.65 <= z <= 0.95 for z in heights)
        lands = set(np.flatnonzero((feet[1:] & ~feet[:-1]).any(axis=1)) + 1)
        lifts = set(np.flatnonzero((feet[:-1] & ~feet[1:]).any(axis=1)) + 1)
        for i in (0, 1):
            h = d.contact[:, i].astype(int)
            on = np.flatnonzero(np.diff(h) == 1) + 1
            off = np.flatnonzero(np.diff(h) == -1) + 1
            assert set(on) <= lands  # no extra support phase at a hand touch-down
            assert set(off) <= lifts  # ... nor at a release
    used = [d.contact[:, :2].any() for d in demos]
    assert np.mean(used) >= 0.95  # the hands are used in (nearly) every walk


@pytest.mark.slow
def test_hands_lean_on_the_support_from_the_first_steps_along_it(body):
    """A hand grasps within two landings of the pelvis coming up to its side's support."""
    demos = demonstration_targets(body, n_motions=16, seed=4)
    for d in demos:
        feet = d.contact[:, 2:]
        lands = np.flatnonzero((feet[1:] & ~feet[:-1]).any(axis=1)) + 1
        for i, side in ((0, 1), (1, -1)):
            x0 = [s.x0 for s in d.hallway.surfaces if s.side == side]
            if not x0:
                continue
            held = d.contact[:, i]
            before = int((d.root_pos[lands, 0] < min(x0) - 0.3).sum())
            assert held.any() and (lands <= np.argmax(held)).sum() <= before + 2, d.name
        # From the first grasp to the last steps, nearly every landing has a hand on a surface.
        k = int((lands <= np.argmax(d.contact[:, :2].any(axis=1))).sum())
        assert (~d.contact[lands[k:-3], :2].any(axis=1)).sum() <= 2, d.name


@pytest.mark.slow
def test_segmentation_recovers_generated_contacts(motions, analyses):
    frames = sum(len(m.t) for m in motions)
    agree = sum(
        (an.contact == m.contact).all(axis=1).sum()
        for m, an in zip(motions, analyses, strict=False)
    )
    assert agree / frames >= 0.95  # the acceptance threshold
    for an in analyses:
        assert an.phases[0].support == "LFRF" and an.phases[-1].support == "LFRF"


def test_detect_contacts_bad_input():
    with pytest.raises(ValueError, match="shape"):
        detect_contacts(np.zeros((5, 3)), 0.1, np.zeros((0, 5)))
    with pytest.raises(ValueError, match="non-finite"):
        detect_contacts(np.full((5, 4, 3), np.nan), 0.1, np.zeros((0, 5)))
    with pytest.raises(ValueError, match="dt"):
        detect_contacts(np.zeros((5, 4, 3)), 0.0, np.zeros((0, 5)))


@pytest.mark.slow
def test_pipeline_on_a_few_motions(robot, motions):
    models = build_pose_models(robot, motions, seed=0)
    vocab = models.vocabulary
    assert NEUTRAL_POSE in vocab.names
    np.testing.assert_array_equal(vocab.q[vocab.index(NEUTRAL_POSE)], robot.neutral)
    for sent in models.sentences:
        assert sent[0] == NEUTRAL_POSE and sent[-1] == NEUTRAL_POSE
        assert all(t in set(vocab.names) for t in sent)
    again = build_pose_models(robot, motions, seed=0)
    assert again.sentences == models.sentences  # determinism under seed
    np.testing.assert_array_equal(again.vocabulary.q, vocab.q)
    assert models.translation.table.shape == (len(vocab.names),) * 2


@pytest.mark.slow
@pytest.mark.parametrize("version", ["legacy", "2.0"])
def test_mmm_round_trip_and_tokens(tmp_path, robot, motions, version):
    m = motions[0]
    # Write only the leg and arm joints, plus one joint the robot does not have.
    joints = list(robot.joint_names[:22]) + ["BLNx_joint"]
    q = np.c_[m.q[:, :22], np.zeros(len(m.t))]
    path = tmp_path / version / f"{m.name}.xml"
    path.parent.mkdir()
    write_mmm(type(m)(m.name, m.t, m.root, q, m.boxes), joints, path, version=version)
    text = path.read_text()
    assert "<RootPosition>" in text
    # Millimetres in the file: the root height (~1 m) appears as ~1000.
    first = text.split("<RootPosition>")[1].split("<")[0].split()
    assert float(first[2]) == pytest.approx(m.root[0, 2] * 1e3, rel=1e-6)  # printed with 9 digits
    read = read_mmm(path, robot, m.boxes)
    assert read.unknown_joints == ("BLNx_joint",)
    assert set(read.missing_joints) == set(robot.joint_names[22:])
    np.testing.assert_allclose(read.motion.q[:, :22], m.q[:, :22], atol=1e-7)  # 9 printed digits
    np.testing.assert_allclose(
        read.motion.q[:, 22:], np.broadcast_to(robot.neutral[22:], (len(m.t), 30))
    )
    # Quaternion sign is free: compare the rotations, 1e-6 for the printed rpy.
    dots = np.abs((read.motion.root[:, 3:] * m.root[:, 3:]).sum(1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-6)
    np.testing.assert_allclose(read.motion.root[:, :3], m.root[:, :3], atol=1e-6)
    sents = tokens_from_mmm_folder(path.parent, robot=robot, surfaces=m.boxes)
    assert len(sents) == 1 and sents[0][0] == NEUTRAL_POSE and sents[0][-1] == NEUTRAL_POSE


def test_mmm_bad_input(tmp_path, robot):
    bad = tmp_path / "bad.xml"
    bad.write_text("<Nope/>")
    with pytest.raises(ValueError, match="not an MMM file"):
        read_mmm(bad, robot)
    bad.write_text("<MMM><Motion name='x'><MotionFrames></MotionFrames></Motion></MMM>")
    with pytest.raises(ValueError, match="frames"):
        read_mmm(bad, robot)
    with pytest.raises(ValueError, match="MMM folder"):
        tokens_from_mmm_folder(tmp_path / "empty_missing", robot=robot)


@pytest.mark.slow
def test_regenerate_reproduces_the_shipped_pose_model(tmp_path):
    """`afford-jax poses` (default motions and seed) rebuilds posemodel/data: the corpus, the
    ARPA model and the vocabulary's names exactly, its joints to IK precision."""
    from afford_jax.posemodel import regenerate
    from afford_jax.posemodel._vocabulary import DATA_DIR

    regenerate("armar4", out_dir=tmp_path)
    for name in ("armar4_corpus.txt", "armar4_5gram.arpa", "armar4_vocabulary.json"):
        assert (tmp_path / name).read_bytes() == (DATA_DIR / name).read_bytes(), name
    new = np.load(tmp_path / "armar4_vocabulary.npz")
    old = np.load(DATA_DIR / "armar4_vocabulary.npz")
    assert sorted(new.files) == sorted(old.files)
    for key in ("names", "support", "mirror", "root_height"):
        np.testing.assert_array_equal(new[key], old[key], err_msg=key)
    np.testing.assert_allclose(new["q"], old["q"], atol=1e-3)  # rad
    np.testing.assert_allclose(new["ee_rel"], old["ee_rel"], atol=1e-3)  # m
    tr_new = np.load(tmp_path / "armar4_translation.npz")
    tr_old = np.load(DATA_DIR / "armar4_translation.npz")
    for key in tr_old.files:
        np.testing.assert_array_equal(tr_new[key], tr_old[key], err_msg=key)
