"""Witten-Bell n-gram training, as SRILM ``ngram-count -wbdiscount [-interpolate]``.

Counting. Each sentence is padded with one ``<s>`` and one ``</s>`` (SRILM);
every k-gram of the padded sentence is counted, k = 1..order, with no count
cut-offs (SRILM's defaults drop singleton trigrams and up: this is
``-gt3min 1 -gt4min 1 ...``). For a context h, c(h) is the number of tokens
that follow it and T(h) the number of distinct followers.

Smoothing (``ngram-discount(7)``, with p(w|h') the model one order down):

- ``interpolated``: p(w|h) = (c(h,w) + T(h) p(w|h')) / (c(h) + T(h)) for seen
  w; unseen w get bow(h) p(w|h') with bow(h) = T(h) / (c(h) + T(h)).
- ``backoff``: p(w|h) = c(h,w) / (c(h) + T(h)) for seen w; unseen w get
  bow(h) p(w|h') with bow(h) = (1 - sum_seen p(w|h)) / (1 - sum_seen p(w|h')).
  If the followers of h cover the whole vocabulary the denominator vanishes;
  then the seen probabilities are rescaled to sum to 1 and bow(h) = 1.

Unigrams (both variants). The predicted vocabulary W is every corpus token
plus ``</s>``; ``<s>`` is never predicted and gets log10 p = -99 (SRILM).
Witten-Bell at order 1 interpolates with the uniform distribution over W:
p(w) = (c(w) + T / |W|) / (N + T) with N = sum of counts; since W is taken
from the corpus, T = |W| and this is add-one: p(w) = (c(w) + 1) / (N + |W|).
``unigram=`` replaces this base distribution (used to cross-check against
nltk, whose lowest order is the MLE unigram over its padded corpus).
"""

from __future__ import annotations

import io
import math
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

from afford_jax.ngram._model import NgramModel, backoff_logprob
from afford_jax.ngram._symbols import BOS, EOS, LOG_ZERO

VARIANTS = ("interpolated", "backoff")
# Below this the backoff denominator 1 - sum_seen p(w|h') is rounding noise, not mass.
_EMPTY_MASS = 1e-9


def _check_sentences(sentences: Sequence[Sequence[str]]) -> list[tuple[str, ...]]:
    if isinstance(sentences, str | bytes):
        raise ValueError("sentences must be a list of token lists, not a string")
    out: list[tuple[str, ...]] = []
    for i, sent in enumerate(sentences):
        if isinstance(sent, str | bytes):
            raise ValueError(f"sentence {i} is a string; give a list of tokens (split it first)")
        toks = tuple(sent)
        for t in toks:
            if not isinstance(t, str) or not t or any(ch.isspace() for ch in t):
                raise ValueError(
                    f"sentence {i}: token {t!r} must be a non-empty string without whitespace"
                )
            if t in (BOS, EOS):
                raise ValueError(
                    f"sentence {i}: {t!r} is implied at the sentence ends and may not appear inside"
                )
        out.append(toks)
    if not any(out):
        raise ValueError("empty corpus: no sentence has a token")
    return out


def count_ngrams(sentences: Sequence[Sequence[str]], order: int) -> list[Counter]:
    """Counts of every k-gram (k = 1..order) of the ``<s>``/``</s>``-padded sentences."""
    if not isinstance(order, int) or isinstance(order, bool) or order < 1:
        raise ValueError(f"n-gram order must be an integer >= 1, got {order!r}")
    counts: list[Counter[tuple[str, ...]]] = [Counter() for _ in range(order)]
    for sent in _check_sentences(sentences):
        padded = (BOS, *sent, EOS)
        for k in range(1, order + 1):
            ck = counts[k - 1]
            for i in range(len(padded) - k + 1):
                ck[padded[i : i + k]] += 1
    return counts


def _unigram_base(
    counts1: Counter, words: list[str], unigram: Mapping[str, float] | None
) -> dict[str, float]:
    if unigram is None:
        total = sum(counts1[(w,)] for w in words)
        n_types = sum(1 for w in words if counts1[(w,)] > 0)  # T: distinct words seen
        return {w: (counts1[(w,)] + n_types / len(words)) / (total + n_types) for w in words}
    missing = [w for w in words if w not in unigram]
    if missing:
        raise ValueError(f"unigram override lacks tokens {missing}")
    bad = {w: unigram[w] for w in words if not (0.0 < float(unigram[w]) <= 1.0)}
    if bad:
        raise ValueError(f"unigram override probabilities must lie in (0, 1]; got {bad}")
    return {w: float(unigram[w]) for w in words}


def train_ngram(
    sentences: Sequence[Sequence[str]],
    order: int = 5,
    variant: str = "interpolated",
    *,
    unigram: Mapping[str, float] | None = None,
    vocab: Sequence[str] | None = None,
) -> NgramModel:
    """Train a Witten-Bell n-gram model (SRILM semantics; see the module docstring).

    ``sentences``: token lists without ``<s>``/``</s>`` (implied). ``variant``:
    ``"interpolated"`` (SRILM ``-interpolate``) or ``"backoff"``. ``unigram``:
    optional base distribution over the predicted vocabulary replacing the
    smoothed unigram (for cross-checks). ``vocab``: extra tokens of the
    vocabulary that the corpus may not contain (SRILM ``-vocab``); unseen ones
    get their share of the unigram's Witten-Bell escape mass. Deterministic: no randomness, tables
    filled in sorted order.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown Witten-Bell variant {variant!r}; available: {list(VARIANTS)}")
    counts = count_ngrams(sentences, order)
    seen = {g[0] for g in counts[0]}
    words = sorted((seen | set(vocab or ())) - {BOS})  # the predicted vocabulary W
    logp: list[dict[tuple[str, ...], float]] = [{} for _ in range(order)]
    bow: list[dict[tuple[str, ...], float]] = [{} for _ in range(order)]

    base = _unigram_base(counts[0], words, unigram)
    logp[0][(BOS,)] = LOG_ZERO
    for w in words:
        logp[0][(w,)] = math.log10(base[w])

    for k in range(2, order + 1):
        followers: dict[tuple[str, ...], list[tuple[str, int]]] = defaultdict(list)
        for gram, c in counts[k - 1].items():
            followers[gram[:-1]].append((gram[-1], c))
        for ctx in sorted(followers):
            items = sorted(followers[ctx])
            c_h = sum(c for _, c in items)
            t_h = len(items)
            # Lower order fully built (orders < k and their bows), so this is p(w|h').
            lower = [10.0 ** backoff_logprob(logp, bow, ctx[1:], w) for w, _ in items]
            if variant == "interpolated":
                probs = [
                    (c + t_h * lo) / (c_h + t_h) for (_, c), lo in zip(items, lower, strict=True)
                ]
                bow_h = t_h / (c_h + t_h)
            else:
                probs = [c / (c_h + t_h) for _, c in items]
                denom = 1.0 - sum(lower)
                if denom < _EMPTY_MASS:
                    mass = sum(probs)
                    probs = [p / mass for p in probs]
                    bow_h = 1.0
                else:
                    bow_h = (t_h / (c_h + t_h)) / denom
            for (w, _), p in zip(items, probs, strict=True):
                logp[k - 1][ctx + (w,)] = math.log10(p)
            bow[k - 2][ctx] = math.log10(bow_h)
    return NgramModel(order, logp, bow, variant=variant)


def read_corpus(path: str | Path) -> list[list[str]]:
    """SRILM text corpus: one sentence per line, whitespace-separated tokens.

    Blank lines are skipped; a leading ``<s>`` and a trailing ``</s>`` are
    dropped (they are implied), inner ones are an error with the line number.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"corpus file {str(path)!r} does not exist")
    sentences: list[list[str]] = []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"corpus file {str(path)!r} is not UTF-8 text: {e}") from None
    for lineno, line in enumerate(io.StringIO(text, newline=None), start=1):
        toks = line.split()
        if toks and toks[0] == BOS:
            toks = toks[1:]
        if toks and toks[-1] == EOS:
            toks = toks[:-1]
        if BOS in toks or EOS in toks:
            raise ValueError(f"{path}:{lineno}: '<s>'/'</s>' may only open/close a sentence")
        if toks:
            sentences.append(toks)
    if not sentences:
        raise ValueError(f"empty corpus: {path} has no tokens")
    return sentences
