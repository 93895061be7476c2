"""The validity monitor and a closed loop that never crashes on a reachable plan."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mmm
from mmm.simulation import Gains, SimulationOptions, Simulator, default_rotor_inertia, simulate
from mmm.simulation.simulator import TIP_MAX_CORRECTION
from mmm.simulation.validity import ValidityLimits, check_validity


@pytest.fixture(scope="module")
def arm():
    return mmm.load(mmm.bundled("paper_4dof.urdf"))


def _plan(arm, duration, center=(0.7, 0.2), start=(0.7, -0.05), samples=80):
    path = mmm.paths.circle(center, start, samples=samples, duration=duration)
    return mmm.plan(arm, path, seed=0, check_limits=False)


def test_a_too_fast_plan_is_refused_with_what_when_and_what_to_change(arm):
    """The issue's circle (centre (0.7, 0.2) m, 80 samples) in 0.3 s bends the links far beyond
    the small-deflection range: simulate raises, naming the link, the deflection, the time and
    the remedy, instead of returning an absurd result."""
    plan = _plan(arm, 0.3)
    with pytest.raises(mmm.SimulationError) as info:
        simulate(arm, plan, strategy="full")
    msg = str(info.value)
    assert "\n" not in msg
    assert "link" in msg and "mm" in msg and "% of its" in msg and "t = " in msg
    assert "duration" in msg
    # the warning-level variant finishes and marks the result invalid
    with pytest.warns(mmm.ValidityWarning, match="small-deflection range"):
        sim = simulate(arm, plan, strategy="none", validity="warn")
    assert not sim.valid and "small-deflection" in sim.validity["message"]
    assert max(sim.validity["peak_deflection_ratio"]) > 0.10


def test_the_verdict_agrees_with_an_independent_check_of_the_records(arm):
    """``validity="warn"``: the recorded peaks are the records' own maxima over |eps| / L."""
    plan = _plan(arm, 1.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = simulate(arm, plan, strategy="none", validity="warn")
    lengths = np.array([f.length for f in arm.flexible])
    peak = np.abs(sim.eps).max(axis=0) / lengths
    assert np.allclose(sim.validity["peak_deflection_ratio"], peak, rtol=1e-12)
    assert np.allclose(sim.validity["peak_slope_rad"], np.abs(sim.alpha).max(axis=0))
    assert sim.valid == bool(peak.max() <= 0.10 and np.abs(sim.alpha).max() <= 0.2)


def test_a_gentle_plan_is_valid(arm):
    plan = _plan(arm, 8.0, center=(0.6, 0.3), start=(0.6, 0.15), samples=60)
    sim = simulate(arm, plan, strategy="full")
    assert sim.valid and sim.validity["message"].startswith("valid")


def test_check_validity_limits_and_first_crossing(arm):
    t = np.linspace(0, 1, 11)
    d = np.zeros((11, 4))
    d[6:, 0] = 0.06  # link1's eps crosses 10 % of 0.5 m at t = 0.6 s
    v = check_validity(arm, t, d)
    assert not v.valid and "link1" in v.message and "t = 0.6 s" in v.message
    v = check_validity(arm, t, d, ValidityLimits(deflection_ratio=0.2))
    assert v.valid
    d[3, 3] = 0.3  # link2's slope crosses first, at 0.3 s
    v = check_validity(arm, t, d)
    assert "link2's tip slope" in v.message and "t = 0.3 s" in v.message
    d[8, 1] = np.nan
    assert "diverged" in check_validity(arm, t, d).message


def test_no_model_error_escapes_a_diverging_run(arm):
    """An unstable controller (absurd gains at a coarse control period) makes the state leave
    the model: the user gets a SimulationError saying when, not a ModelError from deep inside."""
    plan = _plan(arm, 4.0, center=(0.6, 0.3), start=(0.6, 0.05), samples=60)
    gains = Gains(kp=np.full(4, 4e5), kd=np.full(4, 2e3))
    with pytest.raises(mmm.SimulationError, match="diverged at t = "):
        simulate(arm, plan, strategy="full", gains=gains, dt=5e-3, validity="off")


@pytest.mark.parametrize("index", range(8))
def test_the_tip_baseline_stays_bounded_near_its_singular_micro(arm, index):
    """The folded micro of the "tip" strategy is singular by construction; its correction is
    damped and bounded, so the run ends (valid or not) without diverging, on reachable circles
    that made it raise a ModelError before (random_circles, seed 0, uniform speed)."""
    path = mmm.paths.random_circles(arm, 8, 0, time_law="constant")[index]
    plan = mmm.plan_baseline(arm, path, "tip")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = simulate(arm, plan, strategy="tip", validity="warn")
    assert np.all(np.isfinite(sim.q)) and np.all(np.isfinite(sim.tip))
    corr = np.abs(sim.micro_correction)
    assert corr.max() <= TIP_MAX_CORRECTION + 1e-12


def test_the_fixed_baseline_finds_a_micro_shape_the_macro_can_carry(arm):
    """A circle close to the base is out of reach of the macro with the micro stretched or in
    the first sample's shape; the baseline holds the nearest micro shape that works."""
    path = mmm.paths.circle((0.04, 0.31), (0.04, 0.08), samples=60)
    plan = mmm.plan_baseline(arm, path, "fixed")
    assert np.ptp(plan.q[:, arm.micro_idx], axis=0).max() == 0.0  # the micro is held
    tips = np.array([arm.tip(q) for q in plan.q])
    assert np.abs(tips - path.points).max() < 1e-6


def test_simulator_refuses_a_mismatched_baseline_plan(arm):
    plan = _plan(arm, 4.0, center=(0.6, 0.3), start=(0.6, 0.05), samples=40)
    with pytest.raises(mmm.SimulationError, match="baseline"):
        Simulator(arm, plan, "fixed")


def test_validity_option_is_checked(arm):
    with pytest.raises(mmm.SimulationError, match="validity"):
        SimulationOptions(validity="loud")


def test_the_limits_lie_where_the_model_still_agrees_with_a_finer_one(arm):
    """Why 10 % / 0.2 rad: the 2-mode, 8-segment model and a 4-mode, 20-segment model of the
    same arm, driven by the same plan, agree to about 1 % of the peak deflection at small and
    at large deflection (here up to the limit), so the model's truncation is not what limits
    it; the limits sit where the straight mode shapes and the strip's strain stop being small."""
    xml = mmm.bundled("paper_4dof.urdf").read_text()
    fine = mmm.load(xml.replace('modes="2"', 'modes="4"'))
    for duration in (4.0, 2.2):
        path = mmm.paths.circle((0.7, 0.2), (0.7, -0.05), samples=80, duration=duration)
        plan = mmm.plan(arm, path, seed=0, check_limits=False)
        plan_fine = mmm.Plan(**{**plan.__dict__, "arm_hash": fine.hash})
        a = simulate(arm, plan, strategy="none", validity="off", integrator="rk4")
        b = simulate(fine, plan_fine, strategy="none", validity="off", integrator="rk4",
                     n_segments=20)  # fmt: skip
        peak = np.abs(b.eps).max()
        assert np.abs(a.tip - b.tip).max() < 0.02 * peak
    assert peak / 0.5 > 0.05  # the second run bends the links well beyond small deflections


def test_a_bounded_correction_keeps_a_full_run_valid_where_the_micro_runs_out_of_reach(arm):
    """Circle 47 of random_circles(arm, ., 0) with the light drives of the floors alone
    (``default_rotor_inertia(arm, load_ratio=inf)``): the macro lags by centimetres and the
    micro, asked to cancel it near the edge of its reach, turns by more than 3 rad; bounded at
    1.5 rad it stays within the bound and the model's range (sweep study, docs/dynamics.md).
    With the default drives (load rule) the same circle stays valid either way, and the bound
    still holds."""
    path = mmm.paths.random_circles(arm, 48, 0)[47]
    plan = mmm.plan(arm, path, seed=0)
    light = default_rotor_inertia(arm, load_ratio=np.inf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        free = simulate(arm, plan, validity="warn", rotor_inertia=light)
        bounded = simulate(arm, plan, validity="warn", max_correction=1.5, rotor_inertia=light)
        default = simulate(arm, plan, validity="warn", max_correction=1.5)
    assert not free.valid and np.abs(free.micro_correction).max() > 3.0
    assert bounded.valid
    assert np.abs(bounded.micro_correction).max() <= 1.5 + 1e-9
    assert bounded.tip_error_rms < free.tip_error_rms
    assert default.valid and np.abs(default.micro_correction).max() <= 1.5 + 1e-9


@pytest.mark.parametrize("bad", [0.0, -1.0, "large", True, float("nan")])
def test_max_correction_is_checked(bad):
    with pytest.raises(mmm.SimulationError, match="max_correction"):
        SimulationOptions(max_correction=bad)
