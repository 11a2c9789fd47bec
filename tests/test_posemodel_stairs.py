"""Demonstrations over a step or stairs: the ground model, footholds, the walks the robot's
legs reach, ground-relative pose frames and the translation model's vertical displacement.

Hallways and footholds are checked against brute-force evaluations; the walks against the
robot's own IK and FK on the ARMAR-4 URDF.
"""

import numpy as np
import pytest

from afford_jax.posemodel import analyse_motion
from afford_jax.posemodel._demonstrations import demonstration_targets, retarget
from afford_jax.posemodel._gait import (
    EDGE_ROOM,
    FOOT_BACK,
    FOOT_FRONT,
    LF,
    RF,
    _footholds,
)
from afford_jax.posemodel._hallway import (
    FLIGHT_STEPS,
    RISE_RANGE,
    RUN_RANGE,
    random_stair_hallway,
)
from afford_jax.posemodel._kinematics import body_model
from afford_jax.posemodel._translation import learn_translation
from afford_jax.terrain import SWING_REACH


def _ground_brute(hallway, x):
    """Ground height at x by scanning the level segments."""
    out = np.empty_like(x)
    for k, xi in enumerate(x):
        z = hallway.ground[0][1]
        for x0, zi in hallway.ground[1:]:
            if xi >= x0:
                z = zi
        out[k] = z
    return out


def _max_brute(hallway, a, b, n=400):
    """Highest ground over [a, b], sampled densely (segment ends included)."""
    xs = np.linspace(a, b, n)
    ends = [x for x, _ in hallway.ground[1:] if a <= x <= b]
    return float(_ground_brute(hallway, np.r_[xs, ends]).max())


@pytest.mark.parametrize("seed", range(6))
def test_stair_hallways_hold_their_ranges_and_answer_like_a_scan(seed):
    rng = np.random.default_rng(seed)
    h = random_stair_hallway(rng, support=bool(seed % 2))
    g = np.asarray(h.ground)
    rises, runs = np.diff(g[:, 1]), np.diff(g[1:, 0])
    n = len(g) - 1
    assert n == 1 or FLIGHT_STEPS[0] <= n <= FLIGHT_STEPS[1]
    assert np.all((np.abs(rises) >= RISE_RANGE[0]) & (np.abs(rises) <= RISE_RANGE[1]))
    assert np.all(np.sign(rises) == np.sign(rises[0]))  # all up or all down
    assert np.all((runs >= RUN_RANGE[0] - 1e-9) & (runs <= RUN_RANGE[1] + 1e-9))
    assert min(g[:, 1]) == 0.0  # the lowest level is the floor
    x = rng.uniform(-1.0, h.length + 1.0, 300)
    np.testing.assert_array_equal(h.ground_at(x), _ground_brute(h, x))
    for xi in x[:40]:
        assert h.ground_max_near(np.array([xi]), 0.15)[0] == _max_brute(h, xi - 0.15, xi + 0.15)
    # Raised treads and platforms are support boxes for the feet; the mirror keeps the ground.
    raised = h.boxes()[len(h.surfaces) :]
    assert sorted(raised[:, 4]) == sorted(z for z in g[:, 1] if z != 0.0)
    assert h.mirrored().ground == h.ground
    assert bool(h.surfaces) == bool(seed % 2)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("mode", ["over", "to"])
def test_footholds_keep_each_sole_on_one_level_and_never_skip_a_tread(seed, mode):
    rng = np.random.default_rng(100 + seed)
    h = random_stair_hallway(rng, support=False)
    stride = float(rng.uniform(0.18, 0.26))
    xs = _footholds(h, stride, mode, h.length - 0.3)
    levels = h.segments()
    assert len(xs) >= 4 and xs[-1] <= h.length - 0.3
    feet = [0.0, 0.0]  # swing-to-be, stance
    for x in xs:
        # The whole sole on one level: EDGE_ROOM from its ends, or centred on a tread too
        # short for that.
        seg = [
            i
            for i, (a, b, _) in enumerate(levels)
            if a + min(EDGE_ROOM, 0.5 * (b - a - FOOT_BACK - FOOT_FRONT)) - 1e-9 <= x - FOOT_BACK
            and x + FOOT_FRONT <= b - min(EDGE_ROOM, 0.5 * (b - a - FOOT_BACK - FOOT_FRONT)) + 1e-9
        ]
        assert len(seg) == 1, f"sole at {x:.3f} spans a tread edge"
        stance_seg = int(np.searchsorted(levels[1:, 0], feet[1], side="right"))
        assert seg[0] - stance_seg in (0, 1), "a foot skipped a tread"
        assert x >= feet[1] - 1e-9  # never back behind the stance foot
        feet = [feet[1], x]
    # The walk reaches the far level.
    assert h.ground_at(np.array([xs[-1]]))[0] == h.ground[-1][1]


@pytest.fixture(scope="module")
def body(robot):
    return body_model(robot)


@pytest.fixture(scope="module")
def stair_demos(body):
    return demonstration_targets(body, n_motions=1, seed=11, n_stairs=6)[1:]


@pytest.mark.slow
def test_stair_walks_clear_the_treads_and_the_robot_reaches_every_foot_target(
    robot, body, stair_demos
):
    foot_z = body.neutral_ee_rel[[LF, RF], 2]
    ups = 0
    for d in stair_demos:
        h = d.hallway
        # Sole clearance by brute force: every point of each sole above the ground under it
        # (the IK's 5 mm aside).
        for j, f in enumerate((LF, RF)):
            for k in range(0, len(d.t), 3):
                x = d.ee[k, f, 0]
                under = _max_brute(h, x - FOOT_BACK, x + FOOT_FRONT, 60)
                assert d.ee[k, f, 2] - foot_z[j] >= under - 0.005, (d.name, k, f)
        # The pose ground is the planner's rule, evaluated here by scanning.
        per_foot = []
        for f in (LF, RF):
            x = d.ee[:, f, 0]
            per_foot.append(
                np.where(
                    d.contact[:, f],
                    _ground_brute(h, x),
                    [_max_brute(h, xi - SWING_REACH, xi + SWING_REACH, 60) for xi in x],
                )
            )
        np.testing.assert_array_equal(d.ground, np.max(per_foot, axis=0))
        ups += h.ground[-1][1] > h.ground[0][1]
    assert 0 < ups < len(stair_demos)  # both directions in the sample
    motions = retarget(robot, stair_demos)
    for d, m in zip(stair_demos, motions, strict=True):
        an = analyse_motion(robot, m)
        # IK reaches every foot target (FK of the solved joints), 2 mm.
        err = np.linalg.norm(an.ee_world[:, 2:] - d.ee[:, 2:], axis=-1)
        assert err.max() < 2e-3, d.name
        # The contacts found on treads agree with the demonstrator's.
        assert (an.contact[:, 2:] == d.contact[:, 2:]).mean() > 0.95
        # Heights count from the pose's ground: a supporting foot sits its sole height above
        # its own level, which lies (ground - level) below the pose's ground.
        for j, f in enumerate((LF, RF)):
            on = d.contact[:, f]
            level = d.hallway.ground_at(an.ee_world[on, f, 0])
            np.testing.assert_allclose(
                an.ee_rel[on, f, 2], foot_z[j] - (an.ground[on] - level), atol=3e-3
            )
        # The ground under the first and last stance is the flight's start and end.
        assert an.ground[0] == d.hallway.ground[0][1]
        assert an.ground[-1] == d.hallway.ground[-1][1]


def test_translation_vertical_backs_off_like_the_advance():
    names = ["A_1", "B_1", "C_1"]
    data = [
        ("A_1", "B_1", 0.1, 0.12),
        ("A_1", "B_1", 0.3, 0.16),
        ("C_1", "B_1", 0.5, -0.1),
        ("B_1", "C_1", 0.2, 0.0),
    ]
    model = learn_translation(names, data, min_count=2)
    allmean = np.mean([t[3] for t in data])
    assert model.rise[0, 1] == pytest.approx(0.14, rel=1e-6)  # seen twice: its own mean
    assert model.rise[2, 1] == pytest.approx(np.mean([0.12, 0.16, -0.1]), rel=1e-6)  # into B
    assert model.rise[1, 2] == pytest.approx(allmean, rel=1e-6)  # global mean
    assert model.vertical("A_1", "B_1") == pytest.approx(0.14, rel=1e-6)
    # Three-element transitions (flat ground) rise 0; the advance is unchanged by a rise.
    flat = learn_translation(names, [t[:3] for t in data], min_count=2)
    np.testing.assert_array_equal(flat.rise, 0.0)
    np.testing.assert_array_equal(flat.table, model.table)
    with pytest.raises(ValueError, match="finite"):
        learn_translation(names, [("A_1", "B_1", 0.1, float("inf"))])


def test_translation_rise_survives_save_and_load(tmp_path):
    names = ["A_1", "B_1"]
    model = learn_translation(names, [("A_1", "B_1", 0.2, 0.15)] * 3, min_count=2)
    model.save(tmp_path / "t")
    back = type(model).load(tmp_path / "t")
    np.testing.assert_array_equal(back.rise, model.rise)
    assert back.vertical("A_1", "B_1") == pytest.approx(0.15, rel=1e-6)
