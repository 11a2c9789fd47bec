"""Frontier n-gram scoring benchmark: ``python benchmarks/bench_ngram.py [--quick]``."""

import sys

import afford_jax
from afford_jax.bench import format_table
from afford_jax.bench._ngram import run

if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    print(format_table(run(quick="--quick" in sys.argv)))
