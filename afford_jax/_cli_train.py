"""``afford-jax train``: train a Witten-Bell n-gram model and write it as ARPA.

CORPUS is an SRILM text file (one sentence per line, whitespace-separated
tokens, ``<s>``/``</s>`` implied) or a folder of MMM motion files (tokenised
by :mod:`afford_jax.posemodel`); ``--synthetic`` trains on the package's
synthetic demonstration corpus instead. The vocabulary is the corpus's
tokens plus those of ``--vocab`` (a file with one token per line, as SRILM's
``-vocab``, or ``robot:NAME`` for that robot's configuration poses; with
``--synthetic`` the default is ``robot:armar4``, so that poses the corpus never
visits keep a probability). Whether a model's tokens match a robot's
configuration poses is checked when the model is used for planning.

The verb sits above both packages it joins: the generic n-gram package
(:mod:`afford_jax.ngram`) does not import the pose model; this module reads the pose
model's corpora and vocabularies, looked up by name when asked for.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from afford_jax._paths import check_output_file, write_atomic
from afford_jax.ngram import format_arpa, read_corpus, train_ngram


def load_vocab(spec: str | None, synthetic: bool) -> list[str]:
    """Tokens the model must know beyond the corpus (see module docstring)."""
    if spec is None and synthetic:
        spec = "robot:armar4"
    if spec is None:
        return []
    if spec.startswith("robot:"):
        vocab = _posemodel_function("load_vocabulary")(spec.split(":", 1)[1])
        return [str(n) for n in vocab.names]
    path = Path(spec)
    if not path.is_file():
        raise ValueError(f"--vocab {spec!r} is neither a file nor robot:NAME")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"--vocab {spec!r} is not UTF-8 text: {e}") from None
    return [t for line in text.splitlines() for t in line.split()]


def _posemodel_function(name: str):
    try:
        mod = importlib.import_module("afford_jax.posemodel")
    except ImportError as exc:
        raise ValueError(
            f"afford_jax.posemodel is not available ({exc}); cannot provide {name}"
        ) from None
    fn = getattr(mod, name, None)
    if fn is None:
        raise ValueError(
            f"afford_jax.posemodel provides no {name}(); train from a text corpus instead"
        )
    return fn


def load_sentences(corpus: str | None, synthetic: bool) -> list[list[str]]:
    """The training sentences named by the command line (see module docstring)."""
    if synthetic and corpus:
        raise ValueError("give either CORPUS or --synthetic, not both")
    if synthetic:
        return _posemodel_function("synthetic_token_corpus")()
    if not corpus:
        raise ValueError("no corpus: give a CORPUS path or --synthetic")
    path = Path(corpus)
    if path.is_dir():
        return _posemodel_function("tokens_from_mmm_folder")(path)
    if not path.exists():
        raise ValueError(f"corpus {corpus!r} does not exist")
    return read_corpus(path)


def main(args: argparse.Namespace) -> int:
    if args.order < 1:
        raise ValueError(f"--order must be >= 1, got {args.order}")
    vocab_file = args.vocab if args.vocab and not args.vocab.startswith("robot:") else None
    out = check_output_file(args.out, "--out", inputs=(args.corpus, vocab_file))
    sentences = load_sentences(args.corpus, args.synthetic)
    vocab = load_vocab(args.vocab, args.synthetic)
    model = train_ngram(sentences, order=args.order, variant=args.variant, vocab=vocab)
    write_atomic(out, format_arpa(model))
    n_tokens = sum(len(s) for s in sentences)
    sizes = ", ".join(f"{k}-grams={n}" for k, n in model.counts().items())
    print(
        f"trained {args.variant} Witten-Bell {args.order}-gram model on {len(sentences)} sentences"
    )
    print(f"({n_tokens} tokens, {len(model.vocab)} types incl. <s> </s>): {sizes}")
    print(f"wrote {out}")
    return 0
