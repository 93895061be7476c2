"""Closed-loop simulation: integrator accuracy, strategies, bad input, files."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT
from reference_integrators import rk4_step
from scipy.integrate import solve_ivp

import mmm
from mmm.dynamics import FlexibleModel
from mmm.errors import SimulationError
from mmm.simulation import (
    Disturbance,
    Simulation,
    default_rotor_inertia,
    simulate,
    sinusoid,
)


@dataclass
class _Plan:
    """A minimal plan (the contract's attributes) built from the split IK, independent of the
    planner: division point at a fixed offset from the task point."""

    arm_hash: str
    path: object
    q: np.ndarray
    strategy: str = "full"

    @property
    def t(self):
        return self.path.t

    def check_arm(self, arm):
        if arm.hash != self.arm_hash:
            raise mmm.ArmMismatchError("plan for another arm")


@pytest.fixture(scope="module")
def arm():
    return mmm.load(ROOT / "urdf" / "paper_4dof.urdf")


@pytest.fixture(scope="module")
def plan(arm):
    # uniform speed, the motion these tolerances were set for (the default is minimum-jerk)
    path = mmm.paths.circle(
        center=(0.7, 0.3), start=(0.9, 0.3), samples=60, duration=2.0, time_law="constant"
    )
    qs, prev = [], None
    for p in path.points:
        s = arm.ik(p, p - np.array([0.22, 0.05]), branch=(1, -1), q_seed=prev)
        qs.append(s.q)
        prev = s.q
    return _Plan(arm.hash, path, np.unwrap(np.array(qs), axis=0))


@pytest.fixture(scope="module")
def fm(arm):
    return FlexibleModel(arm, n_segments=6, rotor_inertia=default_rotor_inertia(arm))


def _reference(fm, x0, xd0, f, span):
    def rhs(_, y):
        n = fm.nx
        return np.concatenate([y[n:], fm.rhs(y[:n], y[n:], f)])

    sol = solve_ivp(
        rhs, (0, span), np.concatenate([x0, xd0]), method="DOP853", rtol=1e-12, atol=1e-14
    )
    return sol.y[: fm.nx, -1]


@pytest.fixture(scope="module")
def fast_run(fm):
    """A fast state (joint rates up to 2 rad/s), a constant force, 0.1 s, and the DOP853 end."""
    x0 = fm.state([0.3, -0.6, 0.9, 0.2], [0.01, 0.001, -0.008, 0.0005])
    xd0 = np.concatenate([[0.5, -0.8, 1.0, 2.0], np.zeros(fm.n_modes)])
    f = np.concatenate([[0.2, -0.1, 0.01, 0.002], np.zeros(fm.n_modes)])
    span = 0.1
    return x0, xd0, f, span, _reference(fm, x0, xd0, f, span)


def test_rk4_is_fourth_order_against_a_tight_reference(fm, fast_run):
    x0, xd0, f, span, ref = fast_run
    errs = {}
    for frozen in (False, True):
        for h in (1e-3, 5e-4, 2.5e-4):
            x, xd = x0, xd0
            for _ in range(round(span / h)):
                x, xd = rk4_step(fm, x, xd, f, h, frozen)
            errs[frozen, h] = np.abs(x - ref).max()
    # exact RK4: error / 16 per halving (fourth order), below 1e-7 at the 1 ms default
    assert 10 < errs[False, 1e-3] / errs[False, 5e-4] < 24
    assert 10 < errs[False, 5e-4] / errs[False, 2.5e-4] < 24
    assert errs[False, 1e-3] < 1e-6
    # frozen mass matrix: first order, but small at 1 ms
    assert errs[True, 1e-3] < 1e-4
    assert errs[True, 1e-3] / errs[True, 5e-4] > 1.5


def test_full_beats_none_and_fixed(arm, plan):
    none = simulate(arm, plan, strategy="none")
    full = simulate(arm, plan, strategy="full")
    fixed = simulate(arm, mmm.plan_baseline(arm, plan.path, "fixed"), strategy="fixed")
    assert full.tip_error_rms < 0.2 * none.tip_error_rms
    assert full.tip_error_rms < 0.5 * fixed.tip_error_rms
    assert none.micro_correction_rms == 0.0 and full.micro_correction_rms > 0
    # the deflections are those of a moving flexible arm, and their signs flip (vibration)
    assert np.abs(none.eps).max() > 1e-4
    assert none.t.shape == (2001,) and none.q.shape == (2001, arm.n_joints)
    assert none.eps.shape == (2001, 2) and none.modal.shape == (2001, 4)


def test_simulator_calls_the_baseline_planner(arm, plan):
    # the folded micro is singular where the path is well inside the macro's reach
    with pytest.warns(mmm.SingularityWarning):
        sim = simulate(arm, plan, strategy="tip")
    assert sim.settings["plan_strategy"] == "tip"


def test_compensation_cancels_a_kinematic_deflection_disturbance(arm, plan):
    d = sinusoid(np.array([0.005, 0.005, 0.01, 0.01]), 0.5)  # within the micro bandwidth
    dist = Disturbance(deflection=d)
    none = simulate(arm, plan, duration=1.0, strategy="none", disturbance=dist)
    full = simulate(arm, plan, duration=1.0, strategy="full", disturbance=dist)
    assert full.tip_error_rms < 0.3 * none.tip_error_rms


def test_tip_force_deflects_the_arm(arm, plan):
    push = Disturbance(tip_force=lambda t: np.array([0.0, 0.5]))
    base = simulate(arm, plan, duration=0.5, strategy="none")
    pushed = simulate(arm, plan, duration=0.5, strategy="none", disturbance=push)
    dy = pushed.tip[:, 1] - base.tip[:, 1]
    assert dy[-100:].mean() > 1e-4  # the tip moves the way it is pushed


def test_gravity_sags_the_arm(arm, plan):
    # in-plane gravity sags these floppy links by about 10 % of their length: at the edge of
    # the validity monitor's range, which is not what this test is about
    with pytest.warns(mmm.ValidityWarning):
        down = simulate(arm, plan, duration=0.5, strategy="none", gravity=True, validity="warn")
    base = simulate(arm, plan, duration=0.5, strategy="none")
    assert (down.tip[:, 1] - base.tip[:, 1])[-100:].mean() < -1e-4
    with pytest.raises(SimulationError, match="gravity"):
        simulate(arm, plan, duration=0.1, gravity=[0.0, 0.0, -9.81])


def test_bad_input(arm, plan):
    with pytest.raises(SimulationError, match="extend='hold'"):
        simulate(arm, plan, duration=3.0)
    held = simulate(arm, plan, duration=2.2, extend="hold", strategy="none")
    assert held.t[-1] == pytest.approx(2.2)
    assert np.allclose(held.q_plan[-1], plan.q[-1])
    other = mmm.load(ROOT / "urdf" / "deluca_2link.urdf")
    with pytest.raises(mmm.ArmMismatchError):
        simulate(other, plan)
    with pytest.raises(SimulationError, match="strategy"):
        simulate(arm, plan, strategy="best")
    with pytest.raises(SimulationError, match="dt"):
        simulate(arm, plan, dt=0.0)
    with pytest.raises(SimulationError, match="integrator"):
        simulate(arm, plan, integrator="euler")
    with pytest.raises(SimulationError, match="iterations"):
        simulate(arm, plan, iterations=0)
    with pytest.raises(mmm.MmmError, match="rotor_inertia"):
        simulate(arm, plan, rotor_inertia=-1.0)


def test_save_load_roundtrip(arm, plan, tmp_path):
    sim = simulate(arm, plan, duration=0.1, strategy="full")
    f = tmp_path / "sim.npz"
    sim.save(f)
    back = Simulation.load(f)
    for name in ("t", "q", "eps", "alpha", "tip", "tip_desired", "q_ref", "tau", "modal"):
        assert np.array_equal(getattr(back, name), getattr(sim, name))
    assert back.strategy == "full" and back.arm_hash == arm.hash
    assert back.tip_error_rms == sim.tip_error_rms
    back.check_arm(arm)
    with pytest.raises(mmm.MissingFileError, match="does not exist"):
        Simulation.load(tmp_path / "missing.npz")


def test_exact_compensation_option(arm, plan):
    one = simulate(arm, plan, duration=0.3, strategy="full")
    newton = simulate(arm, plan, duration=0.3, strategy="full", iterations=3)
    # the Newton-iterated correction differs from the one-step one only at second order
    diff = np.abs(newton.q_ref - one.q_ref).max()
    assert 0 < diff < 0.1 * np.abs(one.micro_correction).max()


def test_progress(arm, plan, capsys):
    seen = []
    simulate(arm, plan, duration=0.1, strategy="none", progress=lambda frac, t: seen.append(frac))
    assert len(seen) >= 9 and seen[-1] == pytest.approx(1.0, abs=0.01)
    simulate(arm, plan, duration=0.05, strategy="none", progress=True)
    lines = capsys.readouterr().err.splitlines()
    # the shared mmm.Progress: piped, a first line, the last at 100 %, then "done"
    assert re.match(r"mmm\.simulate \[none\]: \d+/100 \(\d+ %\)", lines[0]), lines
    assert lines[-2].startswith("mmm.simulate [none]: 100/100 (100 %)"), lines
    assert "t = 0.05 s" in lines[-2] and lines[-1].startswith("mmm.simulate [none]: done in")
    with pytest.raises(mmm.InputError, match="progress = 'yes'"):
        simulate(arm, plan, duration=0.05, strategy="none", progress="yes")


def test_stepper_rk4_is_rk4_step(fm):
    from mmm.dynamics import Stepper

    rng = np.random.default_rng(3)
    x = fm.state(rng.uniform(-1, 1, fm.n_joints), rng.uniform(-0.01, 0.01, fm.n_modes))
    xd = rng.normal(size=fm.nx)
    f = rng.normal(size=fm.nx)
    for method, frozen in (("rk4", False), ("rk4-frozen-mass", True)):
        x1, xd1 = rk4_step(fm, x, xd, f, 1e-3, frozen)
        y1 = Stepper(fm, 1e-3, method).step(np.concatenate([x, xd]), f)
        # the reference solves with numpy on the checked public API: equal up to round-off
        assert np.allclose(y1, np.concatenate([x1, xd1]), rtol=1e-13, atol=1e-13)


def test_extrapolated_rk4_is_second_order_against_a_tight_reference(fm, fast_run):
    from mmm.dynamics import Stepper

    x0, xd0, f, span, ref = fast_run
    errs = {}
    for h in (1e-3, 5e-4, 2.5e-4):
        stepper = Stepper(fm, h, "rk4-extrapolated")
        y = np.concatenate([x0, xd0])
        for _ in range(round(span / h)):
            y = stepper.step(y, f)
        errs[h] = np.abs(y[: fm.nx] - ref).max()
    # mass matrix and bias extrapolated to each step's midpoint: error / 4 per halving
    assert 3 < errs[1e-3] / errs[5e-4] < 5.5
    assert 3 < errs[5e-4] / errs[2.5e-4] < 5.5
    assert errs[1e-3] < 5e-5  # this state moves fast (2 rad/s); the closed loop is below 1e-6


def test_extrapolated_closed_loop_matches_exact_rk4(arm, plan):
    exact = simulate(arm, plan, duration=1.0, strategy="full", integrator="rk4")
    fast = simulate(arm, plan, duration=1.0, strategy="full", integrator="rk4-extrapolated")
    assert exact.settings["integrator"] == "rk4"
    assert fast.settings["integrator"] == "rk4-extrapolated"
    assert np.abs(fast.q - exact.q).max() < 1e-5
    assert np.abs(fast.tip - exact.tip).max() < 1e-6
    assert fast.tip_error_rms == pytest.approx(exact.tip_error_rms, rel=1e-2)


@pytest.mark.parametrize("strategy", ["full", "none"])
def test_folded_control_law_equals_the_step_by_step_one(arm, plan, strategy):
    """The planar fast path (measurement folded into the control law, records computed in
    batch) against the general path, forced by a zero deflection disturbance, and the recorded
    tip and deflections against Pinocchio's forward kinematics and the measurement."""
    from mmm.dynamics import measured_deflection

    fast = simulate(arm, plan, duration=0.3, strategy=strategy)
    zero = Disturbance(deflection=lambda t: np.zeros(arm.n_deflection))
    general = simulate(arm, plan, duration=0.3, strategy=strategy, disturbance=zero)
    for name in ("q", "qd", "eps", "alpha", "tip", "q_ref", "tau", "modal"):
        assert np.allclose(getattr(fast, name), getattr(general, name), rtol=0, atol=1e-11), name
    fm = FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))
    seg = fm.segments
    for k in (0, 150, 300):
        x = np.concatenate([fast.q[k], fast.modal[k]])
        pin.forwardKinematics(seg.model, seg.data, fm.segment_q(x))
        tip = pin.updateFramePlacement(seg.model, seg.data, seg.tip_frame).translation
        assert np.allclose(fast.tip[k], tip @ arm.plane, rtol=0, atol=1e-12)
        d = measured_deflection(fm, x)
        assert np.allclose(np.concatenate([fast.eps[k], fast.alpha[k]]), d, rtol=0, atol=1e-14)


def test_rigid_configuration_matches_the_arm(arm):
    from mmm.simulation import rigid_configuration

    to_pin = rigid_configuration(arm, arm.model)
    for q in np.random.default_rng(5).uniform(-4, 4, (5, arm.n_joints)):
        assert np.allclose(to_pin(q), arm.to_pin(q), rtol=0, atol=1e-15)
