"""Simulation speed: simulated seconds per wall-clock second for the paper arm.

10 s of closed-loop tracking ("full" strategy) at the default 1 ms control period, for the
exact RK4 (default) and the frozen-mass RK4, and the cost of one dynamics evaluation.
Run: ``python benchmarks/sim_speed.py`` (prints figures; no pass/fail).  The machine's load
average is printed too: wall-clock figures scale with the free CPU; the "per CPU second"
figure (simulated time per second of this process's CPU time) is what an idle core gives.
"""

from __future__ import annotations

import os
import time

import numpy as np

import mmm
from mmm.simulate import default_rotor_inertia, simulate


def _per_call(fn, n=5000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main() -> None:
    arm = mmm.load("urdf/paper_4dof.urdf")
    path = mmm.paths.circle(center=(0.7, 0.3), start=(0.9, 0.3), samples=300, duration=10.0)
    plan = mmm.plan(arm, path, seed=0)
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("paper arm, 10 s simulated, dt = 1 ms, strategy 'full'")
    for n_segments in (8, 4):
        for integrator in ("rk4", "rk4-frozen-mass"):
            c0 = time.process_time()
            sim = simulate(arm, plan, strategy="full", n_segments=n_segments, integrator=integrator)
            cpu = time.process_time() - c0
            span = sim.t[-1] - sim.t[0]
            print(
                f"  n_segments={n_segments:2d} {integrator:16s}: {sim.real_time_factor:5.1f}x real "
                f"time ({sim.wall_time:.2f} s wall; {span / cpu:5.1f}x per CPU second), "
                f"tip error rms {1e3 * sim.tip_error_rms:.3f} mm"
            )
    fm = mmm.FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))
    x = fm.state([0.3, -0.5, 0.7, 0.2], [0.01, 0.001, -0.01, 0.002])
    xd = np.random.default_rng(0).normal(size=fm.nx)
    f = np.zeros(fm.nx)
    t_rhs = _per_call(lambda: fm._rhs(x, xd, f))
    chol = fm._mass_factor(x)
    t_frozen = _per_call(lambda: fm._rhs_frozen(x, xd, f, chol))
    print(
        f"one evaluation of the reduced dynamics (segment model nv = {fm.segments.nv}, "
        f"reduced nx = {fm.nx}): {1e6 * t_rhs:.1f} us (CRBA + RNEA), "
        f"{1e6 * t_frozen:.1f} us with a frozen mass matrix (RNEA)"
    )
    a, b = np.ones(8), np.ones(8)
    print(
        f"calibration: one numpy addition of two 8-vectors costs {1e6 * _per_call(lambda: a + b, 100000):.2f}"
        " us on this machine (compare with yours: the simulator's cost is mostly such calls)"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
