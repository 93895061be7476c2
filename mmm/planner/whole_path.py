"""Whole-path division-point optimisation: the sum of the per-sample objectives, jointly.

:func:`mmm.plan` plans sample by sample (a greedy chain: each sample's ``G`` given the previous
sample's choice).  :func:`optimize_path` minimises the path's total instead,

    J = sum_k G_k + smoothness * sum_k |p_M,k-1 - 2 p_M,k + p_M,k+1|^2,

    G_0 = -Ic_0 (a1 = 1, a2 = 0: paper, section 3),
    G_k = a2 * Ie(q_k, q_k-1) - a1 * Ic_k (k >= 1)               (eqs. 32-34),

jointly over all samples: ``Ie`` (eq. 33, wrapped differences for continuous joints) is a
transition cost between consecutive samples, so the problem is a chain and dynamic programming
solves its discretisations exactly.  ``smoothness`` has units of the objective per m^2 (m^-2,
``G`` being dimensionless): it penalises the division point's acceleration along the path.

Two stages:

1. **A global discrete solve.**

   * Closed-form planar arms (:class:`~mmm.planner.planar_evaluator.PlanarEvaluator`, the paper
     arm): dynamic programming over the division points of a *world-aligned* square lattice
     (spacing ``spacing``, default 1 cm) inside each sample's division region (eqs. 19-20), all
     four IK branch combinations.  Consecutive samples share lattice points, so a transition is
     an index offset: at most ``band`` cells per axis (by default the tip's own per-axis step,
     rounded up to cells, at least one), the same branches; a branch may change only at the
     same lattice point.  Energies between candidate configurations are exact (eq. 33, closed
     form; the macro's part, which depends on the lattice point only, once per lattice point;
     the micro's, with ``Ic``, for all candidates of a sample in one batch,
     :meth:`~mmm.planner.planar_evaluator.PlanarEvaluator.branch_terms`).  **Optimality: the
     lattice path found is a global minimiser of J (without the smoothness term) over all
     lattice paths with moves within the band** (ties aside, exact in floating point).
     With ``a2 = 0`` the samples are independent: each is solved alone from the best lattice
     local minima of every branch (two per branch), refined by the batched pattern search of
     :mod:`mmm.planner.refine`; no band.
   * Every other arm (:class:`~mmm.planner.general_evaluator.GeneralEvaluator`: spatial arms,
     numeric IK; :class:`~mmm.planner.pose_evaluator.PoseEvaluator`: pose-task arms, whose
     task points carry the orientation, 12 numbers per sample): the per-sample GA of
     :func:`mmm.plan` (warm-started chain, ``rng``), whose final populations are the
     samples' candidate sets; dynamic programming over those sets
     with every transition (all pairs of consecutive candidates, the configurations the GA
     evaluated).  **Optimality: a global minimiser over all paths through the candidate sets;
     the GA's own greedy chain is one of them, so the result is never worse than it.**

2. **Continuous refinement** (``refine=True``; branches kept), three tools, each accepting
   only strict decreases of J, so the result is never worse than the discrete solution:

   * *iterated dynamic programming*: every sample gets a stencil of offsets around its current
     division point (:func:`mmm.planner.refine.stencil`: 3x3 in 2-D, 3x3x3 in 3-D; with
     ``smoothness > 0`` DP runs over pairs of consecutive stencil points, 3x3 / 6-axis
     stencils, so the second differences are exact) and DP finds the best path through the
     product of the stencils, i.e. the best *joint* move of all samples; the step halves when
     the current path is the best there (or after ``max_passes`` passes), down to
     ``min_step`` (1e-6 m).  Illegal or infeasible points count as ``+inf``.
   * *Levenberg-Marquardt* on the whole chain: Newton on the energy (its residuals are the
     wrapped joint differences; finite-difference Jacobians and curvatures of the closed-form
     or numeric IK), finite-difference Newton on ``-a1 Ic`` (clipped to positive
     semi-definite), the exact quadratic smoothness term, one banded solve per step.  It makes
     the long, collective moves that stencil searches only creep along: coordinate descent
     (one sample at a time, its transitions to both neighbours, the stencil search of
     :mod:`mmm.planner.refine`) was measured first and still improved after 50 sweeps per step
     at every step down to 1e-6 m.
   * the lattice's energies rank the IK branch classes poorly (a path on a 1 cm lattice moves
     in 1 cm jumps), so the best lattice path ending in each branch combination is refined
     (iterated DP down to ``race_step``, then Levenberg-Marquardt) and only the best of them
     is refined further: iterated DP to ``min_step``, Levenberg-Marquardt, and a last
     iterated DP at the finest steps.

   **Guarantees:** J never increases; the result is at least as good as the lattice (or
   candidate-set) optimum; it is stationary for every joint 3x3 (3x3x3) stencil move of step
   ``min_step``, in particular for every single-sample move.  It is a local optimum of the
   continuous problem, not a certified global one.

The result puts the tip on the path (checked to 1e-6 m with :attr:`mmm.Arm.batch`) with the
division points at ``q``'s, and is deterministic for a given ``rng`` state (only the GA of the
general stage draws from it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import solveh_banded

from ..errors import InputError, InternalError, UnreachableError
from .floor import DEFAULT_MIN_COMPENSABILITY, check_min_compensability, sample_floor
from .ga import GAOptions, run_ga
from .optimizers import warm_genome
from .planar_evaluator import PlanarEvaluator
from .refine import MIN_STEP, pattern_search, stencil
from .region import division_region

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from .objective import Evaluator, Previous

__all__ = ["PathSolution", "optimize_path"]

_TWO_PI = 2.0 * np.pi
_INV_TWO_PI = 1.0 / _TWO_PI
#: relative decrease of the total a refinement pass must reach to count as an improvement
_REL_TOL = 1e-13


@dataclass(frozen=True)
class PathSolution:
    """A jointly optimised path (:func:`optimize_path`).

    Attributes:
        division_points: division points ``p_M`` (N, task_dim), m.
        branches: IK branches (N, 2) (macro, micro), each +1 or -1.
        q: joint configurations (N, n_joints), rad; continuous joints unwrapped along the
            path (consecutive differences are the wrapped ones of eq. 33).
        objective: per-sample objective ``G_k`` (N,): ``-Ic_0`` for the first sample, then
            ``a2 Ie_k - a1 Ic_k`` (eqs. 32-34).
        compensability: ``Ic`` (N,) (eq. 32).
        energy: ``Ie`` (N,) including ``lam`` (eq. 33; 0 for the first sample), rad^2.
        roughness: ``sum_k |p_M,k-1 - 2 p_M,k + p_M,k+1|^2`` (m^2).
        smoothness: the weight of ``roughness`` in ``total``, m^-2.
        total: ``sum(objective) + smoothness * roughness``, the minimised quantity.
        diagnostics: how it was obtained (method, lattice, band, states, totals before and
            after refinement, passes, evaluations, CPU seconds per stage; ``floors``: each
            sample's compensability floor, with a floor).
    """

    division_points: np.ndarray
    branches: np.ndarray
    q: np.ndarray
    objective: np.ndarray
    compensability: np.ndarray
    energy: np.ndarray
    roughness: float
    smoothness: float
    total: float
    diagnostics: dict[str, Any] = field(default_factory=dict)


def _wrap(d: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi] (the square is that of the (-pi, pi] wrap), in place."""
    t = np.rint(d * _INV_TWO_PI)
    t *= _TWO_PI
    d -= t
    return d


@dataclass(frozen=True)
class _Costs:
    """Weights of the total: ``w1`` per sample, the energy's joint weights and wrap mask."""

    w1: np.ndarray  # (N,) weight of Ic per sample (1 for the first)
    a2: float
    lam: float
    kw: np.ndarray  # (n,) a2 * lam * k_i
    wrapped: np.ndarray  # (n,) bool: continuous joints
    smoothness: float
    rho: float = 0.0  # min_compensability (0: no floor)
    floor: np.ndarray | None = None  # (N,) per-sample Ic floor, set by the discrete stage

    @classmethod
    def of(
        cls,
        arm: Arm,
        P: np.ndarray,
        a1: float,
        a2: float,
        lam: float,
        smoothness: float,
        min_compensability: float = 0.0,
    ) -> _Costs:
        w1 = np.full(len(P), float(a1))
        w1[0] = 1.0
        wrapped = np.array([j.kind == "continuous" for j in arm.joints], dtype=bool)
        kw = a2 * lam * np.asarray(arm.weights, dtype=float)
        rho = float(min_compensability)
        floor = np.zeros(len(P)) if rho > 0 else None
        return cls(w1, float(a2), float(lam), kw, wrapped, float(smoothness), rho, floor)

    def set_floor(self, k: int, best: float) -> float:
        """Record sample ``k``'s floor from the best ``Ic`` among its candidates; returns it."""
        assert self.floor is not None  # called only with a floor
        self.floor[k] = sample_floor(self.rho, best)
        return float(self.floor[k])

    def floors(self, samples: np.ndarray | None = None) -> np.ndarray | None:
        """The floor of each row's sample (``samples``: sample indices; ``None``: one row per
        sample, in order), or ``None`` without a floor."""
        if self.floor is None:
            return None
        return self.floor if samples is None else self.floor[samples]

    def energy(self, q: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
        """``a2 Ie`` between configurations (rad; broadcast over leading axes)."""
        d = q - q_prev
        if self.wrapped.all():
            _wrap(d)
        elif self.wrapped.any():
            d[..., self.wrapped] = _wrap(d[..., self.wrapped])
        d *= d
        return d @ self.kw

    def energy_turns(self, y: np.ndarray, y_prev: np.ndarray) -> np.ndarray:
        """:meth:`energy` of configurations given in turns (``q / 2 pi``): the wrap is one
        ``rint``."""
        d = y - y_prev
        if self.wrapped.all():
            d -= np.rint(d)
        elif self.wrapped.any():  # a 0/1 factor, not a boolean index (no gather / scatter)
            t = np.rint(d)
            t *= self.wrapped
            d -= t
        d *= d
        return d @ (self.kw * _TWO_PI**2)


def _number(name: str, v: object, lo: float, strict: bool, unit: str = "") -> float:
    """A finite float >= lo (> lo when strict), else InputError."""
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, bool) or not math.isfinite(x) or x < lo or (strict and x == lo):
        raise InputError(
            f"{name} = {v!r}; expected a finite number {'>' if strict else '>='} {lo:g}{unit}"
        )
    return x


def _check(
    evaluator: Evaluator,
    path_points: ArrayLike,
    a1: float,
    a2: float,
    lam: float,
    bits: int,
    smoothness: float,
    spacing: float,
    band: int | None,
    min_step: float,
    max_passes: int,
) -> tuple[np.ndarray, float, float, float, float]:
    arm = evaluator.arm
    try:
        P = np.asarray(path_points, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"path_points: not an array of task points ({e})") from None
    d = evaluator.point_dim  # task_dim; 12 for a pose evaluator (position + rotation)
    if P.ndim != 2 or P.shape[1] != d or len(P) == 0 or not np.isfinite(P).all():
        raise InputError(
            f"path_points: expected finite task points (N >= 1, {d}) m for arm {arm.name!r}, "
            f"got shape {P.shape}"
        )
    a1_, a2_ = _number("a1", a1, 0.0, False), _number("a2", a2, 0.0, False)
    lam_ = _number("lam", lam, 0.0, True)
    if a1_ == 0 and a2_ == 0:
        raise InputError("a1 = a2 = 0: the objective is identically zero; give a1 or a2 > 0")
    s = _number("smoothness", smoothness, 0.0, False, " (m^-2)")
    _number("spacing", spacing, 0.0, True, " (m)")
    _number("min_step", min_step, 0.0, True, " (m)")
    for name, v, lo in (("bits", bits, 1), ("band", band, 1), ("max_passes", max_passes, 1)):
        if v is None and name == "band":
            continue
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise InputError(f"{name} = {v!r}; expected an integer >= {lo}")
    if int(bits) > 12:
        raise InputError(f"bits = {bits!r}; expected an integer in [1, 12] per coordinate")
    miss = arm.workspace().missing(P[:, : arm.task_dim])
    bad = np.flatnonzero(miss > 1e-12)
    if bad.size:
        i = int(bad[0])
        raise UnreachableError(
            f"path sample {i} (of {len(P)}) at {P[i].tolist()} m is out of reach of arm "
            f"{arm.name!r} by {float(miss[i]):.6g} m ({bad.size} samples unreachable)",
            point=P[i],
            index=i,
            missing=float(miss[i]),
        )
    return P, a1_, a2_, lam_, s


# ---------------------------------------------------------------------------------------------
# stage 1, planar: dynamic programming on a world-aligned lattice


def _needs_wrap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether some difference of the finite entries of ``a`` and ``b`` (turns) exceeds 1/2."""
    with np.errstate(invalid="ignore"):
        amax, amin, bmax, bmin = np.nanmax(a), np.nanmin(a), np.nanmax(b), np.nanmin(b)
    return bool(amax - bmin > 0.5 or bmax - amin > 0.5)


def _bands(P: np.ndarray, h: float, band: int | None) -> np.ndarray:
    """Band (cells per axis) of each transition k-1 -> k (N - 1,): ``band``, or by default that
    transition's largest per-axis tip step in cells, rounded up, at least 1 cell."""
    if len(P) < 2:
        return np.zeros(0, dtype=int)
    if band is not None:
        return np.full(len(P) - 1, int(band))
    step = np.abs(np.diff(P, axis=0)).max(axis=1)
    return np.maximum(1, np.ceil(step / h - 1e-9)).astype(int)


_FLIPS = ((0, 0, 1, 0), (0, 0, 0, 1), (0, 0, 1, 1))


def _lattice_dp(
    ev: PlanarEvaluator, P: np.ndarray, costs: _Costs, h: float, band: int | None
) -> tuple[np.ndarray, np.ndarray, dict[str, Any], np.ndarray | None]:
    """DP over the world-aligned lattice (module docstring).

    Returns ``(X, branches, info, starts)``: the best lattice path (``info["alternatives"]``
    also holds the best one ending in each other branch combination, as (total, X,
    branches)), or for ``a2 = 0`` the independent samples' best lattice point and ``starts``
    (N, m, 4): several starts per sample (x, y, macro branch, micro branch) for refinement.
    """
    arm = ev.arm
    g = arm.reach_geometry
    N = len(P)
    R = g.micro_max
    W = math.ceil(2 * R / h) + 2
    anchors = np.floor((P - R) / h).astype(np.int64)  # (N, 2) lattice index of window (0, 0)
    use_e = costs.a2 != 0 and N > 1
    bands = _bands(P, h, band) if use_e else np.zeros(max(N - 1, 0), dtype=int)
    r = int(bands.max()) if bands.size else 0
    G0 = anchors.min(axis=0) - r
    GS = anchors.max(axis=0) + W + r - G0  # global lattice shape
    kw, wrapped = costs.kw, costs.wrapped
    offsets = [(ox, oy, 0, 0) for ox in range(-r, r + 1) for oy in range(-r, r + 1)]
    moves = offsets + list(_FLIPS) if use_e else []
    # --- the macro's joints on the global lattice (they depend on the lattice point only),
    # and its energy for every move, stored at the move's target point and macro branch
    gx = (G0[0] + np.arange(GS[0])) * h
    gy = (G0[1] + np.arange(GS[1])) * h
    GX, GY = np.meshgrid(gx, gy, indexing="ij")
    gpts = np.stack([GX.ravel(), GY.ravel()], axis=1)
    okM = (
        ev.macro_configurations(gpts, np.ones(len(gpts)))[1]
        | ev.macro_configurations(gpts, -np.ones(len(gpts)))[1]  # joint limits: per branch
    ).reshape(GS[0], GS[1])
    EM: list[np.ndarray] = []
    if use_e:
        qM = np.empty((2, 2, GS[0], GS[1]))  # (macro branch bit, joint, x, y)
        for b, sgn in enumerate((1, -1)):
            qb = ev.macro_configurations(gpts, np.full(len(gpts), sgn))[0]
            qM[b] = np.nan_to_num(qb).T.reshape(2, GS[0], GS[1])
        for ox, oy, fM, _ in moves:
            e = np.full((2, GS[0], GS[1]), np.inf)
            xs, ys = slice(max(0, ox), GS[0] + min(0, ox)), slice(max(0, oy), GS[1] + min(0, oy))
            xp, yp = slice(xs.start - ox, xs.stop - ox), slice(ys.start - oy, ys.stop - oy)
            src = qM[::-1] if fM else qM
            tot = np.zeros((2, xs.stop - xs.start, ys.stop - ys.start))
            for j in range(2):
                dd = qM[:, j, xs, ys] - src[:, j, xp, yp]
                if wrapped[j]:
                    _wrap(dd)
                tot += kw[j] * dd * dd
            e[:, xs, ys] = np.where(okM[xs, ys] & okM[xp, yp], tot, np.inf)
            EM.append(e[:, None])  # (2, 1, X, Y): broadcast over the micro branch
    # energy factors of the micro joints, with the angles held in turns (wrap = - rint)
    f2, f3 = kw[2] * _TWO_PI**2, kw[3] * _TWO_PI**2
    move_index = {m: i for i, m in enumerate(moves)}
    arg_t = np.int8 if len(moves) < 128 else np.int32
    ii = np.arange(W)
    combos = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])  # index 2 * macro bit + micro bit
    V_prev = y2_prev = y3_prev = None
    back: list[np.ndarray] = []
    starts: list[np.ndarray] = []
    n_states = n_moves = 0
    for k in range(N):
        p = P[k]
        ax, ay = anchors[k]
        X, Y = np.meshgrid((ax + ii) * h, (ay + ii) * h, indexing="ij")
        gsl = (slice(ax - G0[0], ax - G0[0] + W), slice(ay - G0[1], ay - G0[1] + W))
        rm = np.hypot(X - p[0], Y - p[1])
        legal = (rm <= g.micro_max + 1e-12) & (rm >= max(g.micro_min - 1e-12, 1e-9)) & okM[gsl]
        li = np.flatnonzero(legal.ravel())
        if li.size == 0:
            raise UnreachableError(
                f"path sample {k} at {p.tolist()} m has no division point on the {h:g} m "
                "lattice (its division region is thinner than the lattice: lower spacing)",
                point=p,
                index=k,
            )
        pts = np.stack([X.ravel()[li], Y.ravel()[li]], axis=1)
        ic, qs, ok = ev.branch_terms(p, pts)
        li, ic = li[ok], ic[..., ok]
        n_states += 4 * li.size
        c_flat = np.full((2, 2, W * W), np.inf)
        bad = np.isnan(ic)  # nan: joint limits
        if costs.floor is not None:  # the whole lattice of the region: its best Ic
            finite = ic[np.isfinite(ic)]
            bad |= ic < costs.set_floor(k, float(finite.max()) if finite.size else 0.0)
        c_flat[:, :, li] = np.where(bad, np.inf, -costs.w1[k] * ic)
        c = c_flat.reshape(2, 2, W, W)
        if not use_e:
            starts.append(_independent_starts(c, ax, ay, h, combos))
            continue
        y2f = np.full((2, 2, W * W), np.nan)
        y3f = np.full((1, 2, W * W), np.nan)
        y2f[:, :, li] = np.broadcast_to(qs[2], (2, 2, len(ok)))[..., ok] * _INV_TWO_PI
        y3f[:, :, li] = qs[3][..., ok] * _INV_TWO_PI  # the micro elbow: no macro dependence
        y2, y3 = y2f.reshape(2, 2, W, W), y3f.reshape(1, 2, W, W)
        if V_prev is None:
            V = c
        else:
            assert y2_prev is not None and y3_prev is not None  # set with V_prev
            best = np.full((2, 2, W, W), np.inf)
            arg = np.zeros((2, 2, W, W), dtype=arg_t)
            dk = anchors[k] - anchors[k - 1]
            wrap2 = bool(wrapped[2]) and _needs_wrap(y2, y2_prev)
            wrap3 = bool(wrapped[3]) and _needs_wrap(y3, y3_prev)
            z2, z3 = np.nan_to_num(y2), np.nan_to_num(y3)
            p2, p3 = np.nan_to_num(y2_prev), np.nan_to_num(y3_prev)
            b_k = int(bands[k - 1])
            for mv in [m for m in offsets if max(abs(m[0]), abs(m[1])) <= b_k] + list(_FLIPS):
                ox, oy, fM, fm = mv
                mi = move_index[mv]
                sx, sy = dk[0] - ox, dk[1] - oy  # source window index = target index + shift
                xa, xb = max(0, -sx), min(W, W - sx)
                ya, yb = max(0, -sy), min(W, W - sy)
                if xa >= xb or ya >= yb:
                    continue
                n_moves += 1
                cur = (slice(None), slice(None), slice(xa, xb), slice(ya, yb))
                prv = (slice(None), slice(None), slice(xa + sx, xb + sx), slice(ya + sy, yb + sy))
                gcur = (
                    slice(None),
                    slice(None),
                    slice(ax - G0[0] + xa, ax - G0[0] + xb),
                    slice(ay - G0[1] + ya, ay - G0[1] + yb),
                )
                flM = slice(None, None, -1) if fM else slice(None)
                flm = slice(None, None, -1) if fm else slice(None)
                d3 = z3[cur] - p3[:, flm][prv]
                if wrap3 or (fm and wrapped[3]):
                    d3 -= np.rint(d3)
                d3 *= d3
                d3 *= f3
                t = EM[mi][gcur] + d3  # (2, 2, ...)
                d2 = z2[cur] - p2[flM, flm][prv]
                if wrap2 or ((fM or fm) and wrapped[2]):
                    d2 -= np.rint(d2)
                d2 *= d2
                d2 *= f2
                d2 += t
                d2 += V_prev[flM, flm][prv]
                bv = best[cur]
                better = d2 < bv
                np.copyto(bv, d2, where=better)
                np.copyto(arg[cur], arg_t(mi), where=better)
            back.append(arg)
            V = best + c
        V_prev, y2_prev, y3_prev = V, y2, y3
    info: dict[str, Any] = {
        "lattice_spacing": h,
        "band": int(r) if use_e else None,
        "mean_band": float(bands.mean()) if use_e else None,
        "window": W,
        "states": n_states,
        "transition_blocks": n_moves,
    }
    if not use_e:
        st = np.stack(starts)  # (N, m, 4): x, y, macro branch, micro branch
        return st[:, 0, :2], st[:, 0, 2:].astype(int), info, st
    if V_prev is None:
        raise InternalError("lattice DP without states")
    if not np.isfinite(V_prev).any():
        raise InputError(
            f"no lattice path follows the path within band = {r} cells of {h:g} m per sample "
            "(the path moves too far between samples): raise band"
        )
    info["lattice_total"] = float(V_prev.min())

    def backtrack(state: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        states = [state]
        for k in range(N - 1, 0, -1):
            bM, bm, i, j = states[-1]
            ox, oy, fM, fm = moves[int(back[k - 1][bM, bm, i, j])]
            dk = anchors[k] - anchors[k - 1]
            states.append((bM ^ fM, bm ^ fm, i + dk[0] - ox, j + dk[1] - oy))
        states.reverse()
        S = np.array(states, dtype=np.int64)
        return (anchors + S[:, 2:]) * h, np.stack([1 - 2 * S[:, 0], 1 - 2 * S[:, 1]], axis=1)

    # the best lattice path, then the best one ending in each other branch combination
    flat = V_prev.reshape(4, -1)
    ends = np.argmin(flat, axis=1)
    vals = flat[np.arange(4), ends]
    alternatives = []
    for b in np.argsort(vals, kind="stable"):
        if np.isfinite(vals[b]):
            ei, ej = np.unravel_index(int(ends[b]), (W, W))
            Xb, Bb = backtrack((int(b) >> 1, int(b) & 1, int(ei), int(ej)))
            alternatives.append((float(vals[b]), Xb, Bb))
    info["alternatives"] = alternatives
    return alternatives[0][1], alternatives[0][2], info, None


def _independent_starts(
    c: np.ndarray, ax: int, ay: int, h: float, combos: np.ndarray, per_branch: int = 2
) -> np.ndarray:
    """The ``per_branch`` best lattice local minima of each branch (rows x, y, bM, bm), best
    overall first; padded by repeating the best."""
    cc = c.reshape(4, *c.shape[2:])
    W = cc.shape[1]
    pad = np.pad(cc, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    loc = np.isfinite(cc)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                loc &= cc <= pad[:, 1 + dx : 1 + dx + W, 1 + dy : 1 + dy + W]
    rows = []
    for b in range(4):
        idx = np.flatnonzero(loc[b].ravel())
        if idx.size == 0:
            fin = np.flatnonzero(np.isfinite(cc[b].ravel()))
            idx = fin[np.argsort(cc[b].ravel()[fin], kind="stable")[:1]]
        vals = cc[b].ravel()[idx]
        for i in idx[np.argsort(vals, kind="stable")[:per_branch]]:
            rows.append((cc[b].ravel()[i], (ax + i // W) * h, (ay + i % W) * h, *combos[b]))
    rows.sort(key=lambda t: t[0])
    out = np.array([t[1:] for t in rows], dtype=float)
    n = 4 * per_branch
    if len(out) < n:
        out = np.concatenate([out, np.repeat(out[:1], n - len(out), axis=0)])
    return out


# ---------------------------------------------------------------------------------------------
# stage 1, general: the per-sample GA's populations as candidate sets, DP over them


def _candidate_dp(
    ev: Evaluator,
    P: np.ndarray,
    costs: _Costs,
    a1: float,
    a2: float,
    lam: float,
    bits: int,
    rng: np.random.Generator,
    ga: GAOptions,
    first: GAOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any], list[tuple[np.ndarray, ...]]]:
    """Warm-started per-sample GA (as :func:`mmm.plan` chains it), then DP over the distinct
    genomes of each final population with exact transitions."""
    arm = ev.arm
    N = len(P)
    prev: Previous | None = None
    last: tuple[np.ndarray, tuple[int, int]] | None = None
    sets: list[tuple[np.ndarray, ...]] = []
    greedy_total = 0.0
    evaluations = 0
    cell = 0.0
    for k, p in enumerate(P):
        region = division_region(arm, p, bits)
        cell = region.cell_size
        w1, w2 = (1.0, 0.0) if k == 0 else (a1, a2)
        fit = ev.fitness_function(region, prev, w1, w2, lam)
        warm = None if last is None else warm_genome(region, *last)
        res = run_ga(fit, region, first if k == 0 else ga, rng, warm=warm)
        evaluations += res.evaluations
        genomes = np.unique(np.append(res.population, res.genome))
        pts = region.division_points(genomes)
        brs = region.branches_of(genomes).reshape(-1, 2)
        q, ic, ok = ev.candidates(p, pts, brs, None if prev is None else prev.q)
        best = int(np.flatnonzero(genomes == res.genome)[0])
        if not ok.any():
            raise UnreachableError(
                f"path sample {k} (of {N}) at {np.round(p, 4).tolist()} m: the search found "
                "no feasible division point in its region (inverse kinematics within the joint "
                "limits): the point is within the arm's reach by distance but not, it seems, by "
                "its joint limits; move the path away from there or widen the limits",
                point=p,
                index=k,
            )
        if not ok[best]:
            raise InternalError(f"sample {k}: the GA's best candidate is infeasible")
        greedy_total += res.fitness
        if costs.floor is not None:  # the best Ic the GA's population found
            fl = costs.set_floor(k, float(np.max(ic[ok])))
            ok = ok & (ic >= fl)
        keep = np.flatnonzero(ok)
        sets.append((pts[keep], brs[keep], q[keep], ic[keep]))
        bp, bb = pts[best], (int(brs[best, 0]), int(brs[best, 1]))
        prev = ev.commit(p, bp, bb, prev)
        last = (bp, bb)
    # DP over the candidate sets
    V = -costs.w1[0] * sets[0][3]
    back: list[np.ndarray] = []
    for k in range(1, N):
        E = costs.energy(sets[k][2][None, :, :], sets[k - 1][2][:, None, :])
        T = V[:, None] + E
        a = np.argmin(T, axis=0)
        back.append(a)
        V = T[a, np.arange(T.shape[1])] - costs.w1[k] * sets[k][3]
    s = int(np.argmin(V))
    chosen = [s]
    for k in range(N - 1, 0, -1):
        s = int(back[k - 1][s])
        chosen.append(s)
    chosen.reverse()
    X = np.array([sets[k][0][i] for k, i in enumerate(chosen)])
    B = np.array([sets[k][1][i] for k, i in enumerate(chosen)])
    Q = np.array([sets[k][2][i] for k, i in enumerate(chosen)])
    info = {
        "candidates": int(sum(len(s_[0]) for s_ in sets)),
        "candidate_total": float(V.min()),
        "greedy_total": greedy_total,
        "ga_evaluations": evaluations,
        "cell_size": cell,
    }
    return X, B, Q, info, sets


# ---------------------------------------------------------------------------------------------
# stage 2: continuous refinement


def _candidates(
    ev: Evaluator,
    P: np.ndarray,
    pts: np.ndarray,
    brs: np.ndarray,
    seeds: np.ndarray | None,
    floor: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``ev.candidates``; with ``floor`` (the floor of each row's sample, (n,)), candidates
    below it count as infeasible (``ok`` False; a ``nan`` Ic fails too)."""
    seed = None if isinstance(ev, PlanarEvaluator) else seeds
    q, ic, ok = ev.candidates(P, pts, brs, seed)
    if floor is not None:
        ok = ok & (ic >= floor)
    return q, ic, ok


def _independent_refine(
    ev: Evaluator,
    P: np.ndarray,
    starts: np.ndarray,
    seeds: np.ndarray | None,
    costs: _Costs,
    h0: float,
    min_step: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """a2 = 0: every sample alone from several starts (N, m, rows x.., bM, bm; IK seeds
    (N, m, n_joints) or ``None``), one batched pattern search for all; the best start of each
    sample wins.  Returns (X, B, chosen flat start rows, polls, evaluations)."""
    N, m, cols = starts.shape
    d = cols - 2
    flat = starts.reshape(N * m, cols)
    X0, B0 = flat[:, :d], flat[:, d:].astype(int)
    sample = np.repeat(np.arange(N), m)
    seed_rows = None if seeds is None else seeds.reshape(N * m, -1)

    def objective(idx: np.ndarray, cand: np.ndarray) -> np.ndarray:
        a, S, _ = cand.shape
        rows = np.repeat(idx, S)
        sd = None if seed_rows is None else seed_rows[rows]
        _, ic, ok = _candidates(
            ev, P[sample[rows]], cand.reshape(a * S, d), B0[rows], sd, costs.floors(sample[rows])
        )
        f = np.where(ok, -costs.w1[sample[rows]] * np.nan_to_num(ic), np.inf)
        return f.reshape(a, S)

    res = pattern_search(objective, X0, h0, min_step=min_step)
    vals = res.values.reshape(N, m)
    rows = np.arange(N) * m + np.argmin(vals, axis=1)
    return res.points[rows], B0[rows], rows, res.polls, res.evaluations


def _idp(
    ev: Evaluator,
    P: np.ndarray,
    X: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray | None,
    costs: _Costs,
    h0: float,
    h_min: float,
    max_passes: int,
    radius: int | None = None,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, float, dict[str, int]]:
    """Iterated DP on shrinking local stencils (module docstring) for A chains at once.

    ``X`` (A, N, d), ``B`` (A, N, 2), ``Q`` (A, N, n) IK seeds or ``None`` (closed form).  At
    each step ``h`` (from ``h0``, halved while ``h >= h_min``) every still improving chain is
    polled: its best path through the product of its samples' stencils, found by DP, replaces
    it when strictly better; a chain stops improving at a step when its current path is the
    best one there (or after ``max_passes`` passes).  Returns ``(X, Q, totals (A,), h, info)``
    with ``h`` the first step not run.
    """
    A, N, d = X.shape
    X = X.copy()
    Q = None if Q is None else Q.copy()
    pair = costs.smoothness > 0 and N > 2
    if pair:
        K = stencil(d, 1) if d == 2 else np.concatenate([np.eye(d), -np.eye(d)])
    else:
        K = stencil(d, radius)
    K = np.concatenate([np.zeros((1, d)), K])  # index 0: stay
    S = len(K)
    if pair:
        M = K[:, None, None, :] - 2 * K[None, :, None, :] + K[None, None, :, :]
        MM = np.einsum("abci,abci->abc", M, M)
    w1 = np.repeat(costs.w1, S)
    floor = costs.floors()  # set by the discrete stage: fixed during the refinement
    floor_rows = None if floor is None else np.repeat(floor, S)
    totals = np.full(A, np.inf)
    passes = evaluations = 0
    h = h0
    while h >= h_min:
        active = np.arange(A)
        level_passes = 0
        while active.size and level_passes < max_passes:
            a_n = active.size
            cand = X[active, :, None, :] + h * K  # (a, N, S, d)
            rows = a_n * N * S
            dp = P.shape[1]
            Pr = np.broadcast_to(P[None, :, None, :], (a_n, N, S, dp)).reshape(rows, dp)
            Br = np.broadcast_to(B[active][:, :, None, :], (a_n, N, S, 2)).reshape(rows, 2)
            seeds = None
            if Q is not None:
                nq = Q.shape[-1]
                seeds = np.broadcast_to(Q[active][:, :, None, :], (a_n, N, S, nq)).reshape(rows, nq)
            fl = None if floor_rows is None else np.tile(floor_rows, a_n)
            q, ic, ok = _candidates(ev, Pr, cand.reshape(rows, d), Br, seeds, fl)
            evaluations += rows
            passes += 1
            level_passes += 1
            n = q.shape[1]
            c = np.where(ok, -np.tile(w1, a_n) * np.nan_to_num(ic), np.inf).reshape(a_n, N, S)
            q = np.nan_to_num(q).reshape(a_n, N, S, n)
            if costs.a2 != 0 and N > 1:
                y = q * _INV_TWO_PI
                E = costs.energy_turns(
                    y[:, 1:, None, :, :], y[:, :-1, :, None, :]
                )  # (a, N-1, src, tgt)
            else:
                E = np.zeros((a_n, max(N - 1, 0), S, S))
            centre = c[:, :, 0].sum(axis=1) + E[:, :, 0, 0].sum(axis=1)
            if pair:
                D2 = X[active, :-2] - 2 * X[active, 1:-1] + X[active, 2:]  # (a, N-2, d)
                centre = centre + costs.smoothness * np.einsum("akd,akd->a", D2, D2)
                V = c[:, 0, :, None] + E[:, 0] + c[:, 1, None, :]  # (a, s_0, s_1)
                back = np.empty((N - 2, a_n, S, S), dtype=np.int64)
                for k in range(2, N):
                    sd = D2[:, k - 2]  # (a, d)
                    SD = np.tensordot(sd, M, axes=([1], [3]))  # (a, s_k-2, s_k-1, s_k)
                    SD *= 2 * h
                    SD += (h * h) * MM
                    SD += np.einsum("ad,ad->a", sd, sd)[:, None, None, None]
                    T = V[:, :, :, None] + costs.smoothness * SD  # (a, s_k-2, s_k-1, s_k)
                    arg = np.argmin(T, axis=1)  # (a, s_k-1, s_k)
                    back[k - 2] = arg
                    V = np.take_along_axis(T, arg[:, None], axis=1)[:, 0] + E[:, k - 1]
                    V += c[:, k, None, :]
                best = V.reshape(a_n, -1).min(axis=1)
            else:
                V = c[:, 0]  # (a, S)
                back = np.empty((max(N - 1, 0), a_n, S), dtype=np.int64)
                for k in range(1, N):
                    T = V[:, :, None] + E[:, k - 1]  # (a, src, tgt)
                    arg = np.argmin(T, axis=1)
                    back[k - 1] = arg
                    V = np.take_along_axis(T, arg[:, None], axis=1)[:, 0] + c[:, k]
                best = V.min(axis=1)
            moved = best < centre - _REL_TOL * np.maximum(1.0, np.abs(centre))
            totals[active] = np.where(moved, best, centre)
            for ai in np.flatnonzero(moved):
                sel = np.empty(N, dtype=np.int64)
                if pair:
                    bi, ci = np.unravel_index(int(np.argmin(V[ai])), (S, S))
                    sel[N - 1], sel[N - 2] = ci, bi
                    for k in range(N - 1, 1, -1):
                        sel[k - 2] = back[k - 2][ai, sel[k - 1], sel[k]]
                else:
                    sel[N - 1] = int(np.argmin(V[ai]))
                    for k in range(N - 1, 0, -1):
                        sel[k - 1] = back[k - 1][ai, sel[k]]
                chain = active[ai]
                X[chain] = cand[ai, np.arange(N), sel]
                if Q is not None:
                    Q[chain] = q[ai, np.arange(N), sel]
            active = active[moved]
        h *= 0.5
    for a in np.flatnonzero(~np.isfinite(totals)):  # not polled (h0 < h_min) or infeasible
        totals[a] = _total(ev, P, X[a], B[a], None if Q is None else Q[a], costs)
    return X, Q, totals, h, {"passes": passes, "refine_evaluations": evaluations}


def _fd_offsets(d: int) -> np.ndarray:
    """Finite-difference stencil (F, d) in units of the step: the centre, +-e_i, then
    (+-e_i +- e_j) for i < j (the 3x3 stencil in 2-D)."""
    rows = [np.zeros(d)]
    eye = np.eye(d)
    for i in range(d):
        rows += [eye[i], -eye[i]]
    for i in range(d):
        for j in range(i + 1, d):
            rows += [eye[i] + eye[j], eye[i] - eye[j], -eye[i] + eye[j], -eye[i] - eye[j]]
    return np.array(rows)


def _lm(
    ev: Evaluator,
    P: np.ndarray,
    X: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray | None,
    costs: _Costs,
    delta: float = 1e-5,
    max_iter: int = 40,
    newton: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, float, dict[str, int]]:
    """Levenberg-Marquardt on the whole chain (module docstring).

    The energy's residuals are the wrapped joint differences ``sqrt(k) (q_t - q_t-1)``: their
    Gauss-Newton Hessian plus (``newton``) the residual-weighted curvature of the IK; ``-a1 Ic``
    by finite differences (its 2x2 / 3x3 Hessian clipped to positive semi-definite, since
    ``Ic`` has kinks); the smoothness term exactly.  Derivatives of ``q(p_M)`` and ``Ic(p_M)``
    come from one batched :meth:`~mmm.planner.objective.Evaluator.candidates` call on the
    difference stencil of step ``delta`` (m) around every sample; the Hessian is block
    tridiagonal (pentadiagonal with smoothness), so a step is one banded Cholesky solve.
    Marquardt damping; only strict decreases of the total are accepted.  A sample whose
    stencil leaves the feasible region (a reach boundary, a fold of the IK) is held fixed in
    that iteration.  Returns ``(X, Q, total, info)``."""
    N, d = X.shape
    X = X.copy()
    Q = None if Q is None else Q.copy()
    F = _fd_offsets(d)
    nF = len(F)
    sq_kw = np.sqrt(costs.kw)
    wrapped = costs.wrapped
    smooth_band = costs.smoothness > 0 and N > 2
    u = (3 if smooth_band else 2) * d - 1  # upper bandwidth
    nv = N * d
    mu = 1e-3
    iters = accepted = evaluations = 0

    f0, q0 = _total_and_q(ev, P, X, B, Q, costs)
    evaluations += N
    if q0 is None:
        return X, Q, f0, {"lm_iterations": 0, "lm_accepted": 0, "lm_evaluations": evaluations}
    while iters < max_iter:
        iters += 1
        cand = X[:, None, :] + delta * F[None]
        seeds = None if Q is None else np.repeat(Q, nF, axis=0)
        q, ic, ok = _candidates(
            ev, np.repeat(P, nF, axis=0), cand.reshape(-1, d), np.repeat(B, nF, axis=0), seeds
        )
        evaluations += N * nF
        frozen: np.ndarray = ~np.all(ok.reshape(N, nF), axis=1)
        c = (-np.repeat(costs.w1, nF) * np.nan_to_num(ic)).reshape(N, nF)
        q = np.nan_to_num(q).reshape(N, nF, -1)
        g = np.zeros((N, d))
        H = np.zeros((N, d, d))
        # -a1 Ic: central differences
        for i in range(d):
            cp, cm = c[:, 1 + 2 * i], c[:, 2 + 2 * i]
            g[:, i] = (cp - cm) / (2 * delta)
            H[:, i, i] = (cp - 2 * c[:, 0] + cm) / delta**2
        col = 1 + 2 * d
        for i in range(d):
            for j in range(i + 1, d):
                pp, pm, mp, mm = (c[:, col + t] for t in range(4))
                H[:, i, j] = H[:, j, i] = (pp - pm - mp + mm) / (4 * delta**2)
                col += 4
        w, v = np.linalg.eigh(H)
        H = np.einsum("kij,kj,klj->kil", v, np.maximum(w, 0.0), v)
        # energy: Gauss-Newton on r_t = sqrt(kw) wrap(q_t - q_t-1)
        off1 = np.zeros((max(N - 1, 0), d, d))
        if costs.a2 != 0 and N > 1:
            dq = np.stack([q[:, 1 + 2 * i] - q[:, 2 + 2 * i] for i in range(d)], axis=-1)
            dq[:, wrapped] = _wrap(dq[:, wrapped])
            Jq = dq / (2 * delta) * sq_kw[None, :, None]  # (N, n, d)
            r = q[1:, 0] - q[:-1, 0]
            r[:, wrapped] = _wrap(r[:, wrapped])
            r *= sq_kw
            Jc, Jp = Jq[1:], Jq[:-1]
            g[1:] += 2 * np.einsum("knd,kn->kd", Jc, r)
            g[:-1] -= 2 * np.einsum("knd,kn->kd", Jp, r)
            H[1:] += 2 * np.einsum("kni,knj->kij", Jc, Jc)
            H[:-1] += 2 * np.einsum("kni,knj->kij", Jp, Jp)
            off1 = -2 * np.einsum("kni,knj->kij", Jp, Jc)  # block (k, k + 1)
            if newton:
                # second-order terms: r_t . d2 q / dx2 (Newton, not only Gauss-Newton)
                Hq = np.zeros((N, q.shape[-1], d, d))
                for i in range(d):
                    t2 = q[:, 1 + 2 * i] + q[:, 2 + 2 * i] - 2 * q[:, 0]
                    Hq[:, :, i, i] = t2 / delta**2
                col = 1 + 2 * d
                for i in range(d):
                    for j in range(i + 1, d):
                        t2 = q[:, col] - q[:, col + 1] - q[:, col + 2] + q[:, col + 3]
                        Hq[:, :, i, j] = Hq[:, :, j, i] = t2 / (4 * delta**2)
                        col += 4
                Hq[:, wrapped] = np.where(np.abs(Hq[:, wrapped]) < 1e3 / delta, Hq[:, wrapped], 0)
                rs = r * sq_kw  # kw (q_t - q_t-1)
                H[1:] += 2 * np.einsum("kn,knij->kij", rs, Hq[1:])
                H[:-1] -= 2 * np.einsum("kn,knij->kij", rs, Hq[:-1])
        off2 = np.zeros((max(N - 2, 0), d, d))
        if costs.smoothness > 0 and N > 2:
            s2 = 2 * costs.smoothness
            D2 = np.diff(X, 2, axis=0)  # centred at k = 1 .. N - 2
            coef = (1.0, -2.0, 1.0)
            for a_, ca in enumerate(coef):
                g[a_ : a_ + N - 2] += s2 * ca * D2
                for b_, cb in enumerate(coef):
                    if b_ == a_:
                        H[a_ : a_ + N - 2] += s2 * ca * cb * np.eye(d)
                    elif b_ == a_ + 1:
                        off1[a_ : a_ + N - 2] += s2 * ca * cb * np.eye(d)
                    elif b_ == a_ + 2:
                        off2[a_ : a_ + N - 2] += s2 * ca * cb * np.eye(d)
        g[frozen] = 0.0
        if frozen.any():
            off1[frozen[:-1]] = 0.0
            off1[frozen[1:]] = 0.0
            if len(off2):
                off2[frozen[:-2]] = 0.0
                off2[frozen[2:]] = 0.0
        gv = g.ravel()
        if not np.isfinite(gv).all() or not np.isfinite(H).all():
            break
        # banded upper form: ab[u + i - j, j] = A[i, j], i <= j
        ab0 = np.zeros((u + 1, nv))
        idx = np.arange(N) * d
        for i in range(d):
            for j in range(i, d):
                ab0[u + i - j, idx + j] = H[:, i, j]
            for j in range(d):
                if len(off1):
                    ab0[u + i - (d + j), idx[:-1] + d + j] = off1[:, i, j]
                if smooth_band:
                    ab0[u + i - (2 * d + j), idx[:-2] + 2 * d + j] = off2[:, i, j]
        diag = ab0[u].copy()
        big = max(float(diag.max()), 1e-300)
        diag_frozen = np.repeat(frozen, d)
        improved = False
        while mu < 1e10:
            ab = ab0.copy()
            ab[u] = diag + mu * (diag + 1e-9 * big)
            ab[u, diag_frozen] = big * 1e6 + 1.0
            try:
                step = solveh_banded(ab, -gv, check_finite=False)
            except np.linalg.LinAlgError:
                mu *= 4
                continue
            Xn = X + step.reshape(N, d)
            fn, qn = _total_and_q(ev, P, Xn, B, Q, costs)
            evaluations += N
            if fn < f0 - _REL_TOL * max(1.0, abs(f0)):
                rel = (f0 - fn) / max(1.0, abs(f0))
                X, f0 = Xn, fn
                if Q is not None:
                    Q = qn
                mu = max(mu / 3, 1e-12)
                improved = True
                accepted += 1
                break
            mu *= 4
        if not improved or rel < 1e-12:
            break
    return (
        X,
        Q,
        f0,
        {"lm_iterations": iters, "lm_accepted": accepted, "lm_evaluations": evaluations},
    )


def _refine_chain(
    ev: Evaluator,
    P: np.ndarray,
    X: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray | None,
    alternatives: list[tuple[float, np.ndarray, np.ndarray]],
    costs: _Costs,
    h0: float,
    race: float,
    min_step: float,
    max_passes: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, Any]]:
    """Stage 2 (module docstring): race the alternatives (iterated DP on 3x3 stencils down
    to ``race``, then Levenberg-Marquardt), keep the best, then iterated DP down to
    ``min_step``, Levenberg-Marquardt, and a last iterated DP at the finest steps (so the
    result is stationary for joint stencil moves there).  Every stage only accepts strict
    decreases of the total."""
    info: dict[str, Any] = {}
    passes = evaluations = lm_iter = 0
    h_next = h0
    if len(alternatives) > 1:
        XA = np.stack([x for _, x, _ in alternatives])
        BA = np.stack([b for _, _, b in alternatives])
        XA, _, totA, h_next, ri = _idp(ev, P, XA, BA, None, costs, h0, race, 4, radius=1)
        passes += ri["passes"]
        evaluations += ri["refine_evaluations"]
        for a in range(len(XA)):
            XA[a], _, totA[a], li = _lm(ev, P, XA[a], BA[a], None, costs)
            lm_iter += li["lm_iterations"]
            evaluations += li["lm_evaluations"]
        win = int(np.argmin(totA))
        X, B = XA[win], BA[win]
        info["race_totals"] = totA.tolist()
        info["race_winner"] = win
    B = np.asarray(B)
    Xa, Qa, _, _, ri = _idp(
        ev, P, X[None], B[None], None if Q is None else Q[None], costs, h_next, min_step,
        max_passes, radius=1,
    )  # fmt: skip
    passes += ri["passes"]
    evaluations += ri["refine_evaluations"]
    X, Q = Xa[0], None if Qa is None else Qa[0]
    X, Q, _, li = _lm(ev, P, X, B, Q, costs, max_iter=100)
    lm_iter += li["lm_iterations"]
    evaluations += li["lm_evaluations"]
    last = max(min_step, min(h_next, 16 * min_step))
    Xa, Qa, _, _, ri = _idp(
        ev, P, X[None], B[None], None if Q is None else Q[None], costs, last, min_step,
        max_passes, radius=1,
    )  # fmt: skip
    passes += ri["passes"]
    evaluations += ri["refine_evaluations"]
    X, Q = Xa[0], None if Qa is None else Qa[0]
    info.update({"passes": passes, "lm_iterations": lm_iter, "refine_evaluations": evaluations})
    return X, B, Q, info


def optimize_path(
    evaluator: Evaluator,
    path_points: ArrayLike,
    a1: float,
    a2: float,
    lam: float,
    bits: int,
    rng: np.random.Generator,
    *,
    smoothness: float = 0.0,
    spacing: float = 0.01,
    band: int | None = None,
    refine: bool = True,
    min_step: float = MIN_STEP,
    max_passes: int = 8,
    race_step: float | None = None,
    ga_options: GAOptions | None = None,
    first_population: int | None = None,
    min_compensability: float = DEFAULT_MIN_COMPENSABILITY,
) -> PathSolution:
    """Minimise the path's total objective jointly over all samples (module docstring).

    ``J = sum_k G_k + smoothness * sum_k |p_M,k-1 - 2 p_M,k + p_M,k+1|^2`` with ``G_0 = -Ic_0``
    and ``G_k = a2 Ie(q_k, q_k-1) - a1 Ic_k`` (eqs. 32-34): a global discrete solve by dynamic
    programming (closed-form planar arms: a world-aligned lattice; other arms: the per-sample
    GA's populations), then iterated-DP refinement on shrinking stencils.

    Args:
        evaluator: the objective's evaluator for the arm (``PlanarEvaluator``: lattice DP;
            any other, e.g. ``GeneralEvaluator``: candidate-set DP); it must provide
            :meth:`~mmm.planner.objective.Evaluator.candidates`.
        path_points: task points (N, task_dim), m, each within reach (a pose evaluator:
            pose task points (N, 12), :meth:`~mmm.planner.pose_evaluator.PoseEvaluator.\
task_points`).
        a1: weight of ``Ic`` (eq. 32), finite, >= 0 (the first sample uses 1).
        a2: weight of ``Ie`` (eq. 33), finite, >= 0 (not both 0).
        lam: energy scale ``lam`` of ``Ie``, finite, > 0.
        bits: cell bits per coordinate of the division regions of the per-sample GA
            (general evaluator; unused by the lattice DP).
        rng: the random generator (the GA's draws; the lattice DP draws none).
        smoothness: weight of the squared second differences of the division point, m^-2
            (objective per m^2), >= 0.  The discrete stage ignores it; the refinement
            includes it exactly.
        spacing: lattice spacing of the planar DP, m.
        band: largest lattice offset per axis between consecutive samples, cells (default:
            per transition, the tip's per-axis step in cells rounded up, at least 1).
        refine: run the continuous refinement.
        min_step: last step of the refinement, m.
        max_passes: refinement passes per step size before the step is halved anyway.
        race_step: the lattice DP's best path ending in each branch combination is refined
            down to this step (m; default spacing / 16), and only the best of them further.
        ga_options: GA settings of the general stage (default ``GAOptions()``).
        first_population: population of the cold-started first sample's GA (default
            ``max(384, population)``, as :func:`mmm.plan`).
        min_compensability: the compensability floor (:mod:`mmm.planner.floor`): each
            sample's ``Ic`` at least this fraction of the best ``Ic`` among the candidates the
            discrete stage evaluated there, in [0, 1); 0: no floor.

    Returns:
        The :class:`PathSolution`.

    Raises:
        InputError: malformed arguments, or no lattice path within ``band``.
        UnreachableError: a path sample is out of reach (or its region thinner than the
            lattice).
        InternalError: the result leaves the tip off the path or the division point off
            ``q``'s (a bug).
    """
    P, a1, a2, lam, smooth = _check(
        evaluator, path_points, a1, a2, lam, bits, smoothness, spacing, band, min_step, max_passes
    )
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    arm = evaluator.arm
    N = len(P)
    rho = check_min_compensability(min_compensability)
    costs = _Costs.of(arm, P, a1, a2, lam, smooth, rho)
    t0 = time.process_time()
    diag: dict[str, Any] = {"samples": N, "a1": a1, "a2": a2, "lam": lam, "smoothness": smooth}
    diag["min_compensability"] = rho
    Q: np.ndarray | None = None
    starts: np.ndarray | None = None
    start_seeds: np.ndarray | None = None
    alternatives: list[tuple[float, np.ndarray, np.ndarray]] = []
    if isinstance(evaluator, PlanarEvaluator):
        h = float(spacing)
        X, B, info, starts = _lattice_dp(evaluator, P, costs, h, band)
        alternatives = info.pop("alternatives", [])
        diag["method"] = "lattice-dp" if starts is None else "independent-lattice"
        if alternatives:
            info["discrete_total"] = alternatives[0][0]
        h0 = h / 2
        race = h / 16 if race_step is None else float(race_step)
    else:
        ga = ga_options if ga_options is not None else GAOptions()
        fp = max(384, ga.population) if first_population is None else int(first_population)
        first = GAOptions(**{**ga.__dict__, "population": fp})
        X, B, Q, info, sets = _candidate_dp(evaluator, P, costs, a1, a2, lam, bits, rng, ga, first)
        diag["method"] = "candidate-dp"
        info["discrete_total"] = info["candidate_total"]
        h0 = info["cell_size"] / 2
        race = h0
        if a2 == 0 or N == 1:
            starts, start_seeds = _set_starts(sets)
    diag.update(info)
    t1 = time.process_time()
    diag["cpu_discrete_s"] = t1 - t0
    if refine:
        if starts is not None:
            X, B, chosen, polls, ev_n = _independent_refine(
                evaluator, P, starts, start_seeds, costs, h0, min_step
            )
            diag["independent_polls"] = polls
            diag["independent_evaluations"] = ev_n
            if start_seeds is not None:
                Q = start_seeds.reshape(-1, start_seeds.shape[-1])[chosen]
                Q = _candidates(evaluator, P, X, B, Q)[0]
        if (a2 != 0 and N > 1) or (smooth > 0 and N > 2):
            X, B, Q, rinfo = _refine_chain(
                evaluator, P, X, B, Q, alternatives, costs, h0, race, min_step, max_passes
            )
            diag.update(rinfo)
    t2 = time.process_time()
    diag["cpu_refine_s"] = t2 - t1
    q, ic, ok = _candidates(evaluator, P, X, B, Q, costs.floors())
    if costs.floor is not None:
        diag["floors"] = costs.floor.tolist()  # each sample's Ic floor
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise InternalError(
            f"sample {i}: the optimised division point {X[i].tolist()} is infeasible"
        )
    return _solution(arm, P, X, B, q, ic, costs, diag)


def _set_starts(
    sets: list[tuple[np.ndarray, ...]], per_sample: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Independent samples' starts from candidate sets: the best candidate (largest ``Ic``)
    of every branch combination present, best first, padded to ``per_sample``."""
    rows, seed_rows = [], []
    for pts, brs, qs, ic in sets:
        order = np.argsort(-ic, kind="stable")
        pick: list[int] = []
        for b in np.unique(brs, axis=0):
            sel = order[np.all(brs[order] == b, axis=1)]
            pick.append(int(sel[0]))
        pick.sort(key=lambda i: -ic[i])
        pick = (pick * per_sample)[:per_sample]
        rows.append(np.concatenate([pts[pick], brs[pick]], axis=1))
        seed_rows.append(qs[pick])
    return np.stack(rows), np.stack(seed_rows)


def _total(
    ev: Evaluator, P: np.ndarray, X: np.ndarray, B: np.ndarray, Q: np.ndarray | None, c: _Costs
) -> float:
    """J of a chain (``+inf`` when a sample is infeasible)."""
    return _total_and_q(ev, P, X, B, Q, c)[0]


def _total_and_q(
    ev: Evaluator, P: np.ndarray, X: np.ndarray, B: np.ndarray, Q: np.ndarray | None, c: _Costs
) -> tuple[float, np.ndarray | None]:
    """J of a chain and its configurations (``(inf, None)`` when a sample is infeasible)."""
    q, ic, ok = _candidates(ev, P, X, B, Q, c.floors())
    if not ok.all():
        return float("inf"), None
    tot = float(-(c.w1 * ic).sum())
    if len(P) > 1 and c.a2 != 0:
        tot += float(c.energy(q[1:], q[:-1]).sum())
    if c.smoothness and len(P) > 2:
        D2 = np.diff(X, 2, axis=0)
        tot += c.smoothness * float(np.sum(D2 * D2))
    return tot, q


def _orientation_error(arm: Arm, q: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Tip orientation error (N,) rad of ``q`` against pose task points ``P`` (N, 12)."""
    from ..kinematics.pose_batch import batch_orientation_error, unpack_pose_points

    return batch_orientation_error(arm, q, unpack_pose_points(P)[1])


def _solution(
    arm: Arm,
    P: np.ndarray,
    X: np.ndarray,
    B: np.ndarray,
    q: np.ndarray,
    ic: np.ndarray,
    costs: _Costs,
    diag: dict[str, Any],
) -> PathSolution:
    """Verify the kinematics against :attr:`mmm.Arm.batch`, unwrap, assemble."""
    batch = arm.batch
    err = np.linalg.norm(batch.tip(q) - P[:, : arm.task_dim], axis=1)
    if P.shape[1] > arm.task_dim:  # pose task points: the orientations too
        err = np.maximum(err, _orientation_error(arm, q, P))
    derr = np.linalg.norm(batch.division_point(q) - X, axis=1)
    if err.max() > 1e-6 or derr.max() > 1e-6:
        i = int(np.argmax(np.maximum(err, derr)))
        raise InternalError(
            f"optimised sample {i}: tip {err[i]:.3g} m off the path, division point "
            f"{derr[i]:.3g} m off q's"
        )
    q = q.copy()
    if costs.wrapped.any() and len(q) > 1:
        q[:, costs.wrapped] = np.unwrap(q[:, costs.wrapped], axis=0)
    N = len(P)
    ie = np.zeros(N)
    if N > 1:
        dq = arm.joint_difference(q[1:], q[:-1])
        ie[1:] = costs.lam * (dq * dq) @ arm.weights
    G = costs.a2 * ie - costs.w1 * ic
    G[0] = -ic[0]
    rough = float(np.sum(np.diff(X, 2, axis=0) ** 2)) if N > 2 else 0.0
    total = float(G.sum() + costs.smoothness * rough)
    diag["total"] = total
    return PathSolution(
        division_points=X.copy(),
        branches=np.asarray(B, dtype=int).copy(),
        q=q,
        objective=G,
        compensability=ic.copy(),
        energy=ie,
        roughness=rough,
        smoothness=costs.smoothness,
        total=total,
        diagnostics=diag,
    )
