"""Inverse kinematics of a *redundant* sub-arm: more joints than task dimensions.

A sub-arm with ``n > d`` joints (``d`` the task dimension) reaches a task point on an
``(n - d)``-dimensional self-motion manifold.  mmm resolves the self-motion by one rule
(docs/redundancy.md): among the configurations that put the sub-arm's end on the target within
the joint limits, take the one *closest to a reference configuration* ``q_ref`` (the previous
path sample's, in the planner) in the eq. (33) metric ``sum_i k_i (q_i - q_ref_i)^2``:

    min_q  (q - q_ref)^T W (q - q_ref)   s.t.  f(q) = target,  lower <= q <= upper

with ``W = diag(k)`` (the eq. (33) joint weights).  It is solved by null-space-projected Newton
steps (the differential-IK way of pink and mink, without a QP solver):

    dq = J_W^+ e + (I - J_W^+ J) (q_ref' - q),     J_W^+ = W^-1 J^T (J W^-1 J^T)^-1

``e = target - f(q)``.  The first term corrects the task (the ``W``-weighted least-norm
correction), the second moves along the self-motion towards the reference.  At a fixed point
``e = 0`` and ``W (q - q_ref')`` lies in the row space of ``J``: the first-order (KKT)
condition of the problem above.  Joint limits are an active set: a joint that a step would
push through a limit is held there (removed from ``W^-1``) for that step.  *Joint-limit
avoidance*: the reference is first pulled into the joint range shrunk by
:data:`LIMIT_MARGIN` of its width on each side, ``q_ref' = clip(q_ref, lower + m, upper - m)``,
so a path that starts near a limit is drawn away from it along the self-motion.

Seeded with the previous sample's configuration, the result moves continuously along a path
(no jump between self-motion branches; tests/kinematics/test_redundant_ik.py).  Batched over
leading rows, on the exact rigid kinematics of :class:`~mmm.kinematics.serial.SerialChain`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["LIMIT_MARGIN", "RedundantIK", "is_redundant", "solve_redundant"]

#: share of a bounded joint's range kept free on each side by the reference (limit avoidance)
LIMIT_MARGIN = 0.02
_MAX_STEP = 0.3  # rad (or m): largest joint change of one step
_TASK_TOL = 1e-12  # m: task residual of a converged solution
_DAMPING = 1e-14  # relative damping of J W^-1 J^T (keeps singular rows finite; the task
# residual it leaves at the fixed point is about _DAMPING |J (q_ref - q)| sigma_max^2 / sigma_min^2)
_NULL_STEP = 0.05  # rad (or m): largest self-motion change of one step
_NULL_GAIN = 0.5  # share of the self-motion step taken (a full step can cycle near a fold)
_NEAR = 1e-3  # m: task error below which the self-motion term is added
_OPT_TOL = 1e-9  # rad: size of the remaining self-motion step of a converged solution


def is_redundant(arm: Arm, which: str) -> bool:
    """Whether sub-arm ``which`` (``"macro"`` or ``"micro"``) has more joints than the task has
    dimensions.

    Args:
        arm: the arm.
        which: ``"macro"`` or ``"micro"``.

    Returns:
        ``True`` for a redundant sub-arm.
    """
    n = arm.n_macro if which == "macro" else arm.n_micro
    return n > arm.task_dim


@dataclass(frozen=True)
class RedundantIK:
    """Result of :func:`solve_redundant` for B rows.

    Attributes:
        q: joint vectors (B, n_joints), rad (m for prismatic joints); only the sub-arm's
            entries differ from the start.
        residual: task error ``|f(q) - target|`` (B,), m.
        optimality: size of the last self-motion step (B,), rad: 0 at the closest
            configuration (the first-order condition of docs/redundancy.md).
        iterations: steps taken (the largest over the rows).
    """

    q: np.ndarray
    residual: np.ndarray
    optimality: np.ndarray
    iterations: int


def _reference(arm: Arm, ref: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The reference pulled into the joint range shrunk by LIMIT_MARGIN on each side."""
    lo, hi = arm.lower[idx], arm.upper[idx]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    m = np.where(bounded, LIMIT_MARGIN * (hi - lo), 0.0)
    return np.clip(ref[..., idx], lo + m, hi - m)


def solve_redundant(
    arm: Arm,
    which: str,
    target: ArrayLike,
    q_start: ArrayLike,
    q_ref: ArrayLike,
    iterations: int = 100,
) -> RedundantIK:
    """The configuration of sub-arm ``which`` closest to ``q_ref`` that puts its end on
    ``target`` within the joint limits (the rule of the module docstring), for B rows.

    Args:
        arm: the arm.
        which: ``"macro"`` (end: the division point) or ``"micro"`` (end: the tip, the macro
            of ``q_start`` fixed).
        target: task points (B, task_dim) (or (task_dim,)), m.
        q_start: starting joint vectors (B, n_joints) (or (n_joints,)), rad or m.
        q_ref: reference joint vectors, broadcastable to (B, n_joints), rad or m.
        iterations: the most steps.

    Returns:
        The :class:`RedundantIK`; a row has converged when ``residual < 1e-10`` m.
    """
    idx = arm.macro_idx if which == "macro" else arm.micro_idx
    ch = arm.serial_chain
    q = np.atleast_2d(np.array(q_start, dtype=float))
    B = len(q)
    target = np.broadcast_to(np.asarray(target, dtype=float), (B, arm.task_dim))
    ref = _reference(arm, np.broadcast_to(np.asarray(q_ref, dtype=float), q.shape), idx)
    lo, hi = arm.lower[idx], arm.upper[idx]
    q[:, idx] = np.clip(q[:, idx], lo, hi)
    w_inv = 1.0 / arm.weights[idx]
    Rb, ob = ch.base(q, which)
    d, n = arm.task_dim, len(idx)
    eye_d = np.eye(d)
    err = np.full(B, np.inf)
    opt = np.full(B, np.inf)
    active = np.ones(B, dtype=bool)
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 (the count is returned)
        a = np.flatnonzero(active)
        x, J = ch.end_and_jacobian(q[a], which, (Rb[a], ob[a]))
        e = target[a] - x
        err[a] = np.linalg.norm(e, axis=-1)
        sub = q[a][:, idx]
        free = np.ones((len(a), n), dtype=bool)
        for _ in range(2):  # a joint pushed through a limit is held there for this step
            Wi = w_inv * free  # (b, n)
            JWi = J * Wi[:, None, :]
            A = JWi @ np.swapaxes(J, -1, -2)
            scale = np.trace(A, axis1=-2, axis2=-1)[:, None, None] / d
            pinv = np.swapaxes(JWi, -1, -2) @ np.linalg.inv(A + (_DAMPING * scale + 1e-300) * eye_d)
            # self-motion only near the task manifold: far from it the task step comes first
            near = (err[a] < _NEAR)[:, None]
            z = (ref[a] - sub) * free * near
            task = (pinv @ e[..., None])[..., 0]
            null = z - (pinv @ (J @ z[..., None]))[..., 0]
            size = np.max(np.abs(null), axis=-1, keepdims=True)
            dq = task + null * np.minimum(_NULL_GAIN, _NULL_STEP / np.maximum(size, 1e-300))
            out = ((sub + dq < lo) | (sub + dq > hi)) & free
            if not out.any():
                break
            free &= ~out
        big = np.max(np.abs(dq), axis=-1, keepdims=True)
        dq = dq * np.minimum(1.0, _MAX_STEP / np.maximum(big, 1e-300))
        q_new = q[a].copy()
        q_new[:, idx] = np.clip(sub + dq, lo, hi)
        q[a] = q_new
        opt[a] = size[:, 0]
        still = (err[a] > _TASK_TOL) | (opt[a] > _OPT_TOL)
        active[a] = still
        if not active.any():
            break
    x, _ = ch.end_and_jacobian(q, which, (Rb, ob))
    err = np.linalg.norm(target - x, axis=-1)
    return RedundantIK(q=q, residual=err, optimality=opt, iterations=done)
