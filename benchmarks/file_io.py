"""Cost of trustworthy files: save / load times of a plan per format, the share of the atomic
write (fsync + rename) in a save, the load-time checks against the arm, and the fingerprint.

A 2000-sample plan of the paper arm (the fixed-division baseline: cheap to make), saved and
loaded five times per format; ``Plan.load`` alone (format, shapes, checksum) and with
``arm=`` (joint names, fingerprint, tip of every sample within 1e-6 m).  Run:
``python benchmarks/file_io.py`` (prints figures and ratios; no pass/fail).  Figures depend on
the disk (fsync) and on the machine's load, printed first.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import mmm
from mmm.files import atomic_write_bytes

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"


def _best(fn, n: int = 5) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    arm = mmm.load(PAPER)
    arm.__dict__.pop("hash", None)
    t_hash = _best(lambda: (arm.__dict__.pop("hash", None), arm.hash))
    print(f"fingerprint (Arm.hash) of the paper arm: {t_hash * 1e3:.2f} ms")
    path = mmm.paths.circle((0.8, 0.2), (1.0, 0.2), samples=2000, duration=20.0)
    plan = mmm.plan_baseline(arm, path, strategy="fixed")
    with tempfile.TemporaryDirectory() as d:
        print(f"{'format':<8}{'bytes':>10}{'save ms':>10}{'load ms':>10}{'load+arm ms':>13}")
        for ext in (".json", ".npz", ".csv"):
            fn = Path(d) / f"plan{ext}"
            t_save = _best(lambda fn=fn: plan.save(fn))
            t_load = _best(lambda fn=fn: mmm.Plan.load(fn))
            t_arm = _best(lambda fn=fn: mmm.Plan.load(fn, arm=arm))
            size = fn.stat().st_size
            print(
                f"{ext:<8}{size:>10}{t_save * 1e3:>10.1f}{t_load * 1e3:>10.1f}{t_arm * 1e3:>13.1f}"
            )
        data = (Path(d) / "plan.npz").read_bytes()
        plain = Path(d) / "plain.bin"
        t_plain = _best(lambda: plain.write_bytes(data))
        t_atomic = _best(lambda: atomic_write_bytes(Path(d) / "atomic.bin", data))
        print(
            f"writing the {len(data)} bytes of the .npz: plain write {t_plain * 1e3:.2f} ms, "
            f"atomic (temp + fsync + rename + folder fsync) {t_atomic * 1e3:.2f} ms "
            f"(x{t_atomic / t_plain:.1f})"
        )


if __name__ == "__main__":
    main()
