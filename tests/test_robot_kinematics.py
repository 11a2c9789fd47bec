"""Robot model, FK and IK against pytorch-kinematics (the trusted reference)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import afford_jax  # noqa: F401  (compilation cache)
from afford_jax.robot import EE_NAMES, Robot, parse_urdf


def _random_q(robot, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.lower, robot.upper, (n, robot.n_q))


def test_fk_matches_pytorch_kinematics(robot, pk_chain):
    q = _random_q(robot, 8, 0)
    names = pk_chain.get_joint_parameter_names()
    order = [robot.joint_names.index(n) for n in names]
    ref = pk_chain.forward_kinematics(torch.tensor(q[:, order]))
    root_ref = ref[robot.root_link].get_matrix().numpy()[0]
    from afford_jax import _quat

    root = np.concatenate([root_ref[:3, 3], _quat.from_matrix(root_ref[:3, :3])])
    ours = robot.fk(q, np.tile(root, (8, 1)))
    for i, link in enumerate(robot.link_names):
        want = ref[link].get_matrix().numpy()
        # float32 kernels: ~1e-7 relative error over ~1.5 m of chain stays well under 1e-5 m.
        np.testing.assert_allclose(ours[:, i, :3, 3], want[:, :3, 3], atol=1e-5)


def test_float32_sincos_matches_libm_and_differentiates_as_sin_and_cos():
    import jax
    import jax.numpy as jnp

    from afford_jax.robot._transforms import sincos

    x = np.concatenate(
        [np.linspace(-40.0, 40.0, 400_001), np.linspace(-1e3, 1e3, 20_001), [0.0, -0.0, -np.pi]]
    )
    s, c = (np.asarray(v, np.float64) for v in jax.jit(sincos)(jnp.asarray(x, jnp.float32)))
    x32 = x.astype(np.float32).astype(np.float64)  # the float32 argument the kernel sees
    # 2 ulp of 1.0 in float32; libm's own float32 sin is within 0.5 ulp.
    np.testing.assert_allclose(s, np.sin(x32), atol=2.4e-7, rtol=0)
    np.testing.assert_allclose(c, np.cos(x32), atol=2.4e-7, rtol=0)
    bad = jax.jit(sincos)(jnp.array([np.nan, np.inf, -np.inf], jnp.float32))
    assert np.isnan(np.asarray(bad)).all()
    # Past |x| = 8192 the phase is lost, but the pair stays on the unit circle.
    huge = jnp.array([8191.0, 1e5, -3e7, 1e9, 3e38], jnp.float32)
    hs, hc = (np.asarray(v, np.float64) for v in jax.jit(sincos)(huge))
    np.testing.assert_allclose(hs**2 + hc**2, 1.0, atol=1e-6)
    g = jax.vmap(jax.grad(lambda t: sincos(t)[0] + 2.0 * sincos(t)[1]))(
        jnp.asarray(x[:50:7], jnp.float32)
    )
    np.testing.assert_allclose(g, np.cos(x32[:50:7]) - 2.0 * np.sin(x32[:50:7]), atol=1e-6)
    with jax.enable_x64(True):  # other dtypes: jnp.sin / jnp.cos
        s64, c64 = sincos(jnp.asarray(x[:1000], jnp.float64))
        assert s64.dtype == jnp.float64
        np.testing.assert_allclose(s64, np.sin(x[:1000]), atol=1e-15)
        np.testing.assert_allclose(c64, np.cos(x[:1000]), atol=1e-15)


def test_ik_reaches_fk_targets(robot):
    n = 64
    rng = np.random.default_rng(1)
    ee = rng.integers(0, 4, n)
    q_goal = np.tile(robot.neutral, (n, 1))
    for k, name in enumerate(EE_NAMES):
        idx = robot.limb_joints[name]
        m = ee == k
        # Moderate perturbations of the neutral pose: reachable and within limits.
        q_goal[np.ix_(m, idx)] = np.clip(
            robot.neutral[idx] + rng.normal(0, 0.2, (m.sum(), len(idx))),
            robot.lower[idx],
            robot.upper[idx],
        )
    root = np.tile(robot.root_pose([0, 0, robot.neutral_root_height], 0.0), (n, 1))
    targets = robot.contact_points(q_goal, root)[np.arange(n), ee]
    res = robot.ik(
        np.tile(robot.neutral, (n, 1)), [EE_NAMES[e] for e in ee], targets, root, max_iters=64
    )
    assert res.converged.mean() >= 0.9
    assert np.all(res.q >= robot.lower - 1e-6) and np.all(res.q <= robot.upper + 1e-6)
    got = robot.contact_points(res.q, root)[np.arange(n), ee]
    ok = res.converged
    # Converged lanes: FK of the returned joints is within the 1 mm tolerance (+ float32 slack).
    assert np.all(np.linalg.norm(got[ok] - targets[ok], axis=1) <= 1e-3 + 1e-5)


@pytest.mark.slow
def test_ik_restarts_recover_lanes_and_stay_true_solutions(robot, pk_chain):
    from afford_jax.robot._cli import fk_targets

    n = 1024
    ee, targets, root = fk_targets(robot, n, seed=21)  # FK of random limb poses: reachable
    q0 = np.tile(robot.neutral, (n, 1))
    names = [EE_NAMES[e] for e in ee]
    plain = robot.ik(q0, names, targets, root, max_iters=32)
    more = robot.ik(q0, names, targets, root, max_iters=32, restarts=3)
    assert more.converged.sum() > plain.converged.sum()
    assert np.all(more.converged >= plain.converged)  # a restart never loses a solution
    same = plain.converged
    np.testing.assert_array_equal(more.q[same], plain.q[same])
    assert np.all(more.q >= robot.lower - 1e-6) and np.all(more.q <= robot.upper + 1e-6)
    # The reference: float64 pytorch-kinematics FK of the returned joints reaches the targets.
    from scipy.spatial.transform import Rotation

    new = np.flatnonzero(more.converged & ~plain.converged)
    order = [robot.joint_names.index(j) for j in pk_chain.get_joint_parameter_names()]
    ref = pk_chain.forward_kinematics(torch.tensor(more.q[new][:, order]))
    for j, i in enumerate(new):
        base_t_root = ref[robot.root_link].get_matrix().numpy()[j]
        base_t_ee = ref[robot.ee_link[names[i]]].get_matrix().numpy()[j]
        root_t_ee = np.linalg.inv(base_t_root) @ base_t_ee
        p_root = root_t_ee[:3, :3] @ robot.arrays.ee_offset[ee[i]] + root_t_ee[:3, 3]
        world_r = Rotation.from_quat(root[i, [4, 5, 6, 3]]).as_matrix()  # (w, x, y, z) -> scipy
        p_world = world_r @ p_root + root[i, :3]
        assert np.linalg.norm(p_world - targets[i]) <= 1e-3 + 2e-5
    with pytest.raises(ValueError, match="restarts"):
        robot.ik(q0[:1], names[:1], targets[:1], root[:1], restarts=-1)


@pytest.mark.slow
def test_ik_queue_answer_does_not_depend_on_the_schedule(robot):
    """A lane's answer is the same wherever the queue schedules it (order, neighbours, batch)."""
    from afford_jax.robot._cli import fk_targets

    n = 1536
    ee, targets, root = fk_targets(robot, n, seed=23)
    targets[5::97] = np.nan  # masked lanes take no slot
    targets[7::61] += np.array([0.0, 0.0, 3.0])  # unreachable: every restart runs
    q0 = np.tile(robot.neutral, (n, 1))
    names = np.array([EE_NAMES[e] for e in ee])
    kw = dict(max_iters=32, restarts=2, pace=8.0)
    ref = robot.ik(q0, list(names), targets, root, **kw)
    perm = np.random.default_rng(3).permutation(n)
    shuffled = robot.ik(q0[perm], list(names[perm]), targets[perm], root[perm], **kw)
    np.testing.assert_array_equal(shuffled.q, ref.q[perm])
    np.testing.assert_array_equal(shuffled.err, ref.err[perm])
    np.testing.assert_array_equal(shuffled.converged, ref.converged[perm])
    # The first 600 lanes alone: a smaller queue, other neighbours, the same answers.
    part = robot.ik(q0[:600], list(names[:600]), targets[:600], root[:600], **kw)
    np.testing.assert_array_equal(part.q, ref.q[:600])
    np.testing.assert_array_equal(part.converged, ref.converged[:600])
    assert not np.any(ref.converged[5::97]) and np.all(np.isinf(ref.err[5::97]))
    assert not np.any(ref.converged[7::61])
    assert ref.converged.mean() > 0.9


@pytest.mark.slow
def test_ik_stragglers_take_the_same_steps_as_one_batch(robot):
    """``stragglers``: the lanes still iterating after the first steps go on in small buffers
    and end exactly where the one-batch loop leaves them."""
    import jax
    import jax.numpy as jnp

    from afford_jax.robot import limb_chains, solve_limb_chains
    from afford_jax.robot._cli import fk_targets
    from afford_jax.robot._transforms import matvec_transposed, pose_to_rt

    n = 400  # below the queue's batch size: the reference is the plain loop
    ee, targets, root = fk_targets(robot, n, seed=31)
    targets[3::41] = np.nan  # masked lanes
    targets[9::23] += np.array([0.0, 0.0, 3.0])  # unreachable: they run until pace stops them

    @jax.jit
    def solve(chains, targets, root):
        world_r_root, world_t_root = pose_to_rt(root.T)
        local = matvec_transposed(world_r_root, targets.T - world_t_root).T
        return [
            solve_limb_chains(chains, local, 1e-3, 0.02, pace=8.0, max_iters=it, stragglers=s)
            for it, s in [(24, 0), (24, 16), (24, 32), (2, 0)]
        ]

    chains = limb_chains(robot.arrays, np.tile(robot.neutral, (n, 1)), ee)
    args = (chains, jnp.asarray(targets, jnp.float32), jnp.asarray(root, jnp.float32))
    plain, staged, wider, two = jax.device_get(solve(*args))
    for got in (staged, wider):
        for a, b in zip(got, plain, strict=True):
            np.testing.assert_array_equal(a, b)
    # Many lanes were still iterating after the shared steps: several buffers of 16 ran.
    assert n - two[2].sum() > 4 * 16
    assert plain[2].mean() > 0.8 and not plain[2][9::23].any() and not plain[2][3::41].any()


@pytest.mark.slow
def test_ik_pace_gives_up_on_lanes_that_cannot_converge(robot):
    from afford_jax.robot._cli import fk_targets

    n = 1024
    ee, targets, root = fk_targets(robot, n, seed=22)  # reachable targets
    # Far targets (3 m off) that no limb reaches: these must be given up on.
    targets[::8] += np.array([0.0, 0.0, 3.0])
    q0 = np.tile(robot.neutral, (n, 1))
    names = [EE_NAMES[e] for e in ee]
    plain = robot.ik(q0, names, targets, root, max_iters=64)
    paced = robot.ik(q0, names, targets, root, max_iters=64, pace=8.0)
    # Lanes the rule does not stop follow the same iterations: same joints, same outcome.
    ok = paced.converged
    assert np.all(plain.converged[ok])
    np.testing.assert_array_equal(paced.q[ok], plain.q[ok])
    # Lanes whose progress picks up late are lost: few on ARMAR-4 (16 of 1024 here).
    lost = np.flatnonzero(plain.converged & ~paced.converged)
    assert len(lost) <= 0.02 * n
    # The unreachable lanes stop with a different (earlier) state than the full budget gives.
    far = np.arange(0, n, 8)
    assert not np.any(paced.converged[far])
    assert np.mean(np.any(paced.q[far] != plain.q[far], axis=1)) > 0.5
    with pytest.raises(ValueError, match="pace"):
        robot.ik(q0[:1], names[:1], targets[:1], root[:1], pace=-1.0)


@pytest.mark.slow
def test_ik_active_set_converges_where_the_clamped_step_stalls(robot):
    """Joints held at a limit leave the step: more lanes converge in a short budget, limits hold."""
    from afford_jax.robot._cli import fk_targets

    n = 1024
    ee, targets, root = fk_targets(robot, n, seed=3)  # reachable targets
    q0 = np.tile(robot.neutral, (n, 1))
    names = [EE_NAMES[e] for e in ee]
    clamped = robot.ik(q0, names, targets, root, max_iters=24, active_set=False)
    active = robot.ik(q0, names, targets, root, max_iters=24)
    # ARMAR-4 here: 908 of 1024 converge with the clamped step, 1014 with the active set.
    assert active.converged.sum() >= clamped.converged.sum() + 0.05 * n
    for res in (clamped, active):
        assert np.all(res.q >= robot.lower - 1e-6) and np.all(res.q <= robot.upper + 1e-6)
        assert np.all(res.err[res.converged] <= 1e-3)


def test_ik_bad_targets(robot):
    root = np.tile(robot.root_pose([0, 0, robot.neutral_root_height], 0.0), (3, 1))
    targets = np.array([[np.nan, 0, 0], [np.inf, 0, 0], [10.0, 0, 0]])
    res = robot.ik(np.tile(robot.neutral, (3, 1)), ["LH", "RH", "LF"], targets, root)
    assert not res.converged.any()
    assert np.all(np.isfinite(res.q))
    assert np.isinf(res.err[0]) and np.isinf(res.err[1]) and np.isfinite(res.err[2])
    empty = robot.ik(np.zeros((0, robot.n_q)), [], np.zeros((0, 3)), np.zeros((0, 7)))
    assert empty.q.shape == (0, robot.n_q)


def test_bad_urdf_and_profile(tmp_path):
    with pytest.raises(ValueError, match="does not parse"):
        parse_urdf(b"<robot><link name='a'>")
    prof = (
        (Robot.load("armar4").profile.source)
        .read_text()
        .replace("link: arml_wri2", "link: no_such_link")
    )
    p = tmp_path / "bad.yaml"
    p.write_text(prof)
    with pytest.raises(ValueError, match="available"):
        Robot.load(p)
    with pytest.raises(ValueError, match="unknown end effector"):
        Robot.load("armar4").ee_index(["XX"])


@pytest.mark.slow
def test_ik_chain_point_matches_batch_last_chain_on_oblique_and_prismatic_joints():
    """The iteration's chain (segments moved into joint frames whose z is the joint axis) against
    the batch-last reference chain of :mod:`afford_jax.robot._chain`, on random chains with oblique
    axes, coordinate axes, prismatic joints and padding."""
    import jax.numpy as jnp
    from scipy.spatial.transform import Rotation

    from afford_jax.robot._chain import ChainJoints, chain_forward
    from afford_jax.robot._ik import _chain_point, chains_from_segments

    rng = np.random.default_rng(3)
    b, L = 64, 5
    g_r = Rotation.random(b * (L + 1), random_state=4).as_matrix().reshape(b, L + 1, 3, 3)
    g_t = rng.normal(0, 0.3, (b, L + 1, 3))
    axis = rng.normal(size=(b, L, 3))
    axis[:, 1] = np.eye(3)[rng.integers(0, 3, b)] * rng.choice([-1, 1], (b, 1))  # coordinate axes
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    jtype = rng.choice([1, 1, 2], (b, L))
    jtype[:, -1] = np.where(rng.random(b) < 0.5, 0, jtype[:, -1])  # padding joints
    axis[jtype == 0] = [0.0, 0.0, 1.0]
    g_r[:, -1][jtype[:, -1] == 0] = np.eye(3)
    g_t[:, -1][jtype[:, -1] == 0] = 0.0
    qc = rng.uniform(-2, 2, (b, L))
    f = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    # batch-last tables, the layout of afford_jax.robot._chain
    g_r_bl = f(np.transpose(g_r, (2, 3, 1, 0)))
    g_t_bl = f(np.transpose(g_t, (2, 1, 0)))
    axis_bl = f(np.transpose(axis, (2, 1, 0)))
    jtype_bl = jnp.asarray(jtype.T, jnp.int32)
    zeros = jnp.zeros((L, b), jnp.float32)
    joints = ChainJoints(
        slot=jnp.zeros((L, b), jnp.int32), q=zeros, axis=axis_bl, jtype=jtype_bl, lower=zeros,
        upper=zeros,
    )  # fmt: skip
    chains = chains_from_segments(g_r_bl, g_t_bl, joints)
    p, jac = _chain_point(chains.tables().chain, f(qc))
    p_ref, jac_ref = chain_forward(g_r_bl, g_t_bl, axis_bl, jtype_bl, f(qc.T))
    np.testing.assert_allclose(np.asarray(p), np.asarray(p_ref).T, atol=2e-5)
    np.testing.assert_allclose(
        np.asarray(jac), np.transpose(np.asarray(jac_ref), (2, 1, 0)), atol=2e-5
    )
    assert np.all(np.asarray(jac)[jtype == 0] == 0)
