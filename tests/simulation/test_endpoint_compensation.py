"""Endpoint compensation: modal filter, macro-error maps, exact remainder, stability analysis."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg
from conftest import ROOT

import mmm
from mmm.dynamics import FlexibleModel, deflection_map
from mmm.errors import SimulationError
from mmm.simulation import (
    EndpointCompensation,
    FoldedCompensation,
    SimulationOptions,
    Simulator,
    compensation_maps,
    default_rotor_inertia,
    locked_modes,
    modal_filters,
    modal_projector,
    simulate,
)
from mmm.simulation.stability import _expm, _open_loop, loop_growth


@pytest.fixture(scope="module")
def arm():
    return mmm.load(ROOT / "urdf" / "paper_4dof.urdf")


@pytest.fixture(scope="module")
def fm(arm):
    return FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))


@pytest.fixture(scope="module")
def plan(arm):
    """A fast circle (2.5 s, s-curve) on which the paper's law leaves millimetres."""
    path = mmm.paths.circle(center=(0.75, 0.25), start=(0.95, 0.25), samples=80, duration=2.5)
    return mmm.plan(arm, path, seed=0)


CONFIGS = np.array([[0.3, 0.6, -1.2, 1.4], [-0.4, 1.1, 0.5, -1.6], [1.0, 0.2, -2.0, 1.0]])


@pytest.mark.parametrize("q", CONFIGS)
def test_modal_projector_keeps_exactly_the_first_modes(fm, q):
    M, Phi = locked_modes(fm, q)
    n = fm.n_joints
    # the modes solve K phi = w^2 M phi, mass-normalised
    w2 = np.diag(Phi.T @ fm.K[n:, n:] @ Phi)
    assert np.allclose(Phi.T @ M @ Phi, np.eye(fm.n_modes), atol=1e-9)
    assert np.all(np.diff(w2) > 0)
    for r in range(fm.n_modes + 1):
        P = modal_projector(fm, q, r)
        assert np.allclose(P @ P, P, atol=1e-9)
        assert np.allclose(P @ Phi[:, :r], Phi[:, :r], atol=1e-9)
        assert np.allclose(P @ Phi[:, r:], 0.0, atol=1e-9)


def test_modal_filter_passes_the_measured_deflection_of_kept_modes(fm, arm):
    C = deflection_map(fm)
    q = CONFIGS[0]
    F = modal_filters(fm, q[None], 2, C)[0]
    _, Phi = locked_modes(fm, q)
    for i in range(fm.n_modes):
        d = C @ Phi[:, i]  # the measurement of mode i alone
        assert np.allclose(F @ d, d if i < 2 else 0.0, atol=1e-9 * np.abs(d).max())


def test_macro_map_cancels_a_macro_joint_error(arm):
    rng = np.random.default_rng(4)
    q = CONFIGS[:2]
    maps = compensation_maps(arm, q, 1e-3)
    assert not maps.damped
    for k in range(len(q)):
        J = arm.jacobians(q[k])
        e = rng.normal(size=arm.n_macro)
        # first order: the tip motion of a macro error is cancelled by the micro's
        assert np.allclose(J.tip_macro @ e + J.tip_micro @ (maps.macro[k] @ e), 0.0, atol=1e-12)
        # and the same identity for the deflection map (paper eq. 11)
        d = rng.normal(size=arm.n_deflection)
        Jd = arm.deflection_jacobian(q[k])
        assert np.allclose(Jd @ d + J.tip_micro @ (maps.deflection[k] @ d), 0.0, atol=1e-12)


def test_compensate_to_a_target_with_the_macro_off_the_plan(arm):
    """``target``: the micro cancels a macro joint error and the deflection, exactly."""
    q_plan = CONFIGS[0]
    q = q_plan.copy()
    q[arm.macro_idx] += [2e-3, -3e-3]
    eps, alpha = np.array([0.01, -0.006]), np.array([0.02, -0.01])
    target = arm.tip(q_plan)
    comp = arm.compensate(q, eps, alpha, iterations=8, target=target)
    assert comp.residual < 1e-10
    assert np.linalg.norm(arm.tip(comp.q, eps, alpha) - target) < 1e-10
    assert np.array_equal(comp.q[arm.macro_idx], q[arm.macro_idx])
    one = arm.compensate(q, eps, alpha, iterations=1, target=target)
    # the one-step correction is first order: its residual is small against the error
    assert one.residual < 0.1 * one.error_before
    with pytest.raises(mmm.InputError, match="target"):
        arm.compensate(q, eps, alpha, target=[1.0, 2.0, 3.0])


def test_newton_micro_converges_quadratically(arm):
    q = CONFIGS[1].copy()
    delta = np.array([0.012, 0.004, 0.03, 0.01])
    target = arm.tip(q)
    residuals = [arm.newton_micro(q, delta, target, steps).residual for steps in range(5)]
    assert residuals[0] > 1e-2
    for a, b in itertools.pairwise(residuals[:4]):
        assert b < 5.0 * a**2  # quadratic convergence: e_{k+1} <= c e_k^2, c ~ 2.3 1/m here
    assert residuals[4] < 1e-12


def test_expm_matches_scipy():
    rng = np.random.default_rng(0)
    for scale in (1e-3, 0.3, 5.0, 80.0):
        X = rng.normal(size=(20, 20)) * scale / 20
        ref = scipy.linalg.expm(X)
        assert np.allclose(_expm(X), ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())


def test_sampled_loop_growth_matches_the_continuous_loop(arm, fm):
    """With a small period the sampled loop's growth tends to the continuous one's
    (independent: ``scipy.linalg.eigvals`` of the continuous closed loop)."""
    from mmm.simulation import ComputedTorque, default_gains

    torque = ComputedTorque(arm, fm.rotor_inertia, np.zeros(3))
    gains = default_gains(arm)
    q = CONFIGS[0]
    n, nx = fm.n_joints, fm.nx
    kpd = np.zeros((n, 2 * nx))
    kpd[np.arange(n), np.arange(n)] = gains.kp
    kpd[np.arange(n), nx + np.arange(n)] = gains.kd
    maps = compensation_maps(arm, q[None], 1e-3)
    C = deflection_map(fm)
    comp = maps.deflection[0] @ C @ modal_projector(fm, q, 2)
    dt = 1e-5
    sampled = loop_growth(
        fm, _open_loop(fm, q, dt), torque.mass(q), kpd, arm.micro_idx, gains, comp,
        maps.macro[0], arm.macro_idx, dt,
    )  # fmt: skip
    Kc = kpd.copy()
    mi, ma = arm.micro_idx, arm.macro_idx
    Kc[np.ix_(mi, n + np.arange(fm.n_modes))] -= gains.kp[mi, None] * comp
    Kc[np.ix_(mi, nx + n + np.arange(fm.n_modes))] -= gains.kd[mi, None] * comp
    Kc[np.ix_(mi, ma)] -= gains.kp[mi, None] * maps.macro[0]
    Kc[np.ix_(mi, nx + ma)] -= gains.kd[mi, None] * maps.macro[0]
    M = fm.mass(fm.state(q))
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((nx, nx)), np.eye(nx)], [-Minv @ fm.K, -Minv @ fm.D]])
    B = np.vstack([np.zeros((nx, n)), Minv @ fm.S])
    cont = np.max(scipy.linalg.eigvals(A - B @ torque.mass(q) @ Kc).real)
    assert cont < 0
    assert sampled == pytest.approx(cont, rel=0.02)


def test_mode_selection_predicts_which_loops_diverge(arm, plan):
    """The linear analysis keeps two modes on the paper arm; cancelling the third, which it
    predicts to grow, does diverge in the nonlinear simulation."""
    sim = Simulator(arm, plan, "full")
    sel = sim.mode_selection
    assert sel.count == 2 and sel.macro_error
    assert np.all(sel.growth[1, :3] < 0) and sel.growth[1, 3] > 10  # 1/s
    assert sel.frequencies_hz[2] > 10 > sel.frequencies_hz[1]
    with pytest.raises(SimulationError, match="modes='auto' keeps the modes"):
        simulate(arm, plan, modes=3)
    with pytest.raises(SimulationError, match=r"cancels every mode \(modes=None\)"):
        simulate(arm, plan, modes=None)  # the raw measurement: every mode
    run = sim.run()
    assert run.valid and run.settings["compensated_modes"] == 2


def test_endpoint_law_beats_the_paper_law(arm, plan):
    paper = simulate(arm, plan, options=SimulationOptions.paper(arm))
    full = simulate(arm, plan)
    none = simulate(arm, plan, strategy="none")
    assert full.tip_error_rms < 0.2 * paper.tip_error_rms
    assert full.tip_error_rms < 0.05 * none.tip_error_rms
    # each part of the law matters on this fast plan
    no_macro = simulate(arm, plan, macro_error=False)
    linear = simulate(arm, plan, iterations=1)
    assert full.tip_error_rms < 0.8 * min(no_macro.tip_error_rms, linear.tip_error_rms)


def test_exact_updates_put_the_deflected_tip_on_the_plan(arm, plan):
    """With an exact update every step the micro reference, with the macro where it is and
    the filtered deflection, puts the deflected tip on the plan's tip."""
    sim = Simulator(arm, plan, "full", SimulationOptions(exact_period=1, iterations=3))
    run = sim.run()
    law = sim.law
    assert isinstance(law, EndpointCompensation)
    for k in (200, 900, 1700):
        q = run.q_ref[k].copy()
        q[arm.macro_idx] = run.q[k, arm.macro_idx]
        d = law.F[k] @ np.concatenate([run.eps[k], run.alpha[k]])
        eps, alpha = arm.split_deflection(d)
        assert np.linalg.norm(arm.tip(q, eps, alpha) - arm.tip(run.q_plan[k])) < 1e-9


def test_extrapolated_exact_updates_match_every_step_updates(arm, plan):
    every = simulate(arm, plan, exact_period=1)
    tenth = simulate(arm, plan)  # exact_period=10, extrapolated in between
    assert np.abs(tenth.q_ref - every.q_ref).max() < 5e-3  # rad
    assert tenth.tip_error_rms == pytest.approx(every.tip_error_rms, rel=0.1)


def test_folded_endpoint_law_equals_the_step_by_step_one(arm, plan):
    fast = Simulator(arm, plan, "full", SimulationOptions(duration=0.5))
    assert isinstance(fast.law, EndpointCompensation) and fast.law.folded
    a = fast.run()
    zero = mmm.simulation.Disturbance(deflection=lambda t: np.zeros(arm.n_deflection))
    b = simulate(arm, plan, duration=0.5, disturbance=zero)
    for name in ("q", "q_ref", "tau", "modal"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9), name


def test_options_select_the_law(arm, plan):
    paper = Simulator(arm, plan, "full", SimulationOptions.paper(arm, duration=0.1))
    assert isinstance(paper.law, FoldedCompensation) and paper.options.paper_law
    tip = Simulator(arm, mmm.plan_baseline(arm, plan.path, "tip"), "tip")
    assert isinstance(tip.law, EndpointCompensation)
    assert tip.law.H is None and tip.law.iterations == 1  # linear, deflection only
    fixed = Simulator(arm, plan, "full", SimulationOptions(modes=1, duration=0.1))
    assert fixed.mode_selection is None and fixed.law.F is not None


@pytest.mark.parametrize(
    "options, match",
    [
        ({"modes": -1}, "modes"),
        ({"modes": "all"}, "modes"),
        ({"modes": True}, "modes"),
        ({"exact_period": 0}, "exact_period"),
        ({"exact_period": 2.5}, "exact_period"),
    ],
)
def test_bad_compensation_options(arm, plan, options, match):
    with pytest.raises(SimulationError, match=match):
        simulate(arm, plan, **options)


def test_more_modes_than_the_model_has(arm, plan):
    with pytest.raises(SimulationError, match="has 4 modes"):
        simulate(arm, plan, modes=5)
