"""Benchmarks of the affordance stage: the support pipeline per scenario, and radius queries.

``affordance``: sampling + belief evaluation + filtering (eq. 6) of the hand's
support affordances on each scenario's primitives, jitted (``afford_jax``) and
in plain numpy (``numpy``); ``per_s`` in samples (poses) per second. One extra
record per implementation samples scenario_2 at a finer spacing to about 1M
poses. ``radius``: 10k queries over 1M points (uniform in a 20 x 20 x 1 m box,
radius 0.2 m, M = 16), the grid index (``afford_jax``) against scipy's
``cKDTree.query_ball_point`` (``scipy_ckdtree``, tree built beforehand, with
the faster of ``workers=1`` and all cores in a probe: ``workers``), the two
timed in 5 alternating rounds (medians);
``per_s`` in queries per second, ``success`` = same neighbour counts and, for
every query, the same M nearest (``order``: by distance, then point index) as
the cKDTree list (``neighbour_agreement``: the fraction of queries that agree).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from afford_jax.bench import compile_warm, time_host, time_interleaved, time_jitted


def _pipeline_records(name: str, prims, spacing: float | None, label: str) -> list[dict]:
    from afford_jax.affordance import (
        AffordanceParams,
        build_index,
        filter_samples,
        make_grid,
        pack_primitives,
        sample_beliefs,
        sampling_capacity,
        support_affordances,
        yaw_angles,
    )
    from afford_jax.bench.baselines import sample_beliefs_numpy

    ap = AffordanceParams.load()
    bp = ap.belief_params("hand")
    sp = ap.spacing if spacing is None else spacing
    pa = pack_primitives(prims, max_edges=ap.max_edges)
    grid, n = make_grid(pa, len(prims), sp)
    cap = sampling_capacity(n)
    yaws = jnp.asarray(yaw_angles(ap.n_yaw))
    lam = jnp.float32(ap.lam)

    def pipeline(pa, grid, yaws, bp, lam):
        b = sample_beliefs(pa, grid, yaws, bp, capacity=cap)
        return filter_samples(b, lam), b.expectation

    fn = jax.jit(pipeline)  # the two jitted kernels traced into one
    compile_s, run_s, (keep, e) = time_jitted(fn, pa, grid, yaws, bp, lam)
    mask_samples = int(np.asarray(sample_beliefs(pa, grid, yaws, bp, capacity=cap).sample).sum())
    samples = mask_samples * ap.n_yaw

    def numpy_pipeline():
        _, e_np, sample_np = sample_beliefs_numpy(pa, grid, np.asarray(yaws), bp)
        return sample_np & (e_np > ap.lam)

    np_s, keep_np = time_host(numpy_pipeline, repeats=1, min_time=0.0)
    agree = float(np.mean(np.asarray(keep)[:n] == keep_np))
    extra = {"scenario": name, "case": label, "samples": samples, "agreement": agree}
    if spacing is None:
        cloud = support_affordances(prims, "hand")
        index = build_index(cloud.points, cloud.expectation, cell_size=0.25)
        extra.update(
            affordance_s=cloud.stats["affordance_s"],
            sampling_size=cloud.stats["sampling_size"],
            point_cloud_s=cloud.stats["point_cloud_s"],
            index_s=float(index.index_s),
            support_points=len(cloud.points),
        )
    return [
        {"benchmark": "affordance", "impl": "afford_jax", "batch": samples, "per_s": samples / run_s,
         "success": True, "compile_s": compile_s, "run_s": run_s, **extra},
        {"benchmark": "affordance", "impl": "numpy", "batch": samples, "per_s": samples / np_s,
         "success": agree > 0.999, "compile_s": 0.0, "run_s": np_s, "speedup_vs_numpy": np_s / run_s, **extra},
    ]  # fmt: skip


def _nearest(pts: np.ndarray, q: np.ndarray, neighbours: list, m: int) -> np.ndarray:
    nb = np.asarray(neighbours, np.int64)
    d = np.sum((pts[nb].astype(np.float64) - q) ** 2, axis=1)
    return nb[np.lexsort((nb, d))[:m]]


def _radius_records(n_points: int, n_queries: int, radius: float = 0.2, m: int = 16) -> list[dict]:
    from scipy.spatial import cKDTree

    from afford_jax._jit import CPU_OPTIONS
    from afford_jax.affordance import build_index, radius_query

    rng = np.random.default_rng(0)
    side = 20.0 * np.sqrt(n_points / 1_000_000)  # keep the density of the 1M-point case
    pts = rng.uniform([0, 0, 0], [side, side, 1.0], (n_points, 3)).astype(np.float32)
    q = rng.uniform([0, 0, 0], [side, side, 1.0], (n_queries, 3)).astype(np.float32)
    index = build_index(pts, None, cell_size=radius)
    # the XLA options of radius_query_jit's top-level call
    fn = jax.jit(lambda index, q, r: radius_query(index, q, r, max_candidates=m),
                 compiler_options=CPU_OPTIONS)  # fmt: skip
    call, compile_s, _ = compile_warm(fn, index, jnp.asarray(q), jnp.float32(radius))
    tree = cKDTree(pts)
    # The baseline gets the faster of one worker and all cores (ours runs on all cores), from a
    # probe (after a warm-up, two calls each, alternating); then the two alternate in rounds.
    tree.query_ball_point(q, radius)  # untimed warm-up
    probe: dict[int, list[float]] = {1: [], -1: []}
    for _ in range(2):
        for w in probe:
            t0 = time.perf_counter()
            tree.query_ball_point(q, radius, workers=w)
            probe[w].append(time.perf_counter() - t0)
    workers = min(probe, key=lambda w: min(probe[w]))
    timed = time_interleaved(
        {
            "ours": call,
            "scipy": lambda: tree.query_ball_point(q, radius, workers=workers),
        },
        rounds=5,
        min_time=0.0,
    )
    (run_s, res), (sc_s, lists) = timed["ours"], timed["scipy"]
    ref = np.array([len(x) for x in lists])
    same = bool(np.all(np.abs(np.asarray(res.count) - ref) <= 0))
    # the M kept past the capacity: the M nearest of each cKDTree list, by (distance, index)
    idx = np.asarray(res.idx)
    agree = np.mean([np.array_equal(idx[i, : min(len(nb), m)], _nearest(pts, q[i], nb, m))
                     for i, nb in enumerate(lists)])  # fmt: skip
    extra = {"points": n_points, "radius": radius, "max_candidates": m, "index_s": float(index.index_s),
             "cell_capacity": index.stats["cell_capacity"]}  # fmt: skip
    return [
        {"benchmark": "radius", "impl": "afford_jax", "batch": n_queries, "per_s": n_queries / run_s,
         "success": bool(same and agree == 1.0), "compile_s": compile_s, "run_s": run_s,
         "speedup_vs_scipy": sc_s / run_s, "order": "nearest", "neighbour_agreement": float(agree),
         **extra},
        {"benchmark": "radius", "impl": "scipy_ckdtree", "batch": n_queries, "per_s": n_queries / sc_s,
         "success": True, "compile_s": 0.0, "run_s": sc_s, "workers": workers, **extra},
    ]  # fmt: skip


def run(quick: bool) -> list[dict]:
    from afford_jax.scene import SCENARIO_NAMES, capture, extract_primitives, load_scenario

    records: list[dict] = []
    names = SCENARIO_NAMES[:1] if quick else SCENARIO_NAMES
    prims_by_name = {}
    for name in names:
        sc = load_scenario(name)
        prims_by_name[name] = extract_primitives(capture(sc, seed=0), seed=0)
        records += _pipeline_records(name, prims_by_name[name], None, "default spacing")
    if not quick:
        records += _pipeline_records(
            "scenario_2",
            extract_primitives(capture(load_scenario("scenario_2"), seed=0), seed=0),
            0.021,
            "~1M samples",
        )
    records += _radius_records(100_000, 2_000) if quick else _radius_records(1_000_000, 10_000)
    return records
