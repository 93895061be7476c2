"""Division-point optimisers behind :func:`mmm.plan`: ``"ga"`` (the paper's), ``"grid"``
(exhaustive search of the same discretised region: the ground truth of the discrete problem)
and ``"de"`` (scipy's differential evolution on the continuous region, for comparison).

Each returns a :class:`StepResult` for one task point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .ga import GAOptions, run_ga

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .objective import Evaluator, Fitness, Previous
    from .region import Region

__all__ = ["OPTIMIZERS", "StepResult", "de_step", "ga_step", "grid_step"]

OPTIMIZERS = ("path", "ga", "grid", "de")

#: objective added to (and dominating) an illegal continuous candidate, plus its violation (m)
PENALTY = 1e3


@dataclass(frozen=True)
class StepResult:
    """The chosen division point (task_dim,) m and IK branches (macro, micro), its objective
    ``fitness``, best/mean objective per generation, and the number of evaluations.

    Attributes:
        point: the chosen division point (task_dim,), m.
        branch: its IK branches (macro, micro), each +1 or -1.
        fitness: its objective ``G``.
        best_history: best objective per generation (G,).
        mean_history: mean objective per generation (G,).
        evaluations: number of objective evaluations made.
    """

    point: np.ndarray
    branch: tuple[int, int]
    fitness: float
    best_history: np.ndarray
    mean_history: np.ndarray
    evaluations: int


def _result(
    region: Region, genome: int, fitness: float, best: ArrayLike, mean: ArrayLike, evals: int
) -> StepResult:
    b = region.branches_of(np.array([genome]))[0]
    return StepResult(
        point=region.division_points(np.array([genome]))[0],
        branch=(int(b[0]), int(b[1])),
        fitness=float(fitness),
        best_history=np.asarray(best, dtype=float),
        mean_history=np.asarray(mean, dtype=float),
        evaluations=int(evals),
    )


def warm_genome(region: Region, point: ArrayLike, branch: ArrayLike) -> int:
    """The legal genome nearest to a division point and branches (for warm starts).

    Args:
        region: the division region.
        point: division point (task_dim,), m.
        branch: IK branches (2,) (macro, micro), each +1 or -1.

    Returns:
        The genome of the nearest legal cell with those branches.
    """
    cell = region.nearest_cell(np.asarray(point)[None])[0]
    return int(region.genome(cell, region.branch_code(np.asarray(branch)[None])[0]))


def ga_step(
    fitness: Fitness,
    region: Region,
    options: GAOptions,
    rng: np.random.Generator,
    warm: tuple[ArrayLike, tuple[int, int]] | None = None,
) -> StepResult:
    """The paper's GA (section 2.2) on the region's genomes.

    Args:
        fitness: genomes (n,) -> objective ``G`` (n,), minimised.
        region: the division region.
        options: GA settings.
        rng: the random generator (all draws of the run come from it).
        warm: optional ``(point, branch)`` (division point (task_dim,) m, branches (2,)) to
            seed the population from (the previous sample's result).

    Returns:
        The best candidate and the GA's history.
    """
    w = None if warm is None else warm_genome(region, *warm)
    r = run_ga(fitness, region, options, rng, warm=w)
    return _result(region, r.genome, r.fitness, r.best_history, r.mean_history, r.evaluations)


def grid_step(fitness: Fitness, region: Region, chunk: int = 1 << 16) -> StepResult:
    """Exhaustive search: every legal cell with every branch combination.

    Args:
        fitness: genomes (n,) -> objective ``G`` (n,), minimised.
        region: the division region.
        chunk: genomes per ``fitness`` call.

    Returns:
        The best candidate (histories of one entry each: best and mean finite objective).
    """
    genomes = region.all_genomes()
    f = np.concatenate([fitness(genomes[i : i + chunk]) for i in range(0, len(genomes), chunk)])
    i = int(np.argmin(f))
    return _result(region, int(genomes[i]), f[i], [f[i]], [np.mean(f[np.isfinite(f)])], len(f))


def objective_range(fitness: Fitness, region: Region) -> tuple[float, float]:
    """(min, max) of the objective over every legal genome of the region.

    Args:
        fitness: genomes (n,) -> objective ``G`` (n,).
        region: the division region.

    Returns:
        ``(min, max)`` of the finite objective values.
    """
    f = fitness(region.all_genomes())
    f = f[np.isfinite(f)]
    return float(f.min()), float(f.max())


def de_step(
    evaluator: Evaluator,
    region: Region,
    prev: Previous | None,
    a1: float,
    a2: float,
    lam: float,
    rng: np.random.Generator,
    maxiter: int = 100,
    popsize: int = 15,
    warm: tuple[ArrayLike, tuple[int, int]] | None = None,
) -> StepResult:
    """scipy's differential evolution on the continuous region.

    Variables: ``u`` in [-1, 1]^d (``p_M = p + micro_max u``) and one integer 0/1 per branch
    bit.  Illegal points (eqs. 19-20 violated) get ``PENALTY + violation``; a best point that
    is still illegal is moved to the nearest legal cell centre.  Vectorised: one evaluator call
    per generation.

    Args:
        evaluator: computes the objective.
        region: the division region (its task point, radii and branch bits).
        prev: the previous sample (``None`` for the first: no energy term).
        a1: weight of ``Ic`` (eq. 32).
        a2: weight of ``Ie`` (eq. 33).
        lam: energy scale of ``Ie``.
        rng: the random generator.
        maxiter: DE generations.
        popsize: DE population size multiplier (scipy's ``popsize``).
        warm: optional ``(point, branch)`` (division point (task_dim,) m, branches (2,)) as
            DE's initial guess ``x0``.

    Returns:
        The best candidate; histories of ``maxiter + 1`` entries (padded with the last).
    """
    from scipy.optimize import differential_evolution

    d = region.dim
    bm, bu = region.branch_bits
    nbb = bm + bu
    rmax = region.geometry.micro_max
    p, target = region.point, region.objective_point
    best_h: list[float] = []
    mean_h: list[float] = []

    def decode(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # x (d + nbb, S)
        pts = p + rmax * x[:d].T
        br = np.ones((x.shape[1], 2), dtype=int)
        j = d
        if bm:
            br[:, 0] = 1 - 2 * np.rint(x[j]).astype(int)
            j += 1
        if bu:
            br[:, 1] = 1 - 2 * np.rint(x[j]).astype(int)
        return pts, br

    def func(x: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(d + nbb, -1)
        pts, br = decode(x)
        viol = region.violation(pts)
        ok = viol <= 0
        f = np.full(len(pts), PENALTY) + viol
        if ok.any():
            prev_use = prev if a2 != 0 else None
            ev = evaluator.evaluate_points(
                target, pts[ok], br[ok], prev_use, a1, a2 if prev_use else 0.0, lam
            )
            f[ok] = ev.fitness
        best_h.append(min(best_h[-1], f.min()) if best_h else f.min())
        mean_h.append(f.mean())
        return f

    bounds = [(-1.0, 1.0)] * d + [(0.0, 1.0)] * nbb
    integrality = [False] * d + [True] * nbb
    x0 = None
    if warm is not None:
        wp, wb = warm
        x0 = list((np.asarray(wp) - p) / rmax)
        if bm:
            x0.append(0.0 if wb[0] > 0 else 1.0)
        if bu:
            x0.append(0.0 if wb[1] > 0 else 1.0)
        x0 = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
    res = differential_evolution(
        func,
        bounds,
        maxiter=maxiter,
        popsize=popsize,
        rng=rng,
        integrality=integrality if nbb else None,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=0.0,
        x0=x0,
    )
    pts, br = decode(np.asarray(res.x, dtype=float)[:, None])
    point, branch = pts[0], (int(br[0, 0]), int(br[0, 1]))
    fit = float(res.fun)
    if region.violation(point[None])[0] > 0:
        cell = region.nearest_cell(point[None])
        point = region.centres[cell[0]]
        prev_use = prev if a2 != 0 else None
        fit = float(
            evaluator.evaluate_points(
                target,
                point[None],
                np.array([branch]),
                prev_use,
                a1,
                a2 if prev_use else 0.0,
                lam,
            ).fitness[0]
        )
    n_gen = maxiter + 1
    best = np.array(best_h + [best_h[-1]] * (n_gen - len(best_h)))[:n_gen]
    mean = np.array(mean_h + [mean_h[-1]] * (n_gen - len(mean_h)))[:n_gen]
    return StepResult(point, branch, fit, best, mean, int(res.nfev))
