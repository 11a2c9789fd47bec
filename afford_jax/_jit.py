"""XLA CPU options and the jit wrapper of the package's kernels: optioned at the top level,
nestable inside a caller's jit.

XLA CPU's classic loop emitters (``xla_cpu_use_fusion_emitters=False``) run the kinematics,
expansion and radius-query kernels faster than the fusion emitters (figures:
``docs/measurements.md``), but a jit with compiler options cannot be traced inside another
jit. A :class:`KernelJit` keeps both: called with concrete arrays it runs the optioned
executable (``.top``); called under a caller's trace it traces the plain jit (``.nested``)
into the caller's kernel. AOT compiles (``planner._search.compiled``) pass
:data:`CPU_OPTIONS` themselves.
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
        return (self.nested if traced(args, kwargs) else self.top)(*args, **kwargs)
