"""Trajectory planning by task space division (paper sections 2-3).

:func:`plan` chooses, for every sample of a path, the division point ``p_M`` and the IK
branches that minimise ``G = a2 * Ie - a1 * Ic`` (the first sample with ``a1 = 1, a2 = 0``),
then solves the split IK; :func:`plan_baseline` gives the two comparison strategies of the
paper's Fig. 5.  See docs/planning.md.  A pose-task arm (docs/pose.md) is planned the same way
with every optimiser through :class:`~mmm.planner.pose_evaluator.PoseEvaluator`, whose task
points carry the path's orientations.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, InternalError, UnreachableError
from ..kinematics.pose_batch import batch_orientation_error, batch_pose_compensability
from ..linalg import checked_real
from ..paths import AT_REST, Path, check_reachable
from .baseline import fixed_micro, fixed_micro_search, tip_division
from .evaluators import make_evaluator
from .floor import DEFAULT_MIN_COMPENSABILITY
from .ga import GAOptions
from .optimizers import OPTIMIZERS, de_step, ga_step, grid_step
from .refine import refine_point
from .region import division_region
from .result import Plan
from .timing import DEFAULT_MAX_ACCELERATION, minimum_duration
from .timing import check_limits as check_limits_of
from .whole_path import optimize_path

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from .objective import Evaluator, Previous

__all__ = ["DEFAULT_SMOOTHNESS", "plan", "plan_baseline"]

#: weight of the division point's squared second difference in the whole-path objective, m^-2
DEFAULT_SMOOTHNESS = 0.0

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
_PATH_KEYS = ("smoothness", "spacing", "band", "min_step", "max_passes", "min_compensability")
_VALID = {
    "path": ("bits", "evaluator", "refine", "first_population", *_PATH_KEYS, *_GA_KEYS),
    "ga": (*_COMMON_KEYS, *_GA_KEYS, "refine"),
    "grid": ("bits", "evaluator", "refine"),
    "de": ("bits", "evaluator", "warm_start", *_DE_KEYS, "refine"),
}


#: options only a pose-task arm takes (its evaluator's first seed, :class:`.PoseEvaluator`)
_POSE_KEYS = ("q_start",)
#: default division-region bits per coordinate of a pose-task arm (each candidate is a 6-D
#: IK: a coarser grid than the spatial default 4; the refinement is continuous)
_POSE_BITS = 3


def _position_task(arm: Arm, what: str) -> None:
    """Refuse a pose-task arm: these planners place the tip's position only, and would
    ignore the path's orientations (a silently wrong plan)."""
    if getattr(arm, "task", "position") == "pose":
        raise InputError(
            f"arm {arm.name!r} has a pose task (task='pose'): {what} plans the tip's position "
            "only and would ignore the orientations; plan it with "
            "mmm.plan(arm, path.with_orientations(...)) (docs/pose.md)"
        )


def _check_weight(name: str, v: float, positive: bool = False) -> float:
    v = checked_real(v, name, InputError, f"a finite number {'>' if positive else '>='} 0")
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
    optimizer: str = "path",
    progress: Callable[[int, int], object] | None = None,
    *,
    duration: float | str | None = None,
    max_velocity: float | ArrayLike | None = None,
    max_acceleration: float | ArrayLike = DEFAULT_MAX_ACCELERATION,
    check_limits: bool = True,
    **options: Any,
) -> Plan:
    """Plan joint trajectories along ``path`` by task space division.

    Minimises ``G = a2 * Ie - a1 * Ic`` per sample (``Ic``: compensability, eq. 32; ``Ie``:
    energy index against the previous sample, eq. 33, weighted by ``lam``); the first sample
    uses ``a1 = 1, a2 = 0``.  ``optimizer``: ``"ga"`` (the paper's genetic algorithm),
    ``"grid"`` (exhaustive search of the same grid) or ``"de"`` (scipy differential
    evolution).  Options: ``bits`` per coordinate (default 7 planar, 4 spatial, 3 for a pose
    task), ``evaluator`` (``"auto"``, ``"planar"``, ``"general"``, ``"pose"``), ``q_start``
    (pose-task arms: the first sample's IK seed, default neutral), ``warm_start`` (seed each sample from the
    previous result, default True); GA: ``population`` (48), ``generations`` (100), ``elite``
    (1), ``crossover`` (0.9), ``mutation`` (0.125 per bit), ``tournament`` (2),
    ``warm_fraction`` (0.25), ``first_population`` (384, at least population: the cold-started
    first sample, whose pure-compensability landscape is the most multimodal), ``islands``
    (True: one sub-population per IK branch combination); DE: ``maxiter`` (100),
    ``popsize`` (15); whole path (``optimizer="path"``, the default): ``smoothness``,
    ``spacing``, ``band``, ``min_step``, ``max_passes`` (:func:`~mmm.planner.whole_path.\
optimize_path`) and ``min_compensability`` (default 0.2: every sample keeps at least this
    fraction of the best compensability of its division region, so no sample sits near a micro
    singularity whatever the arm's scale; 0 turns it off; :mod:`mmm.planner.floor`).  The same
    ``seed`` gives the same plan.  ``progress``: optional callable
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
        duration: the plan's duration, s: ``None`` keeps the path's timing; a number retimes
            the path (same geometry and time law, :meth:`mmm.Path.retimed`); ``"auto"`` picks
            the shortest duration of the path's time law that respects the limits
            (:func:`mmm.planner.timing.minimum_duration`).
        max_velocity: joint velocity limits (rad/s, m/s; scalar or per joint); ``None``: the
            URDF's ``<limit velocity>`` of each joint.
        max_acceleration: joint acceleration limits (rad/s^2, m/s^2; scalar or per joint),
            default :data:`mmm.planner.timing.DEFAULT_MAX_ACCELERATION`.
        check_limits: raise :class:`~mmm.errors.LimitError` when the plan breaks a limit.
        **options: the optimiser options listed above.

    Returns:
        The :class:`~mmm.planner.result.Plan` (strategy ``"full"``): joint angles (N, nq) rad,
        division points (N, task_dim) m, branches, ``Ic``, ``Ie`` and the optimiser history.

    Raises:
        InputError: an argument or option is invalid (unknown optimizer or option, negative
            or non-finite weight, ``a1 = a2 = 0``, ``progress`` not callable).
        UnreachableError: a path sample is out of the arm's reach.
        LimitError: with ``check_limits``, the plan breaks a joint velocity or acceleration
            limit (the message names the joint, when, by how much, and the duration that
            would respect every limit).
    """
    if not (duration is None or duration == "auto"):
        if isinstance(duration, bool) or not isinstance(duration, int | float):
            raise InputError(f"duration = {duration!r}; expected None, 'auto' or seconds > 0")
        path = path.retimed(float(duration))
    if progress is not None and not callable(progress):
        raise InputError(f"progress = {progress!r}; expected None or a callable(done, total)")
    a1, a2 = _check_weight("a1", a1), _check_weight("a2", a2)
    lam = _check_weight("lam", lam, positive=True)
    if a1 == 0 and a2 == 0:
        raise InputError("a1 = a2 = 0: the objective is identically zero; give a1 or a2 > 0")
    pose = getattr(arm, "task", "position") == "pose"
    if optimizer not in OPTIMIZERS:
        raise InputError(f"optimizer = {optimizer!r}; valid: {list(OPTIMIZERS)}")
    valid = (*_VALID[optimizer], *(_POSE_KEYS if pose else ()))
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise InputError(
            f"unknown option(s) {unknown} for optimizer {optimizer!r}"
            f"{' and a pose-task arm' if pose else ''}; valid: {sorted(valid)}"
        )
    t_start = time.perf_counter()
    if pose:  # the 6-D evaluator; its task points carry the orientations (docs/pose.md)
        ev = make_evaluator(arm, options.get("evaluator", "auto"), q_start=options.get("q_start"))
    else:
        ev = make_evaluator(arm, options.get("evaluator", "auto"))
    points = ev.task_points(path)  # a pose evaluator: InputError without orientations
    check_reachable(arm, path)
    bits = options.get("bits", 7 if arm.task_dim == 2 else (_POSE_BITS if pose else 4))
    warm_start = options.get("warm_start", True)
    if not isinstance(warm_start, bool | np.bool_):
        raise InputError(f"warm_start = {warm_start!r}; expected True or False")
    warm_start = bool(warm_start)
    ga_opts = GAOptions(**{k: options[k] for k in (*_GA_KEYS, "warm_fraction") if k in options})
    first_pop = int(options.get("first_population", max(384, ga_opts.population)))
    ga_first = GAOptions(**{**ga_opts.__dict__, "population": first_pop})
    if not (
        isinstance(seed, np.random.Generator)
        or (isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed >= 0)
    ):
        raise InputError(f"seed = {seed!r}; expected an integer >= 0 or a numpy Generator")
    rng = np.random.default_rng(seed)
    refine = options.get("refine", True)
    if not isinstance(refine, bool | np.bool_):
        raise InputError(f"refine = {refine!r}; expected True or False")
    refine = bool(refine)
    if optimizer == "path":
        return _plan_whole_path(
            arm, path, points, ev, a1, a2, lam, seed, rng, bits, ga_opts, first_pop, refine,
            options, progress, t_start, (duration, max_velocity, max_acceleration, check_limits),
        )  # fmt: skip
    N = len(path)
    pM = np.empty((N, arm.task_dim))
    branches = np.empty((N, 2), dtype=int)
    best_h: list[np.ndarray] = []
    mean_h: list[np.ndarray] = []
    evaluations = 0
    prev: Previous | None = None
    last: tuple[np.ndarray, tuple[int, int]] | None = None
    solved: list[np.ndarray | None] = []
    for i, p in enumerate(points):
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
        point = step.point
        if not np.isfinite(step.fitness):
            raise UnreachableError(
                f"path sample {i} (of {N}) at {np.round(p[:3], 4).tolist()} m: the search found "
                "no feasible division point in its region (inverse kinematics within the joint "
                "limits): the point is within the arm's reach by distance but not, it seems, by "
                "its joint limits; move the path away from there or widen the limits",
                point=p[:3],
                index=i,
            )
        if refine:  # off-grid: continuous refinement of the division point, same branch
            point = refine_point(ev, region, point, step.branch, prev, w1, w2, lam).point
        pM[i], branches[i] = point, step.branch
        best_h.append(step.best_history)
        mean_h.append(step.mean_history)
        evaluations += step.evaluations
        prev = ev.commit(p, point, step.branch, prev)
        solved.append(prev.q)
        last = (point, step.branch)
        if progress is not None:
            progress(i + 1, N)
    if any(x is None for x in solved):
        q = ev.configurations(points, pM, branches)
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
        "refine": refine,
        "evaluations": evaluations,
        "planning_time_s": time.perf_counter() - t_start,
        "n_macro": arm.n_macro,
    }
    if optimizer == "ga":
        settings.update({k: getattr(ga_opts, k) for k in (*_GA_KEYS, "warm_fraction")})
        settings["first_population"] = first_pop
    if optimizer == "de":
        settings.update({k: options.get(k, d) for k, d in (("maxiter", 100), ("popsize", 15))})
    path = _timed(arm, path, q, duration, max_velocity, max_acceleration, check_limits, settings)
    return _finish(arm, path, q, pM, branches, np.array(best_h), np.array(mean_h), "full", settings)


def _plan_whole_path(
    arm: Arm,
    path: Path,
    points: np.ndarray,
    ev: Evaluator,
    a1: float,
    a2: float,
    lam: float,
    seed: int | np.random.Generator,
    rng: np.random.Generator,
    bits: int,
    ga_opts: GAOptions,
    first_pop: int,
    refine: bool,
    options: dict[str, Any],
    progress: Callable[[int, int], object] | None,
    t_start: float,
    timing: tuple[Any, Any, Any, bool],
) -> Plan:
    """:func:`plan` with ``optimizer="path"``: :func:`~mmm.planner.whole_path.optimize_path`."""
    kw = {k: options[k] for k in _PATH_KEYS if k in options}
    kw.setdefault("smoothness", DEFAULT_SMOOTHNESS)
    kw.setdefault("min_compensability", DEFAULT_MIN_COMPENSABILITY)
    sol = optimize_path(
        ev, points, a1, a2, lam, bits, rng, refine=refine, ga_options=ga_opts,
        first_population=first_pop, **kw,
    )  # fmt: skip
    if progress is not None:
        progress(len(path), len(path))
    N = len(path)
    settings: dict[str, Any] = {
        "a1": a1,
        "a2": a2,
        "lam": lam,
        "seed": seed if isinstance(seed, int) else None,
        "optimizer": "path",
        "bits": bits,
        "evaluator": type(ev).__name__,
        "refine": refine,
        **{k: v for k, v in kw.items()},
        "total_objective": float(sol.total),
        "planning_time_s": time.perf_counter() - t_start,
        "n_macro": arm.n_macro,
    }
    path = _timed(arm, path, sol.q, *timing, settings)
    empty = np.zeros((N, 0))
    return _finish(
        arm, path, sol.q, sol.division_points, sol.branches, empty, empty, "full", settings
    )


def _timed(
    arm: Arm,
    path: Path,
    q: np.ndarray,
    duration: float | str | None,
    max_velocity: float | ArrayLike | None,
    max_acceleration: float | ArrayLike,
    check_limits: bool,
    settings: dict[str, Any],
) -> Path:
    """The path with its final timing (``duration="auto"``: the shortest that respects the
    limits; the sample geometry of a time law does not depend on the duration, so only the
    times scale), after checking the limits; records the limits in ``settings``."""
    at_rest = path.time_law in AT_REST
    if len(path) < 2:  # a single sample has no motion to time
        settings["limits_checked"] = False
        return path
    if duration == "auto":
        shortest = minimum_duration(arm, path.t, q, at_rest, max_velocity, max_acceleration)
        if shortest > 0:
            path = path.retimed(shortest)
    if check_limits:
        check_limits_of(arm, path.t, q, at_rest, max_velocity, max_acceleration)
    settings["duration_s"] = float(path.duration)
    settings["time_law"] = path.time_law
    settings["max_velocity"] = None if max_velocity is None else np.asarray(max_velocity).tolist()
    settings["max_acceleration"] = np.asarray(max_acceleration).tolist()
    settings["limits_checked"] = bool(check_limits)
    return path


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
    err = np.linalg.norm(tips - path.points, axis=1)
    if err.max() > 1e-6:
        i = int(np.argmax(err))
        raise InternalError(f"planned sample {i} leaves the tip {err[i]:.3g} m off the path")
    if getattr(arm, "task", "position") == "pose":  # the 6-D Ic and the orientations
        ic = batch_pose_compensability(arm, q)
        if path.orientations is not None:
            oerr = batch_orientation_error(arm, q, path.orientations)
            settings["max_orientation_error_rad"] = float(oerr.max())
            if oerr.max() > 1e-6:
                i = int(np.argmax(oerr))
                raise InternalError(
                    f"planned sample {i} leaves the tip {oerr[i]:.3g} rad off the path's "
                    "orientation"
                )
    else:
        ic = batch.compensability(q)
    derr = np.linalg.norm(divs - pM, axis=1)
    if derr.max() > 1e-6:
        i = int(np.argmax(derr))
        raise InternalError(f"sample {i}'s division point is {derr[i]:.3g} m off q's")
    ie = np.zeros(len(q))
    if len(q) > 1:
        d = arm.joint_difference(q[1:], q[:-1])
        ie[1:] = lam * (d * d) @ arm.weights
    timings = {k: settings.pop(k) for k in list(settings) if k.endswith("_time_s")}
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
        joint_names=arm.joint_names,
        timings=timings,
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
    _position_task(arm, "mmm.plan_baseline")
    check_reachable(arm, path)
    if strategy == "fixed":
        first = plan(arm, Path(path.points[:1], path.t[:1], path.kind, path.params), seed=seed)
        q0 = first.q[0].copy()
        if micro_q is not None:
            q0[arm.micro_idx] = np.asarray(micro_q, dtype=float)
            q, br = fixed_micro(arm, path, q0)
        else:
            # the first sample's micro shape, or the nearest one that lets the macro reach
            # the whole path
            q, br = fixed_micro_search(arm, path, q0)
        br[:] = (1, 1)
    else:
        q, br = tip_division(arm, path)
    pM = np.array([arm.division_point(x) for x in q])
    empty = np.zeros((len(path), 0))
    settings = {"strategy": strategy, "seed": seed, "lam": lam, "n_macro": arm.n_macro}
    return _finish(arm, path, q, pM, br, empty, empty, strategy, settings)
