"""JAX process settings the planner is tuned for: :func:`configure` (``afford_jax.configure``).

Nothing here runs at import: a program that imports afford_jax keeps JAX's defaults until it
calls :func:`configure` (what it sets and why: its docstring). The ``afford-jax`` command calls
it before a verb runs; a notebook or a program calls it first, before any JAX computation.

Inline dispatch serves more replayed expansion-kernel calls per second than asynchronous
dispatch, from one thread and from several (docs/measurements.md, "Figures moved from the code").
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import warnings
from pathlib import Path

_DONE = False
_LOCK = threading.Lock()


def configure() -> None:
    """Apply the JAX settings afford_jax is tuned for; once per process, later calls do nothing.

    Sets, process-wide:

    - ``jax_cpu_enable_async_dispatch = False`` (unless the environment sets
      ``JAX_CPU_ENABLE_ASYNC_DISPATCH``): CPU kernels run inline in the calling thread. The
      planner reads every kernel's answer at once, so asynchronous dispatch only adds a
      hand-over to a pool thread per call.
    - the persistent compilation cache in ``$AFFORD_JAX_CACHE`` (default
      ``~/.cache/afford_jax/xla``, created if missing; ``off`` disables it), caching even
      quick compiles: on CPU, start-up time is dominated by compiling many small kernels. A
      folder that cannot be used is reported in one warning on stderr and no cache is set.

    Importing afford_jax changes none of these; the ``afford-jax`` command calls this before
    a verb runs, and a notebook or program that wants the same behaviour calls it first. Call
    it before any JAX computation: the CPU backend reads the dispatch setting when it starts
    (at the first array or computation). Called later, it warns (``RuntimeWarning``) that
    the dispatch setting cannot take effect; the compilation cache still does.
    """
    global _DONE
    with _LOCK:
        if _DONE:
            return
        _DONE = True
        import jax

        if "JAX_CPU_ENABLE_ASYNC_DISPATCH" not in os.environ:
            if _backend_started() and jax.config.read("jax_cpu_enable_async_dispatch"):
                warnings.warn(
                    "afford_jax.configure() was called after JAX's CPU backend started: "
                    "jax_cpu_enable_async_dispatch=False takes effect only in a new process "
                    "that calls configure() before any JAX computation",
                    RuntimeWarning,
                    stacklevel=2,
                )
            jax.config.update("jax_cpu_enable_async_dispatch", False)
        _configure_cache(jax)


def configured() -> bool:
    """Whether :func:`configure` ran in this process."""
    return _DONE


def _backend_started() -> bool:
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # a JAX without this internal: say nothing
        return False


def _configure_cache(jax) -> None:
    where = os.environ.get("AFFORD_JAX_CACHE")
    if where is not None and where.strip().lower() in ("off", "0", "none", ""):
        return
    problem = None
    try:
        if where is None:
            where = str(Path.home() / ".cache" / "afford_jax" / "xla")
        _check_cache_dir(Path(where))
    except (OSError, RuntimeError) as exc:  # Path.home() raises RuntimeError without a home
        problem = exc
    if problem is not None:
        print(
            f"afford_jax: warning: cannot use the compilation cache {where!r} ({problem}); "
            "running without it (set AFFORD_JAX_CACHE to a writable folder, or to off)",
            file=sys.stderr,
        )
        return
    jax.config.update("jax_compilation_cache_dir", where)
    # Cache even quick compiles: CPU start-up time is dominated by many small kernels.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def _check_cache_dir(path: Path) -> None:
    """Create ``path`` and make sure a file can be written there; raises ``OSError`` if not."""
    path.mkdir(parents=True, exist_ok=True)
    if not path.is_dir():
        raise NotADirectoryError(f"{str(path)!r} is not a folder")
    with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
        pass


def clear_caches() -> None:
    """Drop every compiled kernel this process holds: JAX's own caches and the package's
    compiled executables (the planner's expansion kernels, the affordance sampler's).

    Each XLA CPU executable maps its code into the process, and executables stay cached for
    reuse, so a process that plans scenes of many sizes (a sweep over rooms, a test suite)
    can exhaust the kernel's memory-map limit (``vm.max_map_count``, 65530 by default) and
    abort. Later calls compile again (from the persistent cache when :func:`configure` set it).
    """
    import gc

    import jax

    from afford_jax.affordance import _sampling
    from afford_jax.planner import _search

    jax.clear_caches()
    _search._COMPILED.clear()
    _sampling._COMPILED.clear()
    gc.collect()
