"""Reports users run: the paper's Table I reproduced beside its figures, plan and support figures."""

from afford_jax.report._show import interactive_plan, plot_plan
from afford_jax.report._support_figure import plot_support
from afford_jax.report._sweep import default_workers, heatmaps, sweep
from afford_jax.report._table1 import PAPER_TABLE1, table1, to_markdown, write_table1

__all__ = [
    "PAPER_TABLE1",
    "default_workers",
    "heatmaps",
    "interactive_plan",
    "plot_plan",
    "plot_support",
    "sweep",
    "table1",
    "to_markdown",
    "write_table1",
]
