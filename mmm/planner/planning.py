"""Trajectory planning by task space division (paper sections 2-3).

:func:`plan` chooses, for every sample of a path, the division point ``p_M`` and the IK
branches that minimise ``G = a2 * Ie - a1 * Ic`` (the first sample with ``a1 = 1, a2 = 0``),
then solves the split IK; :func:`plan_baseline` gives the two comparison strategies of the
paper's Fig. 5.  See docs/planning.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, InternalError, UnreachableError
from ..paths import Path, check_reachable
from .baseline import fixed_micro, tip_division
from .evaluators import make_evaluator
from .ga import GAOptions
from .optimizers import OPTIMIZERS, de_step, ga_step, grid_step
from .region import division_region
from .result import Plan

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from .objective import Previous

__all__ = ["plan", "plan_baseline"]

_GA_KEYS = (
    "population",
    "generations",
    "elite",
    "crossover",
    "mutation",
    "tournament",
    "islands",
)
_COMMON_KEYS = ("bits", "evaluator", "warm_start", "warm_fraction", "first_population")
_DE_KEYS = ("maxiter", "popsize")
_VALID = {
    "ga": _COMMON_KEYS + _GA_KEYS,
    "grid": ("bits", "evaluator"),
    "de": ("bits", "evaluator", "warm_start", *_DE_KEYS),
}


def _check_weight(name: str, v: float, positive: bool = False) -> float:
    v = float(v)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{name} = {v!r}; expected a finite number {'>' if positive else '>='} 0")
    return v


def plan(
    arm: Arm,
    path: Path,
    a1: float = 1.0,
    a2: float = 1.0,
    lam: float = 2.5,
    seed: int | np.random.Generator = 0,
    optimizer: str = "ga",
    progress: Callable[[int, int], object] | None = None,
    **options: Any,
) -> Plan:
    """Plan joint trajectories along ``path`` by task space division.

    Minimises ``G = a2 * Ie - a1 * Ic`` per sample (``Ic``: compensability, eq. 32; ``Ie``:
    energy index against the previous sample, eq. 33, weighted by ``lam``); the first sample
    uses ``a1 = 1, a2 = 0``.  ``optimizer``: ``"ga"`` (the paper's genetic algorithm),
    ``"grid"`` (exhaustive search of the same grid) or ``"de"`` (scipy differential
    evolution).  Options: ``bits`` per coordinate (default 7 planar, 4 spatial), ``evaluator``
    (``"auto"``, ``"planar"``, ``"general"``), ``warm_start`` (seed each sample from the
    previous result, default True); GA: ``population`` (48), ``generations`` (100), ``elite``
    (1), ``crossover`` (0.9), ``mutation`` (0.125 per bit), ``tournament`` (2),
    ``warm_fraction`` (0.25), ``first_population`` (384, at least population: the cold-started
    first sample, whose pure-compensability landscape is the most multimodal), ``islands``
    (True: one sub-population per IK branch combination); DE: ``maxiter`` (100),
    ``popsize`` (15).  The same ``seed`` gives the same plan.  ``progress``: optional callable
    ``progress(done, total)``, called after each planned sample with the number of samples
    done so far (1, 2, ..., N) and N (e.g. a progress bar; it must not raise).  Raises
    :class:`~mmm.errors.UnreachableError` for a path sample out of reach.

    Args:
        arm: the arm.
        path: the task path (N samples, task coordinates in m, times in s).
        a1: weight of the compensability ``Ic`` (eq. 32), finite, >= 0.
        a2: weight of the energy index ``Ie`` (eq. 33), finite, >= 0 (not both 0).
        lam: energy scale ``lam`` of ``Ie``, finite, > 0.
        seed: seed or generator of the optimiser's random numbers.
        optimizer: ``"ga"``, ``"grid"`` or ``"de"``.
        progress: optional ``progress(done, total)`` callback.
        **options: the optimiser options listed above.

    Returns:
        The :class:`~mmm.planner.result.Plan` (strategy ``"full"``): joint angles (N, nq) rad,
        division points (N, task_dim) m, branches, ``Ic``, ``Ie`` and the optimiser history.

    Raises:
        InputError: an argument or option is invalid (unknown optimizer or option, negative
            or non-finite weight, ``a1 = a2 = 0``, ``progress`` not callable).
        UnreachableError: a path sample is out of the arm's reach.
    """
    if progress is not None and not callable(progress):
        raise InputError(f"progress = {progress!r}; expected None or a callable(done, total)")
    if optimizer not in OPTIMIZERS:
        raise InputError(f"optimizer = {optimizer!r}; valid: {list(OPTIMIZERS)}")
    unknown = sorted(set(options) - set(_VALID[optimizer]))
    if unknown:
        raise InputError(
            f"unknown option(s) {unknown} for optimizer {optimizer!r}; valid: "
            f"{sorted(_VALID[optimizer])}"
        )
    a1, a2 = _check_weight("a1", a1), _check_weight("a2", a2)
    lam = _check_weight("lam", lam, positive=True)
    if a1 == 0 and a2 == 0:
        raise InputError("a1 = a2 = 0: the objective is identically zero; give a1 or a2 > 0")
    check_reachable(arm, path)
    t_start = time.perf_counter()
    ev = make_evaluator(arm, options.get("evaluator", "auto"))
    bits = options.get("bits", 7 if arm.task_dim == 2 else 4)
    warm_start = bool(options.get("warm_start", True))
    ga_opts = GAOptions(**{k: options[k] for k in (*_GA_KEYS, "warm_fraction") if k in options})
    first_pop = int(options.get("first_population", max(384, ga_opts.population)))
    ga_first = GAOptions(**{**ga_opts.__dict__, "population": first_pop})
    rng = np.random.default_rng(seed)
    N = len(path)
    pM = np.empty((N, arm.task_dim))
    branches = np.empty((N, 2), dtype=int)
    best_h: list[np.ndarray] = []
    mean_h: list[np.ndarray] = []
    evaluations = 0
    prev: Previous | None = None
    last: tuple[np.ndarray, tuple[int, int]] | None = None
    solved: list[np.ndarray | None] = []
    for i, p in enumerate(path.points):
        region = division_region(arm, p, bits)
        w1, w2 = (1.0, 0.0) if i == 0 else (a1, a2)
        warm = last if warm_start else None
        if optimizer == "ga":
            fit = ev.fitness_function(region, prev, w1, w2, lam)
            step = ga_step(fit, region, ga_first if i == 0 else ga_opts, rng, warm=warm)
        elif optimizer == "grid":
            step = grid_step(ev.fitness_function(region, prev, w1, w2, lam), region)
        else:
            step = de_step(
                ev,
                region,
                prev,
                w1,
                w2,
                lam,
                rng,
                maxiter=options.get("maxiter", 100),
                popsize=options.get("popsize", 15),
                warm=warm,
            )
        pM[i], branches[i] = step.point, step.branch
        best_h.append(step.best_history)
        mean_h.append(step.mean_history)
        evaluations += step.evaluations
        prev = ev.commit(p, step.point, step.branch, prev)
        solved.append(prev.q)
        last = (step.point, step.branch)
        if progress is not None:
            progress(i + 1, N)
    if any(x is None for x in solved):
        q = ev.configurations(path.points, pM, branches)
    else:
        q = np.array(solved)
    settings = {
        "a1": a1,
        "a2": a2,
        "lam": lam,
        "seed": seed if isinstance(seed, int) else None,
        "optimizer": optimizer,
        "bits": bits,
        "evaluator": type(ev).__name__,
        "warm_start": warm_start,
        "evaluations": evaluations,
        "planning_time_s": time.perf_counter() - t_start,
        "n_macro": arm.n_macro,
    }
    if optimizer == "ga":
        settings.update({k: getattr(ga_opts, k) for k in (*_GA_KEYS, "warm_fraction")})
        settings["first_population"] = first_pop
    if optimizer == "de":
        settings.update({k: options.get(k, d) for k, d in (("maxiter", 100), ("popsize", 15))})
    return _finish(arm, path, q, pM, branches, np.array(best_h), np.array(mean_h), "full", settings)


def _finish(
    arm: Arm,
    path: Path,
    q: np.ndarray,
    pM: np.ndarray,
    branches: np.ndarray,
    best_h: np.ndarray,
    mean_h: np.ndarray,
    strategy: str,
    settings: dict,
) -> Plan:
    """Unwrap, verify the tip on the path, and compute Ic / Ie with the Pinocchio model."""
    lam = settings.get("lam", 2.5)
    wrapped = np.array([j.kind == "continuous" for j in arm.joints])
    q = q.copy()
    if wrapped.any():
        q[:, wrapped] = np.unwrap(q[:, wrapped], axis=0)
    batch = arm.batch  # batched kinematics, tested against the Pinocchio-backed Arm
    tips, divs = batch.tip(q), batch.division_point(q)
    ic = batch.compensability(q)
    err = np.linalg.norm(tips - path.points, axis=1)
    if err.max() > 1e-6:
        i = int(np.argmax(err))
        raise InternalError(f"planned sample {i} leaves the tip {err[i]:.3g} m off the path")
    derr = np.linalg.norm(divs - pM, axis=1)
    if derr.max() > 1e-6:
        i = int(np.argmax(derr))
        raise InternalError(f"sample {i}'s division point is {derr[i]:.3g} m off q's")
    ie = np.zeros(len(q))
    if len(q) > 1:
        d = arm.joint_difference(q[1:], q[:-1])
        ie[1:] = lam * (d * d) @ arm.weights
    return Plan(
        arm_hash=arm.hash,
        path=path,
        q=q,
        division_points=pM,
        branches=branches,
        compensability=ic,
        energy=ie,
        fitness_history=best_h,
        mean_fitness_history=mean_h,
        strategy=strategy,
        settings=settings,
    )


def plan_baseline(
    arm: Arm,
    path: Path,
    strategy: str = "fixed",
    seed: int = 0,
    micro_q: ArrayLike | None = None,
    lam: float = 2.5,
) -> Plan:
    """A comparison plan (paper Fig. 5): ``"fixed"`` micro held constant (at ``micro_q``; by
    default the full planner's choice for the first sample, or the stretched micro (zeros)
    when the macro cannot then reach the whole path), the macro alone tracking; or ``"tip"``:
    division point on the task point, micro folded, compensating only.

    Args:
        arm: the arm.
        path: the task path (N samples, m, s).
        strategy: ``"fixed"`` or ``"tip"``.
        seed: seed of the first-sample plan (``"fixed"`` without ``micro_q``).
        micro_q: micro joint angles (n_micro,) rad to hold (``"fixed"`` only).
        lam: energy scale of ``Ie`` (eq. 33) in the returned plan.

    Returns:
        The :class:`~mmm.planner.result.Plan` with ``strategy`` set and no optimiser history.

    Raises:
        InputError: ``strategy`` is neither ``"fixed"`` nor ``"tip"``.
        UnreachableError: a path sample is out of reach (of the arm, or of the macro with the
            micro held at ``micro_q``).
    """
    if strategy not in ("fixed", "tip"):
        raise InputError(f"strategy = {strategy!r}; valid: 'fixed', 'tip'")
    check_reachable(arm, path)
    if strategy == "fixed":
        first = plan(arm, Path(path.points[:1], path.t[:1], path.kind, path.params), seed=seed)
        q0 = first.q[0].copy()
        if micro_q is not None:
            q0[arm.micro_idx] = np.asarray(micro_q, dtype=float)
            q, br = fixed_micro(arm, path, q0)
        else:
            try:
                q, br = fixed_micro(arm, path, q0)
            except UnreachableError:
                # the first sample's micro shape does not let the macro reach the whole path:
                # hold the micro stretched (all micro angles 0) instead
                q0[arm.micro_idx] = 0.0
                q, br = fixed_micro(arm, path, q0)
        br[:] = (1, 1)
    else:
        q, br = tip_division(arm, path)
    pM = np.array([arm.division_point(x) for x in q])
    empty = np.zeros((len(path), 0))
    settings = {"strategy": strategy, "seed": seed, "lam": lam, "n_macro": arm.n_macro}
    return _finish(arm, path, q, pM, br, empty, empty, strategy, settings)
