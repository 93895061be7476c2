"""Heavy arms at a 1 ms control period: the default rotor inertias (load-to-rotor ratio 10:1),
the integrator's automatic substeps and the check of the plan-tracking loop before a run.

The boom + whole UR5 of examples/ur5_micro_boom.py (rigid loads up to 154 kg m^2) is the case
the old fixed defaults (0.02 / 1e-3 kg m^2) could only run at 0.05 ms steps.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, load_example

import mmm
from mmm.dynamics import FlexibleModel
from mmm.dynamics.stepping import RK4_STEP_LIMIT, stable_substeps
from mmm.simulation import default_gains, default_rotor_inertia, pose_tracking
from mmm.simulation.control import ComputedTorque, rigid_configuration
from mmm.simulation.stability import tracking_stability


@pytest.fixture(scope="module")
def boom():
    ex = load_example("ur5_micro_boom")
    arm = ex.boom_ur5_arm()
    path = ex.pose_path(arm, 6)
    plan = mmm.planner.plan_pose(arm, path, bits=2, q_start=ex.Q_CENTRE).to_plan(arm, path)
    return arm, plan, default_gains(arm, macro_hz=1.0, micro_hz=8.0)


@pytest.mark.parametrize("name", ["paper_4dof", "spatial_6dof", "deluca_2link"])
def test_default_rotor_inertia_is_the_floor_or_a_tenth_of_the_rigid_load(name):
    arm = mmm.load(name)
    data = arm.model.createData()
    to_pin = rigid_configuration(arm, arm.model)
    M = pin.crba(arm.model, data, to_pin(arm.neutral()))
    idx = [j.idx_v for j in arm.joints]
    load = np.diag(M)[idx]  # crba fills the upper triangle, the diagonal is complete
    floor = np.where(np.isin(np.arange(arm.n_joints), arm.micro_idx), 1e-3, 0.02)
    np.testing.assert_allclose(default_rotor_inertia(arm), np.maximum(floor, load / 10), 1e-12)
    np.testing.assert_array_equal(default_rotor_inertia(arm, load_ratio=np.inf), floor)


@pytest.mark.parametrize("bad", [0.0, -1.0, "10", True, np.nan])
def test_default_rotor_inertia_refuses_a_bad_load_ratio(bad):
    with pytest.raises(mmm.MmmError, match="load_ratio"):
        default_rotor_inertia(mmm.load("paper_4dof"), load_ratio=bad)


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def test_stable_substeps_keep_rk4_stable_on_the_free_linearised_model(boom):
    """Against the eigenvalues of the linearised free model, computed here from M, K, D: with
    the rule's step every mode's RK4 amplification is at most 1, and the rule is the fewest
    steps with ``omega h <= RK4_STEP_LIMIT``."""
    arm, plan, _ = boom
    fm = FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))
    qs = plan.q[[0, len(plan.q) // 2, -1]]
    dt = 1e-3
    n = stable_substeps(fm, qs, dt)
    w_max = 0.0
    for q in qs:
        Minv = np.linalg.inv(fm.mass(fm.state(q)))
        nx = fm.nx
        A = np.block([[np.zeros((nx, nx)), np.eye(nx)], [-Minv @ fm.K, -Minv @ fm.D]])
        lam = np.linalg.eigvals(A)
        w_max = max(w_max, float(np.abs(lam).max()))
        assert _rk4_amplification(lam * dt / n).max() <= 1 + 1e-9
    assert n == max(1, int(np.ceil(w_max * dt / RK4_STEP_LIMIT)))
    assert n > 1  # this arm needs them at 1 ms: the test would not see a wrong rule otherwise


def test_boom_with_the_whole_ur5_runs_at_1ms_and_compensates(boom):
    arm, plan, gains = boom
    full = mmm.simulate(arm, plan, strategy="full", gains=gains)
    none = mmm.simulate(arm, plan, strategy="none", gains=gains)
    assert full.validity["valid"] and none.validity["valid"]
    assert full.settings["dt"] == 1e-3 and full.settings["substeps"] > 1
    ef, en = pose_tracking(arm, full), pose_tracking(arm, none)
    assert np.sqrt(np.mean(ef.position**2)) < 0.2 * np.sqrt(np.mean(en.position**2))
    assert np.sqrt(np.mean(ef.orientation**2)) < 0.2 * np.sqrt(np.mean(en.orientation**2))
    # one integration step per period: RK4 is unstable on the fastest free mode
    with pytest.raises(mmm.SimulationError, match="diverged"):
        mmm.simulate(arm, plan, strategy="none", gains=gains, substeps=1)


def test_an_unstable_joint_loop_is_refused_before_the_run_and_does_diverge(boom):
    arm, plan, gains = boom
    floors = default_rotor_inertia(arm, load_ratio=np.inf)
    with pytest.raises(mmm.SimulationError, match=r"joint controller alone .* dt = 0\.001 s"):
        mmm.simulate(arm, plan, strategy="none", gains=gains, rotor_inertia=floors)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(mmm.SimulationError, match="diverged"):
            mmm.simulate(
                arm, plan, strategy="none", gains=gains, rotor_inertia=floors, validity="warn"
            )
    assert any("joint controller alone" in str(w.message) for w in seen)
    # the step the message names is stable by the same analysis, and a short run there is
    fm = FlexibleModel(arm, n_segments=8, rotor_inertia=floors)
    torque = ComputedTorque(arm, floors, np.zeros(3))
    qs = plan.q[[0, len(plan.q) // 2, -1]]
    tr = tracking_stability(fm, torque, gains, qs, 1e-3)
    assert not tr.stable and tr.growth > 100 and tr.stable_dt is not None
    assert tracking_stability(fm, torque, gains, qs, tr.stable_dt).stable
    short = mmm.simulate(
        arm, plan, strategy="none", gains=gains, rotor_inertia=floors, dt=tr.stable_dt,
        duration=0.02,
    )  # fmt: skip
    assert np.all(np.isfinite(short.tip)) and short.validity["valid"]


def test_the_paper_arm_tracking_loop_is_stable_with_one_substep():
    arm = mmm.load("paper_4dof")
    fm = FlexibleModel(arm, n_segments=8, rotor_inertia=default_rotor_inertia(arm))
    torque = ComputedTorque(arm, fm.rotor_inertia, np.zeros(3))
    qs = np.array([arm.neutral(), np.array([0.5, -1.0, 0.8, -0.3])])
    assert tracking_stability(fm, torque, default_gains(arm), qs, 1e-3).stable
    assert stable_substeps(fm, qs, 1e-3) == 1


def test_declared_rotor_inertias_are_used_as_given(tmp_path):
    """``<mmm:joint rotor_inertia=...>`` in the URDF and ``[joint.X] rotor_inertia`` in a
    sidecar reach default_rotor_inertia (the other joints keep the rule), the simulator's
    model and the fingerprint (only when declared)."""
    src = (ROOT / "urdf" / "paper_4dof.urdf").read_text()
    text = src.replace(
        '<mmm:arm macro="joint1 joint2"',
        '<mmm:joint name="joint2" rotor_inertia="0.25"/>\n  <mmm:arm macro="joint1 joint2"',
    )
    assert text != src
    (tmp_path / "arm.urdf").write_text(text)
    plain = mmm.load("paper_4dof")
    arm = mmm.load(tmp_path / "arm.urdf")
    rule = default_rotor_inertia(plain)
    got = default_rotor_inertia(arm)
    assert got[1] == 0.25
    np.testing.assert_array_equal(np.delete(got, 1), np.delete(rule, 1))
    assert arm.hash != plain.hash
    side = tmp_path / "side.toml"
    side.write_text(
        (ROOT / "urdf" / "paper_4dof.toml").read_text()
        + "\n[joint.joint3]\nrotor_inertia = 0.004\n"
    )
    arm2 = mmm.load(tmp_path / "arm.urdf", annotations=side)
    np.testing.assert_array_equal(default_rotor_inertia(arm2)[1:3], [0.25, 0.004])
    path = mmm.paths.circle(center=(0.6, 0.3), start=(0.6, 0.05), samples=20, duration=2.0)
    sim = mmm.Simulator(arm2, mmm.plan(arm2, path, seed=0), "none")
    np.testing.assert_array_equal(sim.model.rotor_inertia, default_rotor_inertia(arm2))


@pytest.mark.parametrize("bad", ["-1", "abc", "nan"])
def test_a_bad_declared_rotor_inertia_is_an_annotation_error(tmp_path, bad):
    src = (ROOT / "urdf" / "paper_4dof.urdf").read_text()
    text = src.replace(
        '<mmm:arm macro="joint1 joint2"',
        f'<mmm:joint name="joint2" rotor_inertia="{bad}"/>\n  <mmm:arm macro="joint1 joint2"',
    )
    (tmp_path / "arm.urdf").write_text(text)
    with pytest.raises(mmm.MmmError, match="rotor_inertia"):
        mmm.load(tmp_path / "arm.urdf")
