"""The package as a library and as a command: importing it changes nothing process-wide, and
``afford_jax.configure()`` applies the planner's JAX settings (the command line calls it)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import afford_jax.cli as cli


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
