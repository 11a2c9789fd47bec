"""``afford-jax sweep``: a tidy table per cell, no recompilation across cells, resumable."""

import csv

import pytest

import afford_jax.report._sweep as sweep_mod
from afford_jax.cli import main
from afford_jax.planner import compile_count
from afford_jax.report import sweep

GRID = {"prune_thresh": [0.2, 0.4], "prune_period": [5, 10], "max_cand_dist": [0.2, 0.25]}


def test_sweep_does_not_recompile_per_cell_and_resumes(tmp_path, monkeypatch):
    calls = []
    real = sweep_mod.plan_scenario_in

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep_mod, "plan_scenario_in", counting)
    sweep(
        {k: v[:1] for k, v in GRID.items()}, ["scenario_1b"], [1.0]
    )  # compiles this scene's kernels
    before = compile_count()
    rows = sweep(GRID, ["scenario_1b"], [1.0], out_dir=tmp_path)
    assert compile_count() == before  # prune parameters are host-side, max_cand_dist is traced
    assert len(rows) == 8 and all(r["found"] for r in rows)
    table = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(table) == 8
    assert {(r["prune_thresh"], r["prune_period"], r["max_cand_dist"]) for r in table} == {
        (str(a), str(b), str(c))
        for a in GRID["prune_thresh"]
        for b in GRID["prune_period"]
        for c in GRID["max_cand_dist"]
    }
    n = len(calls)
    again = sweep(GRID, ["scenario_1b"], [1.0], out_dir=tmp_path)  # resumed: nothing left to plan
    assert len(calls) == n and len(again) == 8
    assert len(list(csv.DictReader((tmp_path / "sweep.csv").open()))) == 8


def test_sweep_cli_writes_heatmaps(tmp_path):
    code = main(
        [
            "sweep",
            "--scenarios",
            "scenario_1b",
            "--distances",
            "1",
            "--prune-thresh",
            "0.2,0.4",
            "--prune-period",
            "5,10",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    assert (tmp_path / "heatmap_planning_s.png").stat().st_size > 5000


def test_sweep_rejects_bad_values(tmp_path, capsys):
    assert main(["sweep", "--prune-period", "0", "--out", str(tmp_path)]) == 2
    assert "prune_period" in capsys.readouterr().err


_SAME = ("scenario", "distance_m", "found", "poses", "iterations", "validations", "log10_prob")


@pytest.mark.slow
def test_threaded_sweep_gives_the_sequential_table(tmp_path):
    grid = {"prune_thresh": [0.2, 0.4], "prune_period": [5, 10]}
    one = sweep(grid, ["scenario_1b", "scenario_3"], [1.0], workers=1)
    many = sweep(grid, ["scenario_1b", "scenario_3"], [1.0], out_dir=tmp_path, workers=3)
    keys = (*_SAME, "prune_thresh", "prune_period")
    assert [{k: r[k] for k in keys} for r in many] == [{k: r[k] for k in keys} for r in one]
    assert len(list(csv.DictReader((tmp_path / "sweep.csv").open()))) == 8
    with pytest.raises(ValueError, match="workers"):
        sweep(grid, ["scenario_1b"], [1.0], workers=0)


@pytest.mark.slow
def test_threaded_sweep_of_split_frontiers_gives_the_sequential_table():
    # One cell at a time, a frontier of 16 is split into two calls at once; in a threaded sweep
    # each cell makes one call per frontier. The table is the same.
    grid = {"frontier": [16], "prune_thresh": [0.2, 0.4]}
    one = sweep(grid, ["scenario_3"], [2.0], workers=1)
    many = sweep(grid, ["scenario_3"], [2.0], workers=2)
    keys = (*_SAME, "frontier", "prune_thresh")
    assert [{k: r[k] for k in keys} for r in many] == [{k: r[k] for k in keys} for r in one]
    assert all(r["found"] for r in one)


@pytest.mark.slow
def test_ray_backend_gives_the_local_table(tmp_path):
    ray = pytest.importorskip("ray")  # the optional extra: pip install 'afford-jax[ray]'
    grid = {"prune_thresh": [0.2, 0.4], "prune_period": [10]}
    local = sweep(grid, ["scenario_1b"], [1.0])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = sweep(grid, ["scenario_1b"], [1.0], out_dir=tmp_path, backend="ray")
    finally:
        ray.shutdown()
    same = (
        "scenario",
        "distance_m",
        "prune_thresh",
        "found",
        "poses",
        "iterations",
        "validations",
        "log10_prob",
    )
    assert [{k: r[k] for k in same} for r in remote] == [{k: r[k] for k in same} for r in local]
    assert len(list(csv.DictReader((tmp_path / "sweep.csv").open()))) == 2


def test_unknown_backend_is_an_error():
    with pytest.raises(ValueError, match="backend"):
        sweep({"prune_period": [10]}, ["scenario_1b"], [1.0], backend="spark")
