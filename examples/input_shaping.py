"""What vibration-aware timing (input shaping of the time law) buys on the paper arm.

    python examples/input_shaping.py [--count 8]

On ``--count`` random reachable circles (``mmm.paths.random_circles(arm, count, 0)``, 4 s) with
the S-curve and the constant time law, simulates ``none`` and ``full`` without shaping and with
the ZV and ZVD shapers of the first flexural mode (``SimulationOptions.shaping``), each held for
1.5 s after the motion ends.  Prints, per setting, the median over the circles of the tip error
RMS during the motion and of the *residual vibration*: the RMS of the tip error over the last
second of the hold (mm).  docs/dynamics.md quotes its output.  Progress (bar with ETA) on stderr.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import mmm
from mmm import Progress

HOLD_S = 1.5


def run(arm, plan, strategy, shaping):
    """(tip error RMS while moving, residual vibration RMS over the hold's last second), m."""
    opts = mmm.SimulationOptions(shaping=shaping, extend="hold", validity="warn")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the shaped motion lasts longer than the plan (half a period for ZV, one for ZVD)
        moving_s = mmm.Simulator(arm, plan, strategy, opts).duration
        sim = mmm.Simulator(
            arm,
            plan,
            strategy,
            mmm.SimulationOptions(
                shaping=shaping, extend="hold", validity="warn", duration=moving_s + HOLD_S
            ),
        ).run()
    e = sim.tip_error
    moving = sim.t <= sim.t[0] + moving_s
    last = sim.t >= sim.t[-1] - 1.0
    return float(np.sqrt(np.mean(e[moving] ** 2))), float(np.sqrt(np.mean(e[last] ** 2)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=8)
    args = ap.parse_args()
    arm = mmm.load(mmm.bundled("paper_4dof.urdf"))
    print(
        "| time law | strategy | shaping | tip error RMS, moving (mm) | residual vibration (mm) |"
    )
    print("|---|---|---|---|---|")
    bar = Progress("input shaping runs")
    total, done = 2 * 2 * 3 * args.count, 0
    for law in ("s-curve", "constant"):
        circles = mmm.paths.random_circles(arm, args.count, 0, time_law=law)
        plans = [mmm.plan(arm, c, seed=0, check_limits=False) for c in circles]
        for strategy in ("none", "full"):
            for shaping in (None, "zv", "zvd"):
                res = []
                for p in plans:
                    res.append(run(arm, p, strategy, shaping))
                    done += 1
                    bar(done, total, f"{law}, {strategy}, {shaping or 'no shaping'}")
                med = np.median(np.array(res), axis=0)
                print(
                    f"| {law} | `{strategy}` | {shaping or 'none'} | {1e3 * med[0]:.3g} | "
                    f"{1e3 * med[1]:.3g} |",
                    flush=True,
                )
    bar.done()


if __name__ == "__main__":
    main()
