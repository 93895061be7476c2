"""What a run that leaves the model's range tells the user to change (mmm.simulation.advice).

The advice rests on the scaling of the quasi-static deflection with the plan's duration
(inertial loads ~ 1/T^2, gravity none), checked here against direct computations; and on
what it recommends: replanning at the duration it names gives a valid closed loop.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import mmm
from mmm.dynamics import quasi_static_deflection
from mmm.simulation.advice import SAFE_FRACTION, motion_advice, motion_load
from mmm.simulation.validity import ValidityLimits

LIM = ValidityLimits()


def _fraction(arm, t, q):
    tr = quasi_static_deflection(arm, t, q)
    L = np.array([f.length for f in arm.flexible])
    n = len(t)
    e = np.abs(tr.eps).reshape(n, len(L), -1).max(axis=(0, 2)) / (LIM.deflection_ratio * L)
    a = np.abs(tr.alpha).reshape(n, len(L), -1).max(axis=(0, 2)) / LIM.slope
    return max(e.max(), a.max())


def test_planar_load_scales_exactly_with_one_over_duration_squared():
    """In the plane of a planar arm gravity does not bend the links: the quasi-static
    deflection is purely inertial, so ``at(T')`` is the direct computation at ``T'``."""
    arm = mmm.load("paper_4dof")
    path = mmm.paths.random_circles(arm, 1, 3, samples=40, duration=1.0)[0]
    plan = mmm.plan(arm, path, seed=0, check_limits=False)
    load = motion_load(arm, plan.t, plan.q, LIM)
    assert load.static < 1e-9 * load.total
    for c in (0.5, 3.0):
        direct = _fraction(arm, plan.t * c, plan.q)
        assert load.at(c * load.duration) == pytest.approx(direct, rel=1e-9)
    T = load.duration_for()
    assert _fraction(arm, plan.t * T / load.duration, plan.q) == pytest.approx(SAFE_FRACTION)


def test_gravity_is_the_part_that_does_not_scale():
    """On the UR5 example (gravity in the bending planes) the static part is what is left at
    a very long duration, and the split reproduces the direct computation at 3 T within 2 %
    of the range (peaks of the two parts add only to first order)."""
    arm = mmm.load("ur5_flexible")
    path = mmm.paths.circle([0.4, 0.2, 0.3], [0.5, 0.2, 0.3], samples=12, duration=1.0)
    plan = mmm.plan(arm, path, seed=0, check_limits=False)
    load = motion_load(arm, plan.t, plan.q, LIM)
    assert load.static > 0 and load.inertial > 0
    slow = _fraction(arm, plan.t * 1000.0, plan.q)
    assert load.static == pytest.approx(slow, abs=0.02)
    assert load.at(3.0) == pytest.approx(_fraction(arm, plan.t * 3.0, plan.q), abs=0.02)


@pytest.mark.parametrize("seed", [3, 21])
def test_a_too_fast_plan_is_told_a_duration_that_works(seed):
    """A 1 s random circle of the paper arm leaves the range; the message says the motion is
    too fast and names a duration; replanned at that duration, the closed loop is valid."""
    arm = mmm.load("paper_4dof")
    path = mmm.paths.random_circles(arm, 1, seed, samples=40, duration=1.0)[0]
    plan = mmm.plan(arm, path, seed=0, check_limits=False)
    with pytest.raises(mmm.SimulationError, match="too fast") as info:
        mmm.simulate(arm, plan, "full")
    found = re.search(r"mmm\.plan\(\.\.\., duration=([0-9.]+)\)", str(info.value))
    assert found, str(info.value)
    T = float(found.group(1))
    assert T > 1.0
    slower = mmm.plan(arm, path, seed=0, duration=T, check_limits=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mmm.ValidityWarning)
        sim = mmm.simulate(arm, slower, "full", validity="warn")
    assert sim.valid


def test_a_slow_plan_that_fails_is_blamed_on_the_closed_loop():
    """The De Luca arm's 20 s circle planned without the compensability floor: the motion's
    own deflection is a few % of the range, so the message blames the closed loop (and points
    to the gains and the compensability), not the duration."""
    arm = mmm.load("deluca_2link")
    path = mmm.paths.random_circles(arm, 1, 7, samples=40, duration=20.0)[0]
    plan = mmm.plan(arm, path, seed=0, check_limits=False, min_compensability=0.0)
    assert motion_load(arm, plan.t, plan.q, LIM).total < SAFE_FRACTION
    with pytest.raises(mmm.SimulationError, match="closed loop is what excites") as info:
        mmm.simulate(arm, plan, "full")
    assert "too fast" not in str(info.value) and "min_compensability" in str(info.value)


def test_advice_without_flexible_links_or_motion():
    arm = mmm.load("paper_4dof")
    q = np.zeros((2, arm.n_joints))
    assert "longer duration" in motion_advice(arm, np.array([0.0, 1.0]), q, LIM)
