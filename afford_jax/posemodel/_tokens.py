"""Configuration-pose classification and token sentences in SRILM's text format.

Each support phase of a motion is assigned to the configuration pose of its
support pose whose contact points (heading-aligned frame below the root) deviate
least from the phase's representative frame, summed over the four end
effectors (paper, Section III-B, step 3). A motion becomes one sentence of
pose names, starting and ending in ``LFRF_1`` (the demonstrations start and
stop in the neutral stance). SRILM's text format: one sentence per line,
tokens separated by single spaces, no sentence markers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afford_jax.posemodel._segment import Phase
from afford_jax.posemodel._support import EE_NAMES, NEUTRAL_POSE, support_mask


def classify_phase(
    vocab, support: str, ee_rel: np.ndarray, on_stairs: bool | None = None
) -> str | None:
    """Name of the configuration pose of ``support`` nearest to contact points ``(4, 3)``.

    ``vocab`` is a ``PoseVocabulary`` (or its geometry); returns ``None`` when the
    vocabulary has no pose of that support. ``on_stairs`` keeps to the stair poses (True)
    or the level ones (False) where the vocabulary has both for that support.
    """
    prefix = np.char.partition(np.asarray(vocab.names).astype(str), "_")[:, 0]
    cand = np.flatnonzero(prefix == support)
    cand = cand[np.asarray(vocab.names)[cand] != NEUTRAL_POSE]
    stairs = getattr(vocab, "stairs", None)
    if on_stairs is not None and stairs is not None:
        kept = cand[np.asarray(stairs, dtype=bool)[cand] == on_stairs]
        cand = kept if len(kept) else cand
    if len(cand) == 0:
        return None
    dev = np.linalg.norm(vocab.ee_rel[cand] - np.asarray(ee_rel)[None], axis=-1).sum(-1)
    return str(vocab.names[cand[int(np.argmin(dev))]])


def phase_tokens(
    vocab, phases: list[Phase], ee_rel: np.ndarray, on_stairs: list[bool] | None = None
) -> tuple[list[str], list[int]]:
    """Tokens of a motion's phases, and the phase index behind each token.

    ``ee_rel (T, 4, 3)`` are the motion's contact points in the heading-aligned frame;
    ``on_stairs`` (one per phase) classifies a phase among the stair or the level poses.
    The first and last phase are the neutral stance ``LFRF_1``; phases whose support has
    no configuration pose are dropped, and repeated tokens merge (one pose, one token).
    """
    tokens: list[str] = []
    source: list[int] = []
    for i, ph in enumerate(phases):
        tok: str | None
        where = None if on_stairs is None else bool(on_stairs[i])
        if (i == 0 or i == len(phases) - 1) and ph.support == "LFRF":
            tok = NEUTRAL_POSE
        else:
            tok = classify_phase(vocab, ph.support, ee_rel[ph.mid], where)
        if tok is None or (tokens and tokens[-1] == tok):
            continue
        tokens.append(tok)
        source.append(i)
    if not tokens or tokens[0] != NEUTRAL_POSE:
        tokens.insert(0, NEUTRAL_POSE)
        source.insert(0, 0)
    if tokens[-1] != NEUTRAL_POSE:
        tokens.append(NEUTRAL_POSE)
        source.append(len(phases) - 1)
    return tokens, source


def max_contact_runs(sentences: list[list[str]]) -> dict[str, int]:
    """Longest run of consecutive poses that keep each end effector in contact."""
    runs = {ee: 0 for ee in EE_NAMES}
    for sent in sentences:
        masks = np.array([support_mask(tok) for tok in sent], dtype=bool).reshape(-1, 4)
        for e, ee in enumerate(EE_NAMES):
            run = 0
            for on in masks[:, e]:
                run = run + 1 if on else 0
                runs[ee] = max(runs[ee], run)
    return runs


def write_srilm_text(sentences: list[list[str]], path: str | Path) -> None:
    """Write sentences in SRILM's text format (one per line, space separated)."""
    for i, sent in enumerate(sentences):
        if not sent or any((not t) or any(c.isspace() for c in t) for t in sent):
            raise ValueError(f"sentence {i} is empty or has a token with whitespace: {sent!r}")
    Path(path).write_text("".join(" ".join(s) + "\n" for s in sentences))


def read_srilm_text(path: str | Path) -> list[list[str]]:
    """Read SRILM text: one sentence per non-empty line; ``<s>``/``</s>`` markers are dropped."""
    out = []
    for line in Path(path).read_text().splitlines():
        toks = [t for t in line.split() if t not in ("<s>", "</s>")]
        if toks:
            out.append(toks)
    return out
