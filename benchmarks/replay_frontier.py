"""Replay one plan's expansion-kernel calls: ``python benchmarks/replay_frontier.py [SCENARIO DISTANCE BEAM]``.

Plans the scenario once in frontier mode (default ``scenario_3 6 128``), one
kernel call per frontier (``threads=1``), while recording every call of the
expansion kernel, then replays the recorded calls in
``--rounds`` rounds (each after three untimed calls) and prints the median time
per call and the kernel's validations per second (kernel time only: no host
search). ``--save FILE.npz`` writes the kernel's answers and ``--compare
FILE.npz`` checks them against a saved run, so that a setting only a new
process can change (``XLA_FLAGS``, say) is compared run against run, with the
answers checked. Separate processes on this shared machine differ by up to
30 %: alternate the runs and compare medians of several.

Uses the planner's internal compile hook (``afford_jax.planner._search.compiled``).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import afford_jax
from afford_jax.planner import PlannerParams, _search, plan_scenario


def record(scenario: str, distance: float, beam: int):
    """The plan, and the (executable, arguments) of its expansion-kernel calls of the first call's shapes."""
    calls = []
    hook = _search.compiled

    def recording(fn, name, statics, *args):
        exe, compile_s = hook(fn, name, statics, *args)

        def call(*a):
            calls.append((exe, a))
            return exe(*a)

        return call, compile_s

    _search.compiled = recording
    try:
        plan = plan_scenario(scenario, distance, PlannerParams(frontier=beam, threads=1))
    finally:
        _search.compiled = hook
    shapes = [getattr(x, "shape", None) for x in jax.tree.leaves(calls[0][1])]
    same = [
        c for c in calls if [getattr(x, "shape", None) for x in jax.tree.leaves(c[1])] == shapes
    ]
    return plan, same


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="scenario_3")
    ap.add_argument("distance", nargs="?", type=float, default=6.0)
    ap.add_argument("beam", nargs="?", type=int, default=128)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--save", help="write the kernel's answers to this .npz")
    ap.add_argument("--compare", help="check the kernel's answers against this .npz")
    ap.add_argument(
        "--halves",
        action="store_true",
        help="also replay each call as two calls of half the paths at once in two threads",
    )
    args = ap.parse_args()

    plan, calls = record(args.scenario, args.distance, args.beam)
    answers = [[np.asarray(x) for x in exe(*a)] for exe, a in calls]
    flat = {f"c{i}_{j}": x for i, out in enumerate(answers) for j, x in enumerate(out)}
    if args.save:
        np.savez(args.save, **flat)
    if args.compare:
        ref = np.load(args.compare)
        same = set(ref.files) == set(flat) and all(
            np.array_equal(ref[k], v, equal_nan=True) for k, v in flat.items()
        )
        diff = max(
            (float(np.nanmax(np.abs(ref[k].astype(float) - v.astype(float)), initial=0.0))
             for k, v in flat.items() if k in ref.files and ref[k].shape == v.shape),
            default=0.0,
        )  # fmt: skip
        print(f"answers identical to {args.compare}: {same} (largest difference {diff:.3g})")
    times = []
    for _ in range(args.rounds):
        for exe, a in calls[:3]:
            jax.block_until_ready(exe(*a))
        t0 = time.perf_counter()
        for exe, a in calls:
            [np.asarray(x) for x in exe(*a)]
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    n_val = plan.stats["validations"] * len(calls) / max(plan.stats["kernel_calls"], 1)
    print(
        f"{args.scenario} {args.distance:g} m, beam {args.beam}: {len(calls)} calls, "
        f"{1e3 * t / len(calls):.3f} ms per call (median of {args.rounds} rounds), "
        f"{n_val / t:,.0f} validations/s of kernel time"
    )
    if args.halves:
        _halves(calls, args.rounds)


def _halves(calls, rounds: int) -> None:
    """Each call whole against its two halves at once (two threads), in alternating rounds."""
    from concurrent.futures import ThreadPoolExecutor

    from afford_jax.planner._kernel import expand_kernel

    h = calls[0][1][1].last.shape[0] // 2  # the paths of a call: argument 1, a Frontier
    split = [
        [
            (a[0], jax.tree.map(lambda x, i=i: x[i * h : (i + 1) * h], a[1]), *a[2:])
            for _, a in calls
        ]
        for i in range(2)
    ]
    d = PlannerParams()  # record() plans with the defaults
    statics = {
        "n_candidates": d.max_candidates,
        "ik_iters": d.ik_iters,
        "collide": d.collision_margin >= 0,
    }
    half, _ = _search.compiled(expand_kernel, "expand", statics, *split[0][0])
    pool = ThreadPoolExecutor(1)

    def run(exe, a):
        return [np.asarray(x) for x in exe(*a)]

    def whole():
        for exe, a in calls:
            run(exe, a)

    def halves():
        for a, b in zip(*split, strict=True):
            other = pool.submit(run, half, b)
            run(half, a)
            other.result()

    times = {whole: [], halves: []}
    for _ in range(rounds):
        for fn in times:
            fn()  # untimed, then timed
            t0 = time.perf_counter()
            fn()
            times[fn].append(time.perf_counter() - t0)
    w, s = (1e3 * float(np.median(times[f])) / len(calls) for f in (whole, halves))
    print(f"whole calls {w:.3f} ms, two halves at once {s:.3f} ms per call: {w / s:.2f}x")


if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    main()
