"""Witten-Bell training against nltk (interpolated), nltk's counter (backoff), and normalisation.

Padding differs: nltk pads each sentence with order-1 "<s>" and order-1 "</s>"
and its lowest order is the MLE unigram over that padded text; SRILM (and
this trainer) pads with one "<s>" and one "</s>" and smooths the unigram. For
contexts without padding symbols both count the same followers, so the two
agree exactly once the unigram base is the same: the cross-check passes
nltk's unigram distribution as ``unigram=``. Contexts that start with "<s>"
are not compared: nltk sees "<s> <s> <s> a" where SRILM sees "<s> a".
"""

import math
import random

import pytest
from nltk.lm import WittenBellInterpolated
from nltk.lm.counter import NgramCounter
from nltk.lm.preprocessing import padded_everygram_pipeline
from nltk.util import everygrams

from afford_jax.ngram import BOS, EOS, LOG_ZERO, VARIANTS, count_ngrams, train_ngram

TOKENS = [f"p{i}" for i in range(7)]


def _corpus(seed: int, n: int = 60) -> list[list[str]]:
    rng = random.Random(seed)
    # Few tokens and a skew so that 4- and 5-grams repeat and contexts have several followers.
    return [
        [
            rng.choice(TOKENS[:3]) if rng.random() < 0.6 else rng.choice(TOKENS)
            for _ in range(rng.randint(1, 14))
        ]
        for _ in range(n)
    ]


@pytest.fixture(scope="module")
def corpus():
    return _corpus(0)


def _nltk_model(sentences, order):
    train, vocab = padded_everygram_pipeline(order, sentences)
    lm = WittenBellInterpolated(order)
    lm.fit(train, vocab)
    return lm


def _real_contexts(sentences, length, rng, n_random=20):
    """Contexts of real tokens only: every one seen in the corpus plus some random (unseen) ones."""
    seen = {tuple(s[i : i + length]) for s in sentences for i in range(len(s) - length + 1)}
    rand = {tuple(rng.choice(TOKENS) for _ in range(length)) for _ in range(n_random)}
    return sorted(seen | rand)


@pytest.mark.parametrize("order", [2, 3, 5])
def test_interpolated_matches_nltk(corpus, order):
    lm = _nltk_model(corpus, order)
    words = sorted({w for s in corpus for w in s} | {EOS})
    base = {w: lm.counts.unigrams.freq(w) for w in words}
    model = train_ngram(corpus, order, "interpolated", unigram=base)
    rng = random.Random(order)
    for length in range(1, order):  # full contexts (order-1) and the shorter orders below them
        for ctx in _real_contexts(corpus, length, rng):
            for w in words:
                ours = 10.0 ** model.logprob(ctx, w)
                ref = lm.score(w, list(ctx))
                # Both are the same float64 formula; log10/pow round trips cost a few ulps.
                assert ours == pytest.approx(ref, rel=1e-9), (ctx, w)


def test_counts_match_nltk_counter(corpus):
    order = 4
    counts = count_ngrams(corpus, order)
    # nltk counts over SRILM-style padding (one <s>, one </s>) are the reference counts.
    ref = NgramCounter(everygrams([BOS, *s, EOS], max_len=order) for s in corpus)
    for k in range(1, order + 1):
        for gram, c in counts[k - 1].items():
            got = ref[gram[0]] if k == 1 else ref[k][gram[:-1]][gram[-1]]
            assert c == got, gram
        n_ref = ref.unigrams.N() if k == 1 else sum(d.N() for d in ref[k].values())
        assert sum(counts[k - 1].values()) == n_ref


def test_backoff_seen_probabilities_follow_witten_bell(corpus):
    order = 4
    model = train_ngram(corpus, order, "backoff")
    ref = NgramCounter(everygrams([BOS, *s, EOS], max_len=order) for s in corpus)
    n_words = len(model.vocab) - 1  # everything but <s> can follow
    for k in range(2, order + 1):
        for ctx, dist in ref[k].items():
            c_h, t_h = dist.N(), len(dist)
            if t_h == n_words:
                continue  # no unseen follower: seen mass is rescaled (tested below)
            for w, c in dist.items():
                # Exact in float64 up to the log10 round trip.
                assert 10.0 ** model.logp[k - 1][(*ctx, w)] == pytest.approx(
                    c / (c_h + t_h), rel=1e-9
                )


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_context_sums_to_one(corpus, variant):
    order = 5
    model = train_ngram(corpus, order, variant)
    words = [w for w in model.vocab if w != BOS]
    rng = random.Random(1)
    contexts = [(), (BOS,)] + [tuple(ctx) for ctx in model.bow[order - 2]]
    contexts += [(BOS, *c) for c in _real_contexts(corpus, 3, rng)] + _real_contexts(corpus, 4, rng)
    for ctx in contexts:
        total = sum(10.0 ** model.logprob(ctx, w) for w in words)
        # float64 sums of ~10 terms: 1e-9 leaves room for log10/pow round-off only.
        assert total == pytest.approx(1.0, abs=1e-9), ctx
    assert model.logprob([], BOS) == LOG_ZERO


def test_unigram_is_add_one_over_predicted_vocabulary(corpus):
    model = train_ngram(corpus, 3)
    counts = {w: sum(s.count(w) for s in corpus) for w in TOKENS}
    counts[EOS] = len(corpus)
    counts = {w: c for w, c in counts.items() if c}
    n, v = sum(counts.values()), len(counts)
    for w, c in counts.items():
        assert 10.0 ** model.logprob([], w) == pytest.approx(
            (c + 1) / (n + v), rel=1e-12
        )  # float64 round trip


def test_training_is_deterministic(corpus):
    a, b = train_ngram(corpus, 4, "backoff"), train_ngram(list(corpus), 4, "backoff")
    assert a.logp == b.logp and a.bow == b.bow


def test_backoff_when_followers_cover_the_vocabulary():
    # "a" is followed by every predicted token, so the backoff denominator vanishes.
    sents = [["a", "a"], ["a", "b"], ["a"], ["b"]]
    model = train_ngram(sents, 2, "backoff")
    total = sum(10.0 ** model.logprob(["a"], w) for w in ("a", "b", EOS))
    assert total == pytest.approx(1.0, abs=1e-12)  # rescaled seen mass, float64
    assert all(math.isfinite(model.logprob(["a"], w)) for w in ("a", "b", EOS))


@pytest.mark.parametrize(
    ("sentences", "kwargs", "match"),
    [
        ([], {}, "empty corpus"),
        ([[], []], {}, "empty corpus"),
        ([["a"]], {"order": 0}, "order"),
        ([["a"]], {"order": 2.5}, "order"),
        ([["a"]], {"variant": "kneser"}, "available"),
        (["a b c"], {}, "string"),
        ([["a", "<s>"]], {}, "implied"),
        ([["a", "b c"]], {}, "whitespace"),
        ([["a"]], {"unigram": {"a": 0.5}}, "lacks"),
    ],
)
def test_bad_training_input(sentences, kwargs, match):
    with pytest.raises(ValueError, match=match):
        train_ngram(sentences, **kwargs)


def test_unknown_token_is_an_error(corpus):
    model = train_ngram(corpus, 3)
    with pytest.raises(ValueError, match="unknown token.*'nope'"):
        model.logprob(["p0"], "nope")
    with pytest.raises(ValueError, match="'ghost'"):
        model.logprob(["ghost", "p0"], "p1")


@pytest.mark.parametrize("variant", VARIANTS)
def test_vocabulary_beyond_the_corpus(corpus, variant):
    # SRILM -vocab: listed tokens the corpus lacks still get probability, and every context sums to 1.
    extra = ["unseen_a", "unseen_b"]
    model = train_ngram(corpus, 3, variant, vocab=extra)
    assert set(extra) <= set(model.vocab)
    words = [w for w in model.vocab if w != BOS]
    for ctx in [(), (BOS,), *[tuple(c) for c in model.bow[1]][:20]]:
        total = sum(10.0 ** model.logprob(ctx, w) for w in words)
        assert total == pytest.approx(1.0, abs=1e-9), ctx  # float64 round-off only
    seen = {w for s in corpus for w in s} | {EOS}
    n, t = sum(len(s) for s in corpus) + len(corpus), len(seen)
    # Witten-Bell unigram: an unseen word gets T / |W| of the escape mass T / (N + T).
    assert 10.0 ** model.logprob([], "unseen_a") == pytest.approx(
        t / len(words) / (n + t), rel=1e-9
    )
