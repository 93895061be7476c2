"""mmm.plan / mmm.plan_baseline and the Plan files."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

import mmm
from mmm.errors import PlanFileError
from mmm.planner import PlanarEvaluator
from mmm.planner.optimizers import grid_step
from mmm.planner.region import division_region

FAST = {"optimizer": "ga", "generations": 30, "population": 48}


@pytest.fixture(scope="module")
def path():
    return mmm.paths.circle(center=(0.6, 0.3), start=(0.6, 0.05), samples=24, duration=2.0)


@pytest.fixture(scope="module")
def full(paper_arm, path):
    return mmm.plan(paper_arm, path, a1=1.0, a2=1.0, lam=2.5, seed=3, **FAST)


def _check_kinematics(arm, plan):
    """Tip on the path, division points = q's, q continuous; Ic/Ie recomputed independently."""
    for i, q in enumerate(plan.q):
        assert np.linalg.norm(arm.tip(q) - plan.path.points[i]) < 1e-6
        assert np.linalg.norm(arm.division_point(q) - plan.division_points[i]) < 1e-9
        assert plan.compensability[i] == pytest.approx(arm.compensability(q), rel=1e-9, abs=1e-15)
        if i:
            lam = plan.settings["lam"]
            assert plan.energy[i] == pytest.approx(arm.energy(q, plan.q[i - 1], lam), rel=1e-9)
    assert plan.energy[0] == 0.0
    # continuous: no 2 pi jumps, consecutive differences equal the wrapped differences
    d = np.diff(plan.q, axis=0)
    assert np.allclose(d, arm.joint_difference(plan.q[1:], plan.q[:-1]), atol=1e-12)


def test_full_plan_kinematics(paper_arm, full, path):
    _check_kinematics(paper_arm, full)
    assert full.q.shape == (24, 4) and full.division_points.shape == (24, 2)
    assert full.fitness_history.shape == (24, 30) == full.mean_fitness_history.shape
    assert set(np.unique(full.branches)) <= {-1, 1}
    assert np.array_equal(full.t, path.t)
    full.check_arm(paper_arm)
    # G at each sample (first: -Ic; then a2 Ie - a1 Ic): the off-grid refinement only lowers
    # the GA's best; without refinement it is the GA's best exactly
    G = full.energy - full.compensability
    G[0] = -full.compensability[0]
    assert np.all(G <= full.fitness_history[:, -1] + 1e-12)
    raw = mmm.plan(paper_arm, path, a1=1.0, a2=1.0, lam=2.5, seed=3, refine=False, **FAST)
    G = raw.energy - raw.compensability
    G[0] = -raw.compensability[0]
    assert np.allclose(raw.fitness_history[:, -1], G, rtol=1e-9, atol=1e-12)


def test_first_sample_maximises_compensability(paper_arm, full, path):
    reg = division_region(paper_arm, path.points[0], 7)
    ev = PlanarEvaluator(paper_arm)
    best = grid_step(ev.fitness_function(reg, None, 1.0, 0.0, 2.5), reg)
    # within 1 % of the objective range (here [-Ic_max, 0]) even with the short FAST settings
    assert full.compensability[0] >= -best.fitness * (1 - 1e-2)


def test_same_seed_same_plan(paper_arm, path, full):
    again = mmm.plan(paper_arm, path, a1=1.0, a2=1.0, lam=2.5, seed=3, **FAST)
    assert np.array_equal(again.q, full.q)
    assert np.array_equal(again.fitness_history, full.fitness_history)
    gen = mmm.plan(paper_arm, path, seed=np.random.default_rng(3), **FAST)
    assert np.array_equal(gen.q, full.q)  # a Generator seeded the same way gives the same plan


def test_weights_change_the_plan_as_the_paper_says(paper_arm, path):
    """With the exact (grid) optimiser: a1=1, a2=0 maximises Ic at every sample, so no other
    weighting beats it there; ignoring compensability (a1=0) moves the joints least."""
    short = mmm.paths.Path(path.points[:8], path.t[:8], "circle", path.params)
    grid = {"optimizer": "grid", "bits": 6, "check_limits": False}
    comp = mmm.plan(paper_arm, short, a1=1.0, a2=0.0, **grid)
    energy = mmm.plan(paper_arm, short, a1=0.0, a2=1.0, **grid)
    both = mmm.plan(paper_arm, short, a1=1.0, a2=1.0, **grid)
    assert np.all(comp.compensability >= both.compensability - 1e-12)
    assert np.all(comp.compensability >= energy.compensability - 1e-12)
    assert energy.energy.sum() <= both.energy.sum() <= comp.energy.sum()
    assert comp.compensability.mean() > energy.compensability.mean()


def test_grid_and_de_optimisers(paper_arm):
    short = mmm.paths.line([0.6, 0.1], [0.7, 0.2], samples=4)
    grid = mmm.plan(paper_arm, short, optimizer="grid", bits=6)
    ga = mmm.plan(paper_arm, short, bits=6, **FAST)
    de = mmm.plan(paper_arm, short, optimizer="de", maxiter=30, popsize=10)
    for p in (grid, ga, de):
        _check_kinematics(paper_arm, p)
    assert grid.fitness_history.shape == (4, 1) and de.fitness_history.shape == (4, 31)
    # first sample: identical objective (-Ic); the grid is the optimum of the grid
    assert -grid.compensability[0] <= -ga.compensability[0] + 1e-15
    assert de.compensability[0] > 0.9 * grid.compensability[0]


def test_warm_start_off_and_general_evaluator(paper_arm):
    short = mmm.paths.line([0.6, 0.1], [0.65, 0.15], samples=3)
    cold = mmm.plan(paper_arm, short, warm_start=False, **FAST)
    _check_kinematics(paper_arm, cold)
    gen = mmm.plan(paper_arm, short, evaluator="general", population=16, generations=5, bits=5)
    _check_kinematics(paper_arm, gen)
    assert gen.settings["evaluator"] == "GeneralEvaluator"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"optimizer": "pso"}, "valid"),
        ({"populaton": 10}, "unknown option"),
        ({"a1": -1.0}, "a1"),
        ({"a1": 0.0, "a2": 0.0}, "identically zero"),
        ({"lam": 0.0}, "lam"),
        ({"optimizer": "grid", "generations": 3}, "unknown option"),
    ],
)
def test_bad_arguments(paper_arm, path, kwargs, match):
    with pytest.raises(mmm.InputError, match=match):
        mmm.plan(paper_arm, path, **kwargs)


def test_baseline_fixed_micro(paper_arm, path):
    b = mmm.plan_baseline(paper_arm, path, "fixed")
    _check_kinematics(paper_arm, b)
    micro = b.q[:, paper_arm.micro_idx]
    assert np.ptp(micro, axis=0).max() == 0.0  # the micro never moves
    assert b.strategy == "fixed" and b.fitness_history.shape == (24, 0)
    held = mmm.plan_baseline(paper_arm, path, "fixed", micro_q=[0.4, 1.2])
    assert np.allclose(held.q[:, 2:], [0.4, 1.2])


def test_baseline_tip_division(paper_arm, path):
    from mmm.planner.baseline import REACH_SMOOTHING, smooth_reach

    b = mmm.plan_baseline(paper_arm, path, "tip")
    _check_kinematics(paper_arm, b)
    g = paper_arm.reach_geometry
    d = np.linalg.norm(path.points - g.base, axis=1)
    inside = d <= g.macro_max * (1 - 2 * REACH_SMOOTHING)
    assert inside.any() and not inside.all()  # the path crosses the blend
    # well inside the macro's reach: p_M = p, the equal-link micro folded (singular)
    assert np.allclose(b.division_points[inside], path.points[inside], atol=1e-9)
    assert np.all(b.compensability[inside] == 0.0)
    assert np.allclose(np.cos(b.q[inside, 3]), -1.0)
    # elsewhere p_M is on the ray to the task point, at the smooth distance
    dM = np.linalg.norm(b.division_points - g.base, axis=1)
    expected = np.array([max(smooth_reach(x, g.macro_max), x - g.micro_max) for x in d])
    assert np.allclose(dM, expected, atol=1e-9)
    cross = np.cross(b.division_points - g.base, path.points - g.base)
    assert np.allclose(cross, 0.0, atol=1e-9)
    with pytest.raises(mmm.InputError, match="valid"):
        mmm.plan_baseline(paper_arm, path, "folded")


@pytest.mark.parametrize("ext", [".json", ".npz", ".csv"])
def test_save_load_round_trip(tmp_path, full, ext):
    fn = full.save(tmp_path / f"plan{ext}")
    back = mmm.Plan.load(fn)
    for k in ("q", "division_points", "branches", "compensability", "energy"):
        assert np.array_equal(getattr(back, k), getattr(full, k)), k
    assert np.array_equal(back.fitness_history, full.fitness_history)
    assert np.array_equal(back.mean_fitness_history, full.mean_fitness_history)
    assert np.array_equal(back.path.points, full.path.points)
    assert np.array_equal(back.t, full.t)
    assert back.path.params == full.path.params and back.path.kind == "circle"
    assert back.settings == full.settings and back.strategy == full.strategy
    assert back.arm_hash == full.arm_hash and back.mmm_version == mmm.__version__


def test_file_errors_and_arm_mismatch(tmp_path, full):
    with pytest.raises(PlanFileError, match="valid extensions"):
        full.save(tmp_path / "plan.txt")
    with pytest.raises(FileNotFoundError):
        mmm.Plan.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "mmm-plan"}')
    with pytest.raises(PlanFileError, match="format version 1"):
        mmm.Plan.load(bad)
    other = mmm.load(ROOT / "urdf" / "spatial_6dof.urdf")
    with pytest.raises(mmm.ArmMismatchError, match="hash"):
        full.check_arm(other)
    with pytest.raises(mmm.ArmMismatchError, match="joints"):
        full.verify(other)


def test_spatial_arm_plan(tmp_path):
    arm = mmm.load(ROOT / "urdf" / "spatial_6dof.urdf")
    q = np.array([0.3, 0.5, -0.8, 0.2, 0.4, 0.6])
    p0 = arm.tip(q)
    path = mmm.paths.line(p0, p0 + np.array([0.0, 0.02, 0.01]), samples=2)
    plan = mmm.plan(arm, path, population=16, generations=3, bits=3, first_population=16)
    assert plan.settings["evaluator"] == "GeneralEvaluator"
    assert plan.division_points.shape == (2, 3)
    for i, qi in enumerate(plan.q):
        assert np.linalg.norm(arm.tip(qi) - path.points[i]) < 1e-6
        assert np.linalg.norm(arm.division_point(qi) - plan.division_points[i]) < 1e-9
        assert plan.compensability[i] == pytest.approx(arm.compensability(qi))


def test_progress_called_once_per_sample_with_increasing_counts(paper_arm):
    path = mmm.paths.line([0.6, 0.1], [0.7, 0.25], samples=7)
    calls = []
    plan = mmm.plan(paper_arm, path, seed=1, progress=lambda d, t: calls.append((d, t)), **FAST)
    assert calls == [(i, len(path)) for i in range(1, len(path) + 1)]
    # the callback does not change the plan
    again = mmm.plan(paper_arm, path, seed=1, **FAST)
    assert np.array_equal(plan.q, again.q)
    with pytest.raises(mmm.InputError, match="progress"):
        mmm.plan(paper_arm, path, progress=3)


def test_smooth_reach_is_c1_and_short_of_the_reach():
    from mmm.planner.baseline import REACH_SMOOTHING, smooth_reach

    R = 1.3
    d = np.linspace(0.0, 2.0 * R, 4001)
    r = np.array([smooth_reach(x, R) for x in d])
    assert np.all(r <= R * (1 - REACH_SMOOTHING) + 1e-15)  # never straight
    low = d <= R * (1 - 2 * REACH_SMOOTHING)
    assert np.array_equal(r[low], d[low])
    slope = np.gradient(r, d)
    assert np.all(np.abs(np.diff(slope)) < 0.02)  # continuous slope: no kink
    assert np.all(slope >= -1e-12) and np.all(slope <= 1 + 1e-12)
