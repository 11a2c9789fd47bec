"""Affordance benchmarks: ``python benchmarks/bench_affordance.py [--quick]`` (same as ``afford-jax bench --only affordance``)."""

import sys

from afford_jax.bench import format_table
from afford_jax.bench._affordance import run

if __name__ == "__main__":
    print(format_table(run(quick="--quick" in sys.argv)))
