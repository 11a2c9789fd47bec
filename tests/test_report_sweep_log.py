"""Sweep results survive kills, torn lines, stale keys and a second sweep (issue 22, items 2-4).

A fake planner (a deterministic function of the cell) stands in for ``plan_cell``: what is
tested is the log, the table, the keys and the lock, not planning.
"""

from __future__ import annotations

import csv
import json
import os
import random
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import afford_jax.report._sweep as sweep_mod
from afford_jax.cli import main
from afford_jax.report import sweep

GRID = {"prune_thresh": [0.1, 0.2, 0.3], "prune_period": [5, 10]}
SCENARIOS = ["scenario_1b", "scenario_3"]
DISTANCES = [1.0, 2.0]
N_CELLS = 3 * 2 * 2 * 2
ROW_FIELDS = ("scenario", "distance_m", "prune_thresh", "prune_period", *sweep_mod.RESULT_COLUMNS)

FAKE = """
def fake_plan_cell(name, distance, values, seed, base):
    import zlib
    h = zlib.crc32(repr((name, distance, sorted(values.items()), seed)).encode())
    return {
        "scenario": name, "distance_m": distance, **values,
        "found": h % 3 != 0, "reason": None if h % 3 else "blocked",
        "log10_prob": -(h % 1000) / 7.0, "poses": h % 40, "hand_contacts": h % 7,
        "iterations": h % 5000, "validations": h % 20000, "expansion_ms": (h % 997) / 100.0,
        "planning_s": (h % 3001) / 1000.0, "compile_s": 0.0,
        "padding": "x" * (h % 2000),
    }
"""
exec(FAKE)  # defines fake_plan_cell here too


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(sweep_mod, "plan_cell", fake_plan_cell)  # noqa: F821


def _clean_rows():
    rows = sweep(GRID, SCENARIOS, DISTANCES, workers=1)
    return [{k: r[k] for k in ROW_FIELDS} for r in rows]


def _table(folder: Path) -> list[dict]:
    with (folder / "sweep.csv").open() as f:
        return list(csv.DictReader(f))


def _log_keys(folder: Path) -> list[str]:
    keys = []
    for line in (folder / "cells.jsonl").read_bytes().splitlines():
        rec = sweep_mod._parse_record(line)
        if rec is not None:
            keys.append(rec["key"])
    return keys


def _check_complete(folder: Path, rows: list[dict], clean: list[dict]) -> None:
    assert [{k: r[k] for k in ROW_FIELDS} for r in rows] == clean
    keys = _log_keys(folder)
    assert len(keys) == len(set(keys)) == N_CELLS  # each cell exactly once in the log
    table = _table(folder)
    assert len(table) == N_CELLS
    assert len({r["cell_key"] for r in table}) == N_CELLS
    # The table's values are the clean run's, as text.
    for t, c in zip(table, clean, strict=True):
        for k in ROW_FIELDS:
            assert t[k] == ("" if c[k] is None else str(c[k])), k


def test_torn_or_corrupt_records_are_never_read(tmp_path, fake):
    clean = _clean_rows()
    full = tmp_path / "full"
    sweep(GRID, SCENARIOS, DISTANCES, out_dir=full, workers=1)
    data = (full / "cells.jsonl").read_bytes()
    rng = random.Random(0)
    for trial in range(40):
        folder = tmp_path / f"t{trial}"
        folder.mkdir()
        cut = rng.randrange(1, len(data))
        damaged = bytearray(data[:cut])
        if trial % 4 == 3:  # a flipped byte inside a complete line as well
            pos = rng.randrange(0, max(1, damaged.rfind(b"\n")))
            damaged[pos] = (damaged[pos] + 1) % 256 or 1
        (folder / "cells.jsonl").write_bytes(bytes(damaged))
        report: dict = {}
        rows = sweep(GRID, SCENARIOS, DISTANCES, out_dir=folder, workers=1, report=report)
        _check_complete(folder, rows, clean)
        assert report["reused"] + report["planned"] == N_CELLS
        assert (folder / "cells.jsonl").read_bytes().endswith(b"\n")


def test_a_record_without_the_schemas_fields_is_not_a_result(tmp_path, fake):
    clean = _clean_rows()
    sweep(GRID, SCENARIOS, DISTANCES, out_dir=tmp_path, workers=1)
    lines = (tmp_path / "cells.jsonl").read_bytes().splitlines()
    rec = json.loads(lines[0])
    rec.pop("crc")
    del rec["row"]["planning_s"]
    line = sweep_mod._canonical(rec)
    import zlib

    line = line[:-1] + f',"crc":{zlib.crc32(line.encode())}}}'
    (tmp_path / "cells.jsonl").write_bytes(b"\n".join([line.encode(), *lines[1:]]) + b"\n")
    report: dict = {}
    rows = sweep(GRID, SCENARIOS, DISTANCES, out_dir=tmp_path, workers=1, report=report)
    assert report["invalid"] == 1 and report["planned"] == 1
    assert [{k: r[k] for k in ROW_FIELDS} for r in rows] == clean


def test_key_holds_seed_scenario_content_params_and_code(tmp_path, fake, monkeypatch):
    from afford_jax.planner import PlannerParams
    from afford_jax.scene import load_scenario

    yaml_path = tmp_path / "room.yaml"
    import yaml

    data = load_scenario("scenario_1b").model_dump(mode="json")
    yaml_path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    grid = {"prune_thresh": [0.2]}
    args = (grid, [str(yaml_path)], [1.0])
    first = sweep(*args, out_dir=out, workers=1)
    assert [r["reused"] for r in first] == [False]
    again = sweep(*args, out_dir=out, workers=1)
    assert [r["reused"] for r in again] == [True]
    assert _table(out)[0]["reused"] == "True"
    assert [r["reused"] for r in sweep(*args, out_dir=out, workers=1, seed=1)] == [False]
    base = PlannerParams(max_iterations=999)
    assert [r["reused"] for r in sweep(*args, out_dir=out, workers=1, base=base)] == [False]
    data["tables"][0]["height"] = 0.8  # the file edited, the name kept
    yaml_path.write_text(yaml.safe_dump(data))
    assert [r["reused"] for r in sweep(*args, out_dir=out, workers=1)] == [False]
    monkeypatch.setattr(sweep_mod, "code_identity", lambda: "another-version")
    assert [r["reused"] for r in sweep(*args, out_dir=out, workers=1)] == [False]
    # threads does not change a plan: not part of the key.
    monkeypatch.undo()
    monkeypatch.setattr(sweep_mod, "plan_cell", fake_plan_cell)  # noqa: F821
    again = sweep(*args, out_dir=out, workers=1, base=PlannerParams(threads=3))
    assert [r["reused"] for r in again] == [True]
    assert len(_log_keys(out)) == 5
    # Every record's key is the hash of its description.
    for line in (out / "cells.jsonl").read_bytes().splitlines():
        rec = json.loads(line)
        assert set(rec["cell"]) == {
            "scenario",
            "scenario_sha256",
            "distance_m",
            "seed",
            "params",
            "code",
        }
        assert "max_time_s" in rec["cell"]["params"] and "threads" not in rec["cell"]["params"]


def test_repeated_grid_values_are_one_cell(tmp_path, fake):
    rows = sweep({"prune_thresh": [0.2, 0.2], "prune_period": [5, 5.0]}, ["scenario_1b"] * 2,
                 [2, 2.0], out_dir=tmp_path, workers=1)  # fmt: skip
    assert len(rows) == 1 and len(_table(tmp_path)) == 1
    with pytest.raises(ValueError, match="prune_period"):
        sweep({"prune_period": [2.5]}, ["scenario_1b"], [1.0], workers=1)
    with pytest.raises(ValueError, match="no values"):
        sweep({"prune_period": []}, ["scenario_1b"], [1.0], workers=1)


def test_a_second_sweep_refuses_or_waits_for_the_lock(tmp_path, fake):
    lock = sweep_mod._FolderLock(tmp_path, wait=False)
    try:
        with pytest.raises(sweep_mod.SweepBusy, match=rf"pid {os.getpid()}.*{tmp_path.name}"):
            sweep(GRID, SCENARIOS, DISTANCES, out_dir=tmp_path, workers=1, wait=False)
    finally:
        lock.release()
    assert len(sweep(GRID, SCENARIOS, DISTANCES, out_dir=tmp_path, workers=1)) == N_CELLS


def test_old_table_is_kept_aside(tmp_path, fake):
    (tmp_path / "sweep.csv").write_text("scenario,distance_m,found\nscenario_1b,1.0,True\n")
    sweep({"prune_thresh": [0.2]}, ["scenario_1b"], [1.0], out_dir=tmp_path, workers=1)
    assert (tmp_path / "sweep.csv.old").read_text().startswith("scenario,distance_m,found")


_SERVER = textwrap.dedent(
    """
    import os, random, signal, sys, time, shutil
    from pathlib import Path
    import afford_jax.report._sweep as sweep_mod
    {fake}
    sweep_mod.plan_cell = fake_plan_cell
    GRID, SCEN, DIST = {grid!r}, {scen!r}, {dist!r}
    out, mode = Path(sys.argv[1]), sys.argv[2]

    def run(folder):
        sys.stderr = open(os.devnull, "w")
        sweep_mod.sweep(GRID, SCEN, DIST, out_dir=folder, workers=1)

    if mode == "once":
        run(out)
        sys.exit(0)
    rng = random.Random(int(sys.argv[3]))
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        run(out / "probe")
        os._exit(0)
    os.waitpid(pid, 0)
    full = time.perf_counter() - t0
    kills = 0
    for rnd in range(int(sys.argv[4])):
        folder = out / f"r{{rnd}}"
        for k in range(6):
            # Kill when the run's log has reached a random number of cells (its own pace, not
            # the probe's: a loaded machine makes the timing vary run to run), then a random
            # part of one cell's time later, so that kills land between and inside writes.
            target = rng.randrange({n_cells})
            pid = os.fork()
            if pid == 0:
                run(folder)
                os._exit(0)
            log = folder / "cells.jsonl"
            status = None
            deadline = time.perf_counter() + 20 * full + 5.0
            while time.perf_counter() < deadline:
                done = log.read_bytes().count(b"\\n") if log.exists() else 0
                if done >= target:
                    break
                reaped, code = os.waitpid(pid, os.WNOHANG)
                if reaped:
                    status = code  # finished before its target: not a kill
                    break
                time.sleep(0.0005)
            if status is None:
                time.sleep(rng.uniform(0.0, full / {n_cells}))
                os.kill(pid, signal.SIGKILL)  # a child that has just exited takes it too
                _, status = os.waitpid(pid, 0)
            kills += os.WIFSIGNALED(status)
    print(kills, full)
    """
)


def _server(tmp_path: Path) -> Path:
    script = tmp_path / "server.py"
    script.write_text(
        _SERVER.format(fake=FAKE, grid=GRID, scen=SCENARIOS, dist=DISTANCES, n_cells=N_CELLS)
    )
    return script


@pytest.mark.slow
def test_sweeps_killed_at_random_points_resume_to_the_clean_table(tmp_path, fake):
    clean = _clean_rows()
    script = _server(tmp_path)
    res = subprocess.run(
        [sys.executable, str(script), str(tmp_path), "kill", "1", "8"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    kills, full = res.stdout.split()
    assert int(kills) >= 24, res.stdout  # most of the 48 runs were killed before they finished
    for rnd in range(8):
        folder = tmp_path / f"r{rnd}"
        rows = sweep(GRID, SCENARIOS, DISTANCES, out_dir=folder, workers=1)
        _check_complete(folder, rows, clean)
        assert not list(folder.glob(".sweep.csv.*.tmp"))


@pytest.mark.slow
def test_concurrent_sweeps_into_one_folder_plan_each_cell_once(tmp_path, fake):
    clean = _clean_rows()
    script = _server(tmp_path)
    out = tmp_path / "shared"
    procs = [
        subprocess.Popen([sys.executable, str(script), str(out), "once"], stderr=subprocess.PIPE)
        for _ in range(3)
    ]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()
    rows = sweep(GRID, SCENARIOS, DISTANCES, out_dir=out, workers=1)
    assert all(r["reused"] for r in rows)
    _check_complete(out, rows, clean)


def test_sweep_cli_bad_values_name_the_flag(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [
        (["--prune-thresh", ","], "--prune-thresh: no values"),
        (["--scenarios", ""], "--scenarios: no scenario names"),
        (["--distances", "abc"], "--distances: 'abc' is not a valid float"),
        (["--distances", "inf"], "--distances: 'inf' is not a finite number"),
        (["--out", str(afile)], "is a file"),
        (["--out", str(tmp_path / "no" / "such")], "does not exist"),
    ]
    for extra, msg in cases:
        argv = ["sweep", "--out", str(tmp_path / "o"), *extra]
        assert main(argv) == 2, extra
        assert msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before any work
