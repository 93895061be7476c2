"""Sweep benchmark: the example study serially and on a local dask cluster, and the
scheduler's per-task overhead.

    python benchmarks/sweep_speed.py [--count 24] [--workers 2]

Runs the first ``--count`` circles of ``examples/sweep_robustness.toml`` (all four strategies)
with ``scheduler="serial"`` and on a ``LocalCluster`` of ``--workers`` single-threaded
processes (cluster start-up included), checks that both give the same table (timing columns
apart), and prints the wall times and the speed-up.  Then it submits 200 empty tasks to a
running cluster and prints the scheduler's overhead per task.  Prints figures and ratios; no
pass/fail.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from mmm.study import TIMING_COLUMNS, load_spec, sweep

ROOT = Path(__file__).resolve().parents[1]


def _noop(x: int) -> int:
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=24, help="circles of the study (default 24)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    spec = load_spec(ROOT / "examples" / "sweep_robustness.toml")
    spec = type(spec).from_dict(
        {
            "study": {"name": spec.name},
            "arms": spec.arms,
            "paths": {**spec.paths, "count": args.count},
            "planner": spec.planner,
            "simulation": spec.simulation,
            "metrics": list(spec.metrics),
        }
    )
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    print(f"study: {args.count} circles x {len(spec.simulation['strategies'])} strategies")
    t = time.perf_counter()
    serial = sweep(spec, scheduler="serial", progress=False)
    t_serial = time.perf_counter() - t
    t = time.perf_counter()
    par = sweep(spec, workers=args.workers, progress=False)
    t_par = time.perf_counter() - t
    cols = [c for c in serial.table.columns if c not in TIMING_COLUMNS]
    same = serial.table[cols].equals(par.table[cols])
    print(
        f"serial:                    {t_serial:7.1f} s wall ({t_serial / args.count:.2f} s per task)"
    )
    print(
        f"local cluster, {args.workers} workers: {t_par:7.1f} s wall (start-up included), "
        f"speed-up {t_serial / t_par:.2f}x; same table: {same}"
    )

    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=args.workers,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=40,
        ) as cluster,
        Client(cluster) as client,
    ):
        client.gather(client.map(_noop, range(10)))  # warm up
        n = 200
        t = time.perf_counter()
        client.gather(client.map(_noop, range(n), pure=False))
        per = (time.perf_counter() - t) / n
    print(
        f"scheduler overhead: {1e3 * per:.2f} ms per empty task ({n} tasks, {args.workers} workers)"
    )
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
