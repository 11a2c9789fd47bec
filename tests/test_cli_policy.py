"""One exit-status policy for every verb (issue 22): 0 found, 1 no plan, 2 bad input naming the
file, field or flag, 3 internal error (traceback only with --debug / AFFORD_JAX_DEBUG=1), 130 on
Ctrl-C; outputs checked before any work; ``show`` draws the planned scene."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import afford_jax.planner._cli as plan_cli
from afford_jax.cli import VERBS, main
from afford_jax.scene import capture, load_scenario, save_cloud


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """A plan of an edited copy of scenario 1b (name kept, table moved), from its YAML file."""
    folder = tmp_path_factory.mktemp("planned")
    data = load_scenario("scenario_1b").model_dump(mode="json")
    data["tables"][0]["center"][1] *= -1.0  # the table on the other side
    room = folder / "room.yaml"
    room.write_text(yaml.safe_dump(data))
    out = folder / "plan.json"
    assert main(["plan", str(room), "--distance", "1", "--out", str(out)]) == 0
    return out, room


def _err(capsys) -> str:
    return capsys.readouterr().err


# --- every verb: internal error 3, Ctrl-C 130, the traceback only with --debug -------------


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_internal_error_and_interrupt_have_their_own_codes(verb, monkeypatch, capsys):
    module = importlib.import_module(VERBS[verb][0])
    argv = {"sweep": ["--out", "x"], "train": ["--out", "x"], "show": ["p.json"]}.get(verb, [])

    def boom(args):
        raise RuntimeError("boom")

    monkeypatch.setattr(module, "main", boom)
    monkeypatch.delenv("AFFORD_JAX_DEBUG", raising=False)
    assert main([verb, *argv]) == 3
    err = _err(capsys)
    assert "internal error: RuntimeError: boom" in err and "Traceback" not in err
    assert main(["--debug", verb, *argv]) == 3
    assert "Traceback" in _err(capsys)
    assert main([verb, "--debug", *argv]) == 3
    assert "Traceback" in _err(capsys)
    monkeypatch.setenv("AFFORD_JAX_DEBUG", "1")
    assert main([verb, *argv]) == 3
    assert "Traceback" in _err(capsys)
    monkeypatch.delenv("AFFORD_JAX_DEBUG")

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, "main", interrupted)
    assert main([verb, *argv]) == 130
    err = _err(capsys)
    assert err.strip() == f"afford-jax {verb}: interrupted"

    def library_bug(args):
        np.zeros(3).reshape(2)  # a ValueError raised inside numpy is no bad input

    monkeypatch.setattr(module, "main", library_bug)
    assert main([verb, *argv]) == 3


@pytest.mark.parametrize(
    "argv, says",
    [
        (["plan", "--distance", "inf"], "--distance"),
        (["plan", "--cloud", "c.npy", "--start", "0", "0", "--distance", "1"], "--cloud 'c.npy'"),
        (["plan", "--heading", "nan"], "--heading"),
        (["plan", "--start", "nan", "0"], "--start"),
        (["plan", "--frontier", "x"], "--frontier"),
        (["plan", "--waypoints", "0", "0"], "at least two points"),
        (["plan", "--waypoints", "0", "0", "1"], "--waypoints needs"),
        (["plan", "--waypoints", "0", "0", "0", "0"], "repeat"),
        (["plan", "--waypoints", "0", "0", "nan", "1"], "not finite"),
        (["plan", "--waypoints", "0", "0", "1", "0", "--goal", "2", "0"], "not both"),
        (["plan", "--waypoints", "0", "0", "1", "0", "--start", "0", "0"], "leave out --start"),
        (["plan", "--goal", "inf", "0"], "--goal"),
        (["plan", "--goal", "2", "0", "--distance", "3"], "leave out --distance"),
        (["plan", "--max-turn", "0"], "max_turn_deg"),
        (["plan", "--corner-radius", "-1"], "corner_radius"),
        (["show", "missing.json"], "missing.json"),
        (["sweep", "--prune-thresh", ",", "--out", "o"], "--prune-thresh"),
        (["table1", "--scenarios", "no_such_room"], "no_such_room"),
        (["table1", "--distances", "abc"], "--distances: 'abc'"),
        (["table1", "--scenarios", ","], "--scenarios"),
        (["table1", "--out", "afile"], "--out 'afile' is a file"),
        (["bench", "--json", "."], "--json '.' is a folder"),
        (["poses", "--out", "afile"], "--out 'afile' is a file"),
        (["sweep", "--out", "afile"], "--out 'afile' is a file"),
        (["train", "--synthetic", "--out", "."], "--out '.' is a folder"),
        (["show", "afile", "--out", "."], "--out '.' is a folder"),
        (["bench", "--only", "no_such_suite"], "no_such_suite"),
        (["poses", "--motions", "0"], "--motions"),
        (["poses", "--stairs", "-1"], "--stairs"),
        (["train", "--out", "m.arpa"], "corpus"),
        (["robot", "--batch", "0"], "--batch"),
        (["plan", "--robot", "nobody"], "unknown robot profile 'nobody'"),
        (["table1", "--robot", "nobody"], "unknown robot profile 'nobody'"),
        (["sweep", "--robot", "nobody", "--out", "o"], "unknown robot profile 'nobody'"),
        (["bench", "--robot", "nobody", "--only", "planner"], "unknown robot profile 'nobody'"),
        (["poses", "--robot", "nobody"], "unknown robot profile 'nobody'"),
        ([], ""),
    ],
)  # fmt: skip
def test_bad_input_is_2_for_every_verb(argv, says, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("{}")
    assert main(argv) == 2
    assert says in capsys.readouterr().err


def test_help_is_0(capsys):
    assert main(["--help"]) == 0
    assert main(["plan", "--help"]) == 0


# --- plan -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_plan_found_0_and_not_found_1(plan_file, tmp_path):
    out, room = plan_file
    assert json.loads(out.read_text())["found"] is True
    code = main(["plan", str(room), "--distance", "1", "--max-iterations", "2",
                 "--out", str(tmp_path / "no.json")])  # fmt: skip
    assert code == 1


@pytest.fixture
def no_planning(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("planned although the input was bad")

    monkeypatch.setattr(plan_cli, "plan_scenario", fail)
    monkeypatch.setattr(plan_cli, "plan_cloud", fail)


def test_plan_refuses_to_overwrite_its_input_and_checks_outputs_first(
    tmp_path, capsys, no_planning
):
    cloud = tmp_path / "mine.npy"
    np.save(cloud, np.zeros((10, 3)))
    before = cloud.read_bytes()
    args = ["plan", "--cloud", str(cloud), "--start", "0", "0", "--distance", "1"]
    assert main([*args, "--out", str(cloud)]) == 2
    assert "refusing to overwrite" in _err(capsys) and cloud.read_bytes() == before
    room = tmp_path / "room.yaml"
    room.write_text(yaml.safe_dump(load_scenario("scenario_1b").model_dump(mode="json")))
    assert main(["plan", str(room), "--out", str(room)]) == 2
    assert "refusing to overwrite" in _err(capsys)
    assert main(["plan", "--out", str(tmp_path)]) == 2
    assert "is a folder" in _err(capsys)
    assert main(["plan", "--out", str(tmp_path / "no" / "plan.json")]) == 2
    assert "does not exist" in _err(capsys)
    (tmp_path / "adir").mkdir()
    assert main([*args[:2], str(tmp_path / "adir"), *args[3:]]) == 2
    assert "is a folder" in _err(capsys)


def test_plan_bad_clouds_and_yaml_name_what_is_wrong(tmp_path, capsys, shipped):
    room = shipped.points("scenario_1b")
    cm = tmp_path / "cm.npy"
    np.save(cm, np.round(room * 100).astype(np.int64))
    args = ["--start", "0", "0", "--distance", "1"]
    assert main(["plan", "--cloud", str(cm), *args]) == 2
    assert "centimetres" in _err(capsys)
    empty = tmp_path / "empty.npy"
    np.save(empty, np.zeros((0, 3)))
    assert main(["plan", "--cloud", str(empty), *args]) == 2
    assert "empty" in _err(capsys)
    data = load_scenario("scenario_1b").model_dump(mode="json")
    for field, value in (("distances", []), ("heading_deg", float("nan"))):
        bad = tmp_path / f"{field}.yaml"
        bad.write_text(yaml.safe_dump({**data, field: value}))
        assert main(["plan", str(bad)]) == 2
        assert f"field '{field}'" in _err(capsys)


# --- train ------------------------------------------------------------------------------------


def test_train_refuses_to_overwrite_its_corpus(tmp_path, capsys):
    corpus = tmp_path / "corpus.txt"
    corpus.write_text("a b c\nb c a\n")
    assert main(["train", str(corpus), "--order", "2", "--out", str(corpus)]) == 2
    assert "refusing to overwrite" in _err(capsys) and corpus.read_text() == "a b c\nb c a\n"
    assert main(["train", str(corpus), "--out", str(tmp_path)]) == 2
    assert "is a folder" in _err(capsys)
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\xff\xfe\x00a")
    assert main(["train", str(binary), "--out", str(tmp_path / "m.arpa")]) == 2
    assert "bin.txt" in _err(capsys)
    assert main(["train", str(corpus), "--order", "2", "--out", str(tmp_path / "m.arpa")]) == 0


# --- show -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_show_bad_plans_and_outputs(plan_file, tmp_path, capsys):
    out, _ = plan_file
    cases = {
        "list.json": "[1, 2]",
        "noposes.json": json.dumps({**json.loads(out.read_text()), "poses": None} | {"poses": 1}),
        "broken.json": "{not json",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        assert main(["show", str(tmp_path / name), "--out", str(tmp_path / "p.png")]) == 2
        assert name in _err(capsys)
    data = json.loads(out.read_text())
    del data["poses"]
    (tmp_path / "missing.json").write_text(json.dumps(data))
    assert main(["show", str(tmp_path / "missing.json"), "--out", str(tmp_path / "p.png")]) == 2
    assert "'poses'" in _err(capsys)
    assert main(["show", str(out), "--out", str(tmp_path)]) == 2
    assert "--out" in _err(capsys)
    assert main(["show", str(out), "--out", str(tmp_path / "p.png"), "--html", str(tmp_path)]) == 2
    assert "--html" in _err(capsys)
    assert main(["show", str(out), "--out", str(out)]) == 2
    assert "refusing to overwrite" in _err(capsys)


@pytest.mark.slow
def test_show_draws_the_planned_scene_and_says_when_its_file_changed(
    plan_file, tmp_path, capsys, monkeypatch
):
    from afford_jax.report._scene_source import scene_points

    out, room = plan_file
    data = json.loads(out.read_text())
    src = data["scene_source"]
    assert src["kind"] == "scenario" and src["path"] == str(room.resolve())
    planned = load_scenario(room)
    pts, seed = scene_points(data)
    np.testing.assert_array_equal(pts, capture(planned, seed=seed))  # not the shipped 1b
    assert not np.array_equal(pts, capture(load_scenario("scenario_1b"), seed=seed))
    edited = yaml.safe_load(room.read_text())
    edited["tables"][0]["height"] = 0.9
    monkeypatch.chdir(tmp_path)  # from another folder
    room_text = room.read_text()
    try:
        room.write_text(yaml.safe_dump(edited))
        fig = tmp_path / "adir"  # no suffix: written exactly there, as PNG
        assert main(["show", str(out), "--out", str(fig)]) == 0
        err = _err(capsys)
        assert "changed since planning" in err
        assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not Path(f"{fig}.png").exists()
    finally:
        room.write_text(room_text)


@pytest.mark.slow
def test_show_of_a_cloud_plan_from_another_folder(plan_file, tmp_path, capsys, monkeypatch):
    out, room = plan_file
    data = json.loads(out.read_text())
    cloud = save_cloud(tmp_path / "room.ply", capture(load_scenario(room), seed=0))
    from afford_jax.planner._source import cloud_source

    monkeypatch.chdir(tmp_path)
    data["scene"] = "room.ply"  # relative, as given on the command line
    data["scene_source"] = cloud_source("room.ply", 0, 0)
    plan = tmp_path / "cloud_plan.json"
    plan.write_text(json.dumps(data))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    from afford_jax.report._scene_source import check_scene, scene_points

    assert check_scene(json.loads(plan.read_text()), plan) == []
    assert len(scene_points(json.loads(plan.read_text()))[0]) > 1000
    save_cloud(cloud, capture(load_scenario(room), seed=1))  # the file changed
    assert "changed since planning" in check_scene(json.loads(plan.read_text()), plan)[0]
    cloud.unlink()
    assert main(["show", str(plan), "--out", str(tmp_path / "x.png")]) == 2
    assert "does not exist" in _err(capsys)


# --- the compilation cache ----------------------------------------------------------------------


def _train_in_subprocess(folder: Path, env: dict) -> subprocess.CompletedProcess:
    """``afford-jax train`` on a tiny corpus in a new process: a verb that runs (and configures)."""
    (folder / "corpus.txt").write_text("a b c\nb c a\n")
    return subprocess.run(
        [sys.executable, "-m", "afford_jax.cli", "train", "corpus.txt", "--order", "2",
         "--out", "m.arpa"],
        cwd=folder, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("where", ["file", "below_a_file"])
def test_unusable_cache_folder_warns_and_runs(tmp_path, where):
    afile = tmp_path / "afile"
    afile.write_text("x")
    cache = afile if where == "file" else afile / "xla"
    env = {**os.environ, "AFFORD_JAX_CACHE": str(cache)}
    res = _train_in_subprocess(tmp_path, env)
    assert res.returncode == 0, res.stderr
    assert "wrote m.arpa" in res.stdout
    assert "warning: cannot use the compilation cache" in res.stderr


@pytest.mark.slow
def test_unusable_home_folder_warns_and_runs(tmp_path):
    # No AFFORD_JAX_CACHE and a HOME that is a file: the default cache folder below it cannot
    # be made; the command warns once and runs without the persistent cache.
    home = tmp_path / "home"
    home.write_text("x")
    env = {k: v for k, v in os.environ.items() if k != "AFFORD_JAX_CACHE"}
    env["HOME"] = str(home)
    res = _train_in_subprocess(tmp_path, env)
    assert res.returncode == 0, res.stderr
    assert res.stderr.count("warning: cannot use the compilation cache") == 1, res.stderr
