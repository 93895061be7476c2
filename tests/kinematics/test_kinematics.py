"""Foundation kinematics of the paper arm against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.kinematics import PlanarChain

L = (0.5, 0.5, 0.16, 0.16)


def u(a):
    return np.array([np.cos(a), np.sin(a)])


def n(a):
    return np.array([-np.sin(a), np.cos(a)])


def hand_tip(q, eps=(0.0, 0.0), alpha=(0.0, 0.0)):
    """The deflected planar chain written out by hand (the convention of docs/design.md)."""
    q1, q2, q3, q4 = q
    a1 = q1
    r1 = L[0] * u(a1) + eps[0] * n(a1)
    a2 = a1 + alpha[0] + q2
    r2 = r1 + L[1] * u(a2) + eps[1] * n(a2)
    a3 = a2 + alpha[1] + q3
    return r2 + L[2] * u(a3) + L[3] * u(a3 + q4)


def hand_jacobian(q):
    """d tip / d q of the rigid chain, by hand."""
    q = np.asarray(q)
    ang = np.cumsum(q)
    J = np.zeros((2, 4))
    for k in range(4):
        for j in range(k, 4):
            J[:, k] += L[j] * n(ang[j])
    return J


@pytest.fixture(scope="module")
def configs():
    rng = np.random.default_rng(12345)
    return rng.uniform(-np.pi, np.pi, size=(200, 4))


def test_partition_and_dims(paper_arm):
    assert paper_arm.n_joints == 4
    assert paper_arm.model.nq == 8  # continuous joints: cos/sin in Pinocchio
    assert paper_arm.task_dim == 2
    assert list(paper_arm.macro_idx) == [0, 1]
    assert list(paper_arm.micro_idx) == [2, 3]
    assert [f.link for f in paper_arm.flexible] == ["link1", "link2"]
    assert [f.length for f in paper_arm.flexible] == pytest.approx([0.5, 0.5])


def test_pin_roundtrip(paper_arm, configs):
    for q in configs[:20]:
        assert np.allclose(paper_arm.from_pin(paper_arm.to_pin(q)), q)


def test_tip_matches_hand_computation(paper_arm, configs):
    rng = np.random.default_rng(7)
    for q in configs:
        assert np.linalg.norm(paper_arm.tip(q) - hand_tip(q)) < 1e-9
        eps = rng.uniform(-0.02, 0.02, 2)
        alpha = rng.uniform(-0.05, 0.05, 2)
        got = paper_arm.tip(q, eps=eps, alpha=alpha)
        assert np.linalg.norm(got - hand_tip(q, eps, alpha)) < 1e-9


def test_division_point(paper_arm, configs):
    for q in configs[:50]:
        expect = L[0] * u(q[0]) + L[1] * u(q[0] + q[1])
        assert np.allclose(paper_arm.division_point(q), expect, atol=1e-12)


def test_frame_jacobians_against_finite_differences(paper_arm, configs):
    h = 1e-6
    for q in configs[:40]:
        J = paper_arm.jacobians(q)
        full = np.hstack([J.tip_macro, J.tip_micro])
        fd = np.column_stack(
            [(paper_arm.tip(q + h * e) - paper_arm.tip(q - h * e)) / (2 * h) for e in np.eye(4)]
        )
        assert np.allclose(full, fd, atol=1e-8)
        assert np.allclose(full, hand_jacobian(q), atol=1e-12)
        fd_div = np.column_stack(
            [
                (paper_arm.division_point(q + h * e) - paper_arm.division_point(q - h * e))
                / (2 * h)
                for e in np.eye(4)[:2]
            ]
        )
        assert np.allclose(J.division_macro, fd_div, atol=1e-8)


def test_jacobian_fields_are_the_columns_of_the_tip_jacobian(paper_arm):
    q = [0.1, 0.2, 0.3, 0.4]
    J = paper_arm.jacobians(q)
    assert J.tip_macro.shape == (2, 2) and J.tip_micro.shape == (2, 2)
    full = paper_arm.planar_chain.tip_jacobian(np.array(q))
    np.testing.assert_allclose(np.hstack([J.tip_macro, J.tip_micro]), full, atol=1e-12)


def test_deflection_jacobian_against_finite_differences(paper_arm, configs):
    h = 1e-7
    for q in configs[:40]:
        Jd = paper_arm.deflection_jacobian(q)
        cols = []
        for e in np.eye(4):
            plus = paper_arm.tip(q, eps=h * e[:2], alpha=h * e[2:])
            minus = paper_arm.tip(q, eps=-h * e[:2], alpha=-h * e[2:])
            cols.append((plus - minus) / (2 * h))
        assert np.allclose(Jd, np.column_stack(cols), atol=1e-7)


def test_deflection_jacobian_is_the_corrected_eq4_formula(paper_arm, configs):
    """Columns: eps_i -> link normal n_i; alpha_i -> z x (p - r_i)."""
    for q in configs[:40]:
        a1, a2 = q[0], q[0] + q[1]
        r1 = L[0] * u(a1)
        r2 = r1 + L[1] * u(a2)
        p = hand_tip(q)

        def zx(v):
            return np.array([-v[1], v[0]])

        expect = np.column_stack([n(a1), n(a2), zx(p - r1), zx(p - r2)])
        assert np.allclose(paper_arm.deflection_jacobian(q), expect, atol=1e-12)


def test_planar_chain_matches_pinocchio(paper_arm, configs):
    ch = PlanarChain.from_arm(paper_arm)
    pts = ch.points(configs)
    Jt = ch.tip_jacobian(configs)
    Jd = ch.deflection_jacobian(configs)
    ic = ch.compensability(configs)
    for k, q in enumerate(configs):
        assert np.allclose(pts.tip[k], paper_arm.tip(q), atol=1e-12)
        assert np.allclose(pts.division[k], paper_arm.division_point(q), atol=1e-12)
        J = paper_arm.jacobians(q)
        assert np.allclose(Jt[k], np.hstack([J.tip_macro, J.tip_micro]), atol=1e-12)
        assert np.allclose(Jd[k], paper_arm.deflection_jacobian(q), atol=1e-12)
        ref = paper_arm.compensability(q)
        assert ic[k] == pytest.approx(ref, rel=1e-6, abs=1e-300)


def test_energy_wraps_continuous_joints(paper_arm):
    q = np.array([np.pi - 0.01, 0.0, 0.0, 0.0])
    q_prev = np.array([-np.pi + 0.01, 0.0, 0.0, 0.0])
    assert paper_arm.energy(q, q_prev, lam=2.5) == pytest.approx(2.5 * 0.02**2)
    assert paper_arm.energy(q, q, lam=2.5) == 0.0


def test_energy_matches_the_documented_scale(paper_arm):
    """Brief: Ie for a 0.05 rad step of each joint is about 0.025 with lam = 2.5."""
    q = np.zeros(4)
    assert paper_arm.energy(q + 0.05, q, lam=2.5) == pytest.approx(0.025)


def test_bad_q_shape_and_nan(paper_arm):
    with pytest.raises(mmm.MmmError, match=r"expected \(4,\)"):
        paper_arm.tip([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="NaN"):
        paper_arm.tip([0.1, np.nan, 0.3, 0.0])
    with pytest.raises(mmm.MmmError, match="eps has shape"):
        paper_arm.tip([0.0] * 4, eps=[0.1, 0.2, 0.3])
    with pytest.raises(mmm.MmmError, match="NaN"):
        paper_arm.tip([0.0] * 4, alpha=[np.inf, 0.0])
    with pytest.raises(mmm.MmmError, match="not in model; available"):
        paper_arm.frame_position("nope", [0.0] * 4)
