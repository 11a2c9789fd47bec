"""Jitted frontier scoring (score_next / score_end) against the host ARPA backoff query."""

import random

import jax
import numpy as np
import pytest

from afford_jax.ngram import BOS, EOS, _tables, encode_histories, score_end, score_next, train_ngram

# float32 tables vs float64 host sums of up to 5 terms around -1..-10: ~1e-6; 1e-5 leaves margin.
TOL = 1e-5
POSES = [f"P{i:02d}" for i in range(23)]


def _corpus(seed=0, n=80):
    rng = random.Random(seed)
    return [
        [
            rng.choice(POSES[:6]) if rng.random() < 0.6 else rng.choice(POSES)
            for _ in range(rng.randint(1, 20))
        ]
        for _ in range(n)
    ]


@pytest.fixture(scope="module")
def models():
    corpus = _corpus()
    return {
        (v, n): train_ngram(corpus, n, v) for v in ("interpolated", "backoff") for n in (1, 3, 5)
    }


def _random_ids(model, n_poses, batch, seed):
    """Histories as ids, mixing corpus n-gram prefixes (high orders hit) with random and padded rows."""
    rng = np.random.default_rng(seed)
    width = model.order - 1
    V = n_poses + 2
    hist = rng.integers(0, V, size=(batch, width)).astype(np.int32)
    ids = {n: i for i, n in enumerate(POSES[:n_poses])} | {BOS: n_poses, EOS: n_poses + 1}
    top = [g for g in model.logp[model.order - 1] if all(t in ids for t in g)] if width else []
    for b in range(0, batch, 2):
        if top:
            hist[b] = [ids[t] for t in top[rng.integers(len(top))][:-1]]
    cut = rng.integers(0, width + 1, size=batch)  # -1 on the left: shorter contexts
    hist[np.arange(width)[None, :] < cut[:, None]] = -1
    if batch > 4 and width:
        hist[3, 0] = V + 7  # out of range counts as "no token"
        hist[4, -1] = -1  # nothing before the newest slot counts either
    return hist


def _context_names(row, names):
    V = len(names) + 2
    toks = (*names, BOS, EOS)
    ctx = []
    for i in row:
        ctx = [] if (i < 0 or i >= V) else [*ctx, toks[i]]
    return ctx


def _check(model, names, hist):
    tables = model.to_tables(names)
    got = np.asarray(score_next(tables, hist))
    end = np.asarray(score_end(tables, hist))
    assert got.shape == (hist.shape[0], len(names)) and end.shape == (hist.shape[0],)
    assert np.all(np.isfinite(got)) and np.all(np.isfinite(end))
    for b, row in enumerate(hist):
        ctx = _context_names(row, names)
        ref = [model.logprob(ctx, w) for w in names]
        np.testing.assert_allclose(got[b], ref, atol=TOL, rtol=0, err_msg=str(ctx))
        assert abs(end[b] - model.logprob(ctx, EOS)) <= TOL


@pytest.mark.parametrize("variant", ["interpolated", "backoff"])
@pytest.mark.parametrize("order", [1, 3, 5])
def test_score_next_matches_host_backoff(models, variant, order):
    model = models[(variant, order)]
    _check(model, POSES, _random_ids(model, len(POSES), 64, seed=order))


def test_key_search_path_matches_dense_rows(models, monkeypatch):
    model = models[("backoff", 5)]
    monkeypatch.setattr(_tables, "_DENSE_MAX_CELLS", 0)  # force the searchsorted path
    assert not any(model.to_tables(POSES).dense)
    _check(model, POSES, _random_ids(model, len(POSES), 64, seed=9))


def test_pose_subset_ignores_other_tokens(models):
    model = models[("interpolated", 5)]
    names = POSES[::2][::-1]  # a different order and a subset: ids follow pose_names
    _check(model, names, _random_ids(model, len(names), 32, seed=4))


def test_encode_histories_right_aligns_and_checks_names(models):
    tables = models[("interpolated", 5)].to_tables(POSES)
    ids = encode_histories(tables, [[], ["P01"], [BOS, "P02", "P03", "P04", "P05", "P06"]])
    np.testing.assert_array_equal(ids, [[-1, -1, -1, -1], [-1, -1, -1, 1], [3, 4, 5, 6]])
    assert ids.dtype == np.int32
    with pytest.raises(ValueError, match=r"unknown pose name.*'Q9'"):
        encode_histories(tables, [["P01", "Q9"]])


def test_unknown_pose_names_are_listed(models):
    model = models[("interpolated", 3)]
    with pytest.raises(ValueError, match=r"not in the n-gram model vocabulary: \['ZZ', 'YY'\]"):
        model.to_tables([*POSES[:3], "ZZ", "YY"])
    with pytest.raises(ValueError, match="duplicates"):
        model.to_tables(["P00", "P00"])
    with pytest.raises(ValueError, match="may not contain"):
        model.to_tables(["P00", BOS])
    with pytest.raises(ValueError, match="empty"):
        model.to_tables([])


def test_wrong_history_width_is_an_error(models):
    tables = models[("interpolated", 5)].to_tables(POSES)
    with pytest.raises(ValueError, match=r"shape \(B, 4\)"):
        score_next(tables, np.zeros((2, 3), np.int32))


def test_no_retrace_for_new_histories(models):
    model = models[("backoff", 3)]
    tables = model.to_tables(POSES)
    score_next(tables, _random_ids(model, len(POSES), 16, seed=0))
    before = score_next._cache_size()
    for seed in range(1, 4):
        jax.block_until_ready(score_next(tables, _random_ids(model, len(POSES), 16, seed=seed)))
    assert score_next._cache_size() == before


def test_same_seed_same_scores(models):
    model = models[("interpolated", 5)]
    a = model.to_tables(POSES)
    b = train_ngram(_corpus(), 5, "interpolated").to_tables(POSES)
    hist = _random_ids(model, len(POSES), 16, seed=2)
    np.testing.assert_array_equal(np.asarray(score_next(a, hist)), np.asarray(score_next(b, hist)))


def test_usable_inside_another_jitted_kernel(models):
    model = models[("interpolated", 5)]
    tables = model.to_tables(POSES)
    hist = _random_ids(model, len(POSES), 8, seed=5)

    @jax.jit
    def best_next(t, h):  # what a planner expansion does: score, then pick
        s = score_next(t, h)
        return s.argmax(axis=1), s.max(axis=1) + score_end(t, h)

    idx, _ = best_next(tables, hist)
    np.testing.assert_array_equal(
        np.asarray(idx), np.asarray(score_next(tables, hist)).argmax(axis=1)
    )
