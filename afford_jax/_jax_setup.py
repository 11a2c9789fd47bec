"""JAX process settings shared by every entry point.

CPU compilation is slow, so compiled kernels are kept in JAX's persistent
compilation cache (``$AFFORD_JAX_CACHE``, default ``~/.cache/afford_jax/xla``).
Set ``AFFORD_JAX_CACHE=off`` to disable it.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

_DONE = False


def configure() -> None:
    """Enable the persistent compilation cache once per process."""
    global _DONE
    if _DONE:
        return
    _DONE = True
    where = os.environ.get("AFFORD_JAX_CACHE", str(Path.home() / ".cache" / "afford_jax" / "xla"))
    if where.lower() in ("off", "0", "none", ""):
        return
    Path(where).mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", where)
    # Cache even quick compiles: CPU start-up time is dominated by many small kernels.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
