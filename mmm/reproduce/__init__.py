"""``mmm reproduce``: analogues of the paper's Figs. 1-5, the closed-loop simulation figure and
the numbers behind them (``summary.json``)."""

from . import closed_loop
from .paper import (
    EXACT_ITERATIONS,
    FIG5_RATE,
    FIGURE_FORMATS,
    disturbance_test,
    run,
    settle_generations,
)
from .scenario import (
    CASE_TITLES,
    CASES,
    DISTURBANCE_AMPLITUDE,
    DISTURBANCE_FREQUENCY,
    PAPER_CIRCLE,
    REPRODUCTION_CIRCLE,
    VARIANT,
    paper_arm,
    reproduction_path,
)

__all__ = [
    "CASES",
    "CASE_TITLES",
    "DISTURBANCE_AMPLITUDE",
    "DISTURBANCE_FREQUENCY",
    "EXACT_ITERATIONS",
    "FIG5_RATE",
    "FIGURE_FORMATS",
    "PAPER_CIRCLE",
    "REPRODUCTION_CIRCLE",
    "VARIANT",
    "closed_loop",
    "disturbance_test",
    "paper_arm",
    "reproduction_path",
    "run",
    "settle_generations",
]
