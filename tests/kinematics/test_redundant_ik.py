"""Redundant sub-arms (more joints than task dimensions): the self-motion rule of
docs/redundancy.md, compensation and compensability with a redundant micro, planning."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

import mmm
from mmm.kinematics import batch_split_ik, solve_redundant
from mmm.kinematics.redundant_ik import LIMIT_MARGIN

ROOT = Path(__file__).resolve().parents[2]
#: spatial_6dof.urdf with a fourth micro joint (a wrist pitch): a redundant micro
SPATIAL_3_4 = ROOT / "urdf" / "spatial_3_4.urdf"
UR5_MACRO = ROOT / "urdf" / "ur5_macro.toml"
#: a comfortable pose of the whole UR5 (6 macro joints) with micro_3dof at its flange, rad
Q_UR5 = np.array([0.3, -1.2, 1.6, -1.0, -1.5, 0.0, 0.2, 0.5, -1.0])
#: a pose of the spatial arm with a 4-joint (redundant) micro, rad
Q_RED = np.array([0.3, 0.4, -0.8, 0.2, 0.5, -1.0, 0.6])


@pytest.fixture(scope="module")
def ur5_macro() -> mmm.Arm:
    return mmm.compose("ur5", "micro_3dof", "tool0", UR5_MACRO)


@pytest.fixture(scope="module")
def red_micro() -> mmm.Arm:
    return mmm.load(SPATIAL_3_4)


def test_redundant_sub_arms_are_accepted(ur5_macro, red_micro):
    assert (ur5_macro.n_macro, ur5_macro.n_micro, ur5_macro.task_dim) == (6, 3, 3)
    assert (red_micro.n_macro, red_micro.n_micro) == (3, 4)
    assert ur5_macro.reach_geometry.branch_bits == (0, 1)
    assert red_micro.reach_geometry.branch_bits == (1, 0)


def _closest_by_scipy(arm, which, target, q_ref):
    """The same problem solved by SLSQP (an independent solver) from q_ref."""
    idx = arm.macro_idx if which == "macro" else arm.micro_idx
    w = arm.weights[idx]
    end = arm.division_point if which == "macro" else arm.tip

    def full(x):
        q = q_ref.copy()
        q[idx] = x
        return q

    res = minimize(
        lambda x: float(np.sum(w * (x - q_ref[idx]) ** 2)),
        q_ref[idx],
        constraints=[{"type": "eq", "fun": lambda x: end(full(x)) - target}],
        bounds=list(zip(arm.lower[idx], arm.upper[idx], strict=True)),
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    return full(res.x)


@pytest.mark.parametrize("which", ["macro", "micro"])
def test_closest_configuration_on_the_task(ur5_macro, red_micro, which):
    """The rule: on the task (1e-12 m) and no farther from the reference (eq. 33 metric) than
    an independent constrained optimiser finds."""
    arm = ur5_macro if which == "macro" else red_micro
    q0 = Q_UR5 if which == "macro" else Q_RED
    end = arm.division_point if which == "macro" else arm.tip
    idx = arm.macro_idx if which == "macro" else arm.micro_idx
    rng = np.random.default_rng(3)
    targets = end(q0) + rng.normal(0.0, 0.01, (6, 3))
    r = solve_redundant(arm, which, targets, np.repeat(q0[None], 6, 0), q0)
    assert np.all(r.residual < 1e-12)
    for q, t in zip(r.q, targets, strict=True):
        assert np.linalg.norm(end(q) - t) < 1e-12
        ref = _closest_by_scipy(arm, which, t, q0)
        assert np.linalg.norm(end(ref) - t) < 1e-8
        ours = np.sum(arm.weights[idx] * (q[idx] - q0[idx]) ** 2)
        theirs = np.sum(arm.weights[idx] * (ref[idx] - q0[idx]) ** 2)
        assert ours <= theirs * (1 + 1e-6) + 1e-14
        others = np.setdiff1d(np.arange(arm.n_joints), idx)
        np.testing.assert_array_equal(q[others], q0[others])


def test_within_joint_limits_and_away_from_them(red_micro):
    """A reference beyond a limit: the result is within the limits and the reference is pulled
    LIMIT_MARGIN of the range inside, so the joint does not sit on its limit."""
    arm = red_micro
    k = int(arm.micro_idx[3])  # micro_wrist, limits +-2.5 rad
    ref = Q_RED.copy()
    ref[k] = 3.0
    rng = np.random.default_rng(5)
    targets = arm.tip(Q_RED) + rng.normal(0.0, 0.03, (20, 3))
    # well inside the micro's reach (0.34 m from the division point)
    targets = targets[np.linalg.norm(targets - arm.division_point(Q_RED), axis=1) < 0.32]
    assert len(targets) >= 10
    r = solve_redundant(arm, "micro", targets, np.repeat(Q_RED[None], len(targets), 0), ref)
    assert np.median(r.residual) < 1e-12 and np.all(r.residual < 1e-10)
    q = r.q
    assert np.all(q >= arm.lower - 1e-15) and np.all(q <= arm.upper + 1e-15)
    bound = arm.upper[k] - LIMIT_MARGIN * (arm.upper[k] - arm.lower[k])
    assert np.all(q[:, k] <= bound + 1e-9)


def test_continuous_along_a_path(ur5_macro):
    """Warm-started sample by sample (the planner's way), the redundant macro moves in small
    steps proportional to the path's: no jump between self-motion branches."""
    arm = ur5_macro
    c = arm.tip(Q_UR5)
    path = mmm.paths.circle(center=c, start=c + np.array([0.1, 0.0, 0.0]), samples=80, duration=4.0)
    offset = arm.division_point(Q_UR5) - c
    q = Q_UR5.copy()
    steps = []
    for p in path.points:
        r = batch_split_ik(arm, p[None], (p + offset)[None], (1, 1), q, search="fast")
        assert r.ok[0] and r.residual[0] < 1e-12
        assert np.all(r.q[0] >= arm.lower) and np.all(r.q[0] <= arm.upper)
        steps.append(np.max(np.abs(arm.joint_difference(r.q[0], q))))
        q = r.q[0]
    steps = np.array(steps[1:])
    dp = np.linalg.norm(np.diff(path.points, axis=0), axis=1).max()
    assert steps.max() < 3 * np.median(steps) + 1e-9
    assert steps.max() < 20 * dp  # rad per m of path: a jump would be of order 1 rad


def test_split_ik_redundant_macro(ur5_macro):
    arm = ur5_macro
    p = arm.tip(Q_UR5) + np.array([0.01, 0.02, -0.01])
    s = arm.ik(p, arm.division_point(Q_UR5) + np.array([0.0, 0.01, 0.0]), q_seed=Q_UR5)
    assert s.residual < 1e-12
    assert np.all(s.q >= arm.lower) and np.all(s.q <= arm.upper)


def test_compensation_with_a_redundant_micro(red_micro):
    """Iterated compensation exact (< 1e-12 m); the one-step residual second order."""
    arm = red_micro
    rng = np.random.default_rng(7)
    eps, alpha = rng.normal(0, 2e-3, (2, 2)), rng.normal(0, 2e-3, (2, 2))
    c = arm.compensate(Q_RED, eps, alpha, iterations=20)
    assert c.residual < 1e-12 and c.error_before > 1e-4
    r1 = arm.compensate(Q_RED, eps, alpha).residual
    r2 = arm.compensate(Q_RED, eps / 2, alpha / 2).residual
    assert r1 / r2 == pytest.approx(4.0, rel=0.05)


def test_compensability_of_a_redundant_micro(red_micro):
    """Eqs. (27-32) with the minimum-norm correction of a non-square micro Jacobian."""
    arm = red_micro
    rng = np.random.default_rng(9)
    Q = Q_RED + rng.normal(0, 0.3, (5, arm.n_joints))
    for q in Q:
        Jm = arm.jacobians(q).tip_micro
        Jt = -np.linalg.pinv(Jm) @ arm.deflection_jacobian(q)
        Jt = Jt * arm.deflection_scale() / arm.costs[arm.micro_idx][:, None]
        expect = 1.0 / np.linalg.svd(Jt, compute_uv=False)[0] ** 2
        assert arm.compensability(q) == pytest.approx(expect, rel=1e-10)
    np.testing.assert_allclose(
        arm.batch.compensability(Q), [arm.compensability(q) for q in Q], rtol=1e-10
    )


def test_planner_within_one_percent_of_exhaustive_search(ur5_macro):
    """The GA's first two samples against the exhaustive search of the same coarse grid."""
    arm = ur5_macro
    c = arm.tip(Q_UR5)
    path = mmm.paths.line(c, c + np.array([0.0, 0.02, 0.0]), samples=2, duration=0.5)
    opts = {"bits": 2, "refine": False}
    ga = mmm.plan(arm, path, optimizer="ga", population=12, generations=10, seed=1, **opts)
    grid = mmm.plan(arm, path, optimizer="grid", **opts)
    # first sample: G = -Ic (a2 = 0); the second: G = a2 Ie - a1 Ic (a1 = a2 = 1)
    assert ga.compensability[0] >= 0.99 * grid.compensability[0] > 0
    np.testing.assert_allclose(ga.q[0], grid.q[0], atol=1e-9)
    g_ga = ga.energy[1] - ga.compensability[1]
    g_grid = grid.energy[1] - grid.compensability[1]
    assert g_ga <= g_grid + 0.01 * abs(g_grid)
