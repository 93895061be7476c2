"""The fused closed-form split IK + Ic (mmm.kinematics.ypp_split) against batch_split_ik and the
batched compensability; the closed-form largest eigenvalue against LAPACK; Ic against an
independent pinv + spectral-norm reference."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.kinematics import batch_split_ik, numeric_ik
from mmm.kinematics.compensability import largest_eigenvalue_sym3
from mmm.kinematics.ypp_split import ClosedFormSplit
from mmm.planner.region import division_region


@pytest.fixture
def arm(ypp_arm):
    return ypp_arm


def _reference(arm, p, p_M, branch, seed):
    r = batch_split_ik(arm, p, p_M, branch, seed)
    ok = r.ok & (r.residual < 1e-9)
    ic = np.full(len(p), np.nan)
    ic[ok] = arm.batch.compensability(r.q[ok])
    return r.q, ic, ok


def test_only_for_two_yaw_pitch_pitch_sub_arms(arm):
    assert ClosedFormSplit.of(arm) is not None
    assert ClosedFormSplit.of(mmm.load("paper_4dof")) is None


@pytest.fixture(params=["numpy", "compiled"])
def split(request, arm):
    cf = ClosedFormSplit.of(arm)
    before = cf.backend
    cf.backend = request.param
    yield cf
    cf.backend = before


def test_the_compiled_kernel_is_the_default():
    assert ClosedFormSplit.of(mmm.load("ur5_flexible")).backend == "compiled"


def test_candidates_equal_batch_split_ik_and_batched_compensability(arm, split, random_q):
    cf = split
    q = random_q(arm, 300, seed=4)
    ch = arm.serial_chain
    p, p_M = ch.tip(q), ch.division_point(q)
    rng = np.random.default_rng(5)
    p_M[::3] += rng.normal(scale=0.2, size=p_M[::3].shape)  # many out of reach
    branch = rng.choice([-1, 1], size=(len(q), 2))
    seed = q + rng.normal(scale=0.5, size=q.shape)
    q_ref, ic_ref, ok_ref = _reference(arm, p, p_M, branch, seed)
    got = cf.candidates(p, p_M, branch, seed)
    assert 0 < ok_ref.sum() < len(q)  # both cases occur
    np.testing.assert_array_equal(got.ok, ok_ref)
    if cf.backend == "numpy":  # the same operations
        np.testing.assert_array_equal(got.q[ok_ref], q_ref[ok_ref])
    # closed forms near a singularity amplify rounding (the compiled kernel rounds differently)
    np.testing.assert_allclose(got.q[ok_ref], q_ref[ok_ref], rtol=0, atol=1e-9)
    # Ic near 0 (a near-singular micro) is ill-conditioned: an absolute floor of 1e-12 max Ic
    ref = ic_ref[ok_ref]
    np.testing.assert_allclose(got.ic[ok_ref], ref, rtol=1e-10, atol=1e-12 * ref.max())
    assert np.isnan(got.q[~ok_ref]).all() and np.isnan(got.ic[~ok_ref]).all()
    np.testing.assert_array_equal(numeric_ik.aspect(arm, got.q[got.ok]), branch[got.ok])


def test_region_equals_candidates_branch_by_branch(arm, split, random_q):
    cf = split
    q0 = random_q(arm, 1, seed=6)[0]
    p = arm.tip(q0)
    reg = division_region(arm, p, 3)
    pts = reg.centres[reg.legal_cells]
    seed = q0 + 0.2
    t = cf.region(p, pts, seed)
    g = reg.all_genomes()
    n = len(g)
    rows = cf.candidates(
        np.broadcast_to(p, (n, 3)), reg.division_points(g), reg.branches_of(g),
        np.broadcast_to(seed, (n, arm.n_joints)),
    )  # fmt: skip
    assert t.ok.shape == (len(pts), 4) and t.ok.any()
    np.testing.assert_array_equal(t.ok.ravel(), rows.ok)
    np.testing.assert_array_equal(t.q.reshape(n, -1)[rows.ok], rows.q[rows.ok])
    np.testing.assert_array_equal(t.ic.ravel()[rows.ok], rows.ic[rows.ok])


def test_compiled_kernel_equals_the_numpy_reference_on_a_region(arm, random_q):
    cf = ClosedFormSplit.of(arm)
    q0 = random_q(arm, 1, seed=9)[0]
    p = arm.tip(q0)
    pts = division_region(arm, p, 4).centres
    pts = pts[np.linalg.norm(pts - p, axis=1) < 0.6]  # legal and illegal points
    seed = q0 - 0.3
    got = {}
    for backend in ("numpy", "compiled"):
        cf.backend = backend
        got[backend] = cf.region(p, pts, seed)
    cf.backend = "compiled"
    a, b = got["compiled"], got["numpy"]
    assert 0 < b.ok.sum() < b.ok.size
    np.testing.assert_array_equal(a.ok, b.ok)
    np.testing.assert_allclose(a.q[b.ok], b.q[b.ok], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.ic[b.ok], b.ic[b.ok], rtol=1e-10, atol=1e-12 * b.ic[b.ok].max())
    assert np.isnan(a.q[~b.ok]).all() and np.isnan(a.ic[~b.ok]).all()


def test_compensability_equals_pinv_and_spectral_norm(arm, random_q):
    """Ic = 1 / ||T_m J_m^+ J_defl T_delta^-1||_2^2 (eqs. 27-32), by pinv and the 2-norm."""
    q = random_q(arm, 200, seed=7)
    got = arm.batch.compensability(q)
    costs, scale = arm.costs[arm.micro_idx], arm.deflection_scale()
    for i in range(0, len(q), 7):
        Jm = arm.jacobians(q[i]).tip_micro
        Jt = (-np.linalg.pinv(Jm) @ arm.deflection_jacobian(q[i])) / costs[:, None] * scale
        assert got[i] == pytest.approx(1.0 / np.linalg.norm(Jt, 2) ** 2, rel=1e-10)
        assert got[i] == pytest.approx(arm.compensability(q[i]), rel=1e-10)


def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return Q


@pytest.mark.parametrize(
    "spectrum",
    [
        None,  # random PSD (3 x 8 products, as Jt Jt^T)
        (1.0, 1.0, 1.0),
        (5.0, 5.0, 1.0),  # double largest: the fallback
        (1.0, 1.0 + 1e-9, 1.0 + 1e-9),
        (1.0, 1.0 + 1e-4, 1.0 + 2e-4),
        (2.0, 1.0, 1.0),
        (1e-12, 1.0, 1.0),
        (0.0, 0.0, 1.0),
        (1e-16, 1e-8, 1.0),
        (3.0, -1.0, 2.0),  # indefinite too
    ],
)
def test_largest_eigenvalue_sym3_equals_eigvalsh(spectrum):
    rng = np.random.default_rng(8)
    if spectrum is None:
        X = rng.normal(size=(5000, 3, 8))
        A = X @ np.swapaxes(X, -1, -2)
    else:
        Q = _rotations(rng, 2000)
        A = (Q * np.array(spectrum)) @ np.swapaxes(Q, -1, -2)
        A = 0.5 * (A + np.swapaxes(A, -1, -2))
    ref = np.linalg.eigvalsh(A)[:, -1]
    got = largest_eigenvalue_sym3(A)
    scale = np.abs(np.linalg.eigvalsh(A)).max(axis=1)
    assert np.all(np.abs(got - ref) <= 1e-12 * scale)


def test_largest_eigenvalue_sym3_shapes():
    A = np.diag([1.0, 4.0, 2.0])
    assert largest_eigenvalue_sym3(A) == pytest.approx(4.0, rel=1e-15)
    assert largest_eigenvalue_sym3(np.zeros((2, 5, 3, 3))).shape == (2, 5)
    assert largest_eigenvalue_sym3(np.zeros((0, 3, 3))).shape == (0,)
    assert largest_eigenvalue_sym3(np.zeros((3, 3))) == 0.0
