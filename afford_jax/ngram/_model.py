"""The n-gram model in its ARPA (backoff) representation, queried on the host.

Every model, trained here or read from an SRILM/KenLM ARPA file, is held the
way ARPA stores it: for each order k a table ``k-gram -> log10 p`` and for each
k-gram that is a context a backoff weight ``log10 bow``. A query backs off
through the orders (ARPA semantics, everything in log10)::

    log p(w | h) = log p_arpa(h w)                  if the n-gram h w is listed
                 = log bow(h) + log p(w | h[1:])    otherwise (a missing bow is 0)

Interpolated Witten-Bell models are stored in the same form (SRILM
``-interpolate`` writes the interpolated probabilities of the seen n-grams
and matching bows), so one query path answers both variants.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from afford_jax.ngram._tables import NgramTables, build_tables


def backoff_logprob(
    logp: Sequence[Mapping[tuple[str, ...], float]],
    bow: Sequence[Mapping[tuple[str, ...], float]],
    context: tuple[str, ...],
    token: str,
) -> float:
    """ARPA backoff query on raw tables; ``context`` already truncated to order - 1.

    Used while training (the tables are filled order by order) and by
    :meth:`NgramModel.logprob` once the model is complete.
    """
    total = 0.0
    ctx = context
    while True:
        gram = ctx + (token,)
        value = logp[len(gram) - 1].get(gram)
        if value is not None:
            return total + value
        if not ctx:
            # Unreachable for validated queries: every token of the vocabulary has a unigram.
            return -math.inf
        total += bow[len(ctx) - 1].get(ctx, 0.0)
        ctx = ctx[1:]


class NgramModel:
    """A backoff n-gram model (log10 probabilities and backoff weights per order).

    ``logp[k - 1]`` maps each listed k-gram (a tuple of k tokens) to its log10
    probability; ``bow[k - 1]`` maps k-grams that are contexts to their log10
    backoff weight (orders 1..order-1). ``vocab`` is every token with a
    unigram, ``<s>`` and ``</s>`` included.
    """

    def __init__(
        self,
        order: int,
        logp: Sequence[Mapping[tuple[str, ...], float]],
        bow: Sequence[Mapping[tuple[str, ...], float]],
        variant: str | None = None,
    ) -> None:
        if not isinstance(order, int) or order < 1:
            raise ValueError(f"n-gram order must be an integer >= 1, got {order!r}")
        if len(logp) != order or len(bow) != order:
            raise ValueError(
                f"expected {order} probability and backoff tables, got {len(logp)} and {len(bow)}"
            )
        if not logp[0]:
            raise ValueError("an n-gram model needs at least one unigram")
        self.order = order
        self.variant = variant
        self.logp: list[dict[tuple[str, ...], float]] = [dict(t) for t in logp]
        self.bow: list[dict[tuple[str, ...], float]] = [dict(t) for t in bow]
        self.vocab: tuple[str, ...] = tuple(g[0] for g in self.logp[0])
        self._vocab_set = frozenset(self.vocab)

    # ------------------------------------------------------------------ queries
    def counts(self) -> dict[int, int]:
        """Number of listed n-grams per order (the ARPA ``\\data\\`` header)."""
        return {k + 1: len(t) for k, t in enumerate(self.logp)}

    def check_tokens(self, tokens: Sequence[str], what: str = "token") -> None:
        """Raise ``ValueError`` naming every token that is not in the vocabulary."""
        unknown = sorted({t for t in tokens if t not in self._vocab_set})
        if unknown:
            shown = ", ".join(sorted(self.vocab)[:20]) + (" ..." if len(self.vocab) > 20 else "")
            raise ValueError(
                f"unknown {what}(s) {unknown} for this {self.order}-gram model; vocabulary ({len(self.vocab)}): {shown}"
            )

    def logprob(self, context: Sequence[str], token: str) -> float:
        """log10 P(token | context); ``context`` oldest first, only its last order-1 tokens count.

        Unknown tokens (in ``context`` or ``token``) raise ``ValueError``. The
        empty context is the unigram distribution; start a sentence with
        ``["<s>"]``. ``"<s>"`` itself scores ``LOG_ZERO`` (-99) as in SRILM.
        """
        if isinstance(context, str):
            raise ValueError("context must be a sequence of tokens, not a single string")
        ctx = tuple(context)
        self.check_tokens((*ctx, token))
        ctx = ctx[max(0, len(ctx) - (self.order - 1)) :] if self.order > 1 else ()
        return backoff_logprob(self.logp, self.bow, ctx, token)

    def to_tables(self, pose_names: Sequence[str]) -> NgramTables:
        """Array form for jitted scoring; see :func:`afford_jax.ngram.build_tables`."""
        return build_tables(self, pose_names)

    def __repr__(self) -> str:
        sizes = ", ".join(f"{k}-grams={n}" for k, n in self.counts().items())
        return f"NgramModel(order={self.order}, vocab={len(self.vocab)}, {sizes})"
