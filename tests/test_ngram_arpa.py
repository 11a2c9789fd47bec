"""ARPA write/read: round trip within 1e-6, and malformed files rejected with their line number."""

import random

import pytest

from afford_jax.ngram import VARIANTS, format_arpa, parse_arpa, read_arpa, train_ngram, write_arpa

# Writer prints 7 decimals (round-off <= 5e-8); the check asked for is 1e-6.
ROUND_TRIP_TOL = 1e-6


@pytest.fixture(scope="module")
def corpus():
    rng = random.Random(3)
    toks = [f"x{i}" for i in range(9)]
    return [
        [
            rng.choice(toks[:4]) if rng.random() < 0.6 else rng.choice(toks)
            for _ in range(rng.randint(1, 12))
        ]
        for _ in range(50)
    ]


@pytest.mark.parametrize("variant", VARIANTS)
def test_round_trip_keeps_every_value(tmp_path, corpus, variant):
    model = train_ngram(corpus, 4, variant)
    back = read_arpa(write_arpa(model, tmp_path / "m.arpa"))
    assert back.order == model.order and set(back.vocab) == set(model.vocab)
    for k in range(model.order):
        assert set(back.logp[k]) == set(model.logp[k]) and set(back.bow[k]) == set(model.bow[k])
        for gram, v in model.logp[k].items():
            assert abs(back.logp[k][gram] - v) <= ROUND_TRIP_TOL, gram
        for gram, v in model.bow[k].items():
            assert abs(back.bow[k][gram] - v) <= ROUND_TRIP_TOL, gram
    # Queries through the backoff chain add at most order-1 bows and one probability.
    for sent in corpus[:10]:
        for i in range(len(sent) + 1):
            tok = sent[i] if i < len(sent) else "</s>"
            ctx = ["<s>", *sent[:i]]
            assert (
                abs(back.logprob(ctx, tok) - model.logprob(ctx, tok))
                <= model.order * ROUND_TRIP_TOL
            )


def test_reads_srilm_style_header_and_spacing():
    text = (
        "written by some toolkit\n\n\\data\\\nngram 1=4\nngram 2=2\n\n\\1-grams:\n"
        "-99\t<s>\t-0.30103\n-0.5  a   -0.2\n-0.4 </s>\n-1.0 <unk>\n\n\\2-grams:\n"
        "-0.1 <s> a\n-0.2 a </s>\n\n\\end\\\n"
    )
    model = parse_arpa(text)
    assert model.order == 2 and set(model.vocab) == {"<s>", "a", "</s>", "<unk>"}
    assert model.logprob(["<s>"], "a") == -0.1  # listed bigram, no arithmetic
    assert model.logprob(["a"], "<unk>") == pytest.approx(
        -0.2 + -1.0
    )  # bow(a) + p(<unk>); float sum


def _good_text(corpus) -> list[str]:
    return format_arpa(train_ngram(corpus, 3)).splitlines()


def _line_of(lines, prefix):
    return next(i for i, line in enumerate(lines) if line.startswith(prefix))


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("bad_number", "not a number"),
        ("too_few_fields", "fields"),
        ("unknown_word", "no unigram"),
        ("duplicate", "duplicate"),
        ("positive", "> 0"),
        ("nan", "NaN"),
        ("count", "header says"),
        ("section_order", "unexpected section"),
    ],
)
def test_malformed_file_names_the_line(corpus, case, match):
    lines = _good_text(corpus)
    first_bigram = _line_of(lines, "\\2-grams:") + 1
    line_no = first_bigram + 1  # 1-based number of the line we break
    logp, *words = lines[first_bigram].split()
    if case == "bad_number":
        lines[first_bigram] = "abc " + " ".join(words)
    elif case == "too_few_fields":
        lines[first_bigram] = f"{logp} {words[0]}"
    elif case == "unknown_word":
        lines[first_bigram] = f"{logp} {words[0]} zzz"
    elif case == "duplicate":
        lines.insert(first_bigram + 1, lines[first_bigram])
        line_no = first_bigram + 2
    elif case == "positive":
        lines[first_bigram] = "0.5 " + " ".join(words)
    elif case == "nan":
        lines[first_bigram] = "nan " + " ".join(words)
    elif case == "count":
        del lines[first_bigram]
        line_no = first_bigram  # the \2-grams: header line
    elif case == "section_order":
        line_no = _line_of(lines, "\\3-grams:") + 1
        lines[line_no - 1] = "\\4-grams:"
    with pytest.raises(ValueError, match=match) as err:
        parse_arpa("\n".join(lines), source="m.arpa")
    assert f"m.arpa:{line_no}:" in str(err.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "no '\\\\data\\\\'"),
        ("\\data\\\n\\1-grams:\n", "ngram k=count"),
        ("\\data\\\nngram 1=1\n\\1-grams:\n-0.5 a\n", "without '\\\\end\\\\'"),
        ("\\data\\\nngram 2=1\n", "expected 'ngram 1="),
    ],
)
def test_malformed_structure(text, match):
    with pytest.raises(ValueError, match=match):
        parse_arpa(text, source="f.arpa")


def test_missing_file_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        read_arpa(tmp_path / "none.arpa")
