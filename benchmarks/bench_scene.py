"""Scene capture and primitive extraction benchmark: ``python benchmarks/bench_scene.py [--quick]``."""

import sys

from afford_jax.bench import format_table
from afford_jax.bench._scene import run

if __name__ == "__main__":
    print(format_table(run(quick="--quick" in sys.argv)))
