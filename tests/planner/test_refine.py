"""Off-grid refinement of the division point (mmm.planner.refine): against an independent dense
search of the region, and its contract (never worse, legal, branch kept, errors)."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.errors import InputError
from mmm.planner import PlanarEvaluator
from mmm.planner.optimizers import grid_step
from mmm.planner.refine import (
    RefinedPoint,
    best_per_branch,
    pattern_search,
    refine_point,
    refine_step,
    stencil,
)
from mmm.planner.region import division_region

LAM = 2.5
BRANCHES = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])


@pytest.fixture(scope="module")
def arm():
    return mmm.load(mmm.bundled("paper_4dof.urdf"))


@pytest.fixture(scope="module")
def ev(arm):
    return PlanarEvaluator(arm)


def _dense(ev, region, prev, a1, a2, step=0.002):
    """(min, max) of G over a square grid of the region with ``step`` (all four branches),
    legality by eqs. 19-20 (``region.violation``): independent of the refinement."""
    R = region.geometry.micro_max
    c = np.arange(-R, R + step / 2, step)
    X, Y = np.meshgrid(c, c, indexing="ij")
    pts = region.point + np.stack([X.ravel(), Y.ravel()], axis=1)
    legal = (region.violation(pts) <= 0) & (np.linalg.norm(pts - region.point, axis=1) > 1e-9)
    pts = pts[legal]
    lo, hi = np.inf, -np.inf
    for b in BRANCHES:
        f = ev.evaluate_points(
            region.point, pts, np.repeat(b[None], len(pts), 0), prev, a1, a2, LAM
        ).fitness
        f = f[np.isfinite(f)]
        lo, hi = min(lo, f.min()), max(hi, f.max())
    return lo, hi


@pytest.mark.parametrize("weights", [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
def test_refined_point_within_0_1_percent_of_a_dense_search(arm, ev, weights):
    """After the 7-bit grid, refinement (same branch) is within 0.1 % of the objective's range
    of a 2 mm dense search of the region, at every sample of a 0.2 m circle (same previous
    configuration for both)."""
    a1, a2 = weights
    path = mmm.paths.circle((0.6, 0.3), (0.6, 0.1), samples=9)
    prev = None
    gaps, grid_gaps = [], []
    for i, p in enumerate(path.points):
        w1, w2 = (1.0, 0.0) if i == 0 else (a1, a2)
        region = division_region(arm, p, 7)
        fit = ev.fitness_function(region, prev, w1, w2, LAM)
        step = grid_step(fit, region)
        r = refine_point(ev, region, step.point, step.branch, prev, w1, w2, LAM)
        assert isinstance(r, RefinedPoint)
        assert r.branch == step.branch
        assert r.fitness <= step.fitness + 1e-15
        assert region.violation(r.point[None])[0] == 0
        again = ev.evaluate_points(p, r.point[None], np.array([r.branch]), prev, w1, w2, LAM)
        assert again.fitness[0] == pytest.approx(r.fitness, rel=1e-9, abs=1e-15)
        lo, hi = _dense(ev, region, prev if w2 else None, w1, w2)
        gaps.append((r.fitness - lo) / (hi - lo))
        grid_gaps.append((step.fitness - lo) / (hi - lo))
        prev = ev.commit(p, r.point, r.branch, prev)
    assert max(gaps) < 1e-3, gaps
    if weights == (1.0, 0.0):
        # the grid alone is far from it where Ic peaks in a kink or on the macro's reach
        assert max(grid_gaps) > 5e-3, grid_gaps


def test_refine_step_starts_from_every_branch(arm, ev):
    p = np.array([0.55, 0.2])
    region = division_region(arm, p, 7)
    fit = ev.fitness_function(region, None, 1.0, 0.0, LAM)
    step = grid_step(fit, region)
    single = refine_point(ev, region, step.point, step.branch, None, 1.0, 0.0, LAM)
    best = refine_step(ev, region, fit, None, 1.0, 0.0, LAM)
    assert best.fitness <= single.fitness + 1e-15
    pts, brs = best_per_branch(region, region.all_genomes(), fit(region.all_genomes()))
    assert len(pts) == 4 and {tuple(b) for b in brs} == {tuple(b) for b in BRANCHES}
    again = refine_step(ev, region, fit, None, 1.0, 0.0, LAM)  # deterministic
    assert np.array_equal(again.point, best.point) and again.fitness == best.fitness


def test_pattern_search_finds_the_apex_of_a_skewed_cone():
    """A narrow, rotated valley with a kink at its bottom: the 5x5 stencil still descends."""
    c = np.array([0.3, -0.2])
    A = np.array([[20.0, 19.0], [19.0, 20.0]])  # eigenvalues 1 and 39

    def f(idx, cand):
        d = cand - c
        return np.sqrt(np.einsum("asi,ij,asj->as", d, A, d)) + 0.1 * d[..., 0]

    res = pattern_search(f, np.array([[0.0, 0.0], [1.0, 1.0]]), 0.05, min_step=1e-9)
    assert np.abs(res.points - c).max() < 1e-7
    assert res.polls > 0 and res.evaluations > 0


def test_stencil():
    s2, s3 = stencil(2), stencil(3)
    assert s2.shape == (24, 2) and s3.shape == (26, 3)
    assert stencil(2, 1).shape == (8, 2)
    assert not np.any(np.all(s2 == 0, axis=1))
    with pytest.raises(InputError):
        stencil(2, 0)


def test_refine_point_input_errors(arm, ev):
    p = np.array([0.6, 0.3])
    region = division_region(arm, p, 7)
    good = p + np.array([0.1, 0.05])
    with pytest.raises(InputError):
        refine_point(ev, region, good[:1], (1, 1), None, 1.0, 0.0, LAM)
    with pytest.raises(InputError):
        refine_point(ev, region, good, (1, 2), None, 1.0, 0.0, LAM)
    with pytest.raises(InputError):  # outside the micro's reach: not a legal start
        refine_point(ev, region, p + np.array([0.5, 0.0]), (1, 1), None, 1.0, 0.0, LAM)
    with pytest.raises(InputError):
        pattern_search(lambda i, c: c[..., 0], np.zeros((1, 2)), -1.0)
