"""The pose-task evaluator (mmm.planner.pose_evaluator) and mmm.plan's optimisers on a pose-task
arm: the boom + whole UR5 of examples/ur5_micro_boom.py, against the exhaustive per-candidate
reference (split_ik_pose + pose_compensability + Arm.energy, plan_pose)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_example
from scipy.spatial.transform import Rotation

import mmm
from mmm.kinematics import pose
from mmm.kinematics.pose_batch import batch_pose_compensability, pose_points
from mmm.planner import PoseEvaluator, make_evaluator, plan_pose
from mmm.planner.region import division_region
from mmm.planner.whole_path import optimize_path

EX = load_example("ur5_micro_boom")
Q = EX.Q_CENTRE


@pytest.fixture(scope="module")
def arm() -> mmm.Arm:
    return EX.boom_ur5_arm()


def _tilted_circle(arm: mmm.Arm, samples: int) -> mmm.Path:
    """Another centre and radius, the tool tilting back and forth about x along the path."""
    c = arm.tip(Q) + np.array([0.03, 0.04, -0.05])
    path = mmm.paths.circle(
        center=c, start=c + np.array([0.0, 0.06, 0.0]), samples=samples, duration=2.0
    )
    s = np.linspace(0.0, 1.0, samples)
    tilt = Rotation.from_rotvec(np.outer(0.2 * np.sin(2 * np.pi * s), [1.0, 0.0, 0.0]))
    return path.with_orientations((tilt * Rotation.from_matrix(EX.DOWN)).as_matrix())


def _turning_line(arm: mmm.Arm, samples: int) -> mmm.Path:
    """A slanted line, the tool turning about the vertical and tilting about y as it goes."""
    c = arm.tip(Q)
    a, b = c + np.array([-0.06, 0.0, 0.0]), c + np.array([0.0, 0.06, 0.03])
    path = mmm.paths.line(a, b, samples=samples)
    s = np.linspace(0.0, 1.0, samples)
    turn = Rotation.from_rotvec(np.outer(0.4 * s, [0.0, 0.0, 1.0]))
    tilt = Rotation.from_rotvec(np.outer(0.15 * s, [0.0, 1.0, 0.0]))
    return path.with_orientations((turn * tilt * Rotation.from_matrix(EX.DOWN)).as_matrix())


PATHS = {
    "example circle": lambda arm, n: EX.pose_path(arm, n),
    "tilted circle": _tilted_circle,
    "turning line": _turning_line,
}


def _total(plan) -> float:
    """The path's objective: -Ic_0 + sum_k (Ie_k - Ic_k) (a1 = a2 = 1)."""
    return float(-plan.compensability[0] + np.sum(plan.energy[1:] - plan.compensability[1:]))


def _on_path(arm: mmm.Arm, plan, path: mmm.Path) -> None:
    for q, p, R in zip(plan.q, path.points, path.orientations, strict=True):
        M = pose.tip_pose(arm, q)
        assert np.linalg.norm(M.translation - p) < 1e-6
        assert np.linalg.norm(pose.pose_error(M, type(M)(R, p))[3:]) < 1e-6
        assert np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12)


@pytest.mark.parametrize("name", ["example circle", "tilted circle"])
def test_evaluate_points_and_candidates_are_the_per_candidate_reference(arm, name):
    """Every candidate of a sample's region (both macro branches), seeded by a configuration:
    G, Ic, Ie, q and feasibility as split_ik_pose + pose_compensability + Arm.energy."""
    path = PATHS[name](arm, 4)
    ev = make_evaluator(arm)
    assert isinstance(ev, PoseEvaluator)
    P = ev.task_points(path)
    seed = Q.copy()
    prev = ev.previous(seed)
    region = division_region(arm, P[1], 2)
    g = region.all_genomes()
    pts, brs = region.division_points(g), region.branches_of(g)
    e = ev.evaluate_points(P[1], pts, brs, prev, 1.0, 0.7, 2.5)
    q, ic, ok = ev.candidates(P[1], pts, brs, seed)
    feasible = 0
    for i, (pM, br) in enumerate(zip(pts, brs, strict=True)):
        try:
            s = pose.split_ik_pose(
                arm, path.points[1], path.orientations[1], pM, q_seed=seed, macro_branch=int(br[0])
            )
        except mmm.UnreachableError:
            assert not ok[i] and e.fitness[i] == np.inf and np.isnan(e.compensability[i])
            continue
        feasible += 1
        assert ok[i]
        ic0 = pose.pose_compensability(arm, s.q)
        ie0 = arm.energy(s.q, seed, 2.5)
        np.testing.assert_allclose(q[i], s.q, atol=1e-9)
        assert ic[i] == pytest.approx(ic0, rel=1e-9, abs=1e-12)
        assert e.compensability[i] == pytest.approx(ic0, rel=1e-9, abs=1e-12)
        assert e.energy[i] == pytest.approx(ie0, rel=1e-9, abs=1e-12)
        assert e.fitness[i] == pytest.approx(0.7 * ie0 - ic0, rel=1e-9, abs=1e-12)
    assert 0 < feasible < len(g)  # both kinds present: the comparison means something
    assert not np.isnan(e.fitness).any()


def test_batched_pose_compensability_is_pose_compensability(arm):
    rng = np.random.default_rng(3)
    Qs = Q + 0.3 * rng.normal(size=(5, arm.n_joints))
    ref = [pose.pose_compensability(arm, x, L=0.4) for x in Qs]
    np.testing.assert_allclose(batch_pose_compensability(arm, Qs, L=0.4), ref, rtol=1e-9)


def test_grid_is_the_exhaustive_pose_search(arm):
    """optimizer="grid" without refinement evaluates the same candidates as plan_pose, so it
    finds the same plan (same objective; the per-sample choices are the same argmin)."""
    path = _tilted_circle(arm, 4)
    plan = mmm.plan(
        arm, path, optimizer="grid", bits=2, refine=False, q_start=Q, check_limits=False
    )
    ref = plan_pose(arm, path, bits=2, q_start=Q)
    assert _total(plan) == pytest.approx(_total(ref.to_plan(arm, path)), abs=1e-9)
    np.testing.assert_allclose(plan.q, ref.q, atol=1e-9)
    np.testing.assert_allclose(plan.compensability, ref.compensability, rtol=1e-9)


@pytest.mark.parametrize("name", list(PATHS))
@pytest.mark.parametrize("optimizer", ["path", "ga"])
def test_plans_on_the_path_and_no_worse_than_the_exhaustive_search(arm, name, optimizer):
    """GA and whole-path plans put the tip on the path's poses (1e-6 m, 1e-6 rad) and their
    total objective is at most 1 % (of its size) above plan_pose's on the coarse grid."""
    path = PATHS[name](arm, 5)
    plan = mmm.plan(arm, path, optimizer=optimizer, q_start=Q, check_limits=False, seed=1)
    _on_path(arm, plan, path)
    np.testing.assert_allclose(plan.path.orientations, path.orientations)
    assert plan.settings["evaluator"] == "PoseEvaluator"
    np.testing.assert_allclose(
        plan.compensability, batch_pose_compensability(arm, plan.q), rtol=1e-12
    )  # the 6-D Ic
    ref = _total(plan_pose(arm, path, bits=2, q_start=Q).to_plan(arm, path))
    assert _total(plan) <= ref + 0.01 * abs(ref)


def test_the_floor_holds(arm):
    """Every sample keeps ``min_compensability`` times the best Ic the discrete stage found
    there (the same best, whatever the fraction: the floors scale with it)."""
    path = _turning_line(arm, 5)
    P = PoseEvaluator(arm).task_points(path)
    floors = {}
    for rho in (0.9, 0.45):
        ev = PoseEvaluator(arm, q_start=Q)
        sol = optimize_path(
            ev, P, 1.0, 1.0, 2.5, 3, np.random.default_rng(0), min_compensability=rho
        )
        floors[rho] = np.array(sol.diagnostics["floors"])
        assert np.all(floors[rho] > 0)
        assert np.all(sol.compensability >= floors[rho])
        _, ic, ok = ev.candidates(P, sol.division_points, sol.branches, sol.q)
        assert ok.all() and np.all(ic >= floors[rho])
    np.testing.assert_allclose(floors[0.45], floors[0.9] / 2, rtol=1e-12)


def test_pose_task_points_carry_the_orientation(arm):
    path = EX.pose_path(arm, 3)
    P = PoseEvaluator(arm).task_points(path)
    assert P.shape == (3, 12)
    np.testing.assert_array_equal(P[:, :3], path.points)
    np.testing.assert_array_equal(P[:, 3:].reshape(3, 3, 3), path.orientations)
    region = division_region(arm, P[0], 2)
    np.testing.assert_array_equal(region.point, path.points[0])  # the geometry: 3-D
    np.testing.assert_array_equal(region.task_point, P[0])
    with pytest.raises(mmm.InputError, match="not a rotation"):
        pose_points(path.points, 2 * path.orientations)


def test_bad_input(arm):
    """A path without orientations, a position arm with the pose evaluator, a position region
    for the pose evaluator: each a clear InputError."""
    pts = EX.pose_path(arm, 3)
    bare = mmm.paths.circle(pts.points[0], pts.points[1], samples=3, duration=2.0)
    for optimizer in ("path", "ga", "grid", "de"):
        with pytest.raises(mmm.InputError, match="needs a tip orientation per sample"):
            mmm.plan(arm, bare, optimizer=optimizer)
    with pytest.raises(mmm.InputError, match="needs task='pose'"):
        make_evaluator(mmm.load("paper_4dof"), "pose")
    ev = PoseEvaluator(arm)
    with pytest.raises(mmm.InputError, match="no pose task point"):
        ev.fitness_function(division_region(arm, pts.points[0], 2), None, 1.0, 1.0, 2.5)
    with pytest.raises(mmm.InputError, match=r"p has shape \(3,\)"):
        ev.candidates(pts.points[0], pts.points[:1], np.ones((1, 2), dtype=int))
    with pytest.raises(mmm.InputError, match="orientation scale"):
        PoseEvaluator(arm, L=-1.0)
