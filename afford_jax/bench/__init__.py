"""``afford-jax bench``: throughput benchmarks, side by side with their baselines.

Each suite is a module ``afford_jax.bench._<name>`` with ``run(quick: bool) ->
list[dict]``; a record is ``{"benchmark", "impl", "batch", "per_s", "success",
"compile_s", "run_s", ...}`` (extra keys allowed). Compilation is timed apart
from execution (see :func:`time_jitted`). ``--json FILE`` writes
``{"machine": {...}, "versions": {...}, "results": [...]}``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import inspect
import json
import os
import platform
import time
from collections.abc import Callable
from typing import Any

# suite name -> module. A suite registers itself here by one line.
SUITES: dict[str, str] = {
    "scene": "afford_jax.bench._scene",
    "ngram": "afford_jax.bench._ngram",
    "affordance": "afford_jax.bench._affordance",
    "kinematics": "afford_jax.bench._kinematics",
    "planner": "afford_jax.bench._planner",
    "collision": "afford_jax.bench._collision",
}


def compile_warm(fn: Any, *args: Any, **static: Any) -> tuple[Callable[[], Any], float, Any]:
    """Compile ``fn`` (a ``jax.jit``-ed callable) for ``args`` and run it once, untimed.

    ``static``: its static keyword arguments, fixed in the executable. Returns
    ``(call, compile_s, out)``: ``call()`` runs the executable on ``args`` and blocks until
    its result is ready; ``compile_s`` is ``lower().compile()``; ``out`` is the first run's
    result (its allocations are not timed).
    """
    import jax

    t0 = time.perf_counter()
    compiled = fn.lower(*args, **static).compile()
    compile_s = time.perf_counter() - t0

    def call():
        return jax.block_until_ready(compiled(*args))

    return call, compile_s, call()


def time_jitted(
    fn: Callable, *args: Any, repeats: int = 5, min_time: float = 0.2
) -> tuple[float, float, Any]:
    """Compile ``fn`` (a ``jax.jit``-ed callable) for ``args``, then time warm calls.

    Returns ``(compile_s, run_s, out)`` where ``run_s`` is the median seconds of one
    call after compilation (at least ``repeats`` calls and ``min_time`` seconds).
    """
    import numpy as np

    call, compile_s, out = compile_warm(fn, *args)
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeats or time.perf_counter() - start < min_time:
        t = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - t)
        if len(times) > 10_000:
            break
    return compile_s, float(np.median(times)), out


def time_host(
    fn: Callable, *args: Any, repeats: int = 3, min_time: float = 0.2
) -> tuple[float, Any]:
    """Median seconds of one call of a plain (host) function, and its last output."""
    import numpy as np

    times: list[float] = []
    out = None
    start = time.perf_counter()
    while len(times) < repeats or time.perf_counter() - start < min_time:
        t = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - t)
        if len(times) > 10_000:
            break
    return float(np.median(times)), out


def time_interleaved(
    fns: dict[str, Callable[[], Any]], rounds: int = 7, min_time: float = 0.35
) -> dict[str, tuple[float, Any]]:
    """Median seconds of one call of each zero-argument callable, timed in alternating rounds.

    Every round runs each callable in turn: one untimed call first (it takes whatever
    the previous callable left behind: a thread pool still spinning, evicted caches),
    then timed calls for ``min_time / rounds`` seconds (at least one). So a slow drift
    of the machine falls on all of them alike, and no callable's samples are all
    first calls after a switch. A callable must block until its result is ready.
    Returns ``{name: (median_s, last output)}``.
    """
    import numpy as np

    times: dict[str, list[float]] = {k: [] for k in fns}
    outs: dict[str, Any] = {}
    for _ in range(rounds):
        for name, fn in fns.items():
            fn()  # untimed: settles the switch from the previous callable
            start = time.perf_counter()
            while True:
                t = time.perf_counter()
                outs[name] = fn()
                times[name].append(time.perf_counter() - t)
                if time.perf_counter() - start >= min_time / rounds:
                    break
    return {k: (float(np.median(v)), outs[k]) for k, v in times.items()}


def machine_info() -> dict[str, Any]:
    info = {
        "platform": platform.platform(),
        "processor": platform.processor(),
        "cpus": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in (
        "afford_jax",
        "jax",
        "jaxlib",
        "numpy",
        "scipy",
        "torch",
        "pytorch_kinematics",
        "open3d",
        "trimesh",
    ):
        try:
            mod = importlib.import_module(name)
            version = getattr(mod, "__version__", None)
            if version is None:  # e.g. pytorch_kinematics: the distribution's metadata knows it
                version = importlib.metadata.version(name.replace("_", "-"))
            out[name] = str(version)
        except Exception:  # noqa: BLE001 - a missing optional package is reported, not fatal
            out[name] = "missing"
    return out


def run_suites(
    names: list[str] | None = None, quick: bool = False, robot: str = "armar4"
) -> dict[str, Any]:
    """Run the suites; ``robot`` goes to the suites whose ``run`` takes one (kinematics,
    collision, planner), and their records name it when it is not ARMAR-4."""
    names = list(SUITES) if not names else names
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise ValueError(f"unknown benchmark suite(s) {unknown}; available: {sorted(SUITES)}")
    results: list[dict] = []
    for name in names:
        run = importlib.import_module(SUITES[name]).run
        if robot != "armar4" and "robot" in inspect.signature(run).parameters:
            results.extend({**r, "robot": robot} for r in run(quick=quick, robot=robot))
        else:
            results.extend(run(quick=quick))
    return {"machine": machine_info(), "versions": versions(), "results": results}


def format_table(results: list[dict]) -> str:
    cols = ["benchmark", "impl", "batch", "per_s", "success", "compile_s", "run_s"]
    extra = sorted({k for r in results for k in r} - set(cols))
    cols += extra

    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "" if v is None else str(v)

    rows = [[fmt(r.get(c)) for c in cols] for r in results]
    widths = [
        max(len(c), *(len(row[i]) for row in rows)) if rows else len(c) for i, c in enumerate(cols)
    ]
    line = lambda vals: "  ".join(v.ljust(w) for v, w in zip(vals, widths, strict=True))  # noqa: E731
    return "\n".join([line(cols), line(["-" * w for w in widths]), *(line(r) for r in rows)])


def format_markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: machine and versions, then one table per benchmark."""
    m, v = report["machine"], report["versions"]
    lines = [
        f"machine: {m.get('cpu_model', m.get('processor'))}, {m.get('cpus')} CPUs, {m.get('platform')}",
        "versions: " + ", ".join(f"{k} {val}" for k, val in v.items()),
        "",
    ]
    by_bench: dict[str, list[dict]] = {}
    for r in report["results"]:
        by_bench.setdefault(r["benchmark"], []).append(r)

    def fmt(x: Any) -> str:
        if isinstance(x, float):
            return f"{x:.4g}"
        return "" if x is None else str(x)

    for name, rows in by_bench.items():
        cols = [c for c in dict.fromkeys(k for r in rows for k in r) if c != "benchmark"]
        lines += [f"### {name}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(fmt(r.get(c)) for c in cols) + " |" for r in rows]
        lines.append("")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    from afford_jax._paths import check_output_file

    names = [n for n in args.only.split(",") if n]
    for flag in ("json", "markdown"):  # checked before the benchmarks run (minutes)
        if getattr(args, flag):
            check_output_file(getattr(args, flag), f"--{flag}")
    if args.robot != "armar4":
        from afford_jax.planner import check_robot

        check_robot(args.robot)  # before the benchmarks run (minutes)
    report = run_suites(names, quick=args.quick, robot=args.robot)
    print(format_table(report["results"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
        print(f"wrote {args.json}")
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(format_markdown(report))
        print(f"wrote {args.markdown}")
    return 0
