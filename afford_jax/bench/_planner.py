"""Planner benchmarks: exact mode against the sequential reference, and frontier mode.

Records, one per configuration (scenario x distance):
``plan_exact`` (impl ``afford_jax`` with ``speedup_vs_reference`` and
``same_plan``, and impl ``reference``; both with the collision test) and
``plan_frontier`` (a beam of ``FRONTIER`` paths, and one of ``WIDE_FRONTIER``
paths, whose kernel calls validate more poses each: the throughput end of the
trade-off; each record the median of ``_FRONTIER_RUNS`` runs; the beam of
``FRONTIER`` also without the collision test, impl ``no_collision``, and its
``collision_overhead``: planning time with the test over planning time
without, minus one), all warm (kernels compiled beforehand);
then, on the uneven-ground scenarios (``TERRAIN_SCENARIOS``), a ``plan_frontier`` record
each at ``TERRAIN_DISTANCE`` (scenario_4_tilted at its longest distance) and a ``terrain``
record of its levelling and terrain-model times beside the scene's point count;
then two ``sweep`` records (plans per second of a warm sweep over the 2 m
configurations, one cell at a time and one per CPU core) and one
``plan_first`` record: a fresh process (no compilation cache) planning the
default scenario end to end, capture and compilation included.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numpy as np

from afford_jax.planner import (
    PlannerParams,
    ReferencePlanner,
    plan_in,
    plan_scenario_in,
    pose_model,
    scenario_environment,
)
from afford_jax.scene import (
    PATH_SCENARIOS,
    ROBOT_SCENARIOS,
    SCENARIO_NAMES,
    UNEVEN_SCENARIOS,
    load_scenario,
)

FRONTIER = 8  # the fastest beam on the Table I configurations (measured against 4, 16 and 32)
# Uneven ground (afford_jax.terrain): frontier plans at 4 m, and the perception of each scene.
TERRAIN_SCENARIOS = UNEVEN_SCENARIOS + PATH_SCENARIOS
TERRAIN_DISTANCE = 4.0
WIDE_FRONTIER = 64  # more validations per second, but more of them per plan


def _configs(quick: bool, robot: str = "armar4"):
    names = ROBOT_SCENARIOS.get(robot, SCENARIO_NAMES)
    for name in names[:1] if quick else names:
        sc = load_scenario(name)
        for d in sc.distances[:1] if quick else sc.distances:
            yield name, float(d)


def _record(bench, impl, name, d, plan, batch=1, **extra):
    s = plan.stats
    run_s = s["planning_s"]
    return {
        "benchmark": bench,
        "impl": impl,
        "batch": batch,
        "scenario": name,
        "distance": d,
        "found": plan.found,
        "per_s": s.get("validations", 0) / max(run_s, 1e-9),
        "success": float(plan.found),
        "compile_s": s.get("compile_s", 0.0),
        "run_s": run_s,
        "planning_s": run_s,
        "iterations": s.get("iterations"),
        "validations": s.get("validations"),
        "validations_per_s": s.get("validations", 0) / max(run_s, 1e-9),
        "expansion_ms_mean": s.get("expansion_ms_mean"),
        "host_ms_per_iter": s.get("host_ms_per_iter"),
        "shards": s.get("shards"),
        "hand_contacts": plan.hand_contacts,
        "collision_checks": s.get("collision_checks"),
        "collision_rejected": s.get("collision_rejected"),
        **extra,
    }


_FRONTIER_RUNS = 3  # warm runs per frontier record; the record is the median one


def _median_plan(env, sc, d, params, runs: int = _FRONTIER_RUNS):
    """The run of median planning time among ``runs`` warm plans of scenario ``sc``'s task
    (the same plan every time)."""
    plans = sorted(
        (plan_scenario_in(env, sc, d, params) for _ in range(runs)),
        key=lambda p: p.stats["planning_s"],
    )
    return plans[len(plans) // 2]


def _first_plan_s() -> float:
    """Seconds for a fresh process to plan the default scenario, compilation cache off."""
    code = "from afford_jax.planner import plan_scenario; p = plan_scenario(); assert p.found, p.reason"
    env = dict(os.environ, AFFORD_JAX_CACHE="off")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    return time.perf_counter() - t0


_SWEEP_RUNS = 7


def _sweep_records(params: PlannerParams) -> list[dict]:
    """Plans per second of a warm sweep over the 2 m configurations (issue target: >= 20).

    Twice: one cell at a time (``workers`` 1) and the local backend's default, two cells per
    CPU core in threads; the same plans either way. A five-cell sweep takes about half a
    second and its wall time moves by a third between runs on a shared machine, so each
    record is the median of ``_SWEEP_RUNS`` sweeps, with the slowest and fastest beside it.
    """
    from afford_jax.report import default_workers, sweep

    grid = {"frontier": [params.frontier]}
    sweep(grid, list(SCENARIO_NAMES), [2.0], workers=1)  # compiles
    out = []
    for workers in (1, default_workers()):
        times = []
        for _ in range(_SWEEP_RUNS):
            t0 = time.perf_counter()
            rows = sweep(grid, list(SCENARIO_NAMES), [2.0], workers=workers)
            times.append(time.perf_counter() - t0)
        run_s = float(np.median(times))
        out.append(
            {
                "benchmark": "sweep",
                "impl": "afford_jax",
                "batch": len(rows),
                "per_s": len(rows) / run_s,
                "success": sum(bool(r["found"]) for r in rows) / len(rows),
                "compile_s": None,
                "run_s": run_s,
                "frontier": params.frontier,
                "workers": workers,
                "runs": _SWEEP_RUNS,
                "per_s_min": len(rows) / max(times),
                "per_s_max": len(rows) / min(times),
            }
        )
    return out


def _terrain_records(name: str, params: PlannerParams) -> list[dict]:
    sc = load_scenario(name)
    d = TERRAIN_DISTANCE if TERRAIN_DISTANCE in sc.distances else max(sc.distances)
    env = scenario_environment(name, 0, params.lam)
    plan_scenario_in(env, sc, d, params)  # compiles
    warm = _median_plan(env, sc, d, params)
    st = env.stats
    perception = {
        "benchmark": "terrain",
        "impl": "afford_jax",
        "batch": 1,
        "scenario": name,
        "points": int(len(env.points)),
        "per_s": 1.0 / max(st["level_s"] + st["terrain_s"], 1e-9),
        "success": 1.0,
        "compile_s": None,
        "run_s": st["level_s"] + st["terrain_s"],
        "level_s": st["level_s"],
        "terrain_s": st["terrain_s"],
        "tilt_deg": st["tilt_deg"],
        "levelled": st["levelled"],
        "primitive_s": st["primitive_s"],
        "field_s": st["field_s"],
    }
    frontier = _record(
        "plan_frontier", "afford_jax", name, d, warm, batch=params.frontier, runs=_FRONTIER_RUNS
    )
    return [frontier, perception]


def run(quick: bool, robot: str = "armar4") -> list[dict]:
    """ARMAR-4 in the paper's scenarios, the uneven ones and a sweep; another robot in its own
    scenarios (``ROBOT_SCENARIOS``), exact and frontier mode only."""
    out: list[dict] = []
    exact = PlannerParams(robot=robot)
    beam, wide = exact.replace(frontier=FRONTIER), exact.replace(frontier=WIDE_FRONTIER)
    model = pose_model(robot)
    for name, d in _configs(quick, robot):
        sc = load_scenario(name)
        env = scenario_environment(name, 0, exact.lam, robot=robot)
        heading = math.radians(sc.heading_deg)
        plan_in(env, sc.start, heading, d, exact)  # compiles (executables are cached per process)
        fast = plan_in(env, sc.start, heading, d, exact)
        ref = ReferencePlanner(env, model, exact).plan(fast.task)
        same = fast.found == ref.found and fast.names == ref.names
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
        for params in (beam, wide) if not quick else (beam,):
            plan_in(env, sc.start, heading, d, params)  # compiles
            warm = _median_plan(env, sc, d, params)
            extra = {}
            if params is beam:
                free = beam.replace(collision_margin=-1.0)
                plan_in(env, sc.start, heading, d, free)  # compiles
                off = _median_plan(env, sc, d, free)
                out.append(
                    _record(
                        "plan_frontier",
                        "no_collision",
                        name,
                        d,
                        off,
                        batch=params.frontier,
                        runs=_FRONTIER_RUNS,
                    )
                )
                extra["collision_overhead"] = (
                    warm.stats["planning_s"] / max(off.stats["planning_s"], 1e-9) - 1.0
                )
            out.append(
                _record(
                    "plan_frontier",
                    "afford_jax",
                    name,
                    d,
                    warm,
                    batch=params.frontier,
                    runs=_FRONTIER_RUNS,
                    **extra,
                )
            )
    if robot != "armar4":
        return out
    for name in TERRAIN_SCENARIOS[:1] if quick else TERRAIN_SCENARIOS:
        out.extend(_terrain_records(name, beam))
    if not quick:
        out.extend(_sweep_records(beam))
        s = _first_plan_s()
        out.append(
            {
                "benchmark": "plan_first",
                "impl": "afford_jax",
                "batch": 1,
                "per_s": 1.0 / s,
                "success": 1.0,
                "compile_s": None,
                "run_s": s,
                "planning_s": s,
            }
        )
    return out
