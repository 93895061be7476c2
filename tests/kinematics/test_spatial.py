"""Spatial (3-D task) macro-micro arms: batched chain, numeric split IK, deflection, compensation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import mmm
from mmm.kinematics import numeric_ik

ROOT = Path(__file__).resolve().parents[2]

SPATIAL_URDF = ROOT / "urdf" / "spatial_6dof.urdf"


@pytest.fixture(scope="module")
def arm() -> mmm.Arm:
    return mmm.load(SPATIAL_URDF)


def _random_q(arm, rng, n):
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return rng.uniform(0.9 * lo, 0.9 * hi, (n, arm.n_joints))


def test_spatial_arm_dimensions(arm):
    assert arm.task_dim == 3 and arm.plane is None
    assert arm.n_macro == 3 and arm.n_micro == 3
    assert arm.planes_per_link == 2 and arm.n_deflection == 8
    kinds = [j.kind for j in arm.joints]
    assert kinds == ["continuous", "revolute", "revolute", "continuous", "revolute", "continuous"]


def test_serial_chain_matches_pinocchio(arm):
    rng = np.random.default_rng(1)
    qs = _random_q(arm, rng, 20)
    ch = arm.serial_chain
    pts = ch.points(qs)  # batched
    data = arm.model.createData()
    for i, q in enumerate(qs):
        qp = arm.to_pin(q)
        pin.framesForwardKinematics(arm.model, data, qp)
        for k, j in enumerate(arm.joints):
            np.testing.assert_allclose(
                pts.origins[i, k], data.oMi[j.joint_id].translation, atol=1e-12
            )
        np.testing.assert_allclose(pts.tip[i], arm.tip(q), atol=1e-12)
        np.testing.assert_allclose(pts.division[i], arm.division_point(q), atol=1e-12)
        J = arm.jacobians(q)
        single = ch.points(q)
        np.testing.assert_allclose(ch.sub_jacobian(single, "micro"), J.tip_micro, atol=1e-12)
        np.testing.assert_allclose(ch.sub_jacobian(single, "macro"), J.division_macro, atol=1e-12)


def test_fk_of_ik_every_reported_branch(arm):
    """Every solution the numeric solver reports puts the frames on the targets, lies in the
    joint limits and carries its aspect; the configuration the targets came from is found."""
    rng = np.random.default_rng(2)
    for q_true in _random_q(arm, rng, 25):
        p_M = arm.division_point(q_true)
        p = arm.tip(q_true)
        macro = numeric_ik.sub_arm_solutions(arm, "macro", p_M, np.zeros(arm.n_joints))
        assert len(macro) >= 1
        found_true = False
        for qm in macro.q:
            assert np.linalg.norm(arm.division_point(qm) - p_M) < 1e-9
            micro = numeric_ik.sub_arm_solutions(arm, "micro", p, qm)
            for q, b in zip(micro.q, micro.branch, strict=True):
                assert np.linalg.norm(arm.tip(q) - p) < 1e-9
                assert np.linalg.norm(arm.division_point(q) - p_M) < 1e-9
                assert np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12)
                Jm = arm.jacobians(q).tip_micro
                assert np.sign(np.linalg.det(Jm)) == b
                found_true |= bool(np.max(np.abs(arm.joint_difference(q, q_true))) < 1e-6)
        assert found_true


def test_split_ik_branches(arm):
    """arm.ik with each branch returns a solution of that aspect (when one exists), exact FK."""
    rng = np.random.default_rng(3)
    done = 0
    for q_true in _random_q(arm, rng, 10):
        p_M, p = arm.division_point(q_true), arm.tip(q_true)
        macro = numeric_ik.sub_arm_solutions(arm, "macro", p_M, np.zeros(arm.n_joints))
        for bm in (1, -1):
            if bm not in macro.branch:
                with pytest.raises(mmm.UnreachableError, match="no solution with branch"):
                    arm.ik(p, p_M, branch=(bm, 1))
                continue
            for bu in (1, -1):
                try:
                    s = arm.ik(p, p_M, branch=(bm, bu))
                except mmm.UnreachableError as exc:
                    assert "branch" in str(exc)
                    continue
                assert s.residual < 1e-9
                assert np.linalg.norm(s.division_point - p_M) < 1e-9
                assert tuple(numeric_ik.aspect(arm, s.q)) == (bm, bu)
                done += 1
    assert done >= 20


def test_ik_returns_solution_closest_to_seed(arm):
    q_true = np.array([0.3, 0.4, -0.8, 0.2, 0.5, 0.9])
    p_M, p = arm.division_point(q_true), arm.tip(q_true)
    br = tuple(numeric_ik.aspect(arm, q_true))
    seed = q_true + 0.05
    s = arm.ik(p, p_M, branch=br, q_seed=seed)
    np.testing.assert_allclose(s.q, q_true, atol=1e-8)
    # the same aspect from a seed near another solution of that aspect picks that one
    micro = numeric_ik.sub_arm_solutions(arm, "micro", p, q_true)
    same = [q for q, b in zip(micro.q, micro.branch, strict=True) if b == br[1]]
    for other in same:
        s2 = arm.ik(p, p_M, branch=br, q_seed=other + 0.02)
        np.testing.assert_allclose(s2.q[3:], other[3:], atol=1e-8)


def test_joint_limits_respected(arm):
    """A target reachable only beyond the shoulder limit (+-2.6 rad) is refused."""
    q_out = np.array([0.0, 2.9, 0.3, 0.0, 0.0, 0.0])  # shoulder past its limit
    p_M = arm.division_point(q_out)
    macro = numeric_ik.sub_arm_solutions(arm, "macro", p_M, np.zeros(arm.n_joints))
    for q in macro.q:
        assert -2.6 - 1e-12 <= q[1] <= 2.6 + 1e-12
        assert not np.allclose(q[:3], q_out[:3], atol=1e-6)


def test_batch_split_ik_agrees_with_split_ik(arm):
    rng = np.random.default_rng(4)
    qs = _random_q(arm, rng, 16)
    p = np.array([arm.tip(q) for q in qs])
    p_M = np.array([arm.division_point(q) for q in qs])
    branch = numeric_ik.aspect(arm, qs)
    seeds = qs + rng.normal(0, 0.05, qs.shape)
    res = numeric_ik.batch_split_ik(arm, p, p_M, branch, seeds)
    assert res.ok.all()
    assert np.all(res.residual < 1e-9)
    np.testing.assert_array_equal(numeric_ik.aspect(arm, res.q), branch)
    full = numeric_ik.batch_split_ik(arm, p, p_M, branch, seeds, search="full")
    for i in range(len(qs)):
        s = arm.ik(p[i], p_M[i], branch=tuple(branch[i]), q_seed=seeds[i])
        np.testing.assert_allclose(full.q[i], s.q, atol=1e-8)


def test_deflection_jacobian_against_finite_differences(arm):
    rng = np.random.default_rng(5)
    nf = len(arm.flexible)
    h = 1e-6
    for q in _random_q(arm, rng, 8):
        J = arm.deflection_jacobian(q)
        assert J.shape == (3, 4 * nf)
        fd = np.zeros_like(J)
        for c in range(4 * nf):
            d = np.zeros(4 * nf)
            d[c] = h
            plus = arm.tip(q, d[: 2 * nf].reshape(nf, 2), d[2 * nf :].reshape(nf, 2))
            minus = arm.tip(q, -d[: 2 * nf].reshape(nf, 2), -d[2 * nf :].reshape(nf, 2))
            fd[:, c] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=1e-8)


def test_two_bending_planes_are_orthogonal_to_the_link(arm):
    q = np.array([0.2, 0.3, -0.5, 0.1, 0.4, 0.6])
    J = arm.deflection_jacobian(q)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(q))
    for i, f in enumerate(arm.flexible):
        u = data.oMi[f.joint_id].rotation @ f.beam_rotation[:, 0]
        for plane in range(2):
            assert abs(J[:, 2 * i + plane] @ u) < 1e-12  # eps moves the tip across the link
        assert abs(J[:, 2 * i] @ J[:, 2 * i + 1]) < 1e-12  # the two planes are orthogonal


def test_compensation_residual_is_second_order(arm):
    rng = np.random.default_rng(6)
    ratios = []
    for q in _random_q(arm, rng, 6):
        if np.linalg.svd(arm.jacobians(q).tip_micro, compute_uv=False)[-1] < 0.02:
            continue
        eps = rng.uniform(-1, 1, (2, 2)) * 5e-3
        alpha = rng.uniform(-1, 1, (2, 2)) * 1e-2
        r1 = arm.compensate(q, eps, alpha).residual
        r2 = arm.compensate(q, eps / 2, alpha / 2).residual
        e1 = arm.compensate(q, eps, alpha).error_before
        assert r1 < 0.05 * e1
        ratios.append(r1 / r2)
    assert len(ratios) >= 3
    np.testing.assert_allclose(ratios, 4.0, rtol=0.1)


def test_iterated_compensation_exact(arm):
    q = np.array([0.2, 0.5, -0.9, 0.3, 0.6, 1.0])
    eps = np.array([[4e-3, -2e-3], [3e-3, 1e-3]])
    alpha = np.array([[1e-2, 5e-3], [-8e-3, 6e-3]])
    c = arm.compensate(q, eps, alpha, iterations=10)
    assert c.residual < 1e-12
    np.testing.assert_allclose(c.q[:3], q[:3])
    np.testing.assert_allclose(arm.tip(c.q, eps, alpha), arm.tip(q), atol=1e-12)


def test_compensability_spatial_matches_definition(arm):
    q = np.array([0.2, 0.5, -0.9, 0.3, 0.6, 1.0])
    J_m = arm.jacobians(q).tip_micro
    Jd = -np.linalg.inv(J_m) @ arm.deflection_jacobian(q)
    Jt = Jd * arm.deflection_scale()[None, :] / arm.costs[3:, None]
    expected = 1.0 / np.linalg.eigvalsh(Jt @ Jt.T).max()
    assert arm.compensability(q) == pytest.approx(expected, rel=1e-12)


def test_spatial_eps_shape_is_checked(arm):
    q = np.zeros(arm.n_joints)
    with pytest.raises(mmm.InputError, match=r"one row of 2 bending planes"):
        arm.tip(q, np.zeros(2), np.zeros(2))


@pytest.mark.parametrize("urdf", ["spatial_6dof.urdf", "paper_4dof.urdf"])
def test_batch_compensability_equals_arm_compensability(urdf):
    arm = mmm.load(ROOT / "urdf" / urdf)
    qs = np.random.default_rng(7).uniform(-2.5, 2.5, (50, arm.n_joints))
    ic = arm.serial_chain.compensability(qs)
    ref = np.array([arm.compensability(q) for q in qs])
    np.testing.assert_allclose(ic, ref, rtol=1e-10)
    # a singular micro (elbow straight) gives 0 in both
    q = np.zeros(arm.n_joints)
    assert arm.serial_chain.compensability(q[None])[0] == arm.compensability(q) == 0.0


def test_batch_search_modes(arm):
    """From an uninformed seed (zeros) the coarse grid finds nearly every row the full grid
    finds; every row reported ok is exact and in its requested aspect."""
    rng = np.random.default_rng(8)
    qs = _random_q(arm, rng, 60)
    p = np.array([arm.tip(q) for q in qs])
    p_M = np.array([arm.division_point(q) for q in qs])
    branch = rng.choice([-1, 1], (60, 2))  # some of these do not exist
    res = {
        s: numeric_ik.batch_split_ik(arm, p, p_M, branch, np.zeros(6), search=s, closed_form=False)
        for s in ("fast", "coarse", "full")
    }
    # the closed form (yaw-pitch-pitch sub-arms) finds every row any numeric search finds
    res["closed"] = numeric_ik.batch_split_ik(arm, p, p_M, branch, np.zeros(6))
    assert np.all(res["closed"].ok[res["full"].ok])
    for r in res.values():
        ok = r.ok
        assert np.all(r.residual[ok] < 1e-9)
        np.testing.assert_array_equal(numeric_ik.aspect(arm, r.q[ok]), branch[ok])
        assert np.all(np.isinf(r.residual[~ok]))
    assert res["coarse"].ok.sum() >= 0.9 * res["full"].ok.sum()
    assert res["full"].ok.sum() > res["fast"].ok.sum()
    with pytest.raises(mmm.MmmError, match="valid: \\['fast', 'coarse', 'full'\\]"):
        numeric_ik.batch_split_ik(arm, p, p_M, branch, np.zeros(6), search="all")
