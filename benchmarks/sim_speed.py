"""Simulation speed: simulated seconds per wall-clock second for the paper arm.

10 s of closed-loop tracking ("full" strategy) at the default 1 ms control period, for the
exact RK4 (default), the extrapolated-terms RK4 and the frozen-mass RK4, each run three times;
then the accuracy cost of the cheaper integrators against the exact one on the same run, and
the cost of one step of each; then each accuracy level (``simulate(accuracy=...)``: segment
count and modes per link, with its stated frequency tolerance) with its real-time factor and
its distance to the ``"fine"`` run.  Run: ``python benchmarks/sim_speed.py`` (prints figures and
ratios; no pass/fail).  The machine's load average is printed too: wall-clock figures scale
with the free CPU; the "per CPU second" figure (simulated time per second of this process's
CPU time, ``time.process_time``) is what an idle core gives.
"""

from __future__ import annotations

import os
import time

import numpy as np

import mmm
from mmm.dynamics import ACCURACY, Stepper
from mmm.simulation import default_rotor_inertia, simulate

INTEGRATORS = ("rk4", "rk4-extrapolated", "rk4-frozen-mass")


def _per_call(fn, n=5000) -> float:
    """Seconds of CPU time per call."""
    fn()
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n


def _timed(repeats: int, **kw):
    """The best wall and CPU time of ``repeats`` runs of ``simulate(**kw)``, and the run."""
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        sim = simulate(**kw)
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - w0)
    return min(walls), min(cpus), sim


def accuracy_levels(arm, plan, repeats: int = 3) -> None:
    """Real-time factor and accuracy of each accuracy level on the 10 s run."""
    print("accuracy levels (simulate(accuracy=...), default integrator rk4-extrapolated):")
    sims = {}
    for name, level in ACCURACY.items():
        wall, cpu, sim = _timed(repeats, arm=arm, plan=plan, strategy="full", accuracy=name)
        sims[name] = sim
        span = sim.t[-1] - sim.t[0]
        print(
            f"  {name:8s} (n_segments={level.n_segments:2d}, {sim.settings['n_modes']} modes; "
            f"first {level.frequencies} locked frequencies within {100 * level.tolerance:g} %): "
            f"{span / wall:5.1f}x real time (wall), {span / cpu:5.1f}x per CPU second; "
            f"tip error rms {1e3 * sim.tip_error_rms:.4f} mm"
        )
    fine = sims["fine"]
    scale = np.abs(fine.eps).max()
    for name in ("fast", "default"):
        s = sims[name]
        print(
            f"  {name:8s} vs fine: max |eps - eps_fine| {1e3 * np.abs(s.eps - fine.eps).max():.3f} "
            f"mm ({100 * np.abs(s.eps - fine.eps).max() / scale:.2f} % of the largest "
            f"deflection), tip error rms {1e3 * s.tip_error_rms:.4f} vs "
            f"{1e3 * fine.tip_error_rms:.4f} mm"
        )


def main(repeats: int = 3) -> None:
    arm = mmm.load(mmm.bundled("paper_4dof.urdf"))
    path = mmm.paths.circle(center=(0.7, 0.3), start=(0.9, 0.3), samples=300, duration=10.0)
    plan = mmm.plan(arm, path, seed=0)
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"paper arm, 10 s simulated, dt = 1 ms, strategy 'full', best of {repeats} runs")
    sims = {}
    for n_segments in (8, 4):
        for integrator in INTEGRATORS:
            walls, cpus = [], []
            for _ in range(repeats):
                w0, c0 = time.perf_counter(), time.process_time()
                sim = simulate(
                    arm, plan, strategy="full", n_segments=n_segments, integrator=integrator
                )
                cpus.append(time.process_time() - c0)
                walls.append(time.perf_counter() - w0)
            span = sim.t[-1] - sim.t[0]
            sims[n_segments, integrator] = sim
            print(
                f"  n_segments={n_segments:2d} {integrator:16s}: {span / min(walls):5.1f}x real "
                f"time (wall, {min(walls):.2f} s), {span / min(cpus):5.1f}x per CPU second "
                f"({1e6 * min(cpus) / len(sim.t):.0f} us CPU per control step, setup included); "
                f"tip error rms {1e3 * sim.tip_error_rms:.4f} mm"
            )
    print("accuracy cost against the exact RK4 on the same 10 s run (n_segments=8):")
    exact = sims[8, "rk4"]
    for integrator in INTEGRATORS[1:]:
        s = sims[8, integrator]
        print(
            f"  {integrator:16s}: max |q - q_rk4| {np.abs(s.q - exact.q).max():.1e} rad, "
            f"max |tip - tip_rk4| {np.abs(s.tip - exact.tip).max():.1e} m, "
            f"tip error rms {1e3 * s.tip_error_rms:.5f} mm vs {1e3 * exact.tip_error_rms:.5f} mm"
        )
    fm = mmm.FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))
    x = fm.state([0.3, -0.5, 0.7, 0.2], [0.01, 0.001, -0.01, 0.002])
    xd = np.random.default_rng(0).normal(size=fm.nx)
    y = np.concatenate([x, xd])
    f = np.zeros(fm.nx)
    rk4 = Stepper(fm, 1e-3, "rk4")
    ext = Stepper(fm, 1e-3, "rk4-extrapolated", closed_loop=True)
    t_acc = _per_call(lambda: rk4.acceleration(y, f))
    t_rk4 = _per_call(lambda: rk4.step(y, f))
    t_ext = _per_call(lambda: ext.step(y, f))
    print(
        f"one dynamics evaluation (segment model nv = {fm.segments.nv}, reduced nx = {fm.nx}, "
        f"RNEA + CRBA + projection + Cholesky solve): {1e6 * t_acc:.1f} us; one 1 ms step: "
        f"rk4 {1e6 * t_rk4:.1f} us, rk4-extrapolated {1e6 * t_ext:.1f} us "
        f"(ratio {t_rk4 / t_ext:.1f})"
    )
    a, b, m = np.ones(8), np.ones(8), np.ones((8, 8))
    print(
        f"calibration: one numpy addition of two 8-vectors costs "
        f"{1e6 * _per_call(lambda: a + b, 100000):.2f} us, an 8x8 matrix-vector product "
        f"{1e6 * _per_call(lambda: m.dot(a), 100000):.2f} us with .dot and "
        f"{1e6 * _per_call(lambda: m @ a, 100000):.2f} us with @ on this machine (the "
        "simulator's cost is mostly such calls)"
    )
    accuracy_levels(arm, plan, repeats)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
