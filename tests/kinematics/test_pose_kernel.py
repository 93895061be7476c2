"""The compiled micro pose IK (mmm.kinematics.pose_kernel) against its numpy reference
(pose_batch._micro_newton_numpy): random candidates of the boom + UR5 (warm and cold starts,
unreachable targets, joints at and beyond their limits, singular wrists and elbows), a variant
with a prismatic micro joint, log3 near 0 and pi, batch_split_ik_pose and a whole mmm.plan with
both backends.

Rows that converge (normalised residual <= 1e-10, the rows the IK keeps) agree to 1e-10 rad
(1e-6 rad where the micro's scaled 6-D Jacobian at the solution has a singular value below
1e-4: there the joints are determined to residual / sigma_min only) and their residuals to
1e-12; rows that do not converge are not compared after many steps (their ill-conditioned steps
amplify rounding differences, and the IK discards them), only their flags, and every row after
0 and 1 step."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

import mmm
from mmm.kinematics import pose_batch, pose_kernel
from mmm.kinematics.pose import _scale

EXAMPLE = load_example("ur5_micro_boom")
CONVERGED = 1e-10


@pytest.fixture(scope="module")
def arm() -> mmm.Arm:
    return EXAMPLE.boom_ur5_arm()


@pytest.fixture(scope="module")
def prismatic_arm(arm) -> mmm.Arm:
    """The boom + UR5 with the UR5's elbow made a prismatic joint (+-0.3 m)."""
    xml, n = re.subn(
        r'(<joint name="ur5_elbow_joint" type=")revolute(".*?<limit [^>]*?)lower="[^"]*" '
        r'upper="[^"]*"',
        r'\1prismatic\2lower="-0.3" upper="0.3"',
        arm.urdf_xml,
        flags=re.S,
    )
    assert n == 1
    out = mmm.load(xml)
    assert [j.kind for j in out.joints].count("prismatic") == 1 and out.task == "pose"
    return out


def _limits(arm):
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return lo, hi


def _candidates(arm, n, seed, noise):
    """Starts q (n, nq) and reachable targets (the tip poses of the starts' macro with other
    micro joints, ``noise`` rad away; ``None``: uniform in the limits)."""
    rng = np.random.default_rng(seed)
    lo, hi = _limits(arm)
    q = rng.uniform(lo, hi, size=(n, arm.n_joints))
    target = q.copy()
    micro = arm.micro_idx
    if noise is None:
        target[:, micro] = rng.uniform(lo[micro], hi[micro], size=(n, len(micro)))
    else:
        target[:, micro] += rng.normal(scale=noise, size=(n, len(micro)))
    target[:, micro] = np.clip(target[:, micro], lo[micro], hi[micro])
    return q, target


def _run(arm, q, target, iters=60, shift=None):
    """(q, residual) of the compiled kernel and of the numpy reference."""
    mc = pose_batch._micro_chain(arm)
    p, R = pose_batch.batch_tip_pose(arm, target)
    if shift is not None:
        p = p + shift
    base, S = mc.base(q), _scale(arm, None)
    before = mc.backend
    out = []
    try:
        for backend in ("compiled", "numpy"):
            mc.backend = backend
            out.append(pose_batch._micro_newton(mc, q, base, p, R, S, iters))
    finally:
        mc.backend = before
    return out


def _assert_joints_close(arm, qk, qn):
    """Converged joint vectors within 1e-10 rad, 1e-6 rad at near-singular solutions (a
    singular value of the scaled micro 6-D Jacobian below 1e-4: there the joints are
    determined to residual / sigma_min only)."""
    mc = pose_batch._micro_chain(arm)
    _, _, J = mc.pose(qn, mc.base(qn), True)
    smin = np.linalg.svd(_scale(arm, None)[:, None] * J, compute_uv=False)[:, -1]
    well = smin > 1e-4
    assert well.any() or len(qn) == 0
    np.testing.assert_allclose(qk[well], qn[well], rtol=0, atol=1e-10)
    np.testing.assert_allclose(qk, qn, rtol=0, atol=1e-6)


def _check(arm, q, target, shift=None, both=True):
    (qk, rk), (qn, rn) = _run(arm, q, target, shift=shift)
    ok = rn <= CONVERGED
    np.testing.assert_array_equal(rk <= CONVERGED, ok)
    if both:  # converged and not converged rows in the set
        assert 0 < ok.sum() < len(q)
    _assert_joints_close(arm, qk[ok], qn[ok])
    np.testing.assert_allclose(rk[ok], rn[ok], rtol=0, atol=1e-12)
    # every row: the start (clipped to the limits) and the first step (rounding differences
    # grow to ~1e-11: the rotation vector of an error near pi divides by sin theta, and with
    # mu = 1e-4 the step's linear system has a condition number up to about 1e5)
    (qk, rk), (qn, rn) = _run(arm, q, target, iters=0, shift=shift)
    np.testing.assert_array_equal(qk, qn)
    np.testing.assert_allclose(rk, rn, rtol=1e-10, atol=1e-12)
    (qk, rk), (qn, rn) = _run(arm, q, target, iters=1, shift=shift)
    np.testing.assert_allclose(qk, qn, rtol=0, atol=1e-10)
    np.testing.assert_allclose(rk, rn, rtol=1e-10, atol=1e-12)
    return ok


def test_the_compiled_kernel_is_the_default(arm):
    assert pose_batch._micro_chain(arm).backend == "compiled"


def test_kernel_equals_numpy_on_warm_and_cold_starts(arm):
    q, target = _candidates(arm, 600, seed=1, noise=0.3)
    ok = _check(arm, q, target)
    assert ok.mean() > 0.5  # most warm starts converge
    q, target = _candidates(arm, 400, seed=2, noise=None)
    _check(arm, q, target)


def test_kernel_equals_numpy_on_unreachable_targets(arm):
    q, target = _candidates(arm, 100, seed=3, noise=0.3)
    (_, rk), (_, rn) = _run(arm, q, target, shift=np.array([0.0, 0.0, 5.0]))
    assert np.all(rk > CONVERGED) and np.all(rn > CONVERGED)
    _check(arm, q, target, shift=np.array([0.0, 0.0, 5.0]), both=False)


def test_kernel_equals_numpy_at_the_joint_limits(arm):
    rng = np.random.default_rng(4)
    q, target = _candidates(arm, 300, seed=5, noise=0.3)
    micro = arm.micro_idx
    lo, hi = _limits(arm)
    # targets with micro joints on a limit; starts beyond the limits (the initial clip)
    for j in micro:
        rows = rng.random(len(q)) < 0.3
        target[rows, j] = np.where(rng.random(rows.sum()) < 0.5, lo[j], hi[j])
        out = rng.random(len(q)) < 0.2
        q[out, j] = np.where(rng.random(out.sum()) < 0.5, lo[j] - 0.5, hi[j] + 0.5)
    _check(arm, q, target)


def test_kernel_equals_numpy_near_singular_configurations(arm):
    q, target = _candidates(arm, 400, seed=6, noise=0.2)
    m0 = arm.micro_idx[0]
    rng = np.random.default_rng(7)
    quarter = len(q) // 4
    # wrist (wrist_2 = 0), elbow (elbow = 0): targets and starts on or near the singularity
    target[:quarter, m0 + 4] = rng.normal(scale=1e-7, size=quarter)
    q[:quarter, m0 + 4] = rng.normal(scale=1e-6, size=quarter)
    target[quarter : 2 * quarter, m0 + 2] = 0.0
    q[quarter : 2 * quarter, m0 + 2] = rng.normal(scale=1e-5, size=quarter)
    _check(arm, q, target)


def test_kernel_equals_numpy_with_a_prismatic_micro_joint(prismatic_arm):
    q, target = _candidates(prismatic_arm, 400, seed=8, noise=0.3)
    _check(prismatic_arm, q, target)


def test_log3_near_zero_and_pi():
    rng = np.random.default_rng(9)
    angles = [0.0, 1e-12, 1e-6, 1e-4, 0.5, 2.0, np.pi - 2e-3, np.pi - 1e-3, np.pi - 1e-6, np.pi]
    Rs = []
    for th in angles:
        for _ in range(10):
            a = rng.normal(size=3)
            Rs.append(pin.exp3(th * a / np.linalg.norm(a)))
    Rs = np.array(Rs)
    Rs[::7] += rng.normal(scale=1e-9, size=Rs[::7].shape)  # slightly off a rotation
    got = np.empty((len(Rs), 3))
    pose_kernel.log3(Rs, got)
    ref = pose_batch.batch_log3(Rs)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)
    near_pi = np.linalg.norm(ref, axis=1) > np.pi - 1e-3
    assert near_pi.sum() >= 20  # the pinocchio.log3 branch was taken
    for Ri, g in zip(Rs[near_pi], got[near_pi], strict=True):
        np.testing.assert_allclose(g, pin.log3(Ri), rtol=0, atol=1e-13)


def _split_both(arm, *args):
    mc = pose_batch._micro_chain(arm)
    before, out = mc.backend, []
    try:
        for backend in ("compiled", "numpy"):
            mc.backend = backend
            out.append(pose_batch.batch_split_ik_pose(arm, *args))
    finally:
        mc.backend = before
    return out


def test_batch_split_ik_pose_with_both_backends(arm):
    q, target = _candidates(arm, 200, seed=10, noise=0.4)
    p, R = pose_batch.batch_tip_pose(arm, target)
    p_M = arm.batch.division_point(target)
    rng = np.random.default_rng(11)
    p_M[::4] += rng.normal(scale=0.05, size=p_M[::4].shape)  # other macro positions
    branch = rng.choice([-1, 1], size=len(q))
    (qk, okk), (qn, okn) = _split_both(arm, p, R, p_M, q, branch)
    np.testing.assert_array_equal(okk, okn)
    assert 0 < okn.sum() < len(q)
    np.testing.assert_array_equal(np.isnan(qk), np.isnan(qn))
    _assert_joints_close(arm, qk[okn], qn[okn])


def test_plan_with_both_backends(arm):
    path = EXAMPLE.pose_path(arm, 6)
    mc = pose_batch._micro_chain(arm)
    before, plans = mc.backend, []
    try:
        for backend in ("compiled", "numpy"):
            mc.backend = backend
            plans.append(mmm.plan(arm, path, bits=EXAMPLE.BITS, q_start=EXAMPLE.Q_CENTRE, seed=0))
    finally:
        mc.backend = before
    a, b = plans
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.branches, b.branches)
    assert abs(a.settings["total_objective"] - b.settings["total_objective"]) <= 1e-9
