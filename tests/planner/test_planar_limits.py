"""Joint limits on the closed-form planar evaluator: a candidate is legal when its branch's
angles are within the limits; its objective is the reference one (Arm.compensability and
Arm.energy, limited joints differenced without wrapping) and plans stay within the limits."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.description import bundled
from mmm.planner import GeneralEvaluator, PlanarEvaluator
from mmm.planner.evaluators import make_evaluator
from mmm.planner.region import division_region

LIMITS = {"joint1": (-1.0, 2.0), "joint2": (-2.5, 2.5), "joint3": (-1.5, 2.8), "joint4": (0.2, 2.9)}


def limited(limits: dict[str, tuple[float, float]]) -> mmm.Arm:
    """The paper arm with its continuous joints made revolute with ``limits`` (rad)."""
    xml = bundled("paper_4dof.urdf").read_text()
    for name, (lo, hi) in limits.items():
        a = xml.index(f'<joint name="{name}" type="continuous">')
        b = xml.index("</joint>", a)
        seg = xml[a:b].replace('type="continuous"', 'type="revolute"')
        seg = seg.replace("<limit ", f'<limit lower="{lo}" upper="{hi}" ')
        xml = xml[:a] + seg + xml[b:]
    return mmm.load(xml)


@pytest.fixture(scope="module")
def arm():
    return limited(LIMITS)


def _in_limits(arm: mmm.Arm, q: np.ndarray) -> np.ndarray:
    """Independent check: each angle is within its limits up to whole turns."""
    ok = np.ones(len(q), dtype=bool)
    for k, j in enumerate(arm.joints):
        shifts = q[:, k, None] + 2 * np.pi * np.arange(-2, 3)
        ok &= np.any((shifts >= j.lower - 1e-9) & (shifts <= j.upper + 1e-9), axis=1)
    return ok


def test_limited_arm_stays_on_the_closed_form_path(arm):
    assert PlanarEvaluator.unsupported(arm) is None
    assert isinstance(make_evaluator(arm), PlanarEvaluator)


@pytest.mark.parametrize("with_prev", [False, True])
def test_fitness_is_the_reference_objective_and_legal_exactly_within_limits(arm, with_prev):
    p = np.array([0.8, 0.3])
    q_prev = np.array([1.9, -2.4, 2.7, 0.3])  # near the limits: wrapped differences would lie
    reg = division_region(arm, p, 5)
    g = reg.all_genomes()
    pe = PlanarEvaluator(arm)
    prev = pe.previous(q_prev) if with_prev else None
    a1, a2, lam = 1.0, (1.0 if with_prev else 0.0), 2.5
    fit = pe.fitness_function(reg, prev, a1, a2, lam)(g)
    # the same candidates on the arm without limits: closed-form configurations
    free = mmm.load("paper_4dof")
    q, _ic, ok = PlanarEvaluator(free).candidates(p, reg.division_points(g), reg.branches_of(g))
    legal = ok & _in_limits(arm, np.nan_to_num(q))
    np.testing.assert_array_equal(np.isfinite(fit), legal)
    assert 0 < legal.sum() < len(g)  # the limits bind
    # legal candidates: G = a2 Ie - a1 Ic with the Arm's reference Ic and Ie
    qc, _icc, okc = pe.candidates(p, reg.division_points(g), reg.branches_of(g))
    np.testing.assert_array_equal(okc, legal)
    assert _in_limits(arm, qc[okc]).all()
    assert np.all((qc[okc] >= arm.lower - 1e-12) & (qc[okc] <= arm.upper + 1e-12))
    for i in np.flatnonzero(legal)[::7]:
        ref = -a1 * arm.compensability(qc[i])
        if with_prev:
            ref += a2 * arm.energy(qc[i], q_prev, lam)
        assert fit[i] == pytest.approx(ref, rel=1e-9, abs=1e-12)
    # the plain (table-free) path and evaluate_points agree with the fast one
    plain = pe._plain_fitness(reg, prev, a1, a2, lam)(g)
    np.testing.assert_allclose(plain, fit, rtol=1e-9, atol=1e-12)
    ev = pe.evaluate_points(p, reg.division_points(g), reg.branches_of(g), prev, a1, a2, lam)
    np.testing.assert_allclose(ev.fitness, fit, rtol=1e-9, atol=1e-12)


def test_general_evaluator_agrees_where_it_converges(arm):
    p = np.array([0.8, 0.3])
    reg = division_region(arm, p, 5)
    g = reg.all_genomes()
    pe, ge = PlanarEvaluator(arm), GeneralEvaluator(arm)
    fp = pe.fitness_function(reg, None, 1.0, 0.0, 2.5)(g)
    fg = ge.fitness_function(reg, None, 1.0, 0.0, 2.5)(g)
    assert np.all(np.isfinite(fp)[np.isfinite(fg)])
    both = np.isfinite(fg)
    np.testing.assert_allclose(fp[both], fg[both], rtol=1e-8, atol=1e-12)


def test_branch_terms_mark_out_of_limit_branches(arm):
    p = np.array([0.8, 0.3])
    reg = division_region(arm, p, 5)
    pts = reg.division_points(reg.legal_cells << reg.n_branch_bits)
    pe = PlanarEvaluator(arm)
    ic, qs, ok = pe.branch_terms(p, pts)
    q = np.stack(np.broadcast_arrays(*qs), axis=-1)  # (2, 2, n, 4)
    for bm, sm in ((0, 1.0), (1, -1.0)):
        for bu, su in ((0, 1.0), (1, -1.0)):
            br = np.tile([sm, su], (len(pts), 1))
            qc, _, okc = pe.candidates(p, pts, br)
            legal = np.isfinite(ic[bm, bu]) & ok
            np.testing.assert_array_equal(legal, okc)
            np.testing.assert_allclose(q[bm, bu][okc], qc[okc], atol=1e-12)


@pytest.mark.parametrize("optimizer", ["path", "ga"])
def test_plans_respect_the_limits_where_the_unlimited_plan_does_not(optimizer):
    narrow = limited({"joint1": (-0.6, 1.2), "joint2": (0.3, 2.6), "joint4": (-2.8, -0.4)})
    free = mmm.load("paper_4dof")
    path = mmm.paths.circle(center=[0.8, 0.2], start=[1.0, 0.2], samples=12)
    kw = {"seed": 0, "optimizer": optimizer, "check_limits": False}
    plan = mmm.plan(narrow, path, **kw)
    assert plan.settings["evaluator"] == "PlanarEvaluator"
    assert np.all((plan.q >= narrow.lower - 1e-9) & (plan.q <= narrow.upper + 1e-9))
    for q, p in zip(plan.q, path.points, strict=True):
        assert np.linalg.norm(narrow.tip(q) - p) < 1e-9
    unlimited = mmm.plan(free, path, **kw)
    assert not np.all((unlimited.q >= narrow.lower) & (unlimited.q <= narrow.upper))
