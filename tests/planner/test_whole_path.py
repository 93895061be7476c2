"""Whole-path optimisation (mmm.planner.whole_path): never worse than the greedy exhaustive
chain, kinematically exact, deterministic; the evaluators' candidate batches."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.errors import InputError, UnreachableError
from mmm.kinematics import numeric_ik
from mmm.planner import GeneralEvaluator, PlanarEvaluator
from mmm.planner.ga import GAOptions
from mmm.planner.optimizers import grid_step
from mmm.planner.region import division_region
from mmm.planner.whole_path import PathSolution, optimize_path

LAM = 2.5
COMBOS = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])

PATHS = {
    "reproduction": lambda: mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=120),
    "circle": lambda: mmm.paths.circle((0.8, -0.2), (0.8, -0.05), samples=80),
    "line": lambda: mmm.paths.line((0.3, -0.4), (0.9, 0.5), samples=80),
}


@pytest.fixture(scope="module")
def arm():
    return mmm.load(mmm.bundled("paper_4dof.urdf"))


@pytest.fixture(scope="module")
def ev(arm):
    return PlanarEvaluator(arm)


def _greedy_total(arm, ev, points, a1, a2):
    """mmm.plan's greedy chain with the exhaustive 7-bit grid, its total as plan sums it."""
    prev, total = None, 0.0
    for i, p in enumerate(points):
        region = division_region(arm, p, 7)
        w1, w2 = (1.0, 0.0) if i == 0 else (a1, a2)
        step = grid_step(ev.fitness_function(region, prev, w1, w2, LAM), region)
        total += step.fitness
        prev = ev.commit(p, step.point, step.branch, prev)
    return total


def _reference_total(arm, sol, points, a1, a2):
    """The total recomputed from q with the Pinocchio-backed Arm (eqs. 32-33)."""
    ic = np.array([arm.compensability(q) for q in sol.q])
    ie = np.array(
        [0.0] + [arm.energy(q, qp, LAM) for q, qp in zip(sol.q[1:], sol.q[:-1], strict=True)]
    )
    G = a2 * ie - a1 * ic
    G[0] = -ic[0]
    return G, ic, ie


def _check_kinematics(arm, sol, points):
    for q, p, pm in zip(sol.q, points, sol.division_points, strict=True):
        assert np.linalg.norm(arm.tip(q) - p) < 1e-6
        assert np.linalg.norm(arm.division_point(q) - pm) < 1e-6
    assert set(np.unique(sol.branches)) <= {-1, 1}


@pytest.mark.parametrize("weights", [(1.0, 1.0), (0.0, 1.0)])
@pytest.mark.parametrize("name", list(PATHS))
def test_whole_path_beats_the_greedy_exhaustive_chain(arm, ev, name, weights):
    a1, a2 = weights
    points = PATHS[name]().points
    sol = optimize_path(ev, points, a1, a2, LAM, 7, np.random.default_rng(0))
    assert isinstance(sol, PathSolution)
    _check_kinematics(arm, sol, points)
    G, ic, ie = _reference_total(arm, sol, points, a1, a2)
    np.testing.assert_allclose(sol.objective, G, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sol.compensability, ic, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(sol.energy, ie, rtol=1e-9, atol=1e-15)
    assert sol.total == pytest.approx(G.sum(), rel=1e-9, abs=1e-12)
    greedy = _greedy_total(arm, ev, points, a1, a2)
    assert G.sum() <= greedy, (G.sum(), greedy)
    d = sol.diagnostics
    assert d["method"] == "lattice-dp"
    assert sol.total <= d["discrete_total"] + 1e-12  # refinement never makes it worse
    # q is continuous (unwrapped) and its differences are the wrapped ones of eq. 33
    np.testing.assert_allclose(
        np.diff(sol.q, axis=0), arm.joint_difference(sol.q[1:], sol.q[:-1]), atol=1e-12
    )


def test_independent_samples_are_each_optimal(arm, ev):
    """a2 = 0: no transition cost; every sample at least as good as the exhaustive grid."""
    points = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=12).points
    sol = optimize_path(ev, points, 1.0, 0.0, LAM, 7, np.random.default_rng(0))
    assert sol.diagnostics["method"] == "independent-lattice"
    _check_kinematics(arm, sol, points)
    for p, g in zip(points, sol.objective, strict=True):
        region = division_region(arm, p, 7)
        best = grid_step(ev.fitness_function(region, None, 1.0, 0.0, LAM), region)
        assert g <= best.fitness + 1e-12


def test_deterministic_and_smoothness(arm, ev):
    points = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=40).points
    a = optimize_path(ev, points, 1.0, 1.0, LAM, 7, np.random.default_rng(1))
    b = optimize_path(ev, points, 1.0, 1.0, LAM, 7, np.random.default_rng(2))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.division_points, b.division_points)
    assert a.total == b.total
    s = 200.0  # objective per m^2 of squared second difference
    smooth = optimize_path(ev, points, 1.0, 1.0, LAM, 7, np.random.default_rng(0), smoothness=s)
    _check_kinematics(arm, smooth, points)
    rough = np.sum(np.diff(smooth.division_points, 2, axis=0) ** 2)
    assert smooth.roughness == pytest.approx(rough, rel=1e-12)
    assert smooth.total == pytest.approx(smooth.objective.sum() + s * rough, rel=1e-12)
    assert smooth.roughness < a.roughness
    assert smooth.smoothness == s and a.smoothness == 0.0


def test_candidates_match_the_reference(arm, ev):
    rng = np.random.default_rng(0)
    n = 60
    P = rng.uniform(-0.7, 0.7, (n, 2))
    ang, rad = rng.uniform(0, 2 * np.pi, n), rng.uniform(0.0, 0.36, n)
    PM = P + rad[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    BR = rng.choice([-1, 1], (n, 2))
    q, ic, ok = ev.candidates(P, PM, BR)
    assert ok.any() and not ok.all()  # some are out of the micro's reach
    assert np.isnan(q[~ok]).all() and np.isnan(ic[~ok]).all()
    for i in np.flatnonzero(ok):
        assert np.linalg.norm(arm.tip(q[i]) - P[i]) < 1e-12
        assert np.linalg.norm(arm.division_point(q[i]) - PM[i]) < 1e-12
        assert ic[i] == pytest.approx(arm.compensability(q[i]), rel=1e-9)
    np.testing.assert_allclose(q[ok], ev.configurations(P[ok], PM[ok], BR[ok]), atol=1e-12)
    # all four branch combinations of one task point at once
    p = np.array([0.6, 0.3])
    ic4, qs, ok4 = ev.branch_terms(p, PM - P + p)
    qq, icc, okk = ev.candidates(p, np.tile(PM - P + p, (4, 1)), np.repeat(COMBOS, n, axis=0))
    np.testing.assert_array_equal(okk.reshape(4, n), np.broadcast_to(ok4, (4, n)))
    np.testing.assert_allclose(ic4.reshape(4, n)[:, ok4], icc.reshape(4, n)[:, ok4], rtol=1e-12)
    Q4 = np.stack([np.broadcast_to(x, (2, 2, n)) for x in qs], axis=-1).reshape(4, n, 4)
    np.testing.assert_allclose(Q4[:, ok4], qq.reshape(4, n, 4)[:, ok4], atol=1e-12)
    qm, okm = ev.macro_configurations(PM, BR[:, 0])
    assert okm[ok].all()
    np.testing.assert_allclose(qm[ok], q[ok, :2], atol=1e-12)


def test_input_errors(arm, ev):
    pts = mmm.paths.circle((0.6, 0.3), (0.6, 0.05), samples=5).points
    rng = np.random.default_rng(0)
    with pytest.raises(InputError):
        optimize_path(ev, pts[:, :1], 1.0, 1.0, LAM, 7, rng)
    with pytest.raises(InputError):
        optimize_path(ev, pts, -1.0, 1.0, LAM, 7, rng)
    with pytest.raises(InputError):
        optimize_path(ev, pts, 0.0, 0.0, LAM, 7, rng)
    with pytest.raises(InputError):
        optimize_path(ev, pts, 1.0, 1.0, 0.0, 7, rng)
    with pytest.raises(InputError):
        optimize_path(ev, pts, 1.0, 1.0, LAM, 7, rng, smoothness=-1.0)
    with pytest.raises(InputError):
        optimize_path(ev, pts, 1.0, 1.0, LAM, 7, rng, band=0)
    with pytest.raises(InputError):
        optimize_path(ev, pts, 1.0, 1.0, LAM, 7, 0)  # not a Generator
    with pytest.raises(UnreachableError):
        optimize_path(ev, np.array([[1.0, 0.0], [1.5, 0.0]]), 1.0, 1.0, LAM, 7, rng)
    with pytest.raises(InputError):
        ev.candidates(pts[0], pts[:2], np.ones((3, 2)))


@pytest.fixture(scope="module")
def spatial():
    sarm = mmm.load(mmm.bundled("spatial_6dof.urdf"))
    c = sarm.tip(np.array([0.2, 0.5, -1.0, 0.0, 0.6, -1.2]))
    path = mmm.paths.circle(c, c + np.array([0.0, 0.08, 0.0]), samples=8, normal=[1, 0, 0])
    return sarm, GeneralEvaluator(sarm), path.points


def test_spatial_arm_candidate_dp(spatial):
    sarm, gev, points = spatial
    kw = dict(ga_options=GAOptions(population=16, generations=8), first_population=32)
    sol = optimize_path(gev, points, 1.0, 1.0, LAM, 4, np.random.default_rng(0), **kw)
    d = sol.diagnostics
    assert d["method"] == "candidate-dp"
    # the GA's greedy chain is a path through the candidate sets: never better than the DP
    assert d["candidate_total"] <= d["greedy_total"] + 1e-12
    assert sol.total <= d["candidate_total"] + 1e-12
    _check_kinematics(sarm, sol, points)
    np.testing.assert_array_equal(numeric_ik.aspect(sarm, sol.q), sol.branches)
    G, _, _ = _reference_total(sarm, sol, points, 1.0, 1.0)
    assert sol.total == pytest.approx(G.sum(), rel=1e-9, abs=1e-12)
    again = optimize_path(gev, points, 1.0, 1.0, LAM, 4, np.random.default_rng(0), **kw)
    np.testing.assert_array_equal(again.q, sol.q)
    assert again.total == sol.total
