"""Running a study: serially, on a local dask cluster, or on an existing one; resumable.

:func:`sweep` expands the spec into tasks (:meth:`~mmm.sweep.spec.SweepSpec.tasks`), skips
those already in ``out`` (resume), submits the rest to dask.distributed (a
:class:`~distributed.LocalCluster` of one single-threaded process per core by default, or the
scheduler at ``scheduler``), and writes the tidy table atomically as it goes (every
``checkpoint_s`` seconds and at the end), so a killed run loses at most that much work.
``scheduler="serial"`` runs the same task function in this process.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..files import check_output
from ..progress import Progress
from .spec import SweepSpec, Task, load_spec
from .table import read_table, to_frame, write_table
from .task import _one_line, failed_rows, run_task

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SweepResult", "sweep"]

#: the columns that measure time: they differ between runs, everything else is deterministic
TIMING_COLUMNS = ("planning_time_s", "simulation_time_s")


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` did.

    Attributes:
        table: the tidy table (one row per task x simulation run; inputs, metrics, ``error``).
        ran: tasks run now.
        skipped: tasks found finished in ``out`` and not rerun.
        failed_rows: rows with a non-empty ``error``.
        wall_time_s: wall-clock time of this call, s.
        scheduler: ``"serial"``, ``"local"`` or the scheduler's address.
        workers: the number of worker processes (1 for serial).
    """

    table: pd.DataFrame
    ran: int
    skipped: int
    failed_rows: int
    wall_time_s: float
    scheduler: str
    workers: int


def _client(scheduler: str | None, workers: int | None) -> tuple[Any, Any, str, int]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency
        raise InputError(
            "mmm sweep needs dask.distributed: pip install 'dask[distributed]' pyarrow"
        ) from None
    if scheduler is None or scheduler == "local":
        import dask

        n = workers or os.cpu_count() or 1
        # the workers' statistical profiler samples every thread's stack every 10 ms: about
        # 10 % of a CPU-bound task here, for a dashboard nobody looks at
        dask.config.set({"distributed.worker.profile.enabled": False})
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=40,
        )
        client = Client(cluster)
        return client, cluster, "local", n
    client = Client(scheduler)
    n = len(client.scheduler_info().get("workers", {}))
    return client, None, scheduler, n


def sweep(
    spec: SweepSpec | str | os.PathLike[str] | dict[str, Any],
    out: str | os.PathLike[str] | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = True,
    progress: bool = True,
    checkpoint_s: float = 30.0,
    on_row: Callable[[dict[str, Any]], Any] | None = None,
) -> SweepResult:
    """Run a design study.

    Args:
        spec: a :class:`SweepSpec`, a TOML file or a dict of the spec's shape.
        out: the table to write (``.parquet`` or ``.csv``), or ``None`` to keep it in memory.
        scheduler: ``None`` / ``"local"`` (a local cluster: one single-threaded process per
            core, ``workers`` to choose), ``"serial"`` (this process), or the address of a
            running dask scheduler (``"tcp://host:8786"``).
        workers: worker processes of the local cluster (default: the machine's cores).
        resume: skip the tasks already in ``out`` (by ``task_id``).
        progress: print a progress line with ETA to stderr.
        checkpoint_s: write the table at most this often while running, s.
        on_row: called with every finished row (e.g. for a custom progress report).

    Returns:
        The :class:`SweepResult`.

    Raises:
        InputError: a bad spec.
        OutputError: ``out`` with an unknown extension, in a missing or read-only folder, or a
            directory (:func:`mmm.files.check_output`, before any work).
    """
    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = spec_from(spec)
    out_path = None if out is None else check_output(out, (".parquet", ".csv"), "study table")
    tasks = spec.tasks()
    old: list[dict[str, Any]] = []
    if out_path is not None and resume and out_path.exists():
        old = read_table(out_path).to_dict("records")
    ids = {t.task_id for t in tasks}
    done_ids = {r["task_id"] for r in old if r.get("task_id") in ids}
    old = [r for r in old if r.get("task_id") in done_ids]
    todo = [t for t in tasks if t.task_id not in done_ids]
    rows: list[dict[str, Any]] = list(old)
    report = Progress(f"sweep of {len(todo)} tasks", quiet=not progress, interval=10.0)
    failed = 0
    last_write = time.perf_counter()

    def collect(new: Sequence[dict[str, Any]], finished: int) -> None:
        nonlocal failed, last_write
        rows.extend(new)
        failed += sum(1 for r in new if r.get("error"))
        if on_row is not None:
            for r in new:
                on_row(r)
        report(finished, len(todo), f"{failed} failed rows")
        if out_path is not None and time.perf_counter() - last_write > checkpoint_s:
            write_table(to_frame(rows), out_path)
            last_write = time.perf_counter()

    if scheduler == "serial":
        name, n_workers = "serial", 1
        for i, task in enumerate(todo):
            collect(run_task(task), i + 1)
    else:
        name, n_workers = _run_dask(todo, scheduler, workers, collect)
    if todo:
        report.done(f": {failed} failed rows")
    table = to_frame(rows)
    if out_path is not None:
        write_table(table, out_path)
    return SweepResult(
        table=table,
        ran=len(todo),
        skipped=len(tasks) - len(todo),
        failed_rows=int((table["error"] != "").sum()) if len(table) else 0,
        wall_time_s=time.perf_counter() - t_start,
        scheduler=name,
        workers=n_workers,
    )


def _run_dask(
    todo: list[Task],
    scheduler: str | None,
    workers: int | None,
    collect: Callable[[Sequence[dict[str, Any]], int], None],
) -> tuple[str, int]:
    if not todo:
        return ("local" if scheduler in (None, "local") else str(scheduler)), 0
    from distributed import as_completed

    client, cluster, name, n = _client(scheduler, workers)
    try:
        futures = {client.submit(run_task, t, pure=False): t for t in todo}
        for i, fut in enumerate(as_completed(list(futures))):
            try:
                rows = fut.result()
            except Exception as e:  # a worker died or the task could not be unpickled
                rows = failed_rows(futures[fut], _one_line(e))
            collect(rows, i + 1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return name, n


def spec_from(spec: str | os.PathLike[str] | dict[str, Any]) -> SweepSpec:
    """A :class:`SweepSpec` from a TOML file or a dict."""
    if isinstance(spec, dict):
        return SweepSpec.from_dict(spec)
    return load_spec(spec)
