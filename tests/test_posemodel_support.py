"""Support-pose names, mirroring, SRILM text and contact runs (no robot needed)."""

import itertools

import numpy as np
import pytest

from afford_jax.posemodel import SUPPORT_POSES
from afford_jax.posemodel._support import mirror_points, mirror_support, support_mask, support_name
from afford_jax.posemodel._tokens import max_contact_runs, read_srilm_text, write_srilm_text
from afford_jax.posemodel._translation import learn_translation
from afford_jax.robot import EE_NAMES


def test_support_poses_are_all_contact_sets_with_a_foot():
    expected = set()
    for bits in itertools.product([False, True], repeat=4):
        mask = dict(zip(EE_NAMES, bits, strict=False))
        if mask["LF"] or mask["RF"]:
            expected.add(frozenset(e for e in EE_NAMES if mask[e]))
    got = {
        frozenset(e for e, m in zip(EE_NAMES, support_mask(s), strict=False) if m)
        for s in SUPPORT_POSES
    }
    assert got == expected and len(SUPPORT_POSES) == 12
    assert {"LFRF", "LFRFLH", "LFRFLHRH", "LFLH", "RFRH"} <= set(SUPPORT_POSES)
    for s in SUPPORT_POSES:
        assert support_name(support_mask(s)) == s
        assert mirror_support(mirror_support(s)) == s
    assert mirror_support("LFLH_3") == "RFRH_3"
    assert support_name(np.array([True, True, False, False])) == "none"
    with pytest.raises(ValueError, match="unknown support pose"):
        support_mask("LHRH")


def test_mirror_points_is_an_involution_swapping_sides():
    pts = np.random.default_rng(0).normal(size=(5, 4, 3))
    m = mirror_points(pts)
    np.testing.assert_array_equal(mirror_points(m), pts)
    np.testing.assert_array_equal(m[:, EE_NAMES.index("LH"), 1], -pts[:, EE_NAMES.index("RH"), 1])


def test_srilm_text_round_trip_and_bad_tokens(tmp_path):
    sents = [["LFRF_1", "LF_2", "LFRF_3", "LFRF_1"], ["LFRF_1", "RFRH_1", "LFRF_1"]]
    path = tmp_path / "corpus.txt"
    write_srilm_text(sents, path)
    assert path.read_text().splitlines()[0] == "LFRF_1 LF_2 LFRF_3 LFRF_1"
    assert read_srilm_text(path) == sents
    with pytest.raises(ValueError, match="whitespace"):
        write_srilm_text([["a b"]], path)


def test_max_contact_runs_counts_consecutive_poses():
    sents = [["LFRF_1", "LFRFLH_1", "LFLH_2", "LFRFLH_3", "LFRF_2", "LFRFLH_1", "LFRF_1"]]
    runs = max_contact_runs(sents)
    assert runs["LH"] == 3 and runs["RH"] == 0


def test_translation_back_off_matches_direct_means():
    names = ["A_1", "B_1", "C_1"]
    data = [("A_1", "B_1", 0.1), ("A_1", "B_1", 0.3), ("C_1", "B_1", 0.5), ("B_1", "C_1", 0.2)]
    model = learn_translation(names, data, min_count=2)
    allmean = np.mean([d for *_, d in data])
    # Float32 storage: 1e-6 relative.
    assert model.table[0, 1] == pytest.approx(0.2, rel=1e-6)  # seen twice: its own mean
    assert model.table[2, 1] == pytest.approx(np.mean([0.1, 0.3, 0.5]), rel=1e-6)  # once: into B
    assert model.table[1, 2] == pytest.approx(allmean, rel=1e-6)  # C seen once: global mean
    assert model.table[0, 0] == pytest.approx(allmean, rel=1e-6)
    assert model.counts[0, 1] == 2 and model.source[0, 1] == 2 and model.source[2, 1] == 1
    with pytest.raises(ValueError, match="not in the vocabulary"):
        learn_translation(names, [("A_1", "Z_9", 0.1)])
    with pytest.raises(ValueError, match="finite"):
        learn_translation(names, [("A_1", "B_1", float("nan"))])
