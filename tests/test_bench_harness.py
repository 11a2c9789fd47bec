"""The benchmark harness times compilation apart from execution and writes the documented JSON."""

import json

import jax
import jax.numpy as jnp

from afford_jax import bench
from afford_jax.cli import main


def test_time_jitted_separates_compile_and_run():
    f = jax.jit(lambda x: jnp.sin(x) @ x.T)
    x = jnp.ones((64, 64))
    compile_s, run_s, out = bench.time_jitted(f, x, repeats=3, min_time=0.0)
    assert compile_s > 0 and run_s > 0
    assert out.shape == (64, 64)


def test_time_interleaved_alternates_and_reports_each_median():
    import time

    calls = []

    def fast():
        calls.append("fast")
        return 1

    def slow():
        calls.append("slow")
        time.sleep(0.004)
        return 2

    out = bench.time_interleaved({"fast": fast, "slow": slow}, rounds=3, min_time=0.0)
    # One call each per round when min_time is 0, in alternation.
    assert calls == ["fast", "slow"] * 3
    assert out["fast"][1] == 1 and out["slow"][1] == 2
    assert out["slow"][0] >= 0.004 > out["fast"][0]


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
