"""The learning pipeline: motions -> phases -> vocabulary -> token sentences -> models.

``build_pose_models`` runs the paper's steps 2-4 (Section III-B) on any list of
robot motions; ``regenerate`` does it on the synthetic demonstrations and
writes the files shipped in ``posemodel/data/`` (vocabulary, corpus in SRILM
text format, translation model, default 5-gram ARPA model).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afford_jax.posemodel._motion import Motion, MotionAnalysis, analyse_motion
from afford_jax.posemodel._tokens import (
    max_contact_runs,
    phase_tokens,
    read_srilm_text,
    write_srilm_text,
)
from afford_jax.posemodel._translation import TranslationModel, learn_translation, translation_path
from afford_jax.posemodel._vocabulary import (
    DATA_DIR,
    STAIR_COUNTS,
    PoseVocabulary,
    cluster_poses,
    load_vocabulary,
    merge_stair_poses,
    place_on_robot,
    vocabulary_path,
)

DEFAULT_N_MOTIONS = 137
# Walks over a step or stairs (up or down, a hand on a table or ledge beside them where it
# reaches) beside the 137 hallway walks: 20 and their mirror images.
DEFAULT_N_STAIRS = 40
DEFAULT_SEED = 0
NGRAM_ORDER = 5


def corpus_path(robot: str = "armar4") -> Path:
    return DATA_DIR / f"{robot}_corpus.txt"


def arpa_path(robot: str = "armar4") -> Path:
    return DATA_DIR / f"{robot}_5gram.arpa"


@dataclass(frozen=True)
class PoseModels:
    """Everything learned from one set of motions."""

    vocabulary: PoseVocabulary
    sentences: list[list[str]]
    translation: TranslationModel
    analyses: list[MotionAnalysis]


# A phase is on a change of level when the ground under it changes by more than this, or a
# supporting foot stands this much below the pose's ground (m).
STAIR_STEP = 0.03


def stair_phases(an: MotionAnalysis, foot_z: np.ndarray) -> list[bool]:
    """Which phases of an analysed motion lie on a change of level (see ``STAIR_STEP``).

    foot_z: (2,) a resting foot contact point's height above its sole.
    """
    out = []
    for ph in an.phases:
        g = an.ground[ph.start : ph.stop]
        feet = an.ee_rel[ph.mid, 2:, 2]
        on = an.contact[ph.mid, 2:]
        lower = bool(np.any(on & (feet < foot_z - STAIR_STEP)))
        out.append(bool(g.max() - g.min() > STAIR_STEP) or lower)
    return out


def tokens_and_transitions(
    vocab, motions, analyses, foot_z: np.ndarray | None = None
) -> tuple[list[list[str]], list[tuple[str, str, float, float]]]:
    """Token sentences of analysed motions, and their ``(prev, next, displacement, rise)``.

    With ``foot_z`` (the resting feet's contact heights), a phase on a change of level is
    classified among the vocabulary's stair poses, any other among its level poses."""
    sentences: list[list[str]] = []
    transitions: list[tuple[str, str, float, float]] = []
    for _motion, an in zip(motions, analyses, strict=False):
        where = None if foot_z is None else stair_phases(an, foot_z)
        toks, src = phase_tokens(vocab, an.phases, an.ee_rel, where)
        sentences.append(toks)
        for a, b, pa, pb in zip(toks[:-1], toks[1:], src[:-1], src[1:], strict=False):
            ma, mb = an.phases[pa].mid, an.phases[pb].mid
            d = an.advance[mb] - an.advance[ma]
            transitions.append((a, b, float(d), float(an.ground[mb] - an.ground[ma])))
    return sentences, transitions


def build_pose_models(
    robot,
    motions: list[Motion],
    counts: dict[str, int] | None = None,
    seed: int = 0,
    min_count: int = 3,
) -> PoseModels:
    """Segment, cluster, classify and fit the translation model on ``motions``."""
    from afford_jax.posemodel._kinematics import neutral_ee_rel

    if not motions:
        raise ValueError("build_pose_models needs at least one motion")
    analyses = [analyse_motion(robot, m) for m in motions]
    n0 = neutral_ee_rel(robot)
    foot_z = n0[2:, 2]
    # Representative frames of every inner phase (the first and last are the neutral stance),
    # level phases and phases on a change of level apart.
    pools: tuple[dict, dict] = ({}, {})
    for motion, an in zip(motions, analyses, strict=False):
        where = stair_phases(an, foot_z)
        for i, ph in enumerate(an.phases[1:-1], start=1):
            ee, rh = pools[int(where[i])].setdefault(ph.support, ([], []))
            ee.append(an.ee_rel[ph.mid])
            rh.append(motion.root[ph.mid, 2] - an.ground[ph.mid])
    level, stairs = (
        {s: (np.array(ee), np.array(rh)) for s, (ee, rh) in pool.items()} for pool in pools
    )
    h0 = robot.neutral_root_height
    geom = cluster_poses(level, n0, h0, counts, seed)
    if stairs:
        geom = merge_stair_poses(geom, cluster_poses(stairs, n0, h0, STAIR_COUNTS, seed))
    vocab = place_on_robot(robot, geom, {})
    bad = vocab.names[vocab.ik_err.max(axis=1) > 5e-3]
    if len(bad):
        warnings.warn(f"configuration poses with IK error > 5 mm: {list(bad)}", stacklevel=2)
    sentences, transitions = tokens_and_transitions(vocab, motions, analyses, foot_z)
    vocab = dataclasses.replace(vocab, max_contact_run=max_contact_runs(sentences))
    translation = learn_translation(vocab.names, transitions, min_count=min_count)
    return PoseModels(vocab, sentences, translation, analyses)


def regenerate(
    robot_name: str = "armar4",
    n_motions: int = DEFAULT_N_MOTIONS,
    seed: int = DEFAULT_SEED,
    out_dir: str | Path | None = None,
    n_stairs: int = DEFAULT_N_STAIRS,
) -> dict:
    """Generate the synthetic corpus (``n_motions`` hallway walks, ``n_stairs`` walks over a
    step or stairs) and write vocabulary, corpus, translation and ARPA files."""
    from afford_jax.posemodel._demonstrations import synthetic_motions
    from afford_jax.robot import Robot

    robot = Robot.load(robot_name)
    motions = synthetic_motions(robot, n_motions, seed, n_stairs=n_stairs)
    models = build_pose_models(robot, motions, seed=seed)
    out = Path(out_dir) if out_dir is not None else DATA_DIR
    out.mkdir(parents=True, exist_ok=True)
    models.vocabulary.save(out / vocabulary_path(robot.name).name)
    write_srilm_text(models.sentences, out / corpus_path(robot.name).name)
    models.translation.save(out / translation_path(robot.name).name)
    agree = np.mean(
        [
            (an.contact == m.contact).all(axis=1).mean()
            for m, an in zip(motions, models.analyses, strict=False)
        ]
    )
    report = {
        "robot": robot.name,
        "motions": len(motions),
        "stair_motions": int(n_stairs),
        "frames": int(sum(len(m.t) for m in motions)),
        "poses": int(len(models.vocabulary.names)),
        "segmentation_agreement": float(agree),
        "max_ik_err_m": float(models.vocabulary.ik_err.max()),
    }
    try:
        from afford_jax.ngram import train_ngram, write_arpa
    except ImportError:
        report["arpa"] = "skipped: afford_jax.ngram is not available"
    else:
        # Every configuration pose is in the model's vocabulary, seen in the corpus or not.
        model = train_ngram(
            models.sentences,
            order=NGRAM_ORDER,
            variant="interpolated",
            vocab=[str(n) for n in models.vocabulary.names],
        )
        write_arpa(model, out / arpa_path(robot.name).name)
        report["arpa"] = str(out / arpa_path(robot.name).name)
    return report


def synthetic_token_corpus(
    n_motions: int = DEFAULT_N_MOTIONS, seed: int = DEFAULT_SEED, n_stairs: int = DEFAULT_N_STAIRS
) -> list[list[str]]:
    """Token sentences of the synthetic demonstrations of ARMAR-4 (one per motion).

    The default corpus (137 hallway and 40 stair motions, seed 0) ships in
    ``posemodel/data`` and is read from there; other sizes or seeds are generated (IK over
    every frame: tens of seconds).
    """
    if n_motions < 1:
        raise ValueError(f"n_motions must be >= 1, got {n_motions}")
    default = (DEFAULT_N_MOTIONS, DEFAULT_SEED, DEFAULT_N_STAIRS)
    if (n_motions, seed, n_stairs) == default and corpus_path().exists():
        return read_srilm_text(corpus_path())
    from afford_jax.posemodel._demonstrations import synthetic_motions
    from afford_jax.robot import Robot

    robot = Robot.load("armar4")
    vocab = load_vocabulary("armar4", robot)
    from afford_jax.posemodel._kinematics import neutral_ee_rel

    motions = synthetic_motions(robot, n_motions, seed, n_stairs=n_stairs)
    analyses = [analyse_motion(robot, m) for m in motions]
    return tokens_and_transitions(vocab, motions, analyses, neutral_ee_rel(robot)[2:, 2])[0]


def load_default_model(robot: str = "armar4"):
    """The shipped n-gram model (n = 5, interpolated Witten-Bell) of a robot's vocabulary."""
    path = arpa_path(robot)
    if not path.exists():
        have = sorted(p.name.removesuffix("_5gram.arpa") for p in DATA_DIR.glob("*_5gram.arpa"))
        raise ValueError(
            f"no default n-gram model for robot {robot!r} (available: {have}); build it with "
            f"`afford-jax poses --robot {robot}`"
        )
    from afford_jax.ngram import read_arpa

    return read_arpa(path)
