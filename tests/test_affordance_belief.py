"""Dempster-Shafer belief values against a generic set-based reference implementation."""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from afford_jax.affordance import expectation
from afford_jax.affordance._belief import (
    conjunction,
    dempster,
    masses,
    soft_threshold,
    support_evidence,
    threshold_evidence,
)

T, F = "T", "F"
FOCAL = [frozenset({T}), frozenset({F}), frozenset({T, F})]


def _as_sets(m):
    return dict(zip(FOCAL, m, strict=False))


def _dempster_sets(m1, m2):
    """Dempster's rule on arbitrary focal sets (textbook definition)."""
    out: dict = {}
    conflict = 0.0
    for (a, wa), (b, wb) in itertools.product(_as_sets(m1).items(), _as_sets(m2).items()):
        inter = a & b
        if inter:
            out[inter] = out.get(inter, 0.0) + wa * wb
        else:
            conflict += wa * wb
    return np.array([out.get(s, 0.0) / (1.0 - conflict) for s in FOCAL])


def _conjunction_sets(m1, m2):
    """Bel/Pl of 'A and B' on the product frame of two independent propositions."""
    target = {(T, T)}
    bel = pl = 0.0
    for (a, wa), (b, wb) in itertools.product(_as_sets(m1).items(), _as_sets(m2).items()):
        prod = set(itertools.product(a, b))
        if prod <= target:
            bel += wa * wb
        if prod & target:
            pl += wa * wb
    return np.array([bel, 1.0 - pl, pl - bel])


def _random_masses(rng, n):
    return rng.dirichlet([0.7, 0.7, 0.7], size=n)


def test_dempster_matches_set_reference():
    rng = np.random.default_rng(0)
    a, b = _random_masses(rng, 64), _random_masses(rng, 64)
    got = np.asarray(dempster(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32)))
    ref = np.stack([_dempster_sets(x, y) for x, y in zip(a, b, strict=False)])
    # float32 arithmetic on values in [0, 1] with one division by (1 - conflict) >= ~0.1
    np.testing.assert_allclose(got, ref, atol=2e-6)


def test_conjunction_matches_product_frame_reference():
    rng = np.random.default_rng(1)
    a, b = _random_masses(rng, 64), _random_masses(rng, 64)
    got = np.asarray(conjunction(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32)))
    ref = np.stack([_conjunction_sets(x, y) for x, y in zip(a, b, strict=False)])
    # float32 products of numbers in [0, 1]
    np.testing.assert_allclose(got, ref, atol=1e-6)


def test_expectation_is_pignistic():
    rng = np.random.default_rng(2)
    m = _random_masses(rng, 32)
    # pignistic transform of the frame {T, F}: m(T) + m({T, F}) / 2; float32 rounding
    np.testing.assert_allclose(
        np.asarray(expectation(jnp.asarray(m, jnp.float32))), m[:, 0] + m[:, 2] / 2, atol=1e-6
    )


def test_total_conflict_is_vacuous():
    got = np.asarray(dempster(jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0])))
    np.testing.assert_array_equal(got, [0.0, 0.0, 1.0])


def test_threshold_evidence_expectation_is_linear():
    q = jnp.linspace(-1.0, 2.0, 31)
    c = 0.8
    e = np.asarray(expectation(threshold_evidence(q, 0.0, 1.0, c)))
    s = np.clip(np.asarray(q), 0, 1)
    # closed form E = (1 - c)/2 + c s derived in _belief.py; float32 rounding
    np.testing.assert_allclose(e, (1 - c) / 2 + c * s, atol=1e-6)


bad_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([0.0, -0.0, 1e-30, -1e30, 1e30]),
)


@settings(deadline=None, max_examples=60)
@given(q=bad_floats, lo=bad_floats, hi=bad_floats, c=bad_floats)
def test_evidence_never_nan(q, lo, hi, c):
    for fn in (threshold_evidence, support_evidence):
        m = np.asarray(fn(jnp.float32(q), jnp.float32(lo), jnp.float32(hi), jnp.float32(c)))
        if np.isfinite(lo) and np.isfinite(hi) and np.isfinite(c):
            assert np.all(np.isfinite(m))
            # masses sum to one up to float32 rounding
            assert abs(m.sum() - 1.0) < 1e-6
        e = float(expectation(jnp.asarray(m)))
        assert 0.0 <= e <= 1.0


@pytest.mark.parametrize("shape", [(), (1,), (3, 1, 2)])
def test_batch_shapes_and_sum(shape):
    rng = np.random.default_rng(3)
    a = jnp.asarray(rng.dirichlet([1, 1, 1], size=shape), jnp.float32)
    b = jnp.asarray(rng.dirichlet([1, 1, 1], size=shape), jnp.float32)
    for fn in (dempster, conjunction):
        m = fn(a, b)
        assert m.shape == (*shape, 3)
        # float32 rounding of a few products
        np.testing.assert_allclose(np.asarray(m.sum(-1)), 1.0, atol=1e-6)
        assert np.all(np.asarray(m) >= 0)


def test_gradients_finite_at_degenerate_points():
    def f(q, lo, hi):
        a = threshold_evidence(q, lo, hi, 0.9)
        b = support_evidence(q, lo, hi, 0.9)
        return expectation(conjunction(dempster(a, b), masses(jnp.float32(1.0), jnp.float32(0.0))))

    for args in [(0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (jnp.nan, 0.0, 1.0), (1.0, 0.0, 1.0)]:
        g = jax.grad(f, argnums=(0, 1, 2))(*map(jnp.float32, args))
        assert all(np.isfinite(np.asarray(x)) for x in g)


def test_soft_threshold_reversed_band():
    s = np.asarray(soft_threshold(jnp.array([0.0, 0.02, 0.05]), 0.03, 0.01))
    np.testing.assert_array_equal(s, [1.0, 0.5, 0.0])
