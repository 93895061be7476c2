"""Design studies at scale (``mmm.study``): ``mmm.sweep(spec)`` and ``mmm sweep SPEC.toml``.

A study is declared (:class:`SweepSpec`, a TOML file: docs/sweep.md), expanded into
independent deterministic tasks (plan one path on one arm variant, simulate every strategy),
run serially or on a dask cluster, and collected into a tidy table (:mod:`.table`, Parquet or
CSV, written atomically, resumable).  :mod:`.plot` draws the common views.
"""

from .plot import plot_metric, plot_strategies, strategy_table
from .runner import TIMING_COLUMNS, SweepResult, spec_from, sweep
from .spec import METRICS, SweepSpec, Task, load_spec
from .table import read_table, to_frame, write_table
from .task import arm_variant, arm_xml, run_task

__all__ = [
    "METRICS",
    "TIMING_COLUMNS",
    "SweepResult",
    "SweepSpec",
    "Task",
    "arm_variant",
    "arm_xml",
    "load_spec",
    "plot_metric",
    "plot_strategies",
    "read_table",
    "run_task",
    "spec_from",
    "strategy_table",
    "sweep",
    "to_frame",
    "write_table",
]
