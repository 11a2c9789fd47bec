"""n-gram frontier scoring: jitted ``score_next`` beside a plain Python dict lookup.

A frontier of B histories (4 poses each, so a 5-gram backs off through every
order) is scored against all P poses. The model is the shipped default
(``afford_jax.posemodel.load_default_model``) when it is available, else a
5-gram interpolated Witten-Bell model trained on a seeded random corpus of
111 tokens (137 sentences, a skewed token distribution so that long n-grams
repeat); the record's ``model`` field says which. ``per_s`` counts
(history, pose) scores per second.
"""

from __future__ import annotations

import random

import numpy as np

from afford_jax.bench import time_host, time_jitted


def _random_corpus(n_tokens: int = 111, n_sentences: int = 137, seed: int = 0) -> list[list[str]]:
    rng = random.Random(seed)
    tokens = [f"T{i:03d}" for i in range(n_tokens)]
    common = tokens[:25]  # a few frequent tokens give the corpus repeated higher-order n-grams
    return [
        [
            rng.choice(common) if rng.random() < 0.7 else rng.choice(tokens)
            for _ in range(rng.randint(8, 40))
        ]
        for _ in range(n_sentences)
    ]


def _model_and_poses():
    from afford_jax.ngram import BOS, EOS, train_ngram

    try:
        from afford_jax.posemodel import load_default_model

        model = load_default_model()
        name = "shipped default"
    except Exception:  # noqa: BLE001 - the default model may not be built yet; fall back, say so
        model = train_ngram(_random_corpus(), order=5)
        name = "random corpus (111 tokens)"
    poses = [t for t in model.vocab if t not in (BOS, EOS, "<unk>")]
    return model, poses, name


def _histories(model, poses: list[str], batch: int, seed: int = 0) -> list[list[str]]:
    """Histories of order-1 tokens: prefixes of sampled model n-grams, so the high orders hit."""
    rng = random.Random(seed)
    top = sorted(g for g in model.logp[model.order - 1] if all(t in poses for t in g[:-1]))
    width = model.order - 1
    out = []
    for b in range(batch):
        if top and b % 2 == 0:
            out.append(list(rng.choice(top)[:-1]))
        else:
            out.append([rng.choice(poses) for _ in range(width)])
    return out


def _python_scores(model, histories: list[list[str]], poses: list[str]) -> list[list[float]]:
    """The same backoff lookup with Python dicts: one ``logprob`` per (history, pose)."""
    return [[model.logprob(h, w) for w in poses] for h in histories]


def run(quick: bool) -> list[dict]:
    import jax.numpy as jnp

    from afford_jax.ngram import encode_histories, score_next

    model, poses, name = _model_and_poses()
    tables = model.to_tables(poses)
    records = []
    for batch in [1000] if quick else [100, 1000, 4000]:
        hist = _histories(model, poses, batch)
        ids = jnp.asarray(encode_histories(tables, hist))
        compile_s, run_s, out = time_jitted(score_next, tables, ids, repeats=5 if quick else 20)
        n_py = min(
            batch, 100 if quick else 1000
        )  # the Python loop is slow; time a slice of the frontier
        py_s, ref = time_host(
            _python_scores, model, hist[:n_py], poses, repeats=1 if quick else 3, min_time=0.0
        )
        err = float(np.max(np.abs(np.asarray(out)[:n_py] - np.asarray(ref))))
        scores = batch * len(poses)
        common = {
            "benchmark": "ngram_score",
            "batch": batch,
            "poses": len(poses),
            "order": model.order,
        }
        records.append(
            {
                **common,
                "impl": "afford_jax",
                "per_s": scores / run_s,
                "success": bool(err < 1e-4),  # float32 vs float64 log10 scores agree to ~1e-6
                "compile_s": compile_s,
                "run_s": run_s,
                "max_abs_err": err,
                "model": name,
            }
        )
        records.append(
            {
                **common,
                "impl": "python",
                "per_s": n_py * len(poses) / py_s,
                "success": True,
                "compile_s": 0.0,
                "run_s": py_s * batch / n_py,  # extrapolated to the whole frontier
                "model": name,
            }
        )
    return records
