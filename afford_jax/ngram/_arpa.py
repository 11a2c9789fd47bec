"""ARPA back-off model files (the format SRILM and KenLM read and write).

Layout::

    \\data\\
    ngram 1=<count>
    ...
    \\1-grams:
    <log10 p>  <w1>  [<log10 bow>]
    ...
    \\2-grams:
    <log10 p>  <w1> <w2>  [<log10 bow>]
    ...
    \\end\\

Text before ``\\data\\`` is ignored (SRILM and KenLM allow comments there);
fields are separated by any whitespace. Values are written with 7 decimals
(round-off <= 5e-8 in log10). The reader raises ``ValueError`` with the line
number for anything it cannot take: a bad header, a section out of order, a
line with the wrong number of fields, a non-numeric or NaN value, a positive
log-probability, a duplicate n-gram, a word without a unigram, a section
whose entry count differs from its header, or a missing ``\\end\\``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from afford_jax.ngram._model import NgramModel

_HEADER = re.compile(r"^ngram\s+(\d+)\s*=\s*(\d+)$")
_SECTION = re.compile(r"^\\(\d+)-grams:$")
# log10 p slightly above 0 is writer round-off (p = 1 printed as 0.0000001), not an error.
_MAX_LOGP = 1e-6


def format_arpa(model: NgramModel) -> str:
    """The model as ARPA text (n-grams in sorted order, so output is deterministic)."""
    lines = ["", "\\data\\"]
    lines += [f"ngram {k}={n}" for k, n in model.counts().items()]
    for k in range(1, model.order + 1):
        lines += ["", f"\\{k}-grams:"]
        table, bows = model.logp[k - 1], model.bow[k - 1]
        for gram in sorted(table):
            row = f"{table[gram]:.7f}\t{' '.join(gram)}"
            if gram in bows:
                row += f"\t{bows[gram]:.7f}"
            lines.append(row)
    lines += ["", "\\end\\", ""]
    return "\n".join(lines)


def write_arpa(model: NgramModel, path: str | Path) -> Path:
    """Write ``model`` as an ARPA file; returns the path."""
    path = Path(path)
    path.write_text(format_arpa(model), encoding="utf-8")
    return path


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {text!r} is not a number") from None
    if math.isnan(value):
        raise ValueError(f"{where}: NaN is not a log-probability")
    return value


def parse_arpa(text: str, source: str = "<arpa>") -> NgramModel:
    """Parse ARPA text; ``source`` names the file in error messages."""
    lines = text.splitlines()
    i = 0
    while i < len(lines) and lines[i].strip() != "\\data\\":
        i += 1
    if i == len(lines):
        raise ValueError(f"{source}: no '\\data\\' line; not an ARPA file")
    declared: dict[int, int] = {}
    i += 1
    while i < len(lines):
        line = lines[i].strip()
        if not line:
            i += 1
            continue
        m = _HEADER.match(line)
        if not m:
            break
        k, n = int(m.group(1)), int(m.group(2))
        if k != len(declared) + 1:
            raise ValueError(
                f"{source}:{i + 1}: expected 'ngram {len(declared) + 1}=...', got {line!r}"
            )
        declared[k] = n
        i += 1
    if not declared:
        raise ValueError(f"{source}:{i + 1}: no 'ngram k=count' lines after '\\data\\'")
    order = len(declared)
    logp: list[dict[tuple[str, ...], float]] = [{} for _ in range(order)]
    bow: list[dict[tuple[str, ...], float]] = [{} for _ in range(order)]

    k = 0  # current section; 0 = between header and first section
    section_line = i
    ended = False

    def close_section() -> None:
        if k and len(logp[k - 1]) != declared[k]:
            raise ValueError(
                f"{source}:{section_line}: \\{k}-grams: has {len(logp[k - 1])} entries, header says {declared[k]}"
            )

    while i < len(lines):
        lineno = i + 1
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line == "\\end\\":
            close_section()
            ended = True
            break
        m = _SECTION.match(line)
        if m:
            close_section()
            new_k = int(m.group(1))
            if new_k != k + 1 or new_k > order:
                raise ValueError(
                    f"{source}:{lineno}: unexpected section {line!r} (expected \\{k + 1}-grams:)"
                )
            k, section_line = new_k, lineno
            continue
        if k == 0:
            raise ValueError(f"{source}:{lineno}: expected '\\1-grams:', got {line!r}")
        fields = line.split()
        where = f"{source}:{lineno}"
        if len(fields) not in (k + 1, k + 2):
            raise ValueError(
                f"{where}: a {k}-gram line needs {k + 1} or {k + 2} fields, got {len(fields)}"
            )
        value = _number(fields[0], where)
        if value > _MAX_LOGP:
            raise ValueError(f"{where}: log10 probability {value} > 0")
        gram = tuple(fields[1 : k + 1])
        if gram in logp[k - 1]:
            raise ValueError(f"{where}: duplicate {k}-gram {' '.join(gram)!r}")
        if k > 1:
            unknown = [w for w in gram if (w,) not in logp[0]]
            if unknown:
                raise ValueError(f"{where}: words {unknown} have no unigram")
        logp[k - 1][gram] = value
        if len(fields) == k + 2:
            bow[k - 1][gram] = _number(fields[k + 1], where)
    if not ended:
        raise ValueError(f"{source}:{len(lines)}: file ends without '\\end\\'")
    if k != order:
        raise ValueError(
            f"{source}: header declares {order} orders but only {k} sections were found"
        )
    return NgramModel(order, logp, bow)


def read_arpa(path: str | Path) -> NgramModel:
    """Read an ARPA file (ours, SRILM's or KenLM's) into an :class:`NgramModel`."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"ARPA file {str(path)!r} does not exist")
    return parse_arpa(path.read_text(encoding="utf-8"), source=str(path))
