"""Gravity in the plane: the static sag is compensated (mmm.simulation.gravity)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mmm
from mmm.dynamics import measured_deflection, segment_tips, static_equilibrium
from mmm.planner import plan as make_plan
from mmm.reproduce.scenario import paper_arm, reproduction_path
from mmm.simulation import SimulationOptions, Simulator


@pytest.fixture(scope="module")
def arm():
    return paper_arm()


@pytest.fixture(scope="module")
def plan(arm):
    # the reproduction's plan of its circle (mmm reproduce)
    return make_plan(
        arm, reproduction_path(), seed=0, optimizer="ga", refine=False, check_limits=False
    )


def _run(arm, plan, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mmm.SingularityWarning)
        return mmm.simulate(arm, plan, strategy="full", validity="warn", **kw)


def test_full_with_gravity_within_2x_of_full_without(arm, plan):
    without = _run(arm, plan)
    with_g = _run(arm, plan, gravity=True)
    uncompensated = _run(arm, plan, gravity=True, gravity_compensation=False)
    # the links sag by centimetres here (a test that gravity is really on)
    assert np.abs(with_g.eps).max() > 0.02
    assert with_g.tip_error_rms < 2 * without.tip_error_rms
    # and the compensation is what does it
    assert uncompensated.tip_error_rms > 5 * with_g.tip_error_rms


def test_run_starts_at_rest_in_the_static_equilibrium(arm, plan):
    sim = Simulator(arm, plan, "full", SimulationOptions(gravity=True, validity="warn"))
    sag = sim.sag
    assert sag is not None
    fm = sim.model
    x0 = np.concatenate([sag.q[0], sag.delta[0]])
    # an equilibrium: the modal forces vanish at the first sample
    zero = np.zeros(fm.nx)
    r = (fm.K @ x0 + fm.bias(x0, zero))[fm.n_joints :]
    assert np.abs(r).max() < 1e-8
    # and the micro's static compensation puts the sagging segment model's tip on the plan
    tip = segment_tips(fm, x0[None])[0]
    assert np.linalg.norm(tip - arm.tip(plan.q[0])) < 1e-6
    # the measured sag is what the equilibrium gives
    eq = static_equilibrium(fm, sag.q[0])
    assert np.allclose(measured_deflection(fm, eq.state), sag.deflection[0], atol=1e-9)


def test_no_gravity_no_change(arm, plan):
    sim = Simulator(arm, plan, "full", SimulationOptions())
    assert sim.sag is None
