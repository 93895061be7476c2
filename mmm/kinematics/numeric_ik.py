"""Numeric inverse kinematics of one sub-arm without a closed form (spatial arms, eqs. 17-18).

A sub-arm (the macro, which places the division point ``p_M``, or the micro, which then puts the
tip on ``p``) with as many joints as task dimensions has finitely many IK solutions.  They are
found by Levenberg-Marquardt (damped least squares) on a batched copy of the Pinocchio chain,
run from a fixed, deterministic set of seeds (plus the caller's ``q_seed``), with joint limits
enforced by projection; converged results that differ by more than ``1e-6`` rad are distinct
solutions.

Branches of a numeric sub-arm.  The branch of a solution is its *aspect*: the sign of the
determinant of the sub-arm's square task Jacobian (``+1`` or ``-1``; ``+1`` on an exact
singularity).  A solution can only change aspect through a singularity, so the aspect is the
spatial analogue of the planar 2R elbow sign (for a planar 2R sub-arm with axes along the plane
normal, ``det J = a b sin(gamma)``: the same sign as the closed-form branch).  Each aspect of a
spatial 3R arm holds up to two solutions (e.g. shoulder front/back combined with elbow
up/down); :func:`solve_sub_arm` returns the one closest to ``q_seed`` in the eq. (33) metric
``sum k_i (q_i - q_seed_i)^2`` (wrapped for continuous joints), so that a path planned sample by
sample stays on one continuous solution.  :func:`sub_arm_solutions` returns them all.

Everything is batched over leading axes (the planner evaluates a population at once).  The
chain model is exact rigid kinematics of the Pinocchio model (tests compare it with
``pinocchio.framesForwardKinematics`` and frame Jacobians).
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, UnreachableError
from ..linalg import wrap_angle
from .redundant_ik import is_redundant, solve_redundant
from .ypp_ik import YPPStructure, ypp_solutions, ypp_structure

if TYPE_CHECKING:
    from .arm import Arm

__all__ = [
    "BatchIK",
    "SubArmSolutions",
    "aspect",
    "batch_split_ik",
    "default_seeds",
    "self_motion_seeds",
    "solve_sub_arm",
    "sub_arm_solutions",
]

_CONVERGED = 1e-12  # m: a converged sub-arm solution
_DISTINCT = 1e-6  # rad: two solutions closer than this are the same
_MAX_STEP = 0.5  # rad (or m): largest joint change of one Levenberg-Marquardt step
_REDUNDANT_COARSE = 16  # seeds of a redundant sub-arm's "coarse" search (besides q_seed)


def _indices(arm: Arm, which: str) -> np.ndarray:
    if which not in ("macro", "micro"):
        raise InputError(f"which = {which!r}; valid: ['macro', 'micro']")
    return arm.macro_idx if which == "macro" else arm.micro_idx


_STRUCTURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _structure(arm: Arm, which: str) -> YPPStructure | None:
    """The closed-form structure of a sub-arm (cached per arm), ``None`` without one."""
    cache = _STRUCTURES.setdefault(arm, {})
    if which not in cache:
        cache[which] = ypp_structure(arm, which)
    return cache[which]


def default_seeds(arm: Arm, which: str, per_joint: int | None = None) -> np.ndarray:
    """The fixed seed set of a sub-arm, shape (S, n_sub) (rad or m).

    A grid of ``g`` values per joint (``g = per_joint``, default 5 for up to 3 joints and 4 for
    4 joints): the centres of ``g`` equal parts of the joint range, ``[-pi, pi]`` for unbounded
    revolute joints and ``[-0.2, 0.2]`` m for unbounded prismatic ones.  Larger sub-arms use 128
    Halton points.

    Args:
        arm: the arm.
        which: ``"macro"`` or ``"micro"``.
        per_joint: grid values per joint (sub-arms of up to 4 joints); ``None``: the default.

    Returns:
        The seeds, shape (S, n_sub): ``S = g ** n_sub`` for a grid, 128 otherwise; rad (m for
        prismatic joints).

    Raises:
        InputError: ``which`` is neither ``"macro"`` nor ``"micro"``.
    """
    idx = _indices(arm, which)
    g = per_joint if per_joint is not None else (5 if len(idx) <= 3 else 4)
    ranges = []
    for k in idx:
        lo, hi = arm.lower[k], arm.upper[k]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            lo, hi = (-0.2, 0.2) if arm.joints[k].kind == "prismatic" else (-np.pi, np.pi)
        ranges.append((lo, hi))
    if len(idx) <= 4:
        axes = [lo + (np.arange(g) + 0.5) / g * (hi - lo) for lo, hi in ranges]
        return np.array(list(itertools.product(*axes)), dtype=float)
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37]
    out = np.empty((128, len(idx)))
    for c, (lo, hi) in enumerate(ranges):
        b = primes[c % len(primes)]
        for i in range(128):
            f, r, n = 1.0, 0.0, i + 1
            while n:
                f /= b
                r += f * (n % b)
                n //= b
            out[i, c] = lo + r * (hi - lo)
    return out


def self_motion_seeds(arm: Arm, count: int = 16) -> np.ndarray:
    """Starting configurations that sample the self-motion of an arm's redundant sub-arms.

    The planner's cold first sample has no previous configuration to stay close to, so the
    self-motion is free there: :class:`~mmm.planner.general_evaluator.GeneralEvaluator` solves
    each candidate from each of these seeds (each its own reference) and keeps the one of
    largest compensability (docs/redundancy.md, "What the planner searches").  Row 0 is the
    neutral configuration; the others put the first ``count`` points of the redundant
    sub-arms' deterministic seed set (:func:`default_seeds`) on
    their joints (zeros elsewhere).

    Args:
        arm: the arm.
        count: seeds besides the neutral one.

    Returns:
        Joint vectors (1 + count, n_joints), rad (m for prismatic joints); one row (the
        neutral configuration) for an arm without a redundant sub-arm.
    """
    out = np.zeros((1 + count, arm.n_joints))
    redundant = [w for w in ("macro", "micro") if is_redundant(arm, w)]
    if not redundant:
        return out[:1]
    for which in redundant:
        idx = arm.macro_idx if which == "macro" else arm.micro_idx
        seeds = default_seeds(arm, which)
        out[1:, idx] = seeds[np.arange(count) % len(seeds)]
    return out


def _project(arm: Arm, q: np.ndarray, idx: np.ndarray) -> np.ndarray:
    lo, hi = arm.lower[idx], arm.upper[idx]
    sub = np.clip(q[..., idx], lo, hi)
    q = q.copy()
    q[..., idx] = sub
    return q


def _solve_batch(
    arm: Arm, q: np.ndarray, idx: np.ndarray, which: str, target: ArrayLike, iters: int = 60
) -> tuple[np.ndarray, np.ndarray]:
    """Projected Levenberg-Marquardt on rows of ``q`` (B, nq); returns (q, error norm).

    Each iteration only touches the rows still active (not converged to ``_CONVERGED``, not stalled).
    """
    ch = arm.serial_chain
    q = _project(arm, np.array(q, dtype=float), idx)
    target = np.broadcast_to(np.asarray(target, dtype=float), (len(q), ch.task_dim))
    Rb, ob = ch.base(q, which)  # the other sub-arm does not move
    x, J = ch.end_and_jacobian(q, which, (Rb, ob))
    err = target - x
    e2 = np.sum(err**2, axis=-1)
    mu = np.full(q.shape[0], 1e-3)
    slow = np.zeros(q.shape[0], dtype=int)  # consecutive iterations with < 10 % progress
    n = len(idx)
    eye = np.eye(n)
    for _ in range(iters):
        # stalled rows (mu at its cap, or stuck in a local minimum of the error) stop
        act = np.flatnonzero((e2 > _CONVERGED**2) & (mu < 1e6) & (slow < 6))
        if act.size == 0:
            break
        qa, ea, Ja = q[act], err[act], J[act]
        JT = np.swapaxes(Ja, -1, -2)
        scale = np.einsum("bij,bij->b", Ja, Ja) / n
        A = JT @ Ja + (mu[act] * np.maximum(scale, 1e-12))[:, None, None] * eye
        dq = np.linalg.solve(A, JT @ ea[..., None])[..., 0]
        big = np.max(np.abs(dq), axis=-1, keepdims=True)
        dq = dq * np.minimum(1.0, _MAX_STEP / np.maximum(big, 1e-300))
        q_new = qa.copy()
        q_new[:, idx] += dq
        q_new = _project(arm, q_new, idx)
        x_new, J_new = ch.end_and_jacobian(q_new, which, (Rb[act], ob[act]))
        err_new = target[act] - x_new
        e2_new = np.sum(err_new**2, axis=-1)
        better = e2_new < e2[act]
        slow[act] = np.where(e2_new > 0.81 * e2[act], slow[act] + 1, 0)
        acc = act[better]
        q[acc], err[acc], e2[acc], J[acc] = (
            q_new[better],
            err_new[better],
            e2_new[better],
            J_new[better],
        )
        mu[act] = np.clip(np.where(better, mu[act] / 3.0, mu[act] * 4.0), 1e-9, 1e6)
    return q, np.sqrt(e2)


def _solve_rows(
    arm: Arm,
    rows: np.ndarray,
    idx: np.ndarray,
    which: str,
    target: ArrayLike,
    ref: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve sub-arm ``which`` from each row of ``rows`` (B, nq); returns (q, error norm).

    A non-redundant sub-arm: projected Levenberg-Marquardt (:func:`_solve_batch`).  A
    redundant one: the same from the row, then the self-motion rule of
    :mod:`mmm.kinematics.redundant_ik` (closest to ``ref`` (B, nq) within the limits).
    """
    sol, err = _solve_batch(arm, rows, idx, which, target)
    if not is_redundant(arm, which):
        return sol, err
    r = solve_redundant(arm, which, target, sol, ref)
    return r.q, r.residual


def aspect(arm: Arm, q: ArrayLike) -> np.ndarray:
    """Branch labels ``(..., 2)``: sign of det of the macro and micro task Jacobians (+1 at 0).

    A redundant sub-arm (more joints than task dimensions, :mod:`mmm.kinematics.redundant_ik`)
    has one continuous self-motion family and no aspect: its label is always +1.

    Args:
        arm: the arm.
        q: joint vectors, shape (..., n_joints), rad or m.

    Returns:
        Integer array of shape (..., 2): the (macro, micro) aspects, each +1 or -1.
    """
    ch = arm.serial_chain
    q = np.asarray(q, dtype=float)
    pts = ch.points(q)
    out = []
    for which in ("macro", "micro"):
        if is_redundant(arm, which):
            out.append(np.ones(q.shape[:-1], dtype=int))
            continue
        d = np.linalg.det(ch.sub_jacobian(pts, which))
        out.append(np.where(d < 0, -1, 1))
    return np.stack(out, axis=-1)


#: whole turns tried after 0, in order, to bring a limited revolute angle within its limits
_SHIFTS = (2 * np.pi, -2 * np.pi, 4 * np.pi, -4 * np.pi)


def canonical_angles(
    arm: Arm, q: np.ndarray, idx: np.ndarray, ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-arm angles shifted by multiples of 2 pi as close to ``ref`` as the limits allow.

    Revolute angles go to the turn nearest ``ref`` (``ref + wrap(q - ref)``), then, for limited
    joints, to the first of those shifted by 0, +-2 pi, +-4 pi that is within the limits
    (1e-12 slack; clipped to them); prismatic values are only checked against their limits.

    Args:
        arm: the arm.
        q: the sub-arm's joint values, shape (..., len(idx)), rad (m for prismatic joints).
        idx: the sub-arm's joint indices in the arm.
        ref: reference values broadcastable against ``q``, rad or m.

    Returns:
        ``(q, within_limits)``: the shifted values (same shape as ``q``) and (...,) bool; a
        value that fits no shift is returned unchanged.
    """
    q = np.array(q, dtype=float)
    ok = np.ones(q.shape[:-1], dtype=bool)
    for c, k in enumerate(idx):
        lo, hi = arm.lower[k], arm.upper[k]
        if arm.joints[k].kind == "prismatic":
            ok &= (q[..., c] >= lo - 1e-12) & (q[..., c] <= hi + 1e-12)
            continue
        r = ref[..., c]
        base = r + wrap_angle(q[..., c] - r)
        if not (np.isfinite(lo) or np.isfinite(hi)):  # unbounded: the turn nearest ref
            q[..., c] = base
            continue
        fits = _first_turn_within(base, lo, hi)
        ok &= ~np.isnan(fits)
        q[..., c] = np.where(np.isnan(fits), q[..., c], np.clip(fits, lo, hi))
    return q, ok


def _first_turn_within(base: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``base`` shifted by the first of 0, :data:`_SHIFTS` within ``[lo, hi]`` (1e-12 slack;
    unclipped), ``nan`` where none is; only the values outside are shifted (most are not)."""
    lo, hi = lo - 1e-12, hi + 1e-12
    miss = (base < lo) | (base > hi)
    out = np.where(miss, np.nan, base)
    for shift in _SHIFTS:
        if not miss.any():
            break
        cand = base + shift
        take = miss & (cand >= lo) & (cand <= hi)
        out = np.where(take, cand, out)
        miss &= ~take
    return out


def _canonical(
    arm: Arm, q: np.ndarray, idx: np.ndarray, ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Shift revolute/continuous angles by multiples of 2 pi as close to ``ref`` as the limits
    allow; returns (q, within_limits)."""
    q = q.copy()
    q[..., idx], ok = canonical_angles(arm, q[..., idx], idx, ref[..., idx])
    return q, ok


def sub_distance(arm: Arm, d: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The eq. (33) metric ``sum_i k_i d_i^2`` of sub-arm differences (wrapped for continuous
    joints).

    Args:
        arm: the arm.
        d: differences of the sub-arm's joints, shape (..., len(idx)), rad or m.
        idx: the sub-arm's joint indices in the arm.

    Returns:
        Shape (...), rad^2 (m^2 for prismatic joints).
    """
    wrapped = np.array([arm.joints[k].kind == "continuous" for k in idx])
    if wrapped.any():
        d = np.where(wrapped, wrap_angle(d), d)
    return np.sum(arm.weights[idx] * d**2, axis=-1)


def _distance(arm: Arm, q: np.ndarray, ref: np.ndarray, idx: np.ndarray) -> np.ndarray:
    return sub_distance(arm, q[..., idx] - ref[..., idx], idx)


@dataclass(frozen=True)
class SubArmSolutions:
    """All distinct IK solutions of one sub-arm for one target.

    q: (S, nq) full joint vectors (only the sub-arm's entries differ between rows), sorted by
    distance to the reference configuration; branch: (S,) aspect of each (+1/-1); residual: (S,)
    m; distance: (S,) eq. (33) metric to the reference (rad^2).
    """

    which: str
    q: np.ndarray
    branch: np.ndarray
    residual: np.ndarray
    distance: np.ndarray

    def __len__(self) -> int:
        """Number of solutions S."""
        return len(self.q)


def sub_arm_solutions(
    arm: Arm,
    which: str,
    target: ArrayLike,
    q: ArrayLike,
    q_seed: ArrayLike | None = None,
    seeds: ArrayLike | None = None,
) -> SubArmSolutions:
    """Every distinct solution the seed set finds for sub-arm ``which`` ("macro": division point
    on ``target``; "micro": tip on ``target`` with the macro of ``q`` fixed).

    Solutions outside the joint limits are dropped.

    Args:
        arm: the arm.
        which: ``"macro"`` or ``"micro"``.
        target: the division point (macro) or the tip (micro), task space, shape (task_dim,),
            m.
        q: (nq,) context (the macro configuration for the micro problem), rad or m.
        q_seed: extra seed and reference for sorting, shape (nq,) (default ``q``).
        seeds: (S, n_sub) seed set (default :func:`default_seeds`), rad or m.

    Returns:
        The :class:`SubArmSolutions`, closest to ``q_seed`` first (eq. 33 metric); empty when
        no seed converges within the limits.

    Raises:
        InputError: bad ``which``, or ``q``/``q_seed`` of the wrong shape or not finite.
    """
    idx = _indices(arm, which)
    q = arm.check_q(q)
    ref = q if q_seed is None else arm.check_q(q_seed, "q_seed")
    target = np.asarray(target, dtype=float)
    seeds = default_seeds(arm, which) if seeds is None else np.asarray(seeds, dtype=float)
    rows = np.repeat(q[None], len(seeds) + 1, axis=0)
    rows[0, idx] = ref[idx]
    rows[1:, idx] = seeds
    sol, err = _solve_rows(arm, rows, idx, which, target, np.broadcast_to(ref, rows.shape))
    sol, inside = _canonical(arm, sol, idx, np.broadcast_to(ref, sol.shape))
    keep = (err < 1e-10) & inside
    sol, err = sol[keep], err[keep]
    distinct: list[int] = []
    for i in range(len(sol)):
        if all(np.max(np.abs(wrap_angle(sol[i, idx] - sol[j, idx]))) > _DISTINCT for j in distinct):
            distinct.append(i)
    sol, err = sol[distinct], err[distinct]
    dist = _distance(arm, sol, np.broadcast_to(ref, sol.shape), idx)
    order = np.argsort(dist, kind="stable")
    sol, err, dist = sol[order], err[order], dist[order]
    br = aspect(arm, sol)[:, 0 if which == "macro" else 1] if len(sol) else np.zeros(0, int)
    return SubArmSolutions(which=which, q=sol, branch=br, residual=err, distance=dist)


def solve_sub_arm(
    arm: Arm,
    which: str,
    target: ArrayLike,
    q: ArrayLike,
    branch: int,
    q_seed: ArrayLike | None = None,
) -> np.ndarray:
    """``q`` with sub-arm ``which`` solved for ``target`` in aspect ``branch`` (+1/-1), the
    solution closest to ``q_seed`` (default ``q``).  Raises :class:`UnreachableError` when no
    solution of that branch exists (the message lists the branches that do).

    Args:
        arm: the arm.
        which: ``"macro"`` (division point on ``target``) or ``"micro"`` (tip on ``target``,
            the macro of ``q`` fixed).
        target: task-space point, shape (task_dim,), m.
        q: (nq,) context, rad or m.
        branch: the aspect, +1 or -1 (sign of det of the sub-arm's task Jacobian).
        q_seed: reference (and extra seed), shape (nq,); default ``q``.

    Returns:
        The joint vector, shape (nq,): ``q`` with the sub-arm's entries solved.

    Raises:
        UnreachableError: no solution of that branch within the joint limits.
        InputError: bad ``which``, ``q`` or ``q_seed``.
    """
    sols = sub_arm_solutions(arm, which, target, q, q_seed=q_seed)
    pick = np.flatnonzero(sols.branch == branch)
    end = "division point" if which == "macro" else "tip"
    if len(pick) == 0:
        found = sorted({int(b) for b in sols.branch})
        what = f"branches {found} exist" if found else "no solution within the joint limits exists"
        raise UnreachableError(
            f"{which} IK: no solution with branch {branch} puts the {end} on "
            f"{np.asarray(target).tolist()}; {what} (branch = sign of det of the {which} "
            "Jacobian)",
            point=np.asarray(target, dtype=float),
        )
    return sols.q[pick[0]]


def closest_per_aspect(
    arm: Arm, struct: YPPStructure, idx: np.ndarray, target: np.ndarray, ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The closed-form solution of each aspect (+1, then -1) of a yaw-pitch-pitch sub-arm
    closest to ``ref`` (eq. 33 metric) within the joint limits.

    Args:
        arm: the arm.
        struct: the sub-arm's :class:`~mmm.kinematics.ypp_ik.YPPStructure`.
        idx: the sub-arm's joint indices.
        target: end points in the sub-arm's parent frame, shape (m, 3), m.
        ref: references (m, 3), rad.

    Returns:
        ``(q, ok)``: angles (m, 2, 3), rad, near ``ref`` by whole turns, and (m, 2) bool (a
        solution of that aspect exists within the limits); ties go to the first of the four
        solutions of :func:`~mmm.kinematics.ypp_ik.ypp_solutions`.
    """
    qs, found = ypp_solutions(struct, target)
    r = ref[:, None, :]
    qs, inside = canonical_angles(arm, qs, idx, r)
    dist = np.where(found & inside, sub_distance(arm, qs - r, idx), np.inf)
    aspect_ = np.array(struct.aspect)
    out = np.empty((len(qs), 2, 3))
    ok = np.empty((len(qs), 2), dtype=bool)
    rows = np.arange(len(qs))
    for c, sign in enumerate((1, -1)):
        d = np.where(aspect_ == sign, dist, np.inf)
        k = np.argmin(d, axis=1)
        out[:, c] = qs[rows, k]
        ok[:, c] = np.isfinite(d[rows, k])
    return out, ok


@dataclass(frozen=True)
class BatchIK:
    """Result of :func:`batch_split_ik`: q (B, nq), ok (B,) bool (both sub-arms converged in the
    requested branches within the limits), residual (B,) tip error (m; inf where not ok)."""

    q: np.ndarray
    ok: np.ndarray
    residual: np.ndarray


def batch_split_ik(
    arm: Arm,
    p: ArrayLike,
    p_M: ArrayLike,
    branch: ArrayLike,
    q_seed: ArrayLike,
    search: str = "fast",
    closed_form: bool = True,
) -> BatchIK:
    """Split IK for a batch of (task point, division point, branch) rows.

    A yaw-pitch-pitch sub-arm (:mod:`mmm.kinematics.ypp_ik`) is solved in closed form: all
    four solutions, the closest to ``q_seed`` of the requested branch, whatever ``search``.
    Other sub-arms are solved numerically.  ``search="fast"`` (default): each sub-arm is
    solved from ``q_seed`` and from ``q_seed`` with the sub-arm's joints mirrored (2 seeds
    per row: for warm starts, e.g. the previous sample of a path); a row whose solutions
    miss the requested branch is marked not ok.
    ``search="coarse"``: ``q_seed`` plus a 2-per-joint grid (9 seeds for 3 joints: for a first
    sample without a good seed).  ``search="full"``: ``q_seed`` plus
    :func:`default_seeds`, the closest-to-seed solution of the branch, exactly like
    :func:`solve_sub_arm`.

    Args:
        arm: the arm.
        p: task points (the tip), shape (B, task_dim) (or (task_dim,) for B = 1), m.
        p_M: division points, shape (B, task_dim) (or (task_dim,)), m.
        branch: (macro, micro) aspects, +1 or -1, shape (B, 2) (or (2,), broadcast).
        q_seed: seeds and references, shape (nq,) or (B, nq), rad or m.
        search: ``"fast"``, ``"coarse"`` or ``"full"`` (above).
        closed_form: solve yaw-pitch-pitch sub-arms in closed form (``False``: numerically).

    Returns:
        The :class:`BatchIK` of the B rows.

    Raises:
        InputError: unknown ``search``.
    """
    if search not in ("fast", "coarse", "full"):
        raise InputError(f"search = {search!r}; valid: ['fast', 'coarse', 'full']")
    p = np.atleast_2d(np.asarray(p, dtype=float))
    p_M = np.atleast_2d(np.asarray(p_M, dtype=float))
    B = len(p)
    branch = np.broadcast_to(np.asarray(branch, dtype=int), (B, 2))
    ref = np.broadcast_to(np.asarray(q_seed, dtype=float), (B, arm.n_joints)).copy()
    q = ref.copy()
    ok = np.ones(B, dtype=bool)
    for s, which, target in ((0, "macro", p_M), (1, "micro", p)):
        idx = _indices(arm, which)
        struct = _structure(arm, which) if closed_form else None
        if struct is not None:  # closed form: all four solutions, whatever the search
            Rb, ob = arm.serial_chain.base(q, which)
            local = np.einsum("bji,bj->bi", Rb, target - ob)
            best, found = closest_per_aspect(arm, struct, idx, local, ref[:, idx])
            col = (1 - branch[:, s]) // 2  # aspect +1 -> 0, -1 -> 1
            q[:, idx] = best[np.arange(B), col]
            ok &= found[np.arange(B), col]
            continue
        if search == "fast":
            extra = None
            S = 1 if is_redundant(arm, which) else 2
        else:
            extra = default_seeds(arm, which, 2 if search == "coarse" else None)
            if search == "coarse" and is_redundant(arm, which):
                extra = extra[:_REDUNDANT_COARSE]
            S = 1 + len(extra)
        rows = np.repeat(q[:, None, :], S, axis=1)
        if extra is None:
            if S > 1:
                rows[:, 1, idx] = -ref[:, idx]  # the mirrored seed
        else:
            rows[:, 1:, idx] = extra[None]
        rows = rows.reshape(B * S, arm.n_joints)
        tgt = np.repeat(target, S, axis=0)
        sol, err = _solve_rows(arm, rows, idx, which, tgt, np.repeat(ref, S, axis=0))
        refS = np.repeat(ref, S, axis=0)
        sol, inside = _canonical(arm, sol, idx, refS)
        br = aspect(arm, sol)[:, s]
        good = (err < 1e-10) & inside & (br == np.repeat(branch[:, s], S))
        dist = np.where(good, _distance(arm, sol, refS, idx), np.inf).reshape(B, S)
        best = np.argmin(dist, axis=1)
        sol = sol.reshape(B, S, arm.n_joints)[np.arange(B), best]
        ok &= np.isfinite(dist[np.arange(B), best])
        q[:, idx] = sol[:, idx]
    ch = arm.serial_chain
    pts = ch.points(q)
    res = np.linalg.norm(ch.to_task(pts.tip) - p, axis=-1)
    res = np.where(ok, res, np.inf)
    return BatchIK(q=q, ok=ok, residual=res)
