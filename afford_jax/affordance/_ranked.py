"""Algorithm 3's ranking of support candidates over the grid index's neighbour rows.

:func:`ranked_query` scores every indexed point within the radius of a query
by E + (1 - dist / radius) and returns the best ``M`` in the order (score
descending, point index ascending). It reads the same neighbour rows of the
:class:`~afford_jax.affordance.GridIndex` as the radius query (the non-empty
ones of the 3 x 3), but it never materialises a per-slot array: on XLA CPU a
kernel that writes the (Q, R L) scores and reads them back runs several times
slower than one whose reductions recompute the scores in place.

``M = 1`` (the planner's first pass) is two float reductions: the best score,
then a code ``T * count + sum(slot)`` over the slots holding it, which names
the slot when it is unique; its point index is then gathered for that slot
alone. Only when some query has two slots with exactly the best score is the
batch ranked again with every slot's point index (a branch, exact for any
number of ties). ``M > 1`` takes the ``2 M`` best scores with ``top_k`` and
orders those by (score, point index): exact unless more than ``M + 1``
candidates tie at the ``M``-th score.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc

from afford_jax.affordance._grid import INT32_MAX, GridIndex, point_of, row_ranges, slice_rows


@jdc.pytree_dataclass
class RankedResult:
    """Support candidates per query ranked by score E + (1 - dist / radius), best first."""

    idx: jax.Array
    """Point indices, -1 pad. Shape: (Q, M)."""
    score: jax.Array
    """E + (1 - dist / radius), -inf in padded slots. Shape: (Q, M)."""
    expectation: jax.Array
    """E of each candidate, 0 in padded slots. Shape: (Q, M)."""
    mask: jax.Array
    """True for real candidates. Shape: (Q, M)."""


def _scores(
    index: GridIndex, qs: jax.Array, r: jax.Array, start: jax.Array, length: jax.Array
) -> jax.Array:
    """Score of every slot of the R rows, -inf outside the radius or past a row's end: (Q, R L)."""
    width = index.row_len
    pts = slice_rows(index.sorted_points, start, width)  # (Q, R, 3, L)
    e = slice_rows(index.sorted_expectation, start, width)
    d2 = (
        (pts[:, :, 0] - qs[:, None, 0:1]) ** 2
        + (pts[:, :, 1] - qs[:, None, 1:2]) ** 2
        + (pts[:, :, 2] - qs[:, None, 2:3]) ** 2
    )
    within = (d2 <= r * r) & (jnp.arange(width) < length[..., None])
    pos = within & (d2 > 0)
    d = jnp.where(pos, jnp.sqrt(jnp.where(pos, d2, 1.0)), 0.0)
    inv_r = jnp.where(r > 0, 1.0 / jnp.where(r > 0, r, 1.0), 0.0)
    return jnp.where(within, e + (1.0 - d * inv_r), -jnp.inf).reshape(qs.shape[0], -1)


def _finish(index: GridIndex, idx: jax.Array, score: jax.Array) -> RankedResult:
    mask = score > -jnp.inf
    idx = jnp.where(mask, idx, -1)
    n = index.expectation.shape[0]
    e = (
        jnp.where(mask, index.expectation[jnp.clip(idx, 0, n - 1)], 0.0)
        if n
        else jnp.zeros_like(score)
    )
    return RankedResult(idx=idx, score=score, expectation=e, mask=mask)


def _best(index: GridIndex, qs, r, start, length) -> RankedResult:
    """M = 1: the best score, and the slot holding it named by a float code when it is unique."""
    n_slots = index.n_rows * index.row_len
    score = _scores(index, qs, r, start, length)
    best = jnp.max(score, axis=1)
    hit = (score == best[:, None]) & (score > -jnp.inf)
    # code = T * count + sum of the slots: T + slot for one slot, >= 2 T (f32 rounding of at most
    # n_slots terms stays below 1e-3 relative) for more; T >= 2 n_slots keeps the two apart.
    t = float(1 << (2 * n_slots).bit_length())
    code = jnp.sum(jnp.where(hit, t + jnp.arange(n_slots, dtype=jnp.float32), 0.0), axis=1)
    found = best > -jnp.inf
    unique = code < 1.5 * t

    def by_slot(_):
        slot = jnp.where(found, code - t, 0.0).astype(jnp.int32)
        return point_of(index, start, slot[:, None])[:, 0]

    def by_index(_):
        # Some query has equal best scores: the lowest point index among them, every slot read.
        pid = slice_rows(index.sorted_index, start, index.row_len).reshape(score.shape)
        tie = jnp.where(hit, pid.astype(jnp.float32), jnp.inf)
        return jnp.min(tie, axis=1).astype(jnp.int32)

    pid = jax.lax.cond(jnp.all(unique | ~found), by_slot, by_index, None)
    return _finish(index, pid[:, None], best[:, None])


def _top(index: GridIndex, qs, r, start, length, m: int) -> RankedResult:
    """M > 1: the 2 M best scores by top_k, ordered by (score, point index)."""
    score = _scores(index, qs, r, start, length)
    if m > score.shape[1]:
        score = jnp.pad(score, ((0, 0), (0, m - score.shape[1])), constant_values=-jnp.inf)
    k = min(2 * m, score.shape[1])
    # The barrier keeps XLA from folding the slices below into the top-k: it runs top-k as a
    # partial sort only when its results are read from their start.
    vals, slot = jax.lax.optimization_barrier(jax.lax.top_k(score, k))
    ok = vals > -jnp.inf
    ids = jnp.where(
        ok, point_of(index, start, jnp.minimum(slot, index.n_rows * index.row_len - 1)), INT32_MAX
    )
    neg, ids = jax.lax.sort((-vals, ids), num_keys=2)
    return _finish(index, ids[:, :m], -neg[:, :m])


def ranked_query(
    index: GridIndex, queries: jax.Array, radius: jax.Array | float, max_candidates: int = 8
) -> RankedResult:
    """The ``max_candidates`` best points within ``radius`` of each query by E + (1 - dist / radius).

    Algorithm 3's ranking of support candidates: every indexed point within
    the radius is scored and the best ``M`` are returned in the order (score
    descending, point index ascending). Pure and traceable; ``radius`` traced
    (clamped to the index's reach inside a kernel). Non-finite queries get no
    candidates. ``max_candidates=1`` takes two reductions instead of a top-k,
    for a first pass that rarely needs more.
    """
    m = int(max_candidates)
    if m < 1:
        raise ValueError(f"max_candidates must be >= 1, got {max_candidates}")
    q = jnp.asarray(queries, jnp.float32)
    if q.ndim != 2 or q.shape[-1] != 3:
        raise ValueError(f"queries must have shape (Q, 3), got {q.shape}")
    qs, r, start, length = row_ranges(index, q, jnp.asarray(radius, jnp.float32))
    if m == 1 and index.n_rows * index.row_len < (1 << 21):
        return _best(index, qs, r, start, length)
    return _top(index, qs, r, start, length, m)
