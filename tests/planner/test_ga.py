"""Division region encoding, the batched objective and the genetic algorithm."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

import mmm
from mmm.planner import GeneralEvaluator, PlanarEvaluator, division_region, make_evaluator
from mmm.planner.ga import GAOptions, _bit_masks, run_ga
from mmm.planner.optimizers import grid_step, objective_range

ARM = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")


def _task_point(rng, r_lo=0.05, r_hi=1.3):
    r = rng.uniform(r_lo, r_hi)
    a = rng.uniform(-np.pi, np.pi)
    return r * np.array([np.cos(a), np.sin(a)])


points = st.builds(
    lambda r, a: r * np.array([np.cos(a), np.sin(a)]),
    st.floats(0.05, 1.2),
    st.floats(-np.pi, np.pi),
)


# ----------------------------------------------------------------------------- region
@settings(max_examples=40, deadline=None)
@given(p=points, bits=st.integers(2, 7))
def test_region_cells_satisfy_eqs_19_20(p, bits):
    reg = division_region(ARM, p, bits)
    g = ARM.reach_geometry
    c = reg.centres
    rm = np.linalg.norm(c - p, axis=1)
    rM = np.linalg.norm(c - g.base, axis=1)
    legal = (rm <= g.micro_max + 1e-12) & (rm > 0) & (rM <= g.macro_max + 1e-12) & (rM > 0)
    assert np.array_equal(reg.legal, legal)
    assert np.all(reg.violation(c[reg.legal]) <= 1e-12)
    assert np.all(reg.violation(c[~reg.legal & (rm > 0) & (rM > 0)]) > 0)


@settings(max_examples=40, deadline=None)
@given(p=points, bits=st.integers(2, 6), data=st.data())
def test_repair_is_nearest_legal_and_identity_on_legal(p, bits, data):
    reg = division_region(ARM, p, bits)
    n = 2**bits
    nb = reg.n_branch_bits
    codes = st.integers(0, (1 << reg.genome_bits) - 1)
    genomes = np.array(data.draw(st.lists(codes, min_size=1, max_size=30)))
    fixed = reg.repair(genomes)
    assert reg.is_legal(fixed).all()
    assert np.array_equal(fixed & ((1 << nb) - 1), genomes & ((1 << nb) - 1))  # branches kept
    assert np.array_equal(reg.repair(fixed), fixed)
    assert np.array_equal(reg.genome_repair_table[genomes], fixed)
    # nearest in cell-index distance (brute force)
    idx = reg.cell_indices(np.arange(n * n))
    legal_idx = idx[reg.legal]
    for g, f in zip(genomes, fixed, strict=True):
        d_best = np.min(np.sum((legal_idx - idx[g >> nb]) ** 2, axis=1))
        assert np.sum((idx[f >> nb] - idx[g >> nb]) ** 2) == d_best


def test_region_thinner_than_a_cell_is_refused():
    with pytest.raises(mmm.UnreachableError, match="no legal division cell") as info:
        division_region(ARM, np.array([1.31, 0.0]), 2)
    assert info.value.missing == 0.0  # reachable, just too coarse a grid
    assert division_region(ARM, np.array([1.31, 0.0]), 7).legal.any()


def test_gray_code_neighbours_differ_in_one_bit():
    reg = division_region(ARM, np.array([0.5, 0.2]), 5)
    codes = np.arange(32 * 32)
    idx = reg.cell_indices(codes)
    assert len({tuple(i) for i in idx}) == 1024  # a bijection
    step = reg.centres[1] - reg.centres[0]
    # cell centres are the grid points of their indices
    assert np.allclose(reg.centres - reg.centres[0], (idx - idx[0]) * reg.cell_size)
    for c in codes[:200]:
        for k in range(2):
            nb = idx[c].copy()
            nb[k] += 1
            if nb[k] < 32:
                other = codes[np.all(idx == nb, axis=1)][0]
                assert bin(int(c) ^ int(other)).count("1") == 1
    assert np.linalg.norm(step) > 0


def test_branch_bits_round_trip():
    reg = division_region(ARM, np.array([0.8, 0.3]), 5)
    assert reg.branch_bits == (1, 1) and reg.genome_bits == 12
    g = np.arange(1 << reg.genome_bits)
    br = reg.branches_of(g)
    assert set(map(tuple, br)) == {(1, 1), (1, -1), (-1, 1), (-1, -1)}
    assert np.array_equal(reg.branch_code(br), g & 3)


@settings(max_examples=25, deadline=None)
@given(p=points, seed=st.integers(0, 2**31), bits=st.integers(3, 7))
def test_ga_only_ever_evaluates_legal_individuals(p, seed, bits):
    """Initialisation, crossover, mutation (and the warm start) never give an illegal genome."""
    reg = division_region(ARM, p, bits)
    ev = PlanarEvaluator(ARM)
    inner = ev.fitness_function(reg, None, 1.0, 0.0, 2.5)
    seen = []

    def fitness(genomes):
        seen.append(np.array(genomes))
        return inner(genomes)

    warm = int(reg.all_genomes()[seed % len(reg.all_genomes())])
    opts = GAOptions(population=12, generations=15, mutation=0.3)
    r = run_ga(fitness, reg, opts, np.random.default_rng(seed), warm=warm)
    allg = np.concatenate(seen)
    assert reg.is_legal(allg).all()
    assert reg.is_legal(r.population).all()
    assert r.evaluations == len(allg)


def test_bit_masks_probability():
    rng = np.random.default_rng(0)
    for p in (0.5, 0.0625, 0.1):
        m = _bit_masks(rng, (20000,), 16, p)
        bits = (m[:, None] >> np.arange(16)) & 1
        assert abs(bits.mean() - p) < 4 * np.sqrt(p * (1 - p) / bits.size) + 1e-3
        assert m.max() < 1 << 16


# ----------------------------------------------------------------------------- objective
def test_batched_objective_matches_pinocchio():
    """Ic, Ie and G of the closed-form batch equal Arm.ik + Arm.compensability + Arm.energy."""
    rng = np.random.default_rng(5)
    ev = PlanarEvaluator(ARM)
    checked = 0
    for _ in range(12):
        p = _task_point(rng)
        reg = division_region(ARM, p, 6)
        g = reg.random_genomes(15, rng)
        q_prev = rng.uniform(-np.pi, np.pi, 4)
        prev = ev.previous(q_prev)
        a1, a2, lam = rng.uniform(0, 2), rng.uniform(0, 2), 2.5
        out = ev.evaluate_points(p, reg.division_points(g), reg.branches_of(g), prev, a1, a2, lam)
        fit = ev.fitness_function(reg, prev, a1, a2, lam)(g)
        for i, gi in enumerate(g):
            br = tuple(int(b) for b in reg.branches_of(np.array([gi]))[0])
            q = ARM.ik(p, reg.division_points(np.array([gi]))[0], branch=br).q
            ic, ie = ARM.compensability(q), ARM.energy(q, q_prev, lam)
            assert out.compensability[i] == pytest.approx(ic, rel=1e-9, abs=1e-15)
            assert out.energy[i] == pytest.approx(ie, rel=1e-9, abs=1e-12)
            assert fit[i] == pytest.approx(a2 * ie - a1 * ic, rel=1e-9, abs=1e-12)
            checked += 1
    assert checked == 180


def test_batch_ik_matches_arm_ik_and_previous_from():
    rng = np.random.default_rng(9)
    ev = PlanarEvaluator(ARM)
    P, PM, BR = [], [], []
    for _ in range(30):
        p = _task_point(rng)
        reg = division_region(ARM, p, 6)
        g = reg.random_genomes(1, rng)
        P.append(p)
        PM.append(reg.division_points(g)[0])
        BR.append(reg.branches_of(g)[0])
    q = ev.configurations(np.array(P), np.array(PM), np.array(BR))
    for i in range(30):
        ref = ARM.ik(P[i], PM[i], branch=tuple(int(b) for b in BR[i])).q
        assert np.allclose(np.cos(q[i] - ref), 1.0, atol=1e-12)
        a = ev.commit(P[i], PM[i], BR[i]).cache
        b = ev.previous(q[i]).cache
        assert np.allclose(a, b, atol=1e-12)


def test_first_sample_objective_is_minus_compensability():
    ev = PlanarEvaluator(ARM)
    reg = division_region(ARM, np.array([1.1, 0.0]), 7)
    step = grid_step(ev.fitness_function(reg, None, 1.0, 0.0, 2.5), reg)
    q = ARM.ik([1.1, 0.0], step.point, branch=step.branch).q
    assert step.fitness == pytest.approx(-ARM.compensability(q), rel=1e-9)
    # docs/design.md: the best Ic at (1.1, 0) on the paper arm is about 0.027
    assert 0.02 < -step.fitness < 0.035


def test_general_evaluator_agrees_with_planar_where_it_converges():
    rng = np.random.default_rng(2)
    pe, ge = PlanarEvaluator(ARM), GeneralEvaluator(ARM)
    p = np.array([0.7, 0.4])
    reg = division_region(ARM, p, 6)
    g = reg.random_genomes(20, rng)
    q_prev = ARM.ik(p, reg.division_points(g[:1])[0]).q
    a = pe.evaluate_points(
        p, reg.division_points(g), reg.branches_of(g), pe.previous(q_prev), 1, 1, 2.5
    )
    b = ge.evaluate_points(
        p, reg.division_points(g), reg.branches_of(g), ge.previous(q_prev), 1, 1, 2.5
    )
    ok = np.isfinite(b.fitness)
    assert ok.sum() >= 10
    assert np.allclose(a.compensability[ok], b.compensability[ok], rtol=1e-9)
    assert np.allclose(a.energy[ok], b.energy[ok], rtol=1e-9, atol=1e-12)


def test_make_evaluator_choice():
    assert isinstance(make_evaluator(ARM), PlanarEvaluator)
    with pytest.raises(mmm.MmmError, match="valid"):
        make_evaluator(ARM, "fast")


# ----------------------------------------------------------------------------- GA quality
def test_ga_within_one_percent_of_grid_on_random_points():
    rng = np.random.default_rng(123)
    ev = PlanarEvaluator(ARM)
    gaps = []
    for k in range(25):
        p = _task_point(rng)
        reg = division_region(ARM, p, 7)
        q_prev = rng.uniform(-np.pi, np.pi, 4)
        a1, a2 = [(1.0, 1.0), (1.0, 0.0), (0.0, 1.0)][k % 3]
        fit = ev.fitness_function(reg, ev.previous(q_prev), a1, a2, 2.5)
        # the planner's settings: cold start with a2 = 0 only at a path's first sample, which
        # gets the larger first_population
        opts = GAOptions(population=384) if a2 == 0 else GAOptions()
        r = run_ga(fit, reg, opts, np.random.default_rng(k))
        lo, hi = objective_range(fit, reg)
        gaps.append((r.fitness - lo) / (hi - lo))
        assert r.fitness == pytest.approx(fit(np.array([r.genome]))[0])
    gaps = np.array(gaps)
    assert gaps.min() >= -1e-12  # the grid is the optimum of the discrete problem
    assert gaps.max() < 0.01, gaps


def test_ga_same_seed_same_result_and_history_shapes():
    ev = PlanarEvaluator(ARM)
    reg = division_region(ARM, np.array([0.6, -0.5]), 7)
    fit = ev.fitness_function(reg, ev.previous(np.array([0.1, 0.5, 1.0, -1.0])), 1, 1, 2.5)
    opts = GAOptions(population=20, generations=40)
    a = run_ga(fit, reg, opts, np.random.default_rng(7))
    b = run_ga(fit, reg, opts, np.random.default_rng(7))
    assert a.genome == b.genome and np.array_equal(a.best_history, b.best_history)
    assert a.best_history.shape == (40,) and a.mean_history.shape == (40,)
    assert np.all(np.diff(a.best_history) <= 0)  # elitism: best never worsens
    assert np.all(a.mean_history >= a.best_history)
    assert a.fitness == a.best_history[-1]


@pytest.mark.parametrize(
    "bad", [{"population": 2}, {"elite": 96}, {"crossover": 1.5}, {"mutation": -0.1}]
)
def test_bad_ga_options(bad):
    with pytest.raises(mmm.InputError):
        GAOptions(**bad)


@pytest.mark.parametrize("bits", [4, 7])
def test_fast_fitness_equals_closed_form_terms_on_every_genome(bits):
    """fitness_function (lookup tables, hot path) == evaluate_points (the plain closed form) on
    every legal genome, for the first-sample, energy and weighted objectives."""
    rng = np.random.default_rng(11)
    ev = PlanarEvaluator(ARM)
    for _ in range(4):
        p = _task_point(rng)
        reg = division_region(ARM, p, bits)
        g = reg.all_genomes()
        prev = ev.previous(rng.uniform(-np.pi, np.pi, 4))
        for a1, a2, pr in ((1.0, 0.0, None), (1.0, 1.0, prev), (0.7, 1.3, prev), (0.0, 1.0, prev)):
            fast = ev.fitness_function(reg, pr, a1, a2, 2.5)
            ref = ev.evaluate_points(p, reg.division_points(g), reg.branches_of(g), pr, a1, a2, 2.5)
            f = fast(g)
            assert np.isfinite(f).all()
            assert np.allclose(f, ref.fitness, rtol=1e-10, atol=1e-12)
            # repeated calls of one size reuse a buffer: results must not alias it
            k = g[: len(g) // 2]
            f1 = fast(k)
            kept = f1.copy()
            fast(k[::-1])
            assert np.array_equal(f1, kept)


def test_fitness_without_tables_for_fine_grids_matches(monkeypatch):
    """Above TABLE_LIMIT genomes the evaluator skips its lookup tables: same values."""
    rng = np.random.default_rng(8)
    ev = PlanarEvaluator(ARM)
    reg = division_region(ARM, _task_point(rng), 6)
    g = reg.random_genomes(300, rng)
    prev = ev.previous(rng.uniform(-np.pi, np.pi, 4))
    cases = [(1.0, 0.0, None), (0.8, 1.2, prev)]
    fast = [ev.fitness_function(reg, pr, a1, a2, 2.5)(g) for a1, a2, pr in cases]
    monkeypatch.setattr(PlanarEvaluator, "TABLE_LIMIT", 1)
    plain = [ev.fitness_function(reg, pr, a1, a2, 2.5)(g) for a1, a2, pr in cases]
    for a, b in zip(fast, plain, strict=True):
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12)


def test_batched_compensability_matches_arm():
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, (25, ARM.n_joints))
    ref = np.array([ARM.compensability(x) for x in q])
    assert np.allclose(ARM.batch.compensability(q), ref, rtol=1e-9, atol=1e-15)
    assert np.allclose(ARM.serial_chain.compensability(q), ref, rtol=1e-9, atol=1e-15)
