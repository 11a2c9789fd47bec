"""Robot kernels against references: float64 FK and Jacobians against pytorch-kinematics,
IK gradients against finite differences, large-batch lanes against batch 1, no retracing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import torch

import afford_jax  # noqa: F401  (compilation cache)
from afford_jax import _quat
from afford_jax.robot import (
    EE_NAMES,
    Robot,
    build_arrays,
    contact_points,
    fk_links,
    limb_jacobian,
    parse_urdf,
    solve_ik,
)
from afford_jax.robot._cli import fk_targets
from afford_jax.robot._ik import _solve_ik


@pytest.fixture(scope="module")
def arrays64(robot):
    # Built in float64 from the URDF: casting the float32 arrays up would keep their round-off.
    return build_arrays(parse_urdf(robot.urdf_path), robot.profile, np.float64)[0]


def _pk_order(robot, chain):
    return [robot.joint_names.index(n) for n in chain.get_joint_parameter_names()]


def _urdf_root(robot, chain):
    """Root pose (7,) that puts our world frame on the URDF base (pytorch-kinematics' frame)."""
    t = chain.forward_kinematics(torch.zeros(1, robot.n_q, dtype=torch.float64))
    m = t[robot.root_link].get_matrix().numpy()[0]
    return np.concatenate([m[:3, 3], _quat.from_matrix(m[:3, :3])])


def _pk_contacts(robot, chain, q):
    """Reference contact points (B, 4, 3), float64, URDF base frame."""
    ref = chain.forward_kinematics(torch.tensor(q[:, _pk_order(robot, chain)]))
    out = []
    for ee in EE_NAMES:
        m = ref[robot.ee_link[ee]].get_matrix().numpy()
        out.append(m[:, :3, 3] + m[:, :3, :3] @ robot.ee_offset[ee])
    return np.stack(out, 1)


def _random_q(robot, n, seed):
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, (n, robot.n_q))


def test_fk_float64_matches_pytorch_kinematics(robot, pk_chain, arrays64):
    q = _random_q(robot, 16, 3)
    root = np.tile(_urdf_root(robot, pk_chain), (16, 1))
    ref = pk_chain.forward_kinematics(torch.tensor(q[:, _pk_order(robot, pk_chain)]))
    with jax.enable_x64(True):
        arrays = arrays64
        links = np.asarray(fk_links(arrays, q, root))
        pts = np.asarray(contact_points(arrays, q, root))
    assert links.dtype == np.float64
    for i, link in enumerate(robot.link_names):
        want = ref[link].get_matrix().numpy()
        # pytorch-kinematics parses URDF numbers into float32 before .to(float64), so the
        # reference carries ~4e-8 of round-off; 1e-6 is that plus margin, 10x inside 1e-5 m.
        np.testing.assert_allclose(links[:, i], want, atol=1e-6)
    np.testing.assert_allclose(pts, _pk_contacts(robot, pk_chain, q), atol=1e-6)


def test_limb_jacobian_matches_finite_differences_of_pk(robot, pk_chain, arrays64):
    n = 4
    q = _random_q(robot, n, 4)
    root = np.tile(_urdf_root(robot, pk_chain), (n, 1))
    h = 1e-6
    for e, ee in enumerate(EE_NAMES):
        idx = robot.limb_joints[ee]
        with jax.enable_x64(True):
            p, jac = limb_jacobian(arrays64, q, root, np.full(n, e))
        p, jac = np.asarray(p), np.asarray(jac)
        np.testing.assert_allclose(p, _pk_contacts(robot, pk_chain, q)[:, e], atol=1e-6)
        for k, qi in enumerate(idx):
            dq = np.zeros(robot.n_q)
            dq[qi] = h
            fd = (
                _pk_contacts(robot, pk_chain, q + dq)[:, e]
                - _pk_contacts(robot, pk_chain, q - dq)[:, e]
            ) / (2 * h)
            # Central differences in float64 (truncation ~h², round-off ~1e-10) of a reference whose
            # geometry carries float32 round-off (~1e-7 relative): 1e-6 m/rad.
            np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-6)
        assert np.all(jac[:, :, len(idx) :] == 0)  # padded columns


@pytest.mark.slow
def test_ik_residual_gradient_matches_finite_differences(robot, arrays64):
    # An arm target 1.5 m in front of the shoulder: unreachable, so the residual is ~0.8 m.
    root = robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0)
    base = robot.contact_points(robot.neutral[None], root[None])[0, 0] + np.array([1.5, 0.2, 0.3])
    with jax.enable_x64(True):
        arrays = arrays64
        q0 = jnp.asarray(robot.neutral[None])
        ee = jnp.zeros(1, jnp.int32)
        r7 = jnp.asarray(root[None])

        def residual(t):
            res = solve_ik(
                arrays, q0, ee, t[None], r7, 1e-3, 0.05, 0.2, max_iters=32, early_exit=False
            )
            return res.err[0]

        t0 = jnp.asarray(base)
        g = np.asarray(jax.grad(residual)(t0))
        r0 = float(residual(t0))
        h = 1e-5
        fd = np.array(
            [
                (float(residual(t0 + h * np.eye(3)[i])) - float(residual(t0 - h * np.eye(3)[i])))
                / (2 * h)
                for i in range(3)
            ]
        )
    assert r0 > 0.3
    # float64, h = 1e-5 on a smooth 32-step map: central differences good to ~1e-6.
    np.testing.assert_allclose(g, fd, atol=1e-5)
    # Near the closest point the residual grows along the miss direction: |grad| is about 1.
    assert 0.5 < np.linalg.norm(g) < 1.5


def test_ik_does_not_recompile_for_new_values_or_thresholds(robot):
    rng = np.random.default_rng(5)
    n = 32
    root = np.tile(robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0), (n, 1))
    ee = rng.integers(0, 4, n)
    q0 = np.tile(robot.neutral, (n, 1))
    targets = robot.contact_points(q0, root)[np.arange(n), ee] + rng.normal(0, 0.05, (n, 3))
    solve_ik(robot.arrays, q0, ee, targets, root, 1e-3, 0.02, 0.3, max_iters=16)
    before = _solve_ik.top._cache_size()  # top-level calls run the optioned executable
    for tol, damping, step in ((2e-3, 0.05, 0.2), (5e-4, 0.01, 0.4)):
        q0 = q0 + rng.normal(0, 0.01, q0.shape)
        targets = targets + rng.normal(0, 0.01, targets.shape)
        jax.block_until_ready(
            solve_ik(robot.arrays, q0, ee, targets, root, tol, damping, step, max_iters=16)
        )
    assert _solve_ik.top._cache_size() == before


@pytest.mark.slow
def test_batch_4096_lanes_agree_with_batch_1(robot):
    # Regression: XLA CPU (jaxlib 0.10.2) miscompiled broadcast-multiply-reduce at large batch.
    n = 4096
    rng = np.random.default_rng(6)
    q = _random_q(robot, n, 7)
    root = np.tile(robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0), (n, 1))
    root[:, :3] += rng.normal(0, 0.5, (n, 3))
    big = np.asarray(contact_points(robot.arrays, q, root))
    lanes = rng.choice(n, 12, replace=False)
    for i in lanes:
        one = np.asarray(contact_points(robot.arrays, q[i : i + 1], root[i : i + 1]))
        # float32, identical arithmetic per lane: differences stay at round-off (< 1e-5 m).
        np.testing.assert_allclose(big[i], one[0], atol=1e-5)

    ee, targets, root = fk_targets(robot, n, seed=8)  # reachable: FK of random limb poses
    q0 = np.tile(robot.neutral, (n, 1))
    res = solve_ik(robot.arrays, q0, ee, targets, root, max_iters=64)
    res_q, res_err = np.asarray(res.q), np.asarray(res.err)
    assert res.converged.mean() > 0.8
    # Lanes that needed the whole budget ran through the compacted tail of a large batch.
    tail = np.flatnonzero(~np.asarray(res.converged))[:4]
    assert len(tail) > 0
    for i in np.concatenate([lanes, tail]):
        one = solve_ik(
            robot.arrays,
            q0[i : i + 1],
            ee[i : i + 1],
            targets[i : i + 1],
            root[i : i + 1],
            max_iters=64,
        )
        # Same iteration per lane; float32 round-off may differ by vectorisation, no more.
        np.testing.assert_allclose(res_q[i], np.asarray(one.q)[0], atol=1e-4)
        np.testing.assert_allclose(res_err[i], np.asarray(one.err)[0], atol=1e-5)


@pytest.mark.slow
def test_fk_batch_16384_lanes_agree_with_batch_1(robot):
    # The FK kernels block the batch (lanes of 8, padded when B is not a multiple): every
    # lane of a large, odd-sized batch must match the same configuration run alone.
    n = 16384 + 3
    rng = np.random.default_rng(9)
    q = _random_q(robot, n, 10)
    root = np.tile(robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0), (n, 1))
    root[:, :3] += rng.normal(0, 0.5, (n, 3))
    links = np.asarray(fk_links(robot.arrays, q, root))
    pts = np.asarray(contact_points(robot.arrays, q, root))
    assert links.shape == (n, robot.arrays.n_links, 4, 4) and pts.shape == (n, 4, 3)
    np.testing.assert_array_equal(
        links[:, :, 3], np.tile([0.0, 0.0, 0.0, 1.0], (n, robot.arrays.n_links, 1))
    )
    ee = np.asarray(robot.arrays.ee_link)
    off = np.asarray(robot.arrays.ee_offset)
    for i in [0, 7, 8, n - 1, *rng.choice(n, 8, replace=False)]:
        one = np.asarray(fk_links(robot.arrays, q[i : i + 1], root[i : i + 1]))[0]
        # float32, identical arithmetic per lane: differences stay at round-off (< 1e-5 m).
        np.testing.assert_allclose(links[i], one, atol=1e-5)
        np.testing.assert_allclose(
            np.asarray(contact_points(robot.arrays, q[i : i + 1], root[i : i + 1]))[0],
            pts[i],
            atol=1e-5,
        )
        # contact points are the contact links' frames applied to the offsets
        want = one[ee, :3, 3] + np.einsum("eij,ej->ei", one[ee, :3, :3], off)
        np.testing.assert_allclose(pts[i], want, atol=1e-5)
    empty = np.asarray(fk_links(robot.arrays, np.zeros((0, robot.n_q)), np.zeros((0, 7))))
    assert empty.shape == (0, robot.arrays.n_links, 4, 4)


def test_unparseable_profile_is_a_clear_error(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: broken\nurdf: {armar: armar4\nroot_link: [unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        Robot.load(bad)
    listing = tmp_path / "list.yaml"
    listing.write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="mapping at the top level"):
        Robot.load(listing)
    with pytest.raises(ValueError, match=r"available: \[.*'armar4'.*'talos'"):
        Robot.load("no_such_robot")
