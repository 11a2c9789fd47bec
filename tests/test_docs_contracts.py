"""Contracts apart from measurements: the package's source and ``docs/architecture.md`` state
what the code guarantees and why a choice was made; the figures a run produced (speed-ups,
timings, success shares, iteration counts) live in ``docs/measurements.md``, dated, with the
command that produced them. This test greps for the shapes such figures take."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).parent.parent

_NUM = r"\d+(?:[.,]\d+)*(?:\s*-\s*\d+(?:[.,]\d+)*)?"  # 12, 1.5, 1,510, 2-4, 1.5-8
_WORD = r"(?:two|three|four|five|ten|twenty|tens of|hundreds of)"
_UNIT = r"(?:ns|us|µs|ms|s)"
MEASUREMENT_PATTERNS = {
    "speed-up (Nx faster)": rf"\b{_NUM}\s*x\s+(?:faster|slower)\b",
    "ratio (Nx over / against)": rf"\b{_NUM}x\s+(?:over|against)\b",
    "N times faster": rf"\b(?:{_NUM}|{_WORD})\s+times\s+(?:faster|slower|more|fewer)\b",
    "N times the iterations": rf"\b{_NUM}\s+times\s+the\s+(?:\w+\s+)?iterations\b",
    "share (N % more / of ...)": rf"\b{_NUM}\s*%\s+(?:more|less|fewer|faster|slower|of)\b",
    "success (N % to N %)": rf"\b{_NUM}\s*%\s+to\s+{_NUM}\s*%",
    "timing (took / costs N ms)": rf"\b(?:took|takes|ran|runs|costs?)\s+(?:about\s+|~)?{_NUM}\s*{_UNIT}\b",
    "timing (~N us)": rf"~\s?{_NUM}\s*{_UNIT}\b",
    "timing (N ms against N ms)": rf"\b{_NUM}\s*{_UNIT}\s+against\s+{_NUM}",
    "iterations from a run": rf"\b(?:took|ran)\s+{_NUM}\s+(?:\w+\s+)?iterations\b",
    "throughput (N plans/s)": rf"\b{_NUM}\s+(?:plans|calls|solves|queries|validations|configs)/s\b",
}
_COMPILED = {name: re.compile(p, re.IGNORECASE) for name, p in MEASUREMENT_PATTERNS.items()}


def _contract_files() -> list[Path]:
    return sorted((ROOT / "afford_jax").rglob("*.py")) + [ROOT / "docs" / "architecture.md"]


def measurement_lines(text: str) -> list[tuple[int, str, str]]:
    """(line number, pattern name, line) of every line of ``text`` that reads as a measurement.
    Lines are joined with the next one first, so a figure broken over two lines is found (and
    reported at the line it starts on)."""
    lines = text.splitlines()
    hits = []
    for i, line in enumerate(lines):
        pair = line + " " + (lines[i + 1].strip(" #*\"'") if i + 1 < len(lines) else "")
        for name, rx in _COMPILED.items():
            m = rx.search(pair)
            if m and m.start() < len(line):
                hits.append((i + 1, name, line.strip()))
                break
    return hits


def test_no_measurements_in_code_or_architecture():
    found = []
    for path in _contract_files():
        for lineno, name, line in measurement_lines(path.read_text(encoding="utf-8")):
            found.append(f"{path.relative_to(ROOT)}:{lineno}: {name}: {line}")
    assert not found, (
        "figures from a run belong in docs/measurements.md (dated, with the command); keep the "
        "contract and the reason here, with a pointer:\n" + "\n".join(found)
    )


def test_patterns_catch_measurements_and_spare_contracts():
    caught = [
        "# chunks of 256: 2-3x faster than one big gather",
        "exact mode 16.5x over all fifteen",
        "the polynomials run about ten times faster",
        "the paper's hallways took 1.5-8 times the search iterations",
        "reach about 16 % more of the hand lattice",
        "raised success from 99.29 % to 99.84 %",
        "parsing cost about 6 ms a file",
        "`np.asarray` costs ~10 us per call",
        "1024 lanes x 64 iterations, 54 ms against 605 ms",
        "one kernel call ran 77 IK iterations",
        "13-15 plans/s with 2 threads",
    ]
    spared = [
        "rises 0.10-0.18 m, runs 0.25-0.35 m",
        "5 cm cells; within 2 mm of the reference",
        "voxel None: 3 cm, or 1.25 x cloud_spacing(points)",
        "2 cm or 2.5 times the cloud's surface noise",
        "a 3 x 3 block of rows; 1024 lanes x 64 iterations",
        "every ground-truth top within 2 cm height and 15 % area",
        "max_iterations: int = 20_000",
    ]
    for text in caught:
        assert measurement_lines(text), text
    for text in spared:
        assert not measurement_lines(text), text
    split = "the kernel ran about\n20 % slower at batch 1024\n"
    assert [h[0] for h in measurement_lines(split)] == [2]
