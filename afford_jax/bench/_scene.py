"""Scene benchmark: simulated capture and primitive extraction per scenario.

Records per scenario: ``scene_capture`` (ray casting all views, points per second),
``scene_extract`` (our iterative one-point RANSAC with voxel-grid patch splitting,
clouds per second) and, in full mode, open3d's ``detect_planar_patches`` on the
same down-sampled cloud as a side-by-side baseline. ``success`` says whether
every ground-truth table top was found exactly once within 2 cm height and 15 %
area (the tests' criterion; for the open3d baseline: one box per top, centre
within 2 cm height). Host code only: ``compile_s`` is 0.
"""

from __future__ import annotations

import time

import numpy as np

from afford_jax.bench import time_host


def _cpu_s(fn) -> float:
    """Process CPU seconds of one call (all threads): a contention-robust companion to wall time."""
    t = time.process_time()
    fn()
    return time.process_time() - t


def _tops_ok(sc, prims) -> bool:
    for top in sc.ground_truth_tops():
        c, half = top["center"], max(top["size"]) / 2
        m = [
            p
            for p in prims
            if p.normal[2] > 0.95
            and np.linalg.norm(p.centroid[:2] - c[:2]) < half
            and abs(p.centroid[2] - c[2]) < 0.1
        ]
        if (
            len(m) != 1
            or abs(m[0].centroid[2] - c[2]) > 0.02
            or abs(m[0].area - top["area"]) > 0.15 * top["area"]
        ):
            return False
    return True


def _o3d_patches(points: np.ndarray, voxel: float):
    import open3d as o3d

    from afford_jax.scene import voxel_down_sample

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(voxel_down_sample(points, voxel)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=16))
    return pcd.detect_planar_patches(
        normal_variance_threshold_deg=30,
        coplanarity_deg=75,
        outlier_ratio=0.75,
        min_plane_edge_length=0.1,
        min_num_points=30,
        search_param=o3d.geometry.KDTreeSearchParamKNN(knn=16),
    )


def _o3d_tops_ok(sc, boxes) -> bool:
    for top in sc.ground_truth_tops():
        c, half = top["center"], max(top["size"]) / 2
        m = [
            b
            for b in boxes
            if abs(np.asarray(b.R)[2, 2]) > 0.95
            and np.linalg.norm(np.asarray(b.center)[:2] - c[:2]) < half
            and abs(b.center[2] - c[2]) < 0.1
        ]
        if len(m) != 1 or abs(m[0].center[2] - c[2]) > 0.02:
            return False
    return True


def run(quick: bool) -> list[dict]:
    from afford_jax.scene import SCENARIO_NAMES, capture, extract_primitives, load_scenario

    names = SCENARIO_NAMES[:2] if quick else SCENARIO_NAMES
    repeats = 1 if quick else 5
    min_time = 0.0 if quick else 1.0
    out: list[dict] = []
    for name in names:
        sc = load_scenario(name)
        cap_s, pts = time_host(
            lambda sc=sc: capture(sc, seed=0), repeats=repeats, min_time=min_time
        )
        n = int(pts.shape[0])
        out.append(
            {
                "benchmark": "scene_capture",
                "impl": "open3d_raycast",
                "batch": n,
                "per_s": n / cap_s,
                "success": n > 0,
                "compile_s": 0.0,
                "run_s": cap_s,
                "scenario": name,
            }
        )
        ext_s, prims = time_host(
            lambda p=pts: extract_primitives(p, seed=0), repeats=repeats, min_time=min_time
        )
        out.append(
            {
                "benchmark": "scene_extract",
                "impl": "ransac1pt_voxel",
                "batch": n,
                "per_s": 1.0 / ext_s,
                "success": _tops_ok(sc, prims),
                "compile_s": 0.0,
                "run_s": ext_s,
                "scenario": name,
                "primitives": len(prims),
                "cpu_s": _cpu_s(lambda p=pts: extract_primitives(p, seed=0)),
            }
        )
        if not quick:
            o3d_s, boxes = time_host(
                lambda p=pts: _o3d_patches(p, 0.03), repeats=repeats, min_time=min_time
            )
            out.append(
                {
                    "benchmark": "scene_extract",
                    "impl": "o3d_planar_patches",
                    "batch": n,
                    "per_s": 1.0 / o3d_s,
                    "success": _o3d_tops_ok(sc, boxes),
                    "compile_s": 0.0,
                    "run_s": o3d_s,
                    "scenario": name,
                    "primitives": len(boxes),
                    "vs_ours": o3d_s / ext_s,
                }
            )
    return out
