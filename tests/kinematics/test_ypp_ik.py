"""Closed-form yaw-pitch-pitch IK against forward kinematics, the numeric aspect and the
numeric IK; the general evaluator's whole-region table against direct evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.description import bundled
from mmm.kinematics import numeric_ik
from mmm.kinematics.ypp_ik import ypp_solutions, ypp_structure
from mmm.planner import GeneralEvaluator
from mmm.planner.region import division_region


@pytest.fixture
def arm(ypp_arm):
    return ypp_arm


@pytest.mark.parametrize("which", ["macro", "micro"])
def test_four_solutions_reach_the_target_and_include_the_original(arm, which, random_q):
    s = ypp_structure(arm, which)
    assert s is not None
    ch = arm.serial_chain
    q = random_q(arm, 200, seed=1)
    idx = arm.macro_idx if which == "macro" else arm.micro_idx
    R, o = ch.base(q, which)
    pts = ch.points(q)
    end = pts.division if which == "macro" else pts.tip
    qs, ok = ypp_solutions(s, np.einsum("bji,bj->bi", R, end - o))
    assert ok.all()
    for k in range(4):
        qq = q.copy()
        qq[:, idx] = qs[:, k]
        p2 = ch.points(qq)
        np.testing.assert_allclose(p2.division if which == "macro" else p2.tip, end, atol=1e-12)
        # the aspect pattern is the numeric one (sign of det of the sub-arm Jacobian)
        got = numeric_ik.aspect(arm, qq)[:, 0 if which == "macro" else 1]
        np.testing.assert_array_equal(got, s.aspect[k])
    back = np.abs(np.angle(np.exp(1j * (qs - q[:, None, idx])))).max(axis=2).min(axis=1)
    assert back.max() < 1e-9


def test_structure_is_refused_where_it_does_not_hold():
    assert ypp_structure(mmm.load("paper_4dof"), "macro") is None  # planar
    xml = bundled("spatial_6dof.urdf").read_text()
    a = xml.index('<joint name="micro_elbow"')
    b = xml.index("</joint>", a)
    tilted = xml[:a] + xml[a:b].replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0.2"/>') + xml[b:]
    arm = mmm.load(tilted)
    assert ypp_structure(arm, "micro") is None and ypp_structure(arm, "macro") is not None
    assert not GeneralEvaluator(arm).closed_form


def test_closed_form_split_ik_finds_every_numeric_solution_and_the_closest(arm, random_q):
    q = random_q(arm, 40, seed=2)
    p = arm.serial_chain.tip(q)
    p_M = arm.serial_chain.division_point(q)
    branch = numeric_ik.aspect(arm, q)
    seed = q + 0.3
    closed = numeric_ik.batch_split_ik(arm, p, p_M, branch, seed)
    full = numeric_ik.batch_split_ik(arm, p, p_M, branch, seed, search="full", closed_form=False)
    assert closed.ok.all() and np.all(closed.residual < 1e-12)
    np.testing.assert_array_equal(numeric_ik.aspect(arm, closed.q), branch)
    both = full.ok

    def dist(x: np.ndarray) -> np.ndarray:
        d = arm.joint_difference(x, seed)
        return (d * d) @ arm.weights

    # the macro is chosen closest to the seed, then the micro: the closed form finds them all
    assert np.all(dist(closed.q)[both] <= dist(full.q)[both] + 1e-9)


def test_region_table_equals_direct_evaluation(arm, random_q):
    q_prev = random_q(arm, 1, seed=3)[0]
    p = arm.tip(q_prev)
    reg = division_region(arm, p, 3)
    ev = GeneralEvaluator(arm)
    assert ev.closed_form
    g = reg.all_genomes()
    prev = ev.previous(q_prev)
    table = ev.fitness_function(reg, prev, 1.0, 1.0, 2.5)
    direct = ev.evaluate_points(
        p, reg.division_points(g), reg.branches_of(g), prev, 1.0, 1.0, 2.5
    ).fitness
    np.testing.assert_array_equal(table(g), direct)
    assert np.isfinite(direct).any()


def test_square_3x3_compensability_equals_the_svd_and_solve_path():
    """The adjugate inverse with a determinant rank test (3x3 micro) against SVD + solve."""
    from mmm.kinematics.compensability import RANK_TOLERANCE, compensability_from_jacobians

    rng = np.random.default_rng(0)
    J = rng.normal(size=(2000, 3, 3))
    D = rng.normal(size=(2000, 3, 8))
    J[:5, 2] = 2 * J[:5, 0]  # exactly singular
    J[5:10, 2] = 2 * J[5:10, 0] + 1e-9 * rng.normal(size=(5, 3))  # near singular
    costs, scale = rng.uniform(0.5, 2.0, 3), rng.uniform(0.5, 2.0, 8)
    got = compensability_from_jacobians(J, D, costs, scale)
    s = np.linalg.svd(J, compute_uv=False)
    ok = s[:, -1] > RANK_TOLERANCE * s[:, 0]
    Jd = -np.linalg.solve(np.where(ok[:, None, None], J, np.eye(3)), D)
    Jt = Jd * scale / costs[:, None]
    ref = np.where(ok, 1.0 / np.linalg.eigvalsh(Jt @ np.swapaxes(Jt, -1, -2))[:, -1], 0.0)
    np.testing.assert_array_equal(got == 0, ref == 0)
    assert np.all(got[:5] == 0)
    np.testing.assert_allclose(got[10:], ref[10:], rtol=1e-10)
    np.testing.assert_allclose(got[:10], ref[:10], rtol=1e-5)  # condition number ~1e9
