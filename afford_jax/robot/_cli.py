"""``afford-jax robot``: load a robot, print its neutral contact points and run a batched IK."""

from __future__ import annotations

import argparse
import time

import numpy as np


def fk_targets(robot, n: int, seed: int):
    """Reachable IK problems: end effectors cycle LH, RH, LF, RF; targets are FK of random limb poses.

    Returns ``(ee (n,) int32, targets (n, 3), root (n, 7))``; the body stays at
    the neutral pose and only the target's limb is randomised within its limits.
    """
    from afford_jax.robot import EE_NAMES

    rng = np.random.default_rng(seed)
    ee = (np.arange(n) % 4).astype(np.int32)
    q = np.tile(robot.neutral, (n, 1))
    for k, name in enumerate(EE_NAMES):
        idx, m = robot.limb_joints[name], ee == k
        q[np.ix_(m, idx)] = rng.uniform(robot.lower[idx], robot.upper[idx], (m.sum(), len(idx)))
    root = np.tile(robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0), (n, 1))
    return ee, robot.contact_points(q, root)[np.arange(n), ee], root


def main(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from afford_jax.bench import compile_warm
    from afford_jax.cli import BadInput
    from afford_jax.robot import EE_NAMES, Robot
    from afford_jax.robot._ik import _solve_ik

    if args.batch < 1:
        raise BadInput(f"--batch must be >= 1, got {args.batch}")
    if args.restarts < 0:
        raise BadInput(f"--restarts must be >= 0, got {args.restarts}")
    robot = Robot.load(args.robot)
    print(f"robot: {robot.name}  ({robot.urdf_path})")
    print(f"joints: {robot.n_q}  links: {len(robot.link_names)}  root link: {robot.root_link}")
    print(f"neutral root height: {robot.neutral_root_height:.4f} m")
    root0 = robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0)
    pts = robot.contact_points(robot.neutral[None], root0[None])[0]
    print("neutral contact points (world, m):")
    for name, p in zip(EE_NAMES, pts, strict=True):
        print(
            f"  {name}: [{p[0]: .4f} {p[1]: .4f} {p[2]: .4f}]  ({robot.ee_link[name]}, {len(robot.limb_joints[name])} joints)"
        )

    ee, targets, root = fk_targets(robot, args.batch, args.seed)
    dt = robot.arrays.origin.dtype
    call = (
        robot.arrays,
        jnp.asarray(np.tile(robot.neutral, (args.batch, 1)), dt),
        jnp.asarray(ee),
        jnp.asarray(targets, dt),
        jnp.asarray(root, dt),
        jnp.asarray(1e-3, dt),
        jnp.asarray(0.02, dt),
        jnp.asarray(0.3, dt),
        jnp.asarray(0.0, dt),  # pace: off, as robot.ik's default
    )
    solve, compile_s, _ = compile_warm(  # compiled, then one untimed run (allocations)
        _solve_ik.top, *call, max_iters=64, early_exit=True, restarts=args.restarts
    )
    t0 = time.perf_counter()
    res = solve()
    run_s = time.perf_counter() - t0
    err = np.asarray(res.err) * 1e3
    print(
        "IK (start: neutral, targets: FK of random limb poses, tol 1 mm, 64 iterations, "
        f"{args.restarts} restarts): batch {args.batch}"
    )
    print(f"  success rate: {float(np.mean(res.converged)):.4f}")
    print(
        f"  error p50: {np.percentile(err, 50):.3f} mm  p90: {np.percentile(err, 90):.3f} mm  "
        f"p99: {np.percentile(err, 99):.3f} mm"
    )
    print(f"  solves/s: {args.batch / run_s:.0f}  (run {run_s * 1e3:.1f} ms after compile)")
    print(f"  compile time: {compile_s:.2f} s")
    return 0
