"""Generic n-gram language model: Witten-Bell training, ARPA I/O, jitted scoring.

Host side (plain Python): :func:`train_ngram` (SRILM ``-wbdiscount``, both
the interpolated and the backoff variant), :func:`read_arpa` /
:func:`write_arpa` (SRILM/KenLM-compatible), :class:`NgramModel` with
``logprob``. Kernel side: ``model.to_tables(pose_names)`` gives an
:class:`NgramTables` pytree that :func:`score_next` / :func:`score_end`
score for a whole batch of histories at once.
"""

from afford_jax.ngram._arpa import format_arpa, parse_arpa, read_arpa, write_arpa
from afford_jax.ngram._model import NgramModel
from afford_jax.ngram._symbols import BOS, EOS, LOG_ZERO
from afford_jax.ngram._tables import (
    NgramTables,
    build_tables,
    encode_histories,
    score_end,
    score_next,
)
from afford_jax.ngram._train import VARIANTS, count_ngrams, read_corpus, train_ngram

__all__ = [
    "BOS",
    "EOS",
    "LOG_ZERO",
    "VARIANTS",
    "NgramModel",
    "NgramTables",
    "build_tables",
    "count_ngrams",
    "encode_histories",
    "format_arpa",
    "parse_arpa",
    "read_arpa",
    "read_corpus",
    "score_end",
    "score_next",
    "train_ngram",
    "write_arpa",
]
