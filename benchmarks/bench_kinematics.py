"""Kinematics benchmark (FK and IK against pytorch-kinematics): ``python benchmarks/bench_kinematics.py [--quick]``."""

import sys

import afford_jax
from afford_jax.bench import format_table
from afford_jax.bench._kinematics import run

if __name__ == "__main__":
    afford_jax.configure()  # the settings afford-jax runs with
    print(format_table(run(quick="--quick" in sys.argv)))
