"""Where a frontier call's XLA operations go: ``python benchmarks/profile_frontier.py [SCENARIO DISTANCE BEAM]``.

Records one plan's expansion-kernel calls (as ``replay_frontier.py`` does),
replays them under ``jax.profiler`` and counts the executed XLA CPU thunks per
call, grouped by the depth of the while loops they run in, the operation and
the leading dimension (the lane count), from the optimized HLO. On XLA CPU a
call's time follows the number of operations it runs more than the lanes they
hold, so this shows which loops make a call long. The profiler slows every operation down: the counts
are exact, the printed times are not the unprofiled ones.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import re
import tempfile

import jax
from replay_frontier import record

import afford_jax


def _names(hlo: str) -> dict[str, str]:
    """HLO instruction name -> "loop depth, operation [leading dimension]"."""
    comps: dict[str, list[str]] = {}
    for block in re.split(r"\n(?=\S)", hlo):
        head = re.match(r"(?:ENTRY )?%?([\w.\-]+) ", block)
        if head:
            comps[head.group(1)] = block.split("\n")[1:]
    parent: dict[str, str] = {}  # loop body or condition -> the computation holding the loop
    for name, lines in comps.items():
        for line in lines:
            if " while(" in line:
                for callee in re.findall(r"(?:body|condition)=%?([\w.\-]+)", line):
                    parent[callee] = name

    def depth(c: str) -> int:
        return 1 + depth(parent[c]) if c in parent else 0

    out = {}
    for comp, lines in comps.items():
        d = depth(comp)
        for line in lines:
            m = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = \(?\w+\[(\d*)[^ ]* (\w[\w\-]*)\(", line)
            if not m:
                continue
            op = re.search(r'op_name="([^"]*)"', line)
            what = op.group(1).split("/")[-1] if op else m.group(3)
            out[m.group(1)] = f"depth {d}: {what} [{m.group(2)}]"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="scenario_3")
    ap.add_argument("distance", nargs="?", type=float, default=6.0)
    ap.add_argument("beam", nargs="?", type=int, default=128)
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args()
    _, calls = record(args.scenario, args.distance, args.beam)
    exe = calls[0][0]
    names = _names(exe.as_text())
    for e, a in calls:
        jax.block_until_ready(e(*a))
    with tempfile.TemporaryDirectory() as where:
        with jax.profiler.trace(where, create_perfetto_trace=True):
            for e, a in calls:
                jax.block_until_ready(e(*a))
        trace = sorted(glob.glob(f"{where}/**/*.trace.json.gz", recursive=True))[-1]
        events = json.load(gzip.open(trace))["traceEvents"]
    count, dur = collections.Counter(), collections.Counter()
    for ev in events:
        key = names.get(ev.get("name", "")) if ev.get("ph") == "X" else None
        if key is not None:
            count[key] += 1
            dur[key] += ev.get("dur", 0)
    n = len(calls)
    total = sum(count.values())
    print(f"{args.scenario} {args.distance:g} m, beam {args.beam}: {n} calls, "
          f"{total / n:,.0f} thunks per call")  # fmt: skip
    print(f"{'per call':>9} {'share':>6} {'profiled ms':>11}  loop depth: operation [lanes]")
    for key, c in count.most_common(args.top):
        print(f"{c / n:9.1f} {c / total:6.1%} {dur[key] / 1e3 / n:11.3f}  {key}")
    by_depth = collections.Counter()
    for key, c in count.items():
        by_depth[key.split(":")[0]] += c
    print("by loop depth: " + ", ".join(
        f"{k} {c / n:,.0f} ({c / total:.0%})" for k, c in sorted(by_depth.items())))  # fmt: skip


if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    main()
