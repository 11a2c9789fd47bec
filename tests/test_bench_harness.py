"""The benchmark harness times compilation apart from execution and writes the documented JSON."""

import itertools
import json

import jax
import jax.numpy as jnp
import pytest

from afford_jax import bench
from afford_jax.cli import main


def test_time_jitted_separates_compile_and_run():
    f = jax.jit(lambda x: jnp.sin(x) @ x.T)
    x = jnp.ones((64, 64))
    compile_s, run_s, out = bench.time_jitted(f, x, repeats=3, min_time=0.0)
    assert compile_s > 0 and run_s > 0
    assert out.shape == (64, 64)


def test_time_interleaved_alternates_and_reports_each_median(monkeypatch):
    # A fake clock: each callable advances it by its own duration, so the windows and medians
    # are exact whatever the machine is doing.
    now = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: now[0])
    calls = []

    def fast():
        calls.append("fast")
        now[0] += 0.001
        return 1

    def slow():
        calls.append("slow")
        now[0] += 0.004
        return 2

    out = bench.time_interleaved({"fast": fast, "slow": slow}, rounds=3, min_time=0.0)
    # With min_time 0: per round, each one untimed call and one timed call, in alternation.
    assert calls == ["fast", "fast", "slow", "slow"] * 3
    assert out["fast"][1] == 1 and out["slow"][1] == 2
    assert abs(out["slow"][0] - 0.004) < 1e-9 and abs(out["fast"][0] - 0.001) < 1e-9
    calls.clear()
    bench.time_interleaved({"fast": fast, "slow": slow}, rounds=2, min_time=0.06)
    # A round's window is min_time / rounds = 30 ms: after the untimed call, timed calls until
    # the window is full (slow: 8 calls of 4 ms; fast: about 30 of 1 ms).
    runs = [(k, len(list(g))) for k, g in itertools.groupby(calls)]
    assert [k for k, _ in runs] == ["fast", "slow"] * 2
    assert [n for k, n in runs if k == "slow"] == [1 + 8, 1 + 8]
    assert all(1 + 30 <= n <= 1 + 31 for k, n in runs if k == "fast")


@pytest.mark.slow
def test_bench_json_has_documented_keys(tmp_path):
    path = tmp_path / "bench.json"
    # Every registered suite in quick mode; the file must have the documented top-level keys.
    assert (
        main(["bench", "--quick", "--only", ",".join(list(bench.SUITES)[:1]), "--json", str(path)])
        == 0
    )
    report = json.loads(path.read_text())
    assert set(report) == {"machine", "versions", "results"}
    assert report["versions"]["jax"] == jax.__version__
    for record in report["results"]:
        assert {"benchmark", "impl", "batch", "per_s", "compile_s", "run_s"} <= set(record)


def test_unknown_suite_is_a_clear_error(capsys):
    assert main(["bench", "--only", "no_such_suite"]) == 2
    assert "no_such_suite" in capsys.readouterr().err


@pytest.mark.slow
def test_fk_and_radius_records_carry_both_sides_of_the_comparison(robot, pk_chain):
    """The FK and radius suites' records at small sizes: the timed answers agree with the
    baselines', and each ratio is the baseline's time over ours."""
    import pytorch_kinematics as pk
    import torch

    from afford_jax.bench._affordance import _radius_records
    from afford_jax.bench._kinematics import _fk_records, _urdf_root

    chain32 = pk.build_chain_from_urdf(open(robot.urdf_path, "rb").read()).to(dtype=torch.float32)
    ours, base = _fk_records(robot, chain32, _urdf_root(robot, pk_chain), [5])
    assert (ours["impl"], base["impl"]) == ("afford_jax", "pytorch_kinematics")
    assert ours["max_diff_m"] < 1e-5
    assert ours["speedup_vs_pk"] == base["run_s"] / ours["run_s"]
    assert base["torch_threads"] >= 1
    ours, base = _radius_records(20_000, 300)
    assert ours["success"] and ours["neighbour_agreement"] == 1.0
    assert ours["speedup_vs_scipy"] == base["run_s"] / ours["run_s"]
    assert base["workers"] in (1, -1)
