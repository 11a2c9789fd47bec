"""``afford-jax robot``: the kinematics demo verb."""

from __future__ import annotations

import pytest

from afford_jax.cli import main


@pytest.mark.slow
def test_robot_verb_prints_the_demo(capsys):
    assert main(["robot", "--batch", "64"]) == 0
    out = capsys.readouterr().out
    for label in (
        "robot: armar4",
        "joints: 52",
        "root link: root",
        "neutral contact points",
        "LH:",
        "RF:",
        "batch 64",
        "success rate:",
        "error p50:",
        "p99:",
        "solves/s:",
        "compile time:",
    ):
        assert label in out, label


def test_robot_verb_bad_name_lists_profiles(capsys):
    assert main(["robot", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert "no_such_robot" in err and "available" in err and "armar4" in err


def test_robot_verb_bad_batch(capsys):
    assert main(["robot", "--batch", "0"]) == 2
    assert main(["robot", "--restarts", "-1"]) == 2
    assert "--batch" in capsys.readouterr().err
