"""``afford-jax train``: text corpus to ARPA, bad input gives exit status 2."""

import importlib

import pytest

from afford_jax.cli import main
from afford_jax.ngram import read_arpa, read_corpus, train_ngram

TEXT = "<s> a b a c </s>\nb a\n\n  c c a b  \n"


def test_train_text_corpus_writes_arpa(tmp_path, capsys):
    corpus = tmp_path / "corpus.txt"
    corpus.write_text(TEXT)
    out = tmp_path / "m.arpa"
    assert (
        main(["train", str(corpus), "--order", "3", "--variant", "backoff", "--out", str(out)]) == 0
    )
    model = read_arpa(out)
    ref = train_ngram([["a", "b", "a", "c"], ["b", "a"], ["c", "c", "a", "b"]], 3, "backoff")
    assert model.order == 3 and model.logp.__len__() == 3
    for k in range(3):
        assert set(model.logp[k]) == set(ref.logp[k])
        for gram, v in ref.logp[k].items():
            assert abs(model.logp[k][gram] - v) <= 1e-6  # ARPA's 7 printed decimals
    assert "wrote" in capsys.readouterr().out


def test_read_corpus_strips_boundary_tags(tmp_path):
    path = tmp_path / "c.txt"
    path.write_text(TEXT)
    assert read_corpus(path) == [["a", "b", "a", "c"], ["b", "a"], ["c", "c", "a", "b"]]
    path.write_text("a </s> b\n")
    with pytest.raises(ValueError, match=":1:"):
        read_corpus(path)


@pytest.mark.parametrize(
    ("content", "extra", "message"),
    [
        ("\n\n", [], "empty corpus"),
        ("a b\n", ["--order", "0"], "--order"),
        (None, [], "no corpus"),
    ],
)
def test_bad_input_exits_2(tmp_path, capsys, content, extra, message):
    args = ["train"]
    if content is not None:
        corpus = tmp_path / "c.txt"
        corpus.write_text(content)
        args.append(str(corpus))
    assert main([*args, *extra, "--out", str(tmp_path / "m.arpa")]) == 2
    assert message in capsys.readouterr().err


def test_missing_corpus_exits_2(tmp_path, capsys):
    assert main(["train", str(tmp_path / "nope.txt"), "--out", str(tmp_path / "m.arpa")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_synthetic_corpus(tmp_path):
    posemodel = importlib.import_module("afford_jax.posemodel")
    out = tmp_path / "syn.arpa"
    assert main(["train", "--synthetic", "--order", "3", "--out", str(out)]) == 0
    model = read_arpa(out)
    assert model.order == 3
    # Every configuration pose of the robot is in the vocabulary, so the planner accepts the model.
    names = [str(n) for n in posemodel.load_vocabulary("armar4").names]
    model.to_tables(names)


def test_vocab_file_adds_tokens(tmp_path):
    corpus = tmp_path / "c.txt"
    corpus.write_text("a b a\nb a\n")
    vocab = tmp_path / "v.txt"
    vocab.write_text("a\nb\nc\n")
    out = tmp_path / "m.arpa"
    assert (
        main(["train", str(corpus), "--order", "2", "--vocab", str(vocab), "--out", str(out)]) == 0
    )
    assert "c" in read_arpa(out).vocab
