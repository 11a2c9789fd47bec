"""Planner benchmarks: exact mode against the sequential reference, and frontier mode.

Records ``plan_exact`` (impl ``afford_jax`` and ``reference``, with
``speedup_vs_reference`` and ``same_plan``) and ``plan_frontier`` (warm
planning time, first plan including compilation), one per configuration.
"""

from __future__ import annotations

import time

from afford_jax.planner import (
    PlannerParams,
    ReferencePlanner,
    plan_in,
    pose_model,
    scenario_environment,
)
from afford_jax.planner._api import plan_scenario
from afford_jax.scene import SCENARIO_NAMES, load_scenario

FRONTIER = 16


def _configs(quick: bool):
    for name in SCENARIO_NAMES[:1] if quick else SCENARIO_NAMES:
        sc = load_scenario(name)
        for d in sc.distances[:1] if quick else sc.distances:
            yield name, float(d)


def _record(bench, impl, name, d, plan, **extra):
    s = plan.stats
    return {
        "benchmark": bench,
        "impl": impl,
        "batch": extra.pop("batch", 1),
        "scenario": name,
        "distance": d,
        "found": plan.found,
        "per_s": s.get("validations", 0) / max(s["planning_s"], 1e-9),
        "success": float(plan.found),
        "compile_s": s.get("compile_s", 0.0),
        "run_s": s["planning_s"],
        "planning_s": s["planning_s"],
        "iterations": s.get("iterations"),
        "validations": s.get("validations"),
        "validations_per_s": s.get("validations", 0) / max(s["planning_s"], 1e-9),
        **extra,
    }


def run(quick: bool) -> list[dict]:
    import math

    out: list[dict] = []
    exact = PlannerParams()
    beam = PlannerParams(frontier=FRONTIER)
    model = pose_model()
    for name, d in _configs(quick):
        sc = load_scenario(name)
        env = scenario_environment(name, 0, exact.lam)
        heading = math.radians(sc.heading_deg)
        plan_in(env, sc.start, heading, d, exact)  # compile (cached executables) outside the timing
        fast = plan_in(env, sc.start, heading, d, exact)
        ref = ReferencePlanner(env, model, exact).plan(fast.task)
        same = fast.names == ref.names
        speedup = ref.stats["planning_s"] / max(fast.stats["planning_s"], 1e-9)
        out.append(
            _record(
                "plan_exact",
                "afford_jax",
                name,
                d,
                fast,
                speedup_vs_reference=speedup,
                same_plan=same,
            )
        )
        out.append(_record("plan_exact", "reference", name, d, ref, same_plan=same))
        t0 = time.perf_counter()
        first = plan_scenario(name, d, params=beam) if not out[:-2] else None
        first_s = time.perf_counter() - t0 if first is not None else None
        warm = plan_in(env, sc.start, heading, d, beam)
        out.append(
            _record(
                "plan_frontier", "afford_jax", name, d, warm, batch=FRONTIER, first_plan_s=first_s
            )
        )
    return out
