"""The compensability floor of the whole-path optimiser (mmm.planner.floor).

The floor keeps every sample's ``Ic`` at least a fraction of the best ``Ic`` of its division
region.  Checked against an independent computation of that best (every genome of the
sample's 7-bit region, through the evaluator's fitness with ``a2 = 0``), on an arm whose scale
makes the energy term win without it (the De Luca arm's 0.1 m micro), with the closed loop it
was added for; and checked not to move the paper arm's plans.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import mmm
from mmm.planner.evaluators import make_evaluator
from mmm.planner.floor import check_min_compensability, sample_floor
from mmm.planner.region import division_region

ROOT = Path(__file__).resolve().parents[2]


def _best_ic_ratio(arm, plan) -> np.ndarray:
    """Each sample's Ic over the best Ic of its 7-bit division region (all genomes)."""
    ev = make_evaluator(arm)
    out = []
    for k, p in enumerate(plan.path.points):
        region = division_region(arm, p, 7)
        g = region.all_genomes()
        f = ev.fitness_function(region, None, 1.0, 0.0, 2.5)(g)
        out.append(arm.compensability(plan.q[k]) / -np.min(f[np.isfinite(f)]))
    return np.array(out)


@pytest.fixture(scope="module")
def deluca():
    arm = mmm.load("deluca_2link")
    path = mmm.paths.random_circles(arm, 1, 7, samples=40, duration=20.0)[0]
    return arm, path


@pytest.fixture(scope="module")
def deluca_plans(deluca):
    arm, path = deluca
    on = mmm.plan(arm, path, seed=0, check_limits=False)
    off = mmm.plan(arm, path, seed=0, check_limits=False, min_compensability=0.0)
    return on, off


def test_the_floor_binds_where_energy_wins(deluca, deluca_plans):
    """Without the floor the plan keeps under 5 % of the best Ic at some samples (a nearly
    stretched micro); with the default floor (0.2 of the lattice's best) at least 0.18 of the
    finer region grid's best everywhere."""
    arm, _ = deluca
    on, off = deluca_plans
    assert on.settings["min_compensability"] == 0.2
    assert off.settings["min_compensability"] == 0.0
    r_on, r_off = _best_ic_ratio(arm, on), _best_ic_ratio(arm, off)
    assert r_off.min() < 0.05
    assert r_on.min() >= 0.18, r_on.min()
    # the tip is still on the path
    np.testing.assert_allclose(arm.batch.tip(on.q), on.path.points, atol=1e-9)


def test_the_floored_plan_is_followable_in_closed_loop(deluca, deluca_plans):
    """The reason for the floor: the unfloored plan's micro corrections leave the model's
    range in the closed loop (a ValidityWarning, tip error above 1 mm); the floored one stays
    valid with a tip error RMS below 0.1 mm, and at least 30x below the uncompensated one."""
    arm, _ = deluca
    on, off = deluca_plans
    opts = mmm.SimulationOptions(validity="warn")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bad = mmm.simulate(arm, off, "full", opts)
    assert not bad.valid and bad.tip_error_rms > 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("error", mmm.ValidityWarning)
        good = mmm.simulate(arm, on, "full", opts)
        none = mmm.simulate(arm, on, "none", opts)
    assert good.valid and good.tip_error_rms < 1e-4
    assert none.tip_error_rms > 30 * good.tip_error_rms


def test_the_floor_does_not_move_the_paper_arms_plans():
    """On the paper arm the default floor never binds (its plans keep at least 24 % of the
    best Ic): the plans are identical with and without it."""
    arm = mmm.load("paper_4dof")
    circles = [mmm.paths.circle([0.6, 0.3], [0.6, 0.05], samples=60, duration=4.0)]
    circles += mmm.paths.random_circles(arm, 2, 3, samples=40, duration=4.0)
    for path in circles:
        a = mmm.plan(arm, path, seed=0)
        b = mmm.plan(arm, path, seed=0, min_compensability=0.0)
        np.testing.assert_array_equal(a.q, b.q)
        assert _best_ic_ratio(arm, a).min() > 0.2


def test_spatial_plans_keep_away_from_micro_singularities():
    """The UR5 example (general evaluator, floor from the GA's candidates): without the floor
    a sample's micro is singular (Ic below 1e-6); with it every sample keeps Ic above 1e-4."""
    arm = mmm.load("ur5_flexible")
    path = mmm.paths.circle([0.4, 0.2, 0.3], [0.5, 0.2, 0.3], samples=12, duration=6.0)
    on = mmm.plan(arm, path, seed=0, check_limits=False)
    off = mmm.plan(arm, path, seed=0, check_limits=False, min_compensability=0.0)
    ic_on = np.array([arm.compensability(q) for q in on.q])
    ic_off = np.array([arm.compensability(q) for q in off.q])
    assert ic_off.min() < 1e-6
    assert ic_on.min() > 1e-4
    np.testing.assert_allclose(arm.batch.tip(on.q), path.points, atol=1e-6)


def test_the_floor_keeps_a_redundant_macro_away_from_micro_singularities():
    """The whole UR5 as the macro (docs/redundancy.md): the paper's weights let the energy win
    on this arm; without the floor the whole-path plan's micro is nearly singular somewhere
    (Ic below 1e-6), with the default floor every sample keeps Ic above 1e-4."""
    arm = mmm.compose("ur5", "micro_3dof", "tool0", ROOT / "urdf" / "ur5_macro.toml")
    q0 = np.array([0.3, -1.2, 1.6, -1.0, -1.5, 0.0, 0.2, 0.5, -1.0])  # examples/ur5_macro.py
    c = arm.tip(q0)
    path = mmm.paths.circle(c, c + np.array([0.1, 0.0, 0.0]), samples=6, duration=2.0)
    budget = {"population": 12, "generations": 8, "bits": 3, "check_limits": False}
    on = mmm.plan(arm, path, seed=0, **budget)
    off = mmm.plan(arm, path, seed=0, min_compensability=0.0, **budget)
    ic_on = np.array([arm.compensability(q) for q in on.q])
    ic_off = np.array([arm.compensability(q) for q in off.q])
    assert ic_off.min() < 1e-6 < 1e-4 < ic_on.min(), (ic_off.min(), ic_on.min())
    np.testing.assert_allclose(arm.batch.tip(on.q), path.points, atol=1e-6)


def test_a_samples_floor():
    """fraction x the best Ic; no floor (0) without a finite positive best."""
    assert sample_floor(0.5, 4.0) == 2.0
    assert sample_floor(0.5, float("inf")) == 0.0 and sample_floor(0.5, float("nan")) == 0.0
    assert sample_floor(0.5, 0.0) == 0.0


@pytest.mark.parametrize("bad", [1.0, -0.1, float("nan"), "x", True, None])
def test_bad_min_compensability(bad):
    with pytest.raises(mmm.InputError, match=r"min_compensability = .*fraction in \[0, 1\)"):
        check_min_compensability(bad)


def test_plan_refuses_a_bad_floor_before_planning():
    arm = mmm.load("paper_4dof")
    path = mmm.paths.circle([0.6, 0.3], [0.6, 0.05], samples=5, duration=4.0)
    with pytest.raises(mmm.InputError, match=r"min_compensability = 1\.5"):
        mmm.plan(arm, path, min_compensability=1.5)
    with pytest.raises(mmm.InputError, match="unknown option"):
        mmm.plan(arm, path, optimizer="ga", min_compensability=0.2)


def test_cli_min_compensability(tmp_path):
    from mmm.cli import main

    out = tmp_path / "plan.json"
    args = ["plan", "deluca_2link", "--circle", "0.5", "0.5", "--start", "0.6", "0.5"]
    args += ["--samples", "8", "--duration", "20", "--out", str(out), "-q"]
    assert main([*args, "--min-compensability", "0.3"]) == 0
    assert mmm.Plan.load(out).settings["min_compensability"] == 0.3
    assert main([*args, "--min-compensability", "0.3", "--optimizer", "ga"]) == 2
