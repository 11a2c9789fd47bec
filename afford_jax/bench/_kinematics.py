"""Kinematics benchmark: FK configurations/s and IK limb solves/s, side by side with pytorch-kinematics.

FK (``benchmark="fk"``): world transforms of every link of ARMAR-4 for random
configurations within the limits; ours is ``fk_links``, the baseline
``Chain.forward_kinematics`` (all frames), both float32 on the CPU. The
baseline's torch thread count comes from a short probe (the faster of 1 and
all threads); then the two are timed in alternating rounds
(:func:`~afford_jax.bench.time_interleaved`): timed one after the other, the
second ran slower while the first one's threads still held the cores
(docs/measurements.md, "Figures moved from the code").

IK (``benchmark="ik"``): position-only limb IK for one arm (LH) and one leg
(LF). Targets are FK of random limb configurations within the limits (the rest
of the body at the neutral pose, so every target is reachable); every solve
starts from the neutral pose. Both solvers aim at the contact link's origin
(our arrays get a zero contact offset, so the two solve identical problems),
with a 1 mm tolerance and at most 64 iterations (ours with robot.ik's damping and
max_step); ours restarts lanes that have not
converged up to 3 times from fixed spread-out limb configurations (``restarts``),
each restart with the same budget, and runs twice: with ``pace`` 0 (robot.ik's
default) and 8 (lanes that cannot converge at their pace give up early; the
planner's setting). The baseline is
``pk.PseudoInverseIK`` on the limb's ``SerialChain`` (from the parent of the
limb's first joint to the contact link), one retry from the neutral limb
configuration, clamped to the joint limits each step; rotation is taken out by
``orientation_weight=0`` (rotation rows of the Jacobian and error are zero)
and ``rot_tolerance=1e9`` (so convergence is the position test only), and
no-improvement early stopping is off (its criterion includes the rotation
error). ``success`` and the error percentiles are measured the same way for
both: the float64 pytorch-kinematics FK of the returned limb joints against
the target. The baseline's thread count (``torch_threads``) is the faster of 1
and all torch threads in a probe after an untimed warm-up call; then ours (both
paces) and the baseline are timed in 3 alternating rounds (medians). A batch
above ``_PK_IK_MAX`` would run the baseline on a subset, which the record names
(``subset``).

Our ``compile_s`` is ``lower().compile()``; the baseline's is 0 (eager torch).
"""

from __future__ import annotations

import os
import time

import numpy as np

from afford_jax.bench import compile_warm, time_host, time_interleaved

_TOL = 1e-3
_ITERS = 64
_RESTARTS = 3  # ours: unconverged lanes restart up to 3 times (the baseline keeps one start)
# Ours runs twice per problem: with robot.ik's default (pace 0: no lane gives up early) and with
# pace 8, the planner's setting (solve_limb_chains: lanes that cannot converge in the budget left
# at their pace stop early, which costs some success; both records give it).
_PACES = (0.0, 8.0)
_LIMBS = ("LH", "LF")
_IK_ROUNDS = 3  # alternating rounds of ours and the baseline (a baseline call at 16384: seconds)
_PK_IK_MAX = 16384  # largest batch the eager baseline IK runs in full (beyond it: a subset)


def _thread_probe(fn, repeats: int, min_time: float = 0.2):
    """The baseline's thread count: one untimed warm-up call, then timed calls with 1 and with
    all torch threads; returns ``(seconds, output, threads)`` of the faster.

    Eager torch pays per-op overhead that extra threads only add to at small
    batches, so the baseline gets whichever thread count suits it.
    """
    import torch

    fn()
    best = None
    for threads in sorted({1, os.cpu_count() or 1}):
        torch.set_num_threads(threads)
        s, out = time_host(fn, repeats=repeats, min_time=0.0 if repeats == 1 else min_time)
        if best is None or s < best[0]:
            best = (s, out, threads)
    torch.set_num_threads(os.cpu_count() or 1)
    return best


def _against_pk(ours: dict, pk_fn, probe_repeats: int, probe_min_time: float = 0.2, **kw):
    """Ours and the pytorch-kinematics baseline timed in alternating rounds.

    The baseline's thread count comes from :func:`_thread_probe` first.
    ``ours`` maps names to zero-argument blocking callables; ``kw`` goes to
    :func:`~afford_jax.bench.time_interleaved`. Returns ``(timed, probe output,
    threads)`` with ``timed["pk"]`` the baseline's.
    """
    import torch

    _, probe_out, threads = _thread_probe(pk_fn, probe_repeats, probe_min_time)
    torch.set_num_threads(threads)
    try:
        timed = time_interleaved({**ours, "pk": pk_fn}, **kw)
    finally:
        torch.set_num_threads(os.cpu_count() or 1)
    return timed, probe_out, threads


def _load(name: str = "armar4"):
    import jax.numpy as jnp  # noqa: F401  (jax set up before torch threads)
    import pytorch_kinematics as pk
    import torch

    import afford_jax  # noqa: F401  (compilation cache)
    from afford_jax.robot import Robot

    robot = Robot.load(name)
    urdf = open(robot.urdf_path, "rb").read()
    chain32 = pk.build_chain_from_urdf(urdf).to(dtype=torch.float32)
    chain64 = pk.build_chain_from_urdf(urdf).to(dtype=torch.float64)
    return robot, urdf, chain32, chain64


def _urdf_root(robot, chain64):
    """Root pose (7,) that makes our world frame the URDF base frame (pk's frame)."""
    import torch

    from afford_jax import _quat

    m = chain64.forward_kinematics(torch.zeros(1, robot.n_q, dtype=torch.float64))
    t = m[robot.root_link].get_matrix().numpy()[0]
    return np.concatenate([t[:3, 3], _quat.from_matrix(t[:3, :3])])


def _fk_records(robot, chain32, base_pose_root, batches) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import torch

    from afford_jax._jit import CPU_OPTIONS
    from afford_jax.robot import fk_links

    kernel = jax.jit(fk_links, compiler_options=CPU_OPTIONS)  # compiled as its top-level call is
    order = [robot.joint_names.index(n) for n in chain32.get_joint_parameter_names()]
    rng = np.random.default_rng(0)
    out = []
    for b in batches:
        q = rng.uniform(robot.lower, robot.upper, (b, robot.n_q)).astype(np.float32)
        root = np.tile(base_pose_root, (b, 1)).astype(np.float32)
        call, compile_s, _ = compile_warm(kernel, robot.arrays, jnp.asarray(q), jnp.asarray(root))
        th = torch.as_tensor(q[:, order])
        with torch.no_grad():
            timed, _, threads = _against_pk(
                {"ours": call}, lambda th=th: chain32.forward_kinematics(th), 3, 0.05
            )
        (run_s, ours), (pk_s, ref) = timed["ours"], timed["pk"]
        names = list(robot.link_names)
        want = np.stack([ref[n].get_matrix().numpy()[:, :3, 3] for n in names], 1)
        err = float(np.abs(np.asarray(ours)[:, :, :3, 3] - want).max())
        common = {"benchmark": "fk", "batch": b, "limb": "all", "max_diff_m": err}
        out.append(
            {
                **common,
                "impl": "afford_jax",
                "per_s": b / run_s,
                "success": None,
                "compile_s": compile_s,
                "run_s": run_s,
                "speedup_vs_pk": pk_s / run_s,
            }
        )
        out.append(
            {
                **common,
                "impl": "pytorch_kinematics",
                "per_s": b / pk_s,
                "success": None,
                "compile_s": 0.0,
                "run_s": pk_s,
                "torch_threads": threads,
            }
        )
    return out


def _limb_problem(robot, chain64, base_pose_root, name: str, b: int, seed: int):
    """Targets (world and limb-base frame), neutral starts and the limb's pk serial chain (float64)."""
    import pytorch_kinematics as pk

    from afford_jax.robot import EE_NAMES, parse_urdf

    e = EE_NAMES.index(name)
    idx = robot.limb_joints[name]
    rng = np.random.default_rng(seed)
    q = np.tile(robot.neutral, (b, 1))
    q[:, idx] = rng.uniform(robot.lower[idx], robot.upper[idx], (b, len(idx)))
    links = robot.fk(q, np.tile(base_pose_root, (b, 1)))
    li = robot.link_names.index(robot.ee_link[name])
    target = links[:, li, :3, 3]
    # The limb's serial chain starts at the parent link of its first joint.
    parent = parse_urdf(robot.urdf_path).joints[robot.joint_names[idx[0]]].parent
    try:
        serial = pk.SerialChain(chain64, robot.ee_link[name], parent)
    except RuntimeError:
        # pytorch-kinematics mixes dtypes cutting a float64 chain whose end link hangs by a
        # fixed joint (the G1's hands): cut the float32 chain, then cast the limb.
        import torch

        chain = pk.build_chain_from_urdf(open(robot.urdf_path, "rb").read())
        serial = pk.SerialChain(chain, robot.ee_link[name], parent).to(dtype=torch.float64)
    assert serial.get_joint_parameter_names() == [robot.joint_names[i] for i in idx]
    neutral_links = robot.fk(robot.neutral[None], base_pose_root[None])[0]
    w_t_base = neutral_links[robot.link_names.index(parent)]
    base_t_w = np.linalg.inv(w_t_base)
    target_base = target @ base_t_w[:3, :3].T + base_t_w[:3, 3]
    return e, idx, target, target_base, serial


def _errors(serial64, q_limb: np.ndarray, target_base: np.ndarray) -> np.ndarray:
    """Reference position error (m): float64 pk FK of the limb joints against the target."""
    import torch

    with torch.no_grad():
        m = serial64.forward_kinematics(torch.as_tensor(q_limb, dtype=torch.float64))
    return np.linalg.norm(m.get_matrix().numpy()[:, :3, 3] - target_base, axis=1)


def _ik_records(robot, urdf, chain64, base_pose_root, batches) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import jax_dataclasses as jdc
    import pytorch_kinematics as pk
    import torch

    from afford_jax._jit import CPU_OPTIONS
    from afford_jax.robot import IK_DAMPING, IK_MAX_STEP, solve_ik

    # Zero contact offsets: both solvers aim at the contact link's origin.
    arrays = jdc.replace(robot.arrays, ee_offset=np.zeros_like(robot.arrays.ee_offset))
    kernel = jax.jit(  # the static options bound; compiled as solve_ik's top-level call is
        lambda *a: solve_ik(*a, max_iters=_ITERS, early_exit=True, restarts=_RESTARTS),
        compiler_options=CPU_OPTIONS,
    )
    chain32 = pk.build_chain_from_urdf(urdf).to(dtype=torch.float32)
    out = []
    for name in _LIMBS:
        for b in batches:
            e, idx, target, target_base, serial64 = _limb_problem(
                robot, chain64, base_pose_root, name, b, seed=10 + b
            )
            f32 = np.float32
            args = (
                arrays,
                jnp.asarray(np.tile(robot.neutral, (b, 1)), f32),
                jnp.full((b,), e, jnp.int32),
                jnp.asarray(target, f32),
                jnp.asarray(np.tile(base_pose_root, (b, 1)), f32),
                jnp.asarray(_TOL, f32),
                jnp.asarray(IK_DAMPING, f32),  # robot.ik's defaults
                jnp.asarray(IK_MAX_STEP, f32),
            )
            compiled, ours_all = {}, []
            for pace in _PACES:
                compiled[pace], compile_s, res = compile_warm(kernel, *args, jnp.asarray(pace, f32))
                err = _errors(serial64, np.asarray(res.q, np.float64)[:, idx], target_base)
                ours_all.append(
                    {
                        "benchmark": "ik",
                        "impl": "afford_jax",
                        "batch": b,
                        "limb": name,
                        "per_s": None,  # from the alternating rounds below
                        "success": float(np.mean(err <= _TOL)),
                        "compile_s": compile_s,
                        "run_s": None,
                        "err_p50_mm": float(np.percentile(err, 50) * 1e3),
                        "err_p99_mm": float(np.percentile(err, 99) * 1e3),
                        "restarts": _RESTARTS,
                        "pace": pace,
                    }
                )
            # Baseline: same targets, same start, same tolerance and iteration budget.
            n = min(b, _PK_IK_MAX)
            serial32 = pk.SerialChain(chain32, robot.ee_link[name], serial64._root.name)
            lim = torch.tensor(
                np.stack([robot.lower[idx], robot.upper[idx]], 1), dtype=torch.float32
            )
            q0 = torch.tensor(robot.neutral[idx], dtype=torch.float32)[None]
            tgt = torch.tensor(target_base[:n], dtype=torch.float32)
            poses = pk.Transform3d(pos=tgt, dtype=torch.float32)

            def solve(poses=poses, serial32=serial32, lim=lim, q0=q0):
                ik = pk.PseudoInverseIK(
                    serial32,
                    pos_tolerance=_TOL,
                    rot_tolerance=1e9,
                    retry_configs=q0,
                    joint_limits=lim,
                    max_iterations=_ITERS,
                    orientation_weight=0.0,
                    early_stopping_no_improvement=None,
                    clamp_to_limits=True,
                    enforce_joint_limits=False,
                )
                return ik.solve(poses)

            # Ours (both paces) and the baseline timed in alternating rounds.
            timed, sol, threads = _against_pk(
                compiled, solve, 1 if n >= 64 else 3, rounds=_IK_ROUNDS, min_time=_IK_ROUNDS * 0.2
            )
            pk_s = timed["pk"][0]
            for ours in ours_all:
                ours["run_s"] = timed[ours["pace"]][0]
                ours["per_s"] = b / ours["run_s"]
            q_pk = sol.solutions[:, 0].numpy().astype(np.float64)
            err_pk = _errors(serial64, q_pk, target_base[:n])
            base = {
                "benchmark": "ik",
                "impl": "pytorch_kinematics",
                "batch": b,
                "limb": name,
                "per_s": n / pk_s,
                "success": float(np.mean(err_pk <= _TOL)),
                "compile_s": 0.0,
                "run_s": pk_s,
                "torch_threads": threads,
                "err_p50_mm": float(np.percentile(err_pk, 50) * 1e3),
                "err_p99_mm": float(np.percentile(err_pk, 99) * 1e3),
            }
            if n < b:
                base["subset"] = n  # timed and scored on the first n lanes of the same targets
            for ours in ours_all:
                ours["speedup_vs_pk"] = ours["per_s"] / base["per_s"]
            out += [*ours_all, base]
    return out


def run(quick: bool, robot: str = "armar4") -> list[dict]:
    import torch

    torch.set_num_threads(os.cpu_count() or 1)
    t0 = time.perf_counter()
    robot, urdf, chain32, chain64 = _load(robot)
    base_pose_root = _urdf_root(robot, chain64)
    batches = (1, 64) if quick else (1, 64, 1024, 16384)
    records = _fk_records(robot, chain32, base_pose_root, batches)
    records += _ik_records(robot, urdf, chain64, base_pose_root, batches)
    load = os.getloadavg()[0]
    for r in records:
        r["load1"] = round(load, 2)
    records[-1]["suite_s"] = time.perf_counter() - t0
    return records
