"""One jit for the kinematics kernels: XLA CPU options at the top level, nestable inside a caller's jit.

XLA CPU's classic loop emitters (``xla_cpu_use_fusion_emitters=False``) run
these kernels 2-4x faster than the fusion emitters of jaxlib 0.10.2, but a
jit with compiler options cannot be traced inside another jit. A
:class:`KernelJit` keeps both: called with concrete arrays it runs the
optioned executable (``.top``); called under a caller's trace it traces the
plain jit (``.nested``) into the caller's kernel.
"""

from __future__ import annotations

import jax

CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def traced(*xs) -> bool:
    """Whether any argument is being traced (inside a caller's jit)."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(xs))


class KernelJit:
    """``fn`` jitted twice: ``top`` with :data:`CPU_OPTIONS`, ``nested`` without (same static arguments)."""

    def __init__(self, fn, **jit_kwargs):
        self.fn = fn
        self.top = jax.jit(fn, compiler_options=CPU_OPTIONS, **jit_kwargs)
        self.nested = jax.jit(fn, **jit_kwargs)

    def __call__(self, *args, **kwargs):
        return (self.nested if traced(args) else self.top)(*args, **kwargs)
