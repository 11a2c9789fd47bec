"""Dempster-Shafer belief values over the frame {affordance, no affordance}.

A belief value is a mass triple ``(m_true, m_false, m_unknown)`` on the last
axis, summing to one: mass on "the affordance exists", on "it does not", and on
the whole frame (ignorance). Every function here is a pure array function of
any leading batch shape, jittable, and safe on masked lanes: no division is
evaluated without a guard, so values and gradients stay finite.

Choices (the paper cites Kaiser et al. for the formalism but gives no formulas):

- Evidence from a scalar geometric property ``q`` (an angle, a margin, an
  area) is a *soft threshold*: ``s = clip((q - lo) / (hi - lo), 0, 1)`` and
  ``m_true = c s^2, m_false = c (1 - s)^2, m_unknown = 1 - m_true - m_false``
  with a certainty ``c`` in [0, 1]. Far from the band the evidence is decisive
  (up to ``c``); inside it ignorance grows, as in Kaiser et al.'s property
  belief functions. The pignistic expectation of this value is linear in ``s``:
  ``E = (1 - c) / 2 + c s``.
- Evidence that can only confirm (immobility assumed from size) puts its mass
  on ``true`` or on ignorance, never on ``false`` (:func:`support_evidence`).
- Two sources of evidence about the *same* proposition are fused by Dempster's
  rule (:func:`dempster`); a higher-level affordance that needs *all* of its
  constituents (Fig. 2 of the paper: support = platform graspability AND
  horizontal AND fixed) uses the conjunctive composition on belief intervals
  (:func:`conjunction`): ``Bel(A and B) = Bel(A) Bel(B)``,
  ``Pl(A and B) = Pl(A) Pl(B)``, i.e. independent propositions.
- The expected probability is the pignistic one, ``E = m_true + m_unknown / 2``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

# A mass triple whose conflict is total (Dempster's rule undefined) becomes vacuous.
_CONFLICT_EPS = 1e-12


def masses(m_true: jax.Array, m_false: jax.Array) -> jax.Array:
    """Stack a mass triple from ``m_true`` and ``m_false``; the rest is ignorance. Shape: (..., 3)."""
    m_true = jnp.clip(m_true, 0.0, 1.0)
    m_false = jnp.clip(m_false, 0.0, 1.0 - m_true)
    return jnp.stack([m_true, m_false, 1.0 - m_true - m_false], axis=-1)


def vacuous(shape: tuple[int, ...] = ()) -> jax.Array:
    """Total ignorance (0, 0, 1). Shape: (*shape, 3)."""
    return jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], jnp.float32), (*shape, 3))


def soft_threshold(q: jax.Array, lo: jax.Array | float, hi: jax.Array | float) -> jax.Array:
    """Position of ``q`` in the band from ``lo`` (no) to ``hi`` (yes), in [0, 1]; NaN -> 0.

    ``hi < lo`` reverses the direction (small ``q`` is good). A zero-width band
    is a hard step at ``lo``.
    """
    finite = jnp.isfinite(q) & jnp.isfinite(lo) & jnp.isfinite(hi)
    # Double where: non-finite inputs never reach the arithmetic, so their gradients are zero, not NaN.
    q = jnp.where(finite, q, 0.0)
    lo = jnp.where(finite, lo, 0.0)
    hi = jnp.where(finite, hi, 1.0)
    width = hi - lo
    safe = jnp.abs(width) > 1e-12
    # Double where: the unused branch never divides by zero, so gradients stay finite.
    s_band = (q - lo) / jnp.where(safe, width, 1.0)
    s_step = jnp.where(width >= 0, q >= lo, q <= lo).astype(q.dtype)
    s = jnp.where(safe, s_band, s_step)
    return jnp.where(finite & jnp.isfinite(s), jnp.clip(s, 0.0, 1.0), 0.0)


def threshold_evidence(
    q: jax.Array, lo: jax.Array | float, hi: jax.Array | float, certainty: jax.Array
) -> jax.Array:
    """Two-sided evidence from a property ``q`` (soft threshold ``lo`` -> ``hi``). Shape: (..., 3)."""
    s = soft_threshold(q, lo, hi)
    c = jnp.clip(certainty, 0.0, 1.0)
    return masses(c * s * s, c * (1.0 - s) * (1.0 - s))


def support_evidence(q: jax.Array, lo: jax.Array, hi: jax.Array, certainty: jax.Array) -> jax.Array:
    """One-sided evidence: confirms the proposition as ``q`` passes ``lo`` -> ``hi``, else ignorance. Shape: (..., 3)."""
    s = soft_threshold(q, lo, hi)
    return masses(jnp.clip(certainty, 0.0, 1.0) * s, jnp.zeros_like(s))


def dempster(a: jax.Array, b: jax.Array) -> jax.Array:
    """Dempster's rule of combination of two mass triples on {T, F}. Shape: (..., 3).

    Total conflict (one source certain of T, the other of F) has no Dempster
    combination; it is defined here as the vacuous value (0, 0, 1).
    """
    at, af, au = a[..., 0], a[..., 1], a[..., 2]
    bt, bf, bu = b[..., 0], b[..., 1], b[..., 2]
    conflict = at * bf + af * bt
    norm = 1.0 - conflict
    ok = norm > _CONFLICT_EPS
    inv = 1.0 / jnp.where(ok, norm, 1.0)
    t = (at * bt + at * bu + au * bt) * inv
    f = (af * bf + af * bu + au * bf) * inv
    t = jnp.where(ok, t, 0.0)
    f = jnp.where(ok, f, 0.0)
    return masses(t, f)


def conjunction(a: jax.Array, b: jax.Array) -> jax.Array:
    """Conjunctive composition "A and B" of independent propositions on belief intervals. Shape: (..., 3).

    ``Bel = Bel_a Bel_b`` and ``Pl = Pl_a Pl_b``, so ``m_true = at bt`` and
    ``m_false = 1 - (1 - af)(1 - bf)``.
    """
    t = a[..., 0] * b[..., 0]
    f = 1.0 - (1.0 - a[..., 1]) * (1.0 - b[..., 1])
    return masses(t, f)


def expectation(m: jax.Array) -> jax.Array:
    """Pignistic expected probability ``m_true + m_unknown / 2``, in [0, 1]. Shape: (...)."""
    e = m[..., 0] + 0.5 * m[..., 2]
    return jnp.where(jnp.isfinite(e), jnp.clip(e, 0.0, 1.0), 0.0)


def belief(m: jax.Array) -> jax.Array:
    """Belief (lower probability) of the affordance, ``m_true``. Shape: (...)."""
    return m[..., 0]


def plausibility(m: jax.Array) -> jax.Array:
    """Plausibility (upper probability) of the affordance, ``1 - m_false``. Shape: (...)."""
    return 1.0 - m[..., 1]
