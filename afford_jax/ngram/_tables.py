"""n-gram model as arrays, scored by a jitted kernel for a whole frontier at once.

Token ids: ``0..P-1`` are the poses in ``pose_names`` order, ``P`` is ``<s>``,
``P+1`` is ``</s>``; ``V = P + 2``. Every listed n-gram of order k >= 2 (and
every prefix of a longer one, so chains never break) gets a dense id within
its order: the rank of its key ``key = id(prefix) * V + last`` in a sorted
int32 array, where a unigram's id is its token id. A context of length j is
found by j-1 ``searchsorted`` steps along its prefixes (B lookups each). The
n-grams (context, w) for all P poses come from one row gather per order: a
dense (contexts + 1, V) table of log10 p (1.0 where not listed); an order too
large to be dense (over ``_DENSE_MAX_CELLS``) is searched instead, one
``searchsorted`` of a (B, P) key array. Backoff runs through the orders from low to high, each order
overriding the lower estimate where its n-gram is listed::

    S_1(w) = log p(w);   S_k(w) = log p(c_k w) if listed else log bow(c_k) + S_{k-1}(w)

which is the ARPA recursion unrolled; a context missing from the model has
bow 0 and lists nothing, so it leaves S unchanged. No Python loop runs over
histories or candidates; a static loop runs over the orders. Explicit leading
batch axis B.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np

from afford_jax.ngram._symbols import BOS, EOS

if TYPE_CHECKING:
    from afford_jax.ngram._model import NgramModel

# Marks an id that exists only as the prefix of a longer n-gram; valid log10 p are <= 0.
_PREFIX_ONLY = 1.0
# Largest dense row table per order (float32 cells, 64 MiB); larger orders use key search.
_DENSE_MAX_CELLS = 1 << 24


@jdc.pytree_dataclass
class NgramTables:
    """Array form of an n-gram model over a fixed pose list (see module docstring)."""

    unigram: jax.Array
    """log10 p(w) per token id (poses, then <s>, </s>). Shape: (V,)."""
    unigram_bow: jax.Array
    """log10 bow of each one-token context. Shape: (V,)."""
    keys: tuple[jax.Array, ...]
    """Per order k = 2..n, sorted keys id(prefix) * V + last. Shapes: (N_k,)."""
    logp: tuple[jax.Array, ...]
    """Per order k = 2..n, log10 p of the n-gram at each key (1.0: prefix only). Shapes: (N_k,)."""
    bow: tuple[jax.Array, ...]
    """Per order k = 2..n, log10 bow of the n-gram as a context (0 if none). Shapes: (N_k,)."""
    rows: tuple[jax.Array, ...]
    """Per order k = 2..n, log10 p(c w) by context id c (1.0: not listed; last row: no context).
    Shapes: (N_{k-1} + 1, V), or (0, V) where the order is too large to be dense."""
    order: jdc.Static[int]
    """Model order n; histories have n - 1 columns. Shape: ()."""
    dense: jdc.Static[tuple[bool, ...]]
    """Per order k = 2..n, whether ``rows`` holds it (else keys are searched). Shape: (n-1,)."""
    pose_names: jdc.Static[tuple[str, ...]]
    """The poses, in id order. Shape: (P,)."""

    @property
    def n_poses(self) -> int:
        return len(self.pose_names)

    @property
    def vocab_size(self) -> int:
        return len(self.pose_names) + 2


def build_tables(model: NgramModel, pose_names: Sequence[str]) -> NgramTables:
    """Host: turn ``model`` into :class:`NgramTables` over ``pose_names``.

    Every pose must be a token of the model (``ValueError`` lists the missing
    ones); model tokens that are not poses are unused. The model must have
    ``<s>`` and ``</s>``.
    """
    if isinstance(pose_names, str):
        raise ValueError("pose_names must be a sequence of names, not a single string")
    names = tuple(pose_names)
    if not names:
        raise ValueError("pose_names is empty")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"pose_names has duplicates: {dup}")
    if BOS in names or EOS in names:
        raise ValueError(f"pose_names may not contain {BOS!r} or {EOS!r}; they get ids P and P+1")
    vocab = set(model.vocab)
    missing = [n for n in names if n not in vocab]
    if missing:
        raise ValueError(
            f"{len(missing)} pose name(s) are not in the n-gram model vocabulary: {missing}; "
            f"model tokens: {sorted(vocab)}"
        )
    for tok in (BOS, EOS):
        if tok not in vocab:
            raise ValueError(f"the n-gram model has no unigram for {tok!r}")
    tokens = (*names, BOS, EOS)
    ids = {t: i for i, t in enumerate(tokens)}
    V = len(tokens)
    n = model.order

    unigram = np.array([model.logp[0][(t,)] for t in tokens], np.float64)
    unigram_bow = np.array([model.bow[0].get((t,), 0.0) for t in tokens], np.float64)

    # Id tuples of every mapped n-gram per order, with all prefixes (chains must not break).
    grams: list[set[tuple[int, ...]]] = [set() for _ in range(n + 1)]
    for k in range(2, n + 1):
        for g in model.logp[k - 1]:
            if all(t in ids for t in g):
                mapped = tuple(ids[t] for t in g)
                for j in range(2, k + 1):
                    grams[j].add(mapped[:j])
    gid: list[dict[tuple[int, ...], int]] = [{}, {(i,): i for i in range(V)}]
    keys, logp, bow, rows, dense = [], [], [], [], []
    for k in range(2, n + 1):
        items = sorted(grams[k], key=lambda g: gid[k - 1][g[:-1]] * V + g[-1])
        key = np.array([gid[k - 1][g[:-1]] * V + g[-1] for g in items], np.int64)
        if key.size and key.max() >= np.iinfo(np.int32).max:
            raise ValueError(
                f"{k}-gram keys overflow int32 ({key.max()}); the model is too large for these tables"
            )
        gid.append({g: r for r, g in enumerate(items)})
        names_of = [tuple(tokens[t] for t in g) for g in items]
        lp = np.array([model.logp[k - 1].get(g, _PREFIX_ONLY) for g in names_of], np.float64)
        logp.append(lp)
        bow.append(np.array([model.bow[k - 1].get(g, 0.0) for g in names_of], np.float64))
        keys.append(key)
        n_ctx = len(gid[k - 1])
        # One row per context id, plus a never-listed row for "no context"; a gather beats a search.
        dense.append((n_ctx + 1) * V <= _DENSE_MAX_CELLS)
        table = np.full((n_ctx + 1 if dense[-1] else 0, V), _PREFIX_ONLY, np.float64)
        if dense[-1] and key.size:
            table[key // V, key % V] = lp
        rows.append(table)
    # An empty order gets one never-matching key so every searchsorted has an array to search.
    keys = [k if k.size else np.array([-1], np.int64) for k in keys]
    logp = [v if v.size else np.array([_PREFIX_ONLY]) for v in logp]
    bow = [v if v.size else np.array([0.0]) for v in bow]
    return NgramTables(
        unigram=jnp.asarray(unigram, jnp.float32),
        unigram_bow=jnp.asarray(unigram_bow, jnp.float32),
        keys=tuple(jnp.asarray(k, jnp.int32) for k in keys),
        logp=tuple(jnp.asarray(v, jnp.float32) for v in logp),
        bow=tuple(jnp.asarray(v, jnp.float32) for v in bow),
        rows=tuple(jnp.asarray(r, jnp.float32) for r in rows),
        order=n,
        dense=tuple(dense),
        pose_names=names,
    )


def encode_histories(tables: NgramTables, histories: Sequence[Sequence[str]]) -> np.ndarray:
    """Host: token-name histories (oldest first) -> (B, order-1) int32 ids, right-aligned.

    Shorter histories are padded with -1 on the left, longer ones keep their
    last order-1 tokens. Names other than the poses, ``<s>`` and ``</s>``
    raise ``ValueError``.
    """
    ids = {n: i for i, n in enumerate(tables.pose_names)}
    ids[BOS], ids[EOS] = tables.n_poses, tables.n_poses + 1
    width = tables.order - 1
    out = np.full((len(histories), width), -1, np.int32)
    unknown: set[str] = set()
    for b, hist in enumerate(histories):
        if isinstance(hist, str):
            raise ValueError(f"history {b} is a string; give a list of pose names")
        toks = list(hist)[max(0, len(hist) - width) :] if width else []
        unknown.update(t for t in toks if t not in ids)
        for j, t in enumerate(toks):
            out[b, width - len(toks) + j] = ids.get(t, -1)
    if unknown:
        raise ValueError(
            f"unknown pose name(s) in histories: {sorted(unknown)}; available: {sorted(ids)}"
        )
    return out


def _lookup(keys: jax.Array, query: jax.Array) -> jax.Array:
    """Index of each query key in the sorted ``keys``, -1 where absent (any shape)."""
    idx = jnp.clip(
        jnp.searchsorted(keys, query, method="compare_all" if keys.size <= 8 else "scan"),
        0,
        keys.size - 1,
    )
    return jnp.where((keys[idx] == query) & (query >= 0), idx, -1)


def _context_ids(tables: NgramTables, history: jax.Array) -> list[jax.Array | None]:
    """Dense id of the context of each length j = 1..n-1 ending at the newest token, -1 if absent."""
    V = tables.vocab_size
    width = tables.order - 1
    tok = jnp.where((history >= 0) & (history < V), history, -1)
    # A position counts only if it and every newer one hold a token (-1 cuts the history).
    valid = jnp.flip(jnp.cumprod(jnp.flip(tok >= 0, axis=1), axis=1), axis=1).astype(bool)
    ctx: list[jax.Array | None] = [None]
    for j in range(1, width + 1):
        start = width - j
        g = tok[:, start]
        for t in range(start + 1, width):
            k = t - start + 1  # order of the n-gram id being looked up
            q = jnp.where(g >= 0, g * V + tok[:, t], -1)
            g = _lookup(tables.keys[k - 2], q)
        ctx.append(jnp.where(valid[:, start], g, -1))
    return ctx


def _score_words(tables: NgramTables, history: jax.Array, words: jax.Array | None) -> jax.Array:
    """log10 P(w | history) per history row, for the ids ``words`` (None: all poses). (B, W)."""
    if history.ndim != 2 or history.shape[1] != tables.order - 1:
        raise ValueError(
            f"history must have shape (B, {tables.order - 1}) for a {tables.order}-gram model, got {history.shape}"
        )
    history = history.astype(jnp.int32)
    V, P = tables.vocab_size, tables.n_poses
    ctx = _context_ids(tables, history)
    uni = tables.unigram[:P] if words is None else tables.unigram[words]
    score = jnp.broadcast_to(uni, (history.shape[0], uni.shape[0]))
    for k in range(2, tables.order + 1):
        c = ctx[k - 1]
        assert c is not None  # only ctx[0] (the empty context) is None
        ctx_bow = tables.unigram_bow if k == 2 else tables.bow[k - 3]
        c_bow = jnp.where(c >= 0, ctx_bow[jnp.maximum(c, 0)], 0.0)
        if tables.dense[k - 2]:
            rows = tables.rows[k - 2]
            # The last row lists nothing: absent contexts fall through to the lower order.
            row = rows[jnp.where(c >= 0, c, rows.shape[0] - 1)]
            lp = row[:, :P] if words is None else row[:, words]
        else:
            w = jnp.arange(P, dtype=jnp.int32) if words is None else words
            q = jnp.where(c[:, None] >= 0, c[:, None] * V + w[None, :], -1)
            idx = _lookup(tables.keys[k - 2], q)
            lp = jnp.where(idx >= 0, tables.logp[k - 2][jnp.maximum(idx, 0)], _PREFIX_ONLY)
        score = jnp.where(lp <= 0.0, lp, score + c_bow[:, None])
    return score


@jax.jit
def score_next(tables: NgramTables, history: jax.Array) -> jax.Array:
    """log10 P(pose | history) for every pose. history (B, order-1) int32, oldest first. -> (B, P).

    -1 (or any id outside 0..P+1) means "no token": the context is the part
    of the history after the last such entry. Jitted; usable inside other
    jitted kernels (the shape check runs at trace time).
    """
    return _score_words(tables, history, None)


@jax.jit
def score_end(tables: NgramTables, history: jax.Array) -> jax.Array:
    """log10 P("</s>" | history). history (B, order-1) int32, oldest first. -> (B,)."""
    words = jnp.array([tables.n_poses + 1], dtype=jnp.int32)
    return _score_words(tables, history, words)[:, 0]
