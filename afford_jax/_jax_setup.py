"""JAX process settings shared by every entry point.

CPU compilation is slow, so compiled kernels are kept in JAX's persistent
compilation cache (``$AFFORD_JAX_CACHE``, default ``~/.cache/afford_jax/xla``).
Set ``AFFORD_JAX_CACHE=off`` to disable it. A cache folder that cannot be used (a file
stands there, it is not writable, there is no home directory) is reported in one warning on
stderr and the process runs without the persistent cache.

CPU computations run inline in the calling thread (``jax_cpu_enable_async_dispatch``
off) unless ``JAX_CPU_ENABLE_ASYNC_DISPATCH`` is set: the planner reads every
kernel's answer at once, so asynchronous dispatch only adds a hand-over to a pool
thread per call. Replayed expansion-kernel calls of a search (scenario_1a, 2 m,
frontier 8; best of three), asynchronous against inline: 500 against 578 calls/s
from one thread, 898 against 1,510 from two, 1,229 against 1,533 from four. The
setting takes effect only if the CPU backend has not started yet (importing
afford_jax first ensures that).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import jax

_DONE = False


def configure() -> None:
    """Inline CPU dispatch and the persistent compilation cache, once per process."""
    global _DONE
    if _DONE:
        return
    _DONE = True
    if "JAX_CPU_ENABLE_ASYNC_DISPATCH" not in os.environ:
        jax.config.update("jax_cpu_enable_async_dispatch", False)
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
