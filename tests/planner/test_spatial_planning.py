"""Task space division on a spatial arm: the GA against an exhaustive coarse 3-D grid, and a
planned 3-D path (the division region is a ball, the IK numeric)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mmm
from mmm.kinematics import numeric_ik
from mmm.planner import GeneralEvaluator
from mmm.planner.ga import GAOptions, run_ga
from mmm.planner.optimizers import objective_range
from mmm.planner.region import division_region

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def arm():
    return mmm.load(ROOT / "urdf" / "spatial_6dof.urdf")


CASES = [
    # (configuration that reaches the task point = previous sample, weights a1, a2)
    (np.array([0.2, 0.5, -1.0, 0.0, 0.6, -1.2]), 1.0, 1.0),
    (np.array([-0.6, 0.2, -1.6, 0.4, -0.5, 1.1]), 1.0, 0.0),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_ga_within_one_percent_of_grid_on_a_coarse_3d_grid(arm, case):
    q_prev, a1, a2 = CASES[case]
    p = arm.tip(q_prev)
    reg = division_region(arm, p, 4)  # 16 cells per axis, a ball of micro reach
    assert reg.dim == 3
    ev = GeneralEvaluator(arm)
    fit = ev.fitness_function(reg, ev.previous(q_prev), a1, a2, 2.5)
    lo, hi = objective_range(fit, reg)  # exhaustive: every legal cell and branch
    r = run_ga(fit, reg, GAOptions(population=32, generations=40), np.random.default_rng(case))
    gap = (r.fitness - lo) / (hi - lo)
    assert -1e-12 <= gap < 0.01, gap
    # the GA's answer is a real configuration: tip on p, division point on the chosen cell
    g = np.array([r.genome])
    point, branch = reg.division_points(g)[0], reg.branches_of(g)[0]
    q = ev.solve(p, point, branch, ev.previous(q_prev))
    assert np.linalg.norm(arm.tip(q) - p) < 1e-9
    assert np.linalg.norm(arm.division_point(q) - point) < 1e-9
    assert tuple(numeric_ik.aspect(arm, q)) == tuple(branch)


def test_plan_a_3d_circle(arm):
    q0 = CASES[0][0]
    c = arm.tip(q0)
    path = mmm.paths.circle(
        center=c, start=c + np.array([0.0, 0.08, 0.0]), samples=6, normal=[1, 0, 0]
    )
    plan = mmm.plan(arm, path, seed=0, population=16, generations=15)
    assert plan.q.shape == (6, 6) and plan.division_points.shape == (6, 3)
    for q, p, pm in zip(plan.q, path.points, plan.division_points, strict=True):
        assert np.linalg.norm(arm.tip(q) - p) < 1e-6
        assert np.linalg.norm(arm.division_point(q) - pm) < 1e-6
    np.testing.assert_array_equal(numeric_ik.aspect(arm, plan.q), plan.branches)
    np.testing.assert_allclose(
        plan.compensability, arm.serial_chain.compensability(plan.q), rtol=1e-9
    )


@pytest.mark.parametrize("optimizer", ["path", "grid"])
def test_a_point_reachable_by_distance_but_not_by_the_limits_is_a_user_error(optimizer):
    """spatial_6dof, random circle 1 of seed 0 (radius 0.05-0.12 m): sample 8 lies within the
    reach shell, but no division point of its region is feasible within the joint limits."""
    arm = mmm.load("spatial_6dof")
    path = mmm.paths.random_circles(arm, 3, 0, radius=(0.05, 0.12), samples=40, duration=3.0)[1]
    with pytest.raises(mmm.UnreachableError, match=r"path sample 8 .*joint limits") as e:
        mmm.plan(arm, path, seed=0, optimizer=optimizer)
    assert e.value.index == 8
    np.testing.assert_array_equal(e.value.point, path.points[8])


def test_a_tip_baseline_the_limits_forbid_is_a_user_error():
    """spatial_6dof, random circle 2 of seed 0: the full plan exists, but the 'tip' baseline's
    division point (5 % short of the macro's reach) has no IK within the joint limits."""
    arm = mmm.load("spatial_6dof")
    path = mmm.paths.random_circles(arm, 3, 0, radius=(0.05, 0.12), samples=40, duration=3.0)[2]
    with pytest.raises(mmm.UnreachableError, match="'tip' baseline") as e:
        mmm.plan_baseline(arm, path, "tip")
    assert e.value.index == 0
