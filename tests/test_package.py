"""The package as a library and as a command: importing it changes nothing process-wide,
``afford_jax.configure()`` applies the planner's JAX settings (and the command line calls it),
``afford-jax --help`` builds its parser without jax, and the version lives in one place."""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.resources
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import afford_jax
import afford_jax.cli as cli
from afford_jax._cli_args import ARGUMENTS, DEFAULT_SCENARIO, NGRAM_VARIANTS

ROOT = Path(__file__).parent.parent
HEAVY = ("jax", "jaxlib", "numpy", "open3d", "trimesh", "torch", "scipy", "afford_jax.planner")


def _python(code: str, tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter with HOME at ``tmp_path`` and JAX's own defaults."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("AFFORD_JAX_CACHE", "JAX_CPU_ENABLE_ASYNC_DISPATCH")}  # fmt: skip
    res = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env={**base, "HOME": str(tmp_path), **env}, cwd=tmp_path,
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res


# --- no side effects at import ------------------------------------------------------------------


def test_import_keeps_jax_defaults_makes_no_folder_and_starts_no_thread(tmp_path):
    res = _python(
        """
        import threading
        import afford_jax, afford_jax.planner, afford_jax.report, afford_jax.scene  # noqa
        import jax
        print(jax.config.read("jax_cpu_enable_async_dispatch"))
        print(jax.config.jax_compilation_cache_dir)
        print(sorted(t.name for t in threading.enumerate()))
        """,
        tmp_path,
    )
    assert res.stdout.split("\n")[:3] == ["True", "None", "['MainThread']"], res.stdout
    assert not (tmp_path / ".cache").exists()


def test_configure_sets_the_planner_settings_once(tmp_path):
    res = _python(
        """
        import warnings
        import afford_jax, jax
        warnings.simplefilter("error")  # called first: no warning
        afford_jax.configure()
        afford_jax.configure()  # idempotent
        import jax.numpy as jnp
        jnp.zeros(2).sum().block_until_ready()
        print(jax.config.read("jax_cpu_enable_async_dispatch"))
        print(jax.config.jax_compilation_cache_dir)
        """,
        tmp_path,
    )
    cache = tmp_path / ".cache" / "afford_jax" / "xla"
    assert res.stdout.split("\n")[:2] == ["False", str(cache)]
    assert cache.is_dir()


@pytest.mark.slow
def test_configure_after_jax_started_warns(tmp_path):
    res = _python(
        """
        import afford_jax, jax.numpy as jnp
        jnp.zeros(2).sum().block_until_ready()  # the CPU backend starts here
        afford_jax.configure()
        """,
        tmp_path,
        AFFORD_JAX_CACHE="off",
    )
    assert "RuntimeWarning" in res.stderr and "configure() was called after" in res.stderr
    assert not (tmp_path / ".cache").exists()


def test_the_command_line_configures_before_the_verb_runs(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr(cli, "configure", lambda: seen.append("configure"))
    module = importlib.import_module(cli.VERBS["train"][0])
    monkeypatch.setattr(module, "main", lambda args: seen.append("train") or 0)
    assert cli.main(["train", "--out", str(tmp_path / "m.arpa")]) == 0
    assert seen == ["configure", "train"]
    seen.clear()
    assert cli.main(["--help"]) == 0 and cli.main(["train", "--help"]) == 0
    assert seen == []  # help does no JAX work


# --- a fast --help: the parser is built from light modules ---------------------------------------


def test_help_imports_no_jax(tmp_path):
    res = _python(
        f"""
        import sys
        import afford_jax.cli as c
        codes = [c.main(["--help"])] + [c.main([verb, "--help"]) for verb in c.VERBS]
        assert codes == [0] * (len(c.VERBS) + 1), codes
        heavy = [m for m in {HEAVY!r} if m in sys.modules]
        assert not heavy, heavy
        print("ok")
        """,
        tmp_path,
    )
    assert res.stdout.rstrip().endswith("ok")
    for verb in cli.VERBS:
        assert f"afford-jax {verb}" in res.stdout  # each verb's own usage line
    assert not (tmp_path / ".cache").exists()


def test_the_installed_command_answers_help(tmp_path):
    script = Path(sys.executable).with_name("afford-jax")
    if not script.exists():
        pytest.skip("afford-jax is not installed beside this interpreter")
    for argv in (["--help"], ["plan", "--help"]):
        res = subprocess.run([str(script), *argv], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        assert "usage: afford-jax" in res.stdout


def test_every_verb_has_its_flags():
    assert list(ARGUMENTS) == list(cli.VERBS)


def test_light_defaults_agree_with_their_sources():
    from afford_jax.ngram import VARIANTS
    from afford_jax.planner import DEFAULT_SCENARIO as planner_default

    assert DEFAULT_SCENARIO == planner_default
    assert tuple(NGRAM_VARIANTS) == tuple(VARIANTS)


def test_plan_flags_left_out_keep_planner_defaults(monkeypatch):
    import afford_jax.planner._cli as plan_cli
    from afford_jax.planner import PlannerParams

    got = {}

    class Stop(Exception):
        pass

    def capture(scenario, distance, params, seed):
        got.update(scenario=scenario, params=params)
        raise Stop

    monkeypatch.setattr(plan_cli, "plan_scenario", capture)
    args = cli.build_parser().parse_args(["plan"])
    with pytest.raises(Stop):
        plan_cli.main(args)
    assert got == {"scenario": DEFAULT_SCENARIO, "params": PlannerParams()}
    args = cli.build_parser().parse_args(["plan", "--frontier", "8", "--max-time", "5"])
    with pytest.raises(Stop):
        plan_cli.main(args)
    assert got["params"] == PlannerParams(frontier=8, max_time_s=5.0)


def test_table1_defaults_to_every_shipped_scenario(monkeypatch):
    import afford_jax.report._cli as table1_cli
    from afford_jax.scene import SCENARIO_NAMES

    got = []

    class Stop(Exception):
        pass

    def capture(scenarios, *a, **k):
        got.append(scenarios)
        raise Stop

    monkeypatch.setattr(table1_cli, "table1", capture)
    with pytest.raises(Stop):
        table1_cli.main(cli.build_parser().parse_args(["table1"]))
    assert got == [list(SCENARIO_NAMES)]


# --- the version in one place; typed ---------------------------------------------------------------


def test_version_comes_from_the_package_metadata():
    assert afford_jax.__version__ == importlib.metadata.version("afford-jax")
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["version"] == afford_jax.__version__


def test_py_typed_is_shipped():
    assert importlib.resources.files("afford_jax").joinpath("py.typed").is_file()
    tomllib = pytest.importorskip("tomllib")
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["afford_jax"]


def test_clear_caches_releases_compiled_code():
    # Compiled kernels map their code into the process; dropping the caches unmaps it.
    import jax
    import jax.numpy as jnp

    maps = Path("/proc/self/maps")
    if not maps.exists():
        pytest.skip("no /proc/self/maps here")
    count = lambda: len(maps.read_text().splitlines())  # noqa: E731
    fns = [jax.jit(lambda x, k=k: jnp.sin(x) * k + jnp.cumsum(x)) for k in range(40)]
    before = count()
    for k, f in enumerate(fns):
        f(jnp.arange(16 + k, dtype=jnp.float32)).block_until_ready()
    grown = count()
    afford_jax.clear_caches()
    del fns
    import gc

    gc.collect()
    assert grown > before and count() < grown
