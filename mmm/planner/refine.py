"""Off-grid refinement of a division point (after the discrete search of section 2.2).

The GA and the exhaustive grid choose among cell centres of the 0-1 encoding (``2^bits`` cells
per coordinate, 5 mm at the default 7 bits on the paper arm), so their optimum is up to half a
cell from the continuous one.  Where the optimum of ``Ic`` (eq. 32) is a kink (the two
eigenvalues of ``Jt Jt^T`` coincide there, so ``1 / lambda_max`` is cone-shaped) or lies on the
macro's reach (eq. 19; ``q`` has a square-root fold there) that costs a first-order share of
the objective: for ``(a1, a2) = (1, 0)`` on the paper arm, along a 0.2 m circle, the 7-bit
grid is up to 1.3 % (median 0.3 %) of the objective's range over the region worse than a 1 mm
dense search, and 14 % at a sample whose optimum is on the macro's reach.

:func:`refine_point` keeps the IK branch and moves the division point continuously inside
the legal region (eqs. 19-20) to minimise the same per-sample objective
``G = a2 Ie - a1 Ic`` (eqs. 32-34), by a batched pattern search (:func:`pattern_search`):

* poll the ``(2r + 1)^d - 1`` points of a stencil around the current point, ``r = 2`` in 2-D
  (a 5x5 stencil: 24 directions, steps of one and two units, so that a narrow valley or the
  cone of a kink, where a 4-direction compass search stalls, rarely leaves it without a
  descent direction) and ``r = 1`` in 3-D (26 directions);
* move to the best polled point if it is strictly better, else halve the step; stop below
  ``min_step`` (default 1e-6 m);
* one batched :meth:`~mmm.planner.objective.Evaluator.evaluate_points` call per poll; illegal
  points (``region.violation(points) > 0``) and infeasible ones count as ``+inf``, so the
  search never leaves the region.

The result is never worse than the start (every move is a strict descent) and is
stencil-stationary at ``min_step``: no stencil point at the final step improves it.  Several
starts (e.g. the best cell of each branch, :func:`refine_step`) run in the same batched calls.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, InternalError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .objective import Evaluator, Fitness, Previous
    from .region import Region

__all__ = [
    "RefinedPoint",
    "SearchResult",
    "best_per_branch",
    "pattern_search",
    "refine_point",
    "refine_points",
    "refine_step",
    "stencil",
]

#: batched objective of :func:`pattern_search`: (search indices (a,), candidates (a, S, d)) ->
#: values (a, S) (``+inf`` where illegal or infeasible)
BatchObjective = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: default smallest step of the searches, m
MIN_STEP = 1e-6


def stencil(dim: int, radius: int | None = None) -> np.ndarray:
    """Unit offsets of the ``(2 radius + 1)^dim`` stencil without its centre.

    Args:
        dim: task dimension (2 or 3).
        radius: stencil half-width in steps; default 2 in 2-D (5x5), 1 in 3-D (3x3x3).

    Returns:
        Offsets (S, dim), in units of the step; nearest points first.

    Raises:
        InputError: ``dim`` or ``radius`` is not a positive integer.
    """
    if radius is None:
        radius = 2 if dim <= 2 else 1
    if int(dim) != dim or dim < 1 or int(radius) != radius or radius < 1:
        raise InputError(f"stencil(dim={dim!r}, radius={radius!r}): expected integers >= 1")
    axes = [np.arange(-radius, radius + 1)] * int(dim)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, int(dim))
    grid = grid[np.any(grid != 0, axis=1)].astype(float)
    order = np.argsort(np.abs(grid).max(axis=1), kind="stable")
    return grid[order]


@dataclass(frozen=True)
class SearchResult:
    """Result of :func:`pattern_search` for m independent searches.

    Attributes:
        points: final points (m, d), m.
        values: their objective values (m,).
        polls: number of batched objective calls after the initial one.
        evaluations: number of candidate values computed (the starts included).
    """

    points: np.ndarray
    values: np.ndarray
    polls: int
    evaluations: int


def pattern_search(
    objective: BatchObjective,
    starts: ArrayLike,
    step: float | ArrayLike,
    *,
    min_step: float = MIN_STEP,
    offsets: ArrayLike | None = None,
    start_values: ArrayLike | None = None,
    max_polls: int = 10_000,
) -> SearchResult:
    """Batched pattern search: m independent minimisations, one objective call per poll.

    Each search polls ``x + step * offsets``, moves to the best polled point when it is
    strictly better than ``x``, else halves its step; it ends when its step falls below
    ``min_step``.  All active searches are polled in the same ``objective`` call.

    Args:
        objective: ``objective(idx, cand)`` -> values (a, S) for the searches ``idx`` (a,) at
            candidates ``cand`` (a, S, d); ``+inf`` marks an illegal or infeasible candidate.
        starts: starting points (m, d).
        step: initial step (scalar or (m,)), in the units of the points.
        min_step: the searches end when their step falls below it.
        offsets: stencil (S, d) in units of the step (default :func:`stencil` of d).
        start_values: the objective at ``starts`` (m,) when known (saves a call).
        max_polls: safety bound on the number of polls.

    Returns:
        The :class:`SearchResult` (never worse than the starts).

    Raises:
        InputError: non-positive or non-finite steps, or malformed starts.
        InternalError: the objective returns values of the wrong shape.
    """
    x = np.array(starts, dtype=float)
    if x.ndim != 2 or not np.isfinite(x).all():
        raise InputError(f"starts: expected finite points (m, d), got shape {x.shape}")
    m, d = x.shape
    h = np.broadcast_to(np.asarray(step, dtype=float), (m,)).copy()
    if not (np.isfinite(h).all() and (h > 0).all()) or not (np.isfinite(min_step) and min_step > 0):
        raise InputError(f"step {step!r} and min_step {min_step!r}: expected positive numbers")
    K = stencil(d) if offsets is None else np.asarray(offsets, dtype=float)
    everyone = np.arange(m)
    if start_values is None:
        fx = np.asarray(objective(everyone, x[:, None, :]), dtype=float).reshape(m)
        evaluations = m
    else:
        fx = np.array(start_values, dtype=float).reshape(m)
        evaluations = 0
    polls = 0
    active = everyone[h >= min_step]
    while active.size and polls < max_polls:
        cand = x[active, None, :] + h[active, None, None] * K[None]
        f = np.asarray(objective(active, cand), dtype=float)
        if f.shape != cand.shape[:2]:
            raise InternalError(f"objective returned shape {f.shape}, expected {cand.shape[:2]}")
        polls += 1
        evaluations += f.size
        j = np.argmin(f, axis=1)
        fj = f[np.arange(active.size), j]
        better = fj < fx[active]
        won = active[better]
        x[won] = cand[better, j[better]]
        fx[won] = fj[better]
        h[active[~better]] *= 0.5
        active = active[h[active] >= min_step]
    return SearchResult(points=x, values=fx, polls=polls, evaluations=evaluations)


@dataclass(frozen=True)
class RefinedPoint:
    """A refined division point.

    Attributes:
        point: the division point (task_dim,), m.
        branch: its IK branches (macro, micro), each +1 or -1 (kept from the start).
        fitness: its objective ``G = a2 Ie - a1 Ic`` (eqs. 32-34).
        start_fitness: the objective at the (best) start.
        polls: batched objective calls made.
        evaluations: candidates evaluated.
    """

    point: np.ndarray
    branch: tuple[int, int]
    fitness: float
    start_fitness: float
    polls: int
    evaluations: int


def _point_objective(
    evaluator: Evaluator,
    region: Region,
    branches: np.ndarray,
    prev: Previous | None,
    a1: float,
    a2: float,
    lam: float,
) -> BatchObjective:
    p, target = region.point, region.objective_point
    use_prev = prev if a2 != 0 else None
    w2 = a2 if use_prev is not None else 0.0

    def objective(idx: np.ndarray, cand: np.ndarray) -> np.ndarray:
        a, S, d = cand.shape
        pts = cand.reshape(a * S, d)
        ok = (region.violation(pts) <= 0) & (np.linalg.norm(pts - p, axis=1) > 1e-9)
        out = np.full(a * S, np.inf)
        if ok.any():
            br = np.repeat(branches[idx], S, axis=0)[ok]
            with np.errstate(all="ignore"):
                fit = evaluator.evaluate_points(target, pts[ok], br, use_prev, a1, w2, lam).fitness
            out[ok] = np.where(np.isfinite(fit), fit, np.inf)
        return out.reshape(a, S)

    return objective


def refine_points(
    evaluator: Evaluator,
    region: Region,
    points: ArrayLike,
    branches: ArrayLike,
    prev: Previous | None,
    a1: float,
    a2: float,
    lam: float,
    *,
    step: float | None = None,
    min_step: float = MIN_STEP,
    offsets: ArrayLike | None = None,
) -> RefinedPoint:
    """Refine several starts (each keeping its branch) in one batched search; the best wins.

    Args:
        evaluator: the objective (its :meth:`~mmm.planner.objective.Evaluator.evaluate_points`).
        region: the task point's division region (its point and legality, eqs. 19-20).
        points: starting division points (m, task_dim), m, legal.
        branches: their IK branches (m, 2) (macro, micro), each +1 or -1.
        prev: the previous sample (``None`` for the first: no energy term).
        a1: weight of ``Ic`` (eq. 32), >= 0.
        a2: weight of ``Ie`` (eq. 33), >= 0.
        lam: energy scale ``lam`` of ``Ie``, > 0.
        step: initial step, m (default: the region's cell size).
        min_step: final step, m (default 1e-6).
        offsets: stencil in units of the step (default :func:`stencil`).

    Returns:
        The best :class:`RefinedPoint` (ties: the first start).

    Raises:
        InputError: malformed points or branches, or no start is legal and feasible.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    br = np.atleast_2d(np.asarray(branches, dtype=int))
    if pts.ndim != 2 or pts.shape[1] != region.dim or br.shape != (len(pts), 2):
        raise InputError(
            f"points {pts.shape} / branches {br.shape}: expected (m, {region.dim}) / (m, 2)"
        )
    if not np.isin(br, (-1, 1)).all():
        raise InputError(f"branches must be +1 or -1, got {np.unique(br).tolist()}")
    h = region.cell_size if step is None else float(step)
    obj = _point_objective(evaluator, region, br, prev, a1, a2, lam)
    res = pattern_search(obj, pts, h, min_step=min_step, offsets=offsets)
    start = obj(np.arange(len(pts)), pts[:, None, :])[:, 0]
    if not np.isfinite(res.values).any():
        raise InputError(
            f"no start of {pts.tolist()} is a legal, feasible division point of task point "
            f"{region.point.tolist()} (eqs. 19-20)"
        )
    i = int(np.argmin(res.values))
    return RefinedPoint(
        point=res.points[i],
        branch=(int(br[i, 0]), int(br[i, 1])),
        fitness=float(res.values[i]),
        start_fitness=float(np.min(start)),
        polls=res.polls,
        evaluations=res.evaluations + len(pts),
    )


def refine_point(
    evaluator: Evaluator,
    region: Region,
    point: ArrayLike,
    branch: ArrayLike,
    prev: Previous | None,
    a1: float,
    a2: float,
    lam: float,
    *,
    step: float | None = None,
    min_step: float = MIN_STEP,
    offsets: ArrayLike | None = None,
) -> RefinedPoint:
    """Refine one division point continuously, keeping its IK branch (module docstring).

    Minimises the per-sample objective ``G = a2 Ie - a1 Ic`` (eqs. 32-34) of
    :meth:`~mmm.planner.objective.Evaluator.evaluate_points` over the legal region (eqs.
    19-20) by :func:`pattern_search`, from ``point`` with an initial step of one cell.

    Args:
        evaluator: the objective.
        region: the task point's division region.
        point: the starting division point (task_dim,), m (e.g. the GA's or grid's choice).
        branch: its IK branches (2,) (macro, micro), each +1 or -1.
        prev: the previous sample (``None`` for the first: no energy term).
        a1: weight of ``Ic`` (eq. 32), >= 0.
        a2: weight of ``Ie`` (eq. 33), >= 0.
        lam: energy scale ``lam`` of ``Ie``, > 0.
        step: initial step, m (default: the region's cell size).
        min_step: final step, m (default 1e-6).
        offsets: stencil in units of the step (default :func:`stencil`).

    Returns:
        The :class:`RefinedPoint`: never worse than ``point``.

    Raises:
        InputError: malformed arguments, or ``point`` is not a legal, feasible division point.
    """
    pt = np.asarray(point, dtype=float)
    b = np.asarray(branch, dtype=int)
    if pt.shape != (region.dim,) or b.shape != (2,):
        raise InputError(f"point {pt.shape} / branch {b.shape}: expected ({region.dim},) / (2,)")
    return refine_points(
        evaluator,
        region,
        pt[None],
        b[None],
        prev,
        a1,
        a2,
        lam,
        step=step,
        min_step=min_step,
        offsets=offsets,
    )


def best_per_branch(
    region: Region, genomes: ArrayLike, values: ArrayLike, per_branch: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Starting points for :func:`refine_points`: the ``per_branch`` best distinct genomes of
    every IK branch combination among evaluated ones (e.g. the grid's, or a GA population).

    Args:
        region: the division region (its encoding).
        genomes: evaluated genomes (n,).
        values: their objective (n,) (``+inf`` infeasible: skipped).
        per_branch: starts per branch combination.

    Returns:
        ``(points, branches)``: division points (m, d) m and branches (m, 2), best first.
    """
    g = np.asarray(genomes, dtype=np.int64)
    v = np.asarray(values, dtype=float)
    g, first = np.unique(g, return_index=True)
    v = v[first]
    keep = np.isfinite(v)
    g, v = g[keep], v[keep]
    code = g & (region.n_branches - 1)
    chosen: list[int] = []
    for c in range(region.n_branches):
        idx = np.flatnonzero(code == c)
        chosen.extend(idx[np.argsort(v[idx], kind="stable")[:per_branch]].tolist())
    sel = np.array(sorted(chosen, key=lambda i: v[i]), dtype=int)
    return region.division_points(g[sel]), region.branches_of(g[sel]).reshape(-1, 2)


def refine_step(
    evaluator: Evaluator,
    region: Region,
    fitness: Fitness,
    prev: Previous | None,
    a1: float,
    a2: float,
    lam: float,
    *,
    genomes: ArrayLike | None = None,
    per_branch: int = 1,
    min_step: float = MIN_STEP,
) -> RefinedPoint:
    """Discrete search, then refinement: the best genome of every branch combination among
    ``genomes`` (default: every legal genome, the exhaustive grid) refined together by
    :func:`refine_points`; the best refined point wins.

    Starting from every branch (not only the discrete winner) matters where two branches'
    optima are within the grid's discretisation error of each other.

    Args:
        evaluator: the objective.
        region: the task point's division region.
        fitness: genomes -> ``G`` over ``region`` (``evaluator.fitness_function``, same
            weights).
        prev: the previous sample (``None`` for the first).
        a1: weight of ``Ic`` (eq. 32).
        a2: weight of ``Ie`` (eq. 33).
        lam: energy scale of ``Ie``.
        genomes: candidate genomes (e.g. a GA's final population); default all legal ones.
        per_branch: starts per branch combination.
        min_step: final step, m.

    Returns:
        The best :class:`RefinedPoint`.
    """
    g = region.all_genomes() if genomes is None else np.asarray(genomes, dtype=np.int64)
    pts, brs = best_per_branch(region, g, fitness(g), per_branch)
    return refine_points(evaluator, region, pts, brs, prev, a1, a2, lam, min_step=min_step)
