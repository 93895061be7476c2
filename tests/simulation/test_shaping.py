"""Vibration-aware timing: ZV/ZVD impulses, shaped sample times, and what they do to a mode."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mmm
from mmm.paths import path_fraction
from mmm.simulation.reference import shaped_times, shaper_impulses


def _vibration(times, amps, f_hz, zeta):
    """Singer & Seering's residual vibration of an impulse sequence on a damped mode
    (1 = an unshaped unit impulse)."""
    w = 2 * np.pi * f_hz
    wd = w * np.sqrt(1 - zeta**2)
    tn = times[-1]
    s = np.sum(amps * np.exp(zeta * w * (times - tn)) * np.exp(1j * wd * times))
    return abs(s)


@pytest.mark.parametrize("zeta", [0.0, 0.02, 0.1])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_impulses_cancel_their_mode(kind, zeta):
    t, a = shaper_impulses(kind, 1.3, zeta)
    assert a.sum() == pytest.approx(1.0) and np.all(a > 0) and t[0] == 0
    assert _vibration(t, a, 1.3, zeta) < 1e-12


def test_zvd_is_robust_to_a_frequency_error():
    for err in (0.9, 1.1):
        zv = _vibration(*shaper_impulses("zv", 1.0), err, 0.0)
        zvd = _vibration(*shaper_impulses("zvd", 1.0), err, 0.0)
        assert zvd < zv / 3 and zv > 0.1  # ZV leaves ~16 %, ZVD ~2.4 % at 10 % error


@pytest.mark.parametrize("law", ["constant", "s-curve", "minimum-jerk"])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_shaped_times_reach_each_sample_when_the_shaped_law_does(law, kind):
    t = np.linspace(0.0, 4.0, 61)
    ts = shaped_times(t, law, kind, 1.1, 0.02)
    ti, ai = shaper_impulses(kind, 1.1, 0.02)
    assert ts[0] == 0.0 and ts[-1] == pytest.approx(4.0 + ti[-1])
    assert np.all(np.diff(ts) > 0)
    u = path_fraction(t / 4.0, law)
    shaped = sum(a * path_fraction((ts - s) / 4.0, law) for s, a in zip(ti, ai, strict=True))
    np.testing.assert_allclose(shaped[1:-1], u[1:-1], atol=1e-9)


@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_a_shaped_ramp_leaves_a_damped_mode_at_rest(kind):
    """An independent check: a mode x'' + 2 z w x' + w^2 x = w^2 u(t) driven by a constant-speed
    ramp u, unshaped and shaped (u_s = sum a_i u(t - t_i)), integrated by scipy."""
    f, z, T = 1.1, 0.02, 2.0
    w = 2 * np.pi * f
    ti, ai = shaper_impulses(kind, f, z)

    def residual(shaped):
        def u(t):
            if not shaped:
                return path_fraction(t / T, "constant")
            return sum(
                a * path_fraction((t - s) / T, "constant") for s, a in zip(ti, ai, strict=True)
            )

        sol = solve_ivp(lambda t, y: [y[1], w * w * (u(t) - y[0]) - 2 * z * w * y[1]],
                        (0.0, T + 3.0), [0.0, 0.0], rtol=1e-10, atol=1e-12, max_step=0.01,
                        dense_output=True)  # fmt: skip
        tt = np.linspace(T + ti[-1] + 0.1, T + 3.0, 400)
        x = sol.sol(tt)[0]
        return np.max(np.abs(x - 1.0))

    free, shaped = residual(False), residual(True)
    assert free > 0.01
    assert shaped < free / 100


def test_shaping_cuts_the_residual_vibration_of_the_flexible_arm(paper_arm):
    (path,) = mmm.paths.random_circles(paper_arm, 1, 0)
    plan = mmm.plan(paper_arm, path, seed=0)

    def residual(shaping):
        opts = mmm.SimulationOptions(shaping=shaping, extend="hold")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mmm.SingularityWarning)
            moving = mmm.Simulator(paper_arm, plan, "none", opts).duration
            opts = mmm.SimulationOptions(shaping=shaping, extend="hold", duration=moving + 1.5)
            sim = mmm.Simulator(paper_arm, plan, "none", opts).run()
        last = sim.t >= sim.t[-1] - 1.0
        # the links' vibration about their mean over the last second of the hold
        eps = sim.eps[last]
        return float(np.sqrt(np.mean((eps - eps.mean(axis=0)) ** 2)))

    free, zvd = residual(None), residual("zvd")
    assert zvd < 0.5 * free


def test_bad_shaping_options():
    with pytest.raises(mmm.SimulationError, match="valid"):
        shaper_impulses("zvdd", 1.0)
    with pytest.raises(mmm.SimulationError, match="expected > 0"):
        shaper_impulses("zv", 0.0)
    with pytest.raises(mmm.SimulationError, match="shaping"):
        mmm.SimulationOptions(shaping="fast")
