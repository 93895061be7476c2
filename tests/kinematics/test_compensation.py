"""Deflection compensation (paper eqs. 4-13, corrected) and compensability (eqs. 22-32)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mmm

L = (0.5, 0.5, 0.16, 0.16)


def hand_jacobian(q):
    ang = np.cumsum(q)
    J = np.zeros((2, 4))
    for k in range(4):
        for j in range(k, 4):
            J[:, k] += L[j] * np.array([-np.sin(ang[j]), np.cos(ang[j])])
    return J


def compensability_from_equations(q, eps_max=(1, 1), alpha_max=(1, 1), costs=(1, 1)):
    """Eqs. (22)-(32) written from the corrected formulas of docs/design.md, independently of mmm.

    Equivalent joint errors (docs/design.md, corrected eq. 4): th_d1 = eps1/l1,
    th_d2 = alpha1 - eps1/l1 + eps2/l2, th_d3 = alpha2 - eps2/l2; the tip error is
    J_theta th_d; dq_m = -J_m^-1 (tip error) (corrected eq. 11/22).
    """
    J = hand_jacobian(q)
    l1, l2 = L[0], L[1]
    # rows: th_d1, th_d2, th_d3; columns: eps1, eps2, alpha1, alpha2
    T = np.array(
        [
            [1 / l1, 0, 0, 0],
            [-1 / l1, 1 / l2, 1, 0],
            [0, -1 / l2, 0, 1],
        ]
    )
    J_tip_defl = J[:, :3] @ T
    J_delta = -np.linalg.inv(J[:, 2:]) @ J_tip_defl
    T_m = np.diag(1 / np.asarray(costs, float))
    T_delta_inv = np.diag([*eps_max, *alpha_max])
    Jt = T_m @ J_delta @ T_delta_inv
    return 1.0 / np.linalg.norm(Jt @ Jt.T, 2)


@pytest.fixture(scope="module")
def configs():
    rng = np.random.default_rng(2024)
    qs = rng.uniform(-np.pi, np.pi, size=(400, 4))
    # keep away from exact micro singularities (q4 = 0 or pi) for the relative comparison
    keep = np.abs(np.sin(qs[:, 3])) > 0.05
    return qs[keep][:200]


def test_compensability_equals_equations(paper_arm, configs):
    for q in configs:
        assert paper_arm.compensability(q) == pytest.approx(
            compensability_from_equations(q), rel=1e-6
        )


def test_compensability_best_value_scale(paper_arm):
    """Brief: the best Ic at task point (1.1, 0) is about 0.027 on the paper arm."""
    p = np.array([1.1, 0.0])
    best = 0.0
    for r in np.linspace(0.01, 0.32, 25):
        for t in np.linspace(-np.pi, np.pi, 90, endpoint=False):
            pm = p + r * np.array([np.cos(t), np.sin(t)])
            for b in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                try:
                    s = paper_arm.ik(p, pm, branch=b)
                except mmm.UnreachableError:
                    continue
                best = max(best, paper_arm.compensability(s.q))
    assert 0.02 < best < 0.035


def test_compensability_invariant_to_base_rotation(paper_xml, configs):
    base = mmm.load(paper_xml)
    for gamma in (0.7, -2.1):
        xml = paper_xml.replace(
            '<child link="link1"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>',
            f'<child link="link1"/>\n    <origin xyz="0.3 -0.2 0" rpy="0 0 {gamma}"/>',
        )
        assert xml != paper_xml
        rotated = mmm.load(xml)
        for q in configs[:30]:
            assert rotated.compensability(q) == pytest.approx(base.compensability(q), rel=1e-9)
            assert not np.allclose(rotated.tip(q), base.tip(q))


def test_compensability_uses_weights_and_costs(paper_xml, configs):
    xml = paper_xml.replace(
        '<link name="link1">\n    <mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>',
        '<link name="link1">\n    <mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02" '
        'eps_max="0.01" alpha_max="0.02"/>',
    ).replace(
        '<mmm:arm macro="joint1 joint2"',
        '<mmm:joint name="joint3" cost="2.0"/>\n  <mmm:arm macro="joint1 joint2"',
    )
    arm = mmm.load(xml)
    for q in configs[:30]:
        expect = compensability_from_equations(
            q, eps_max=(0.01, 1), alpha_max=(0.02, 1), costs=(2.0, 1.0)
        )
        assert arm.compensability(q) == pytest.approx(expect, rel=1e-6)


def test_compensability_zero_at_micro_singularity(paper_arm):
    assert paper_arm.compensability([0.3, 0.4, 0.5, 0.0]) == 0.0


def test_one_step_removes_first_order_error(paper_arm, configs):
    rng = np.random.default_rng(3)
    checked = 0
    for q in configs:
        if paper_arm.compensability(q) <= 1e-3:
            continue
        d = rng.normal(size=4)
        d *= 1e-4 / np.linalg.norm(d)
        eps, alpha = d[:2], d[2:]
        c = paper_arm.compensate(q, eps, alpha)
        assert np.allclose(c.q[:2], q[:2])  # only micro joints change
        assert c.error_before > 0
        assert c.residual < 0.05 * c.error_before
        checked += 1
    assert checked > 50


def test_one_step_residual_is_second_order(paper_arm, configs):
    rng = np.random.default_rng(4)
    ratios = []
    for q in configs[:60]:
        if paper_arm.compensability(q) <= 1e-3:
            continue
        d = rng.normal(size=4)
        d *= 2e-3 / np.linalg.norm(d)
        r1 = paper_arm.compensate(q, d[:2], d[2:]).residual
        r2 = paper_arm.compensate(q, d[:2] / 2, d[2:] / 2).residual
        ratios.append(r1 / r2)
    assert np.median(ratios) == pytest.approx(4.0, rel=0.05)


def test_iterated_compensation_is_exact(paper_arm, configs):
    rng = np.random.default_rng(5)
    for q in configs[:40]:
        if paper_arm.compensability(q) <= 1e-3:
            continue
        d = rng.uniform(-5e-3, 5e-3, size=4)
        c = paper_arm.compensate(q, d[:2], d[2:], iterations=20)
        assert c.residual < 1e-12
        tip = paper_arm.tip(c.q, eps=d[:2], alpha=d[2:])
        assert np.linalg.norm(tip - paper_arm.tip(q)) < 1e-12
        assert np.allclose(c.q[:2], q[:2])


def test_singular_micro_uses_damped_inverse(paper_arm):
    q = [0.3, 0.4, 0.5, np.pi]  # micro folded: singular Jacobian
    with pytest.warns(mmm.SingularityWarning, match="damped inverse"):
        c = paper_arm.compensate(q, eps=[1e-3, 0], alpha=[0, 1e-3])
    assert c.damped
    assert np.all(np.isfinite(c.q))
    assert np.max(np.abs(c.delta_micro)) < 1.0


def test_regular_micro_is_not_damped(paper_arm):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = paper_arm.compensate([0.3, -0.5, 0.8, 0.4], eps=[1e-3, 0], alpha=[0, 2e-3])
    assert not c.damped


def test_bad_iterations(paper_arm):
    with pytest.raises(mmm.MmmError, match="iterations"):
        paper_arm.compensate([0.0, 0.1, 0.2, 0.3], eps=[0, 0], iterations=0)
