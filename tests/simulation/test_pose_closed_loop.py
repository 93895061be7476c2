"""The closed loop of a pose-task arm is 6-D end to end: the exact (Newton) part of the
endpoint law and the gravity feed-forward's static compensation hold the tool's orientation,
not only its position (examples/ur5_micro_boom.py's boom + whole UR5)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

import mmm
from mmm.kinematics import pose
from mmm.simulation import default_gains, pose_tracking


@pytest.fixture(scope="module")
def example():
    return load_example("ur5_micro_boom")


@pytest.fixture(scope="module")
def arm(example):
    return example.boom_ur5_arm()


@pytest.fixture(scope="module")
def plan(example, arm):
    path = example.pose_path(arm, 6)
    return mmm.planner.plan_pose(arm, path, bits=2, q_start=example.Q_CENTRE).to_plan(arm, path)


def _deflection(arm, rng):
    """A deflection of up to 5 mm / 5 mrad per entry of ``[eps; alpha]``."""
    return rng.uniform(-5e-3, 5e-3, arm.n_deflection)


def test_newton_micro_pose_reaches_a_target_pose_exactly(example, arm):
    rng = np.random.default_rng(3)
    q = example.Q_CENTRE.copy()
    delta = _deflection(arm, rng)
    q_goal = q.copy()
    q_goal[arm.micro_idx] += rng.uniform(-0.05, 0.05, arm.n_micro)
    target = pose.tip_pose(arm, q_goal, *arm.split_deflection(delta))
    out = pose.newton_micro_pose(arm, q, delta, target, steps=20)
    assert out.residual < 1e-12 and out.steps >= 2
    e = pose.pose_error(pose.tip_pose(arm, out.q, *arm.split_deflection(delta)), target)
    assert np.linalg.norm(e[:3]) < 1e-12 and np.linalg.norm(e[3:]) < 1e-12
    np.testing.assert_array_equal(out.q[arm.macro_idx], q[arm.macro_idx])


def test_compensate_pose_to_another_target_with_a_warm_start(example, arm):
    rng = np.random.default_rng(4)
    q = example.Q_CENTRE.copy()
    eps, alpha = arm.split_deflection(_deflection(arm, rng))
    rigid = pose.tip_pose(arm, q)
    goal = pin.SE3(rigid.rotation @ pin.exp3(np.array([0.0, 0.0, 0.01])), rigid.translation + 0.002)
    for start in (None, q[arm.micro_idx] + 0.01):
        c = pose.compensate_pose(arm, q, eps, alpha, iterations=20, target=goal, micro_start=start)
        assert c.position_residual < 1e-12 and c.orientation_residual < 1e-12
        assert c.position_before > 1e-3  # the target was not where the deflected tip was


def test_gravity_is_compensated_in_orientation_too(arm, plan):
    """With gravity (the UR5's 18 kg sags the boom by about 15 mm and 8 mrad) the `full` loop
    stays within 2x of its error without gravity in position *and* orientation; a static
    compensation of the position only left 2.3 mrad RMS of orientation (measured)."""
    gains = default_gains(arm, macro_hz=1.0, micro_hz=8.0)
    base = pose_tracking(arm, mmm.simulate(arm, plan, gains=gains))
    grav = mmm.simulate(arm, plan, gains=gains, gravity=True, validity="warn")
    none = mmm.simulate(arm, plan, strategy="none", gains=gains, gravity=True, validity="warn")
    g, n = pose_tracking(arm, grav), pose_tracking(arm, none)

    def rms(v):
        return float(np.sqrt(np.mean(v**2)))

    assert grav.valid
    assert rms(g.position) < 2 * rms(base.position) + 1e-5
    assert rms(g.orientation) < 2 * rms(base.orientation) + 1e-5
    assert rms(n.orientation) > 100 * rms(g.orientation)
