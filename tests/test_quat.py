"""afford_jax._quat: the quaternion helpers agree with each other, with scipy, and between numpy
and JAX (the reference planner rotates with the kernel's function in float32 numpy)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from afford_jax import _quat


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("seed", range(3))
def test_matrix_rotate_multiply_conjugate_agree_with_scipy(seed):
    rng = np.random.default_rng(seed)
    a, b = _unit(rng, 50), _unit(rng, 50)
    v = rng.normal(size=(50, 3))
    ref = Rotation.from_quat(np.roll(a, -1, axis=1))  # scipy: (x, y, z, w)
    np.testing.assert_allclose(_quat.to_matrix(a), ref.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(
        np.moveaxis(_quat.to_matrix_bl(a.T), (0, 1), (-2, -1)), ref.as_matrix(), atol=1e-12
    )
    for i in range(5):
        np.testing.assert_allclose(_quat.rotate(a[i], v), ref[i].apply(v), atol=1e-12)
    ab = _quat.multiply(a, b)
    np.testing.assert_allclose(
        _quat.to_matrix(ab), _quat.to_matrix(a) @ _quat.to_matrix(b), atol=1e-12
    )
    ident = _quat.multiply(a, _quat.conjugate(a))
    np.testing.assert_allclose(np.abs(ident), np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-12)
    for i in range(10):
        q = _quat.from_matrix(_quat.to_matrix(a[i]))
        np.testing.assert_allclose(q, a[i] * np.sign(a[i, 0]), atol=1e-12)


def test_zero_quaternion_reads_as_identity():
    np.testing.assert_array_equal(_quat.to_matrix(np.zeros(4)), np.eye(3))
    np.testing.assert_array_equal(np.asarray(_quat.to_matrix(jnp.zeros(4))), np.eye(3))


def test_float32_numpy_rotation_is_the_jitted_one_to_rounding():
    rng = np.random.default_rng(3)
    for q in _unit(rng, 8).astype(np.float32):
        v = rng.normal(size=(40, 4, 3)).astype(np.float32)
        host = _quat.rotate(q, v)
        assert host.dtype == np.float32
        kernel = jax.jit(_quat.rotate)(jnp.asarray(q), jnp.asarray(v))
        np.testing.assert_allclose(host, np.asarray(kernel), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(
            _quat.rotate(_quat.conjugate(q), v),
            np.asarray(jax.jit(lambda q, v: _quat.rotate(_quat.conjugate(q), v))(q, v)),
            rtol=1e-6,
            atol=1e-6,
        )
