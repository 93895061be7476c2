"""The 6-D pose task (``<mmm:arm task="pose">``): tip position and orientation.

Conventions (docs/pose.md):

- a tip *pose* is a ``pinocchio.SE3`` (rotation matrix and translation, world frame, m); an
  orientation is a rotation matrix ``R`` (world from tip frame); scipy's
  ``Rotation.from_quat`` / ``as_quat`` use the scalar-last order ``(x, y, z, w)``, and
  ``Rotation.as_matrix()`` gives the ``R`` mmm takes;
- the 6-D task error of a pose ``(p, R)`` against a target ``(p_d, R_d)`` is
  ``e = [p - p_d; log3(R R_d^T)]`` (m, rad), both parts in world axes.  Its first-order change
  with the joints is the LOCAL_WORLD_ALIGNED frame Jacobian ``[J_v; J_w]`` of Pinocchio;
- the **orientation scale** ``L`` (m/rad) weighs rotation against translation where a norm of
  the 6-D error is needed: the task normalisation ``S = diag(1, 1, 1, L, L, L)``.  Default:
  the micro's reach (:func:`orientation_scale`), the distance the micro's farthest point moves
  when it turns by 1 rad about its base.  A square (6-joint) micro's compensation and
  compensability do not depend on ``L`` (it cancels in ``J_m^-1``); a redundant or singular
  one's least-squares correction does;
- the macro's task stays the division point's *position* (3-D); the micro places the tip pose.

Deflection: the deflection of link ``i`` moves everything outboard by ``v_i`` and turns it by
``w_i`` about the link's beam frame (docs/design.md, "Deflection coordinates"), so the 6-D
deflection Jacobian has columns ``[n_k; 0]`` for ``eps_k`` and ``[a x (p - r_i); a]`` for
``alpha_k`` (``a`` the slope's rotation axis, ``r_i`` the beam frame origin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InputError, UnreachableError
from ..linalg import checked_array, damped_newton, damped_pinv
from .compensability import compensability_from_jacobians
from .numeric_ik import default_seeds, solve_sub_arm

if TYPE_CHECKING:
    from .arm import Arm, NewtonMicro

__all__ = [
    "PoseCompensation",
    "PoseIKSolution",
    "check_rotation",
    "compensate_pose",
    "newton_micro_pose",
    "orientation_scale",
    "pose_compensability",
    "pose_deflection_jacobian",
    "pose_error",
    "pose_jacobian",
    "pose_task_jacobians",
    "split_ik_pose",
    "tip_pose",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def check_rotation(R: ArrayLike, name: str = "R") -> np.ndarray:
    """``R`` as a rotation matrix (3, 3), or a clear :class:`~mmm.errors.InputError`.

    Args:
        R: a rotation matrix (world from tip frame).
        name: the argument's name, for the message.

    Returns:
        ``R`` as a float array (3, 3).

    Raises:
        InputError: another shape, not finite, not orthonormal within 1e-9 or a reflection.
    """
    R = checked_array(R, (3, 3), name, " (rotation matrix, world from tip frame)", InputError)
    off = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if off > 1e-9 or np.linalg.det(R) < 0:
        raise InputError(
            f"{name} = {R.tolist()} is not a rotation matrix (|R^T R - I| = {off:.3g}, det = "
            f"{np.linalg.det(R):.6g}); expected orthonormal with det +1, e.g. "
            "scipy.spatial.transform.Rotation.as_matrix()"
        )
    return R


def orientation_scale(arm: Arm) -> float:
    """The default orientation scale ``L`` of the task normalisation, m/rad: the micro's reach.

    Args:
        arm: the arm.

    Returns:
        ``L`` = the micro's largest base-to-tip distance (:meth:`mmm.Arm.reach`), m/rad.
    """
    return float(arm.reach().micro_max)


def _scale(arm: Arm, L: float | None) -> np.ndarray:
    L = orientation_scale(arm) if L is None else L
    if not (np.isfinite(L) and L > 0):
        raise InputError(f"orientation scale L = {L!r}; expected a positive number (m/rad)")
    return np.array([1.0, 1.0, 1.0, L, L, L])


def tip_pose(
    arm: Arm, q: ArrayLike, eps: ArrayLike | None = None, alpha: ArrayLike | None = None
) -> pin.SE3:
    """The tip frame's pose (world), of the deflected arm when ``eps``/``alpha`` are given.

    Args:
        arm: the arm.
        q: joint vector (n_joints,), rad or m.
        eps: tip displacements, m (shapes of :meth:`mmm.Arm.stack_deflection`).
        alpha: tip slopes, rad.

    Returns:
        A copy of the tip's ``pinocchio.SE3`` (translation in m).
    """
    if eps is None and alpha is None:
        arm._forward(q)
        return pin.SE3(arm.data.oMf[arm.tip_frame_id])
    arm._deflected_forward(q, arm.stack_deflection(eps, alpha))
    return pin.SE3(arm._ddata.oMf[arm.tip_frame_id])


def pose_error(M: pin.SE3, M_d: pin.SE3) -> np.ndarray:
    """The 6-D task error ``[p - p_d; log3(R R_d^T)]`` (m, rad), world axes.

    Args:
        M: the pose.
        M_d: the target pose.

    Returns:
        Shape (6,): position error (m), then the rotation vector of ``R R_d^T`` (rad).
    """
    return np.concatenate([M.translation - M_d.translation, pin.log3(M.rotation @ M_d.rotation.T)])


def pose_jacobian(arm: Arm, q: ArrayLike) -> np.ndarray:
    """d [p; theta] / d q of the tip (LOCAL_WORLD_ALIGNED frame Jacobian), shape (6, n_joints).

    Args:
        arm: the arm.
        q: joint vector (n_joints,), rad or m.

    Returns:
        Rows: linear velocity (m/rad), then angular velocity (rad/rad), world axes.
    """
    J = pin.computeFrameJacobian(arm.model, arm.data, arm.to_pin(q), arm.tip_frame_id, _LWA)
    return J[:, arm._idx_v]


def pose_deflection_jacobian(arm: Arm, q: ArrayLike) -> np.ndarray:
    """First-order 6-D tip error per unit deflection at zero deflection, (6, n_deflection).

    Args:
        arm: the arm.
        q: joint vector (n_joints,), rad or m.

    Returns:
        Columns in the order of :meth:`mmm.Arm.stack_deflection`: ``eps`` (m/m; rad/m rows
        zero), then ``alpha`` (m/rad, rad/rad).
    """
    if arm.plane is not None:
        raise InputError(f"arm {arm.name!r} is planar: the 6-D pose task needs a spatial arm")
    top = arm.deflection_jacobian(q)  # the position rows (frame kinematics, tested)
    nf, k = len(arm.flexible), arm.planes_per_link
    bottom = np.zeros((3, 2 * nf * k))
    for i, f in enumerate(arm.flexible):
        R = (arm.data.oMi[f.joint_id] * f.beam_frame).rotation
        for plane in range(k):
            bottom[:, nf * k + i * k + plane] = R[:, 2] if plane == 0 else -R[:, 1]
    return np.vstack([top, bottom])


def pose_task_jacobians(
    arm: Arm, Q: ArrayLike, L: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised 6-D tip and deflection Jacobians ``S J`` and ``S J_defl`` along rows of ``Q``.

    Args:
        arm: a spatial arm.
        Q: joint vectors (T, n_joints), rad.
        L: orientation scale of ``S``, m/rad (default :func:`orientation_scale`).

    Returns:
        ``(S J, S J_defl)``: shapes (T, 6, n_joints) and (T, 6, n_deflection); rows: m (the
        orientation rows times ``L``).
    """
    S = _scale(arm, L)[:, None]
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    J = np.array([S * pose_jacobian(arm, q) for q in Q])
    Jd = np.array([S * pose_deflection_jacobian(arm, q) for q in Q])
    return J, Jd


def pose_compensability(arm: Arm, q: ArrayLike, L: float | None = None) -> float:
    """``Ic`` of eqs. (27-32) for the 6-D task: ``J_delta = -(S J_m)^+ S J_defl``.

    Args:
        arm: the arm.
        q: joint vector (n_joints,), rad or m.
        L: orientation scale, m/rad (default :func:`orientation_scale`).

    Returns:
        ``Ic``, 1 / (normalised micro motion)^2 (0 where the 6-D micro Jacobian is rank
        deficient, ``inf`` without flexible links).
    """
    if not arm.flexible:
        return float("inf")
    S = _scale(arm, L)[:, None]
    Jm = pose_jacobian(arm, q)[:, arm.micro_idx]
    Jd = pose_deflection_jacobian(arm, q)
    ic = compensability_from_jacobians(
        (S * Jm)[None], (S * Jd)[None], arm.costs[arm.micro_idx], arm.deflection_scale()
    )
    return float(ic[0])


@dataclass(frozen=True)
class PoseCompensation:
    """Result of :func:`compensate_pose`.

    Attributes:
        q: the corrected joint vector (only micro entries differ), rad.
        position_before, orientation_before: the deflected tip's error before, m and rad.
        position_residual, orientation_residual: after the correction, m and rad.
        iterations: steps taken.
        damped: whether a damped inverse was used.
    """

    q: np.ndarray
    position_before: float
    orientation_before: float
    position_residual: float
    orientation_residual: float
    iterations: int
    damped: bool


def compensate_pose(
    arm: Arm,
    q: ArrayLike,
    eps: ArrayLike | None = None,
    alpha: ArrayLike | None = None,
    iterations: int = 1,
    tol: float = 1e-12,
    L: float | None = None,
    singular_threshold: float = 1e-3,
    target: pin.SE3 | None = None,
    micro_start: ArrayLike | None = None,
) -> PoseCompensation:
    """Correct the micro joints so that the deflected tip returns to the pose ``tip_pose(q)``
    (or reaches ``target``).

    The first step is the paper's (eq. 11 with the sign of docs/design.md), in 6-D:
    ``dq_m = -(S J_m)^+ S J_defl delta`` (first order; the residual is second order).  More
    iterations continue with Newton steps on the exact deflected kinematics,
    ``dq_m = -(S J_m)^+ S e`` with ``e`` the 6-D error of the deflected tip, until
    ``|S e| < tol``.

    Args:
        arm: the arm (any task; the pose is the tip frame's).
        q: the planned joint vector (n_joints,), rad.
        eps, alpha: the deflection (shapes of :meth:`mmm.Arm.stack_deflection`), m and rad.
        iterations: 1: the one-step correction; more: Newton steps as above (integer >= 1).
        tol: normalised residual ``|S e|`` at which to stop, m.
        L: orientation scale of ``S``, m/rad (default :func:`orientation_scale`).
        singular_threshold: smallest singular value of ``S J_m`` below which a damped inverse
            is used, m/rad.
        target: the pose the deflected tip must reach (default ``tip_pose(arm, q)``); the
            one-step correction then also cancels ``tip_pose(q)``'s error against it.
        micro_start: starting micro angles (n_micro,) rad of the Newton steps instead of the
            one-step correction (a warm start).

    Returns:
        The :class:`PoseCompensation` (``*_before``: the deflected tip at ``q`` against the
        target).

    Raises:
        InputError: malformed ``q``, ``eps``, ``alpha``, ``iterations`` or ``L``.
    """
    q = arm.check_q(q)
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise InputError(f"iterations = {iterations!r}; expected an integer >= 1")
    S = _scale(arm, L)
    delta = arm.stack_deflection(eps, alpha)
    rigid = tip_pose(arm, q)
    target = rigid if target is None else target
    e0 = pose_error(tip_pose(arm, q, eps, alpha), target)
    qc = q.copy()
    if micro_start is None:
        Jm = S[:, None] * pose_jacobian(arm, q)[:, arm.micro_idx]
        inv = damped_pinv(Jm, singular_threshold)
        damped = inv.damped
        first = pose_deflection_jacobian(arm, q) @ delta + pose_error(rigid, target)
        qc[arm.micro_idx] -= inv.matrix @ (S * first)
    else:
        qc[arm.micro_idx] = checked_array(
            micro_start, (arm.n_micro,), "micro_start", " (micro angles, rad)", InputError
        )
        damped = False
    newton = newton_micro_pose(arm, qc, delta, target, iterations - 1, S, tol, singular_threshold)
    qc, steps, damped = newton.q, 1 + newton.steps, damped or newton.damped
    e = pose_error(tip_pose(arm, qc, *arm.split_deflection(delta)), target)
    return PoseCompensation(
        q=qc,
        position_before=float(np.linalg.norm(e0[:3])),
        orientation_before=float(np.linalg.norm(e0[3:])),
        position_residual=float(np.linalg.norm(e[:3])),
        orientation_residual=float(np.linalg.norm(e[3:])),
        iterations=steps,
        damped=bool(damped),
    )


def newton_micro_pose(
    arm: Arm,
    q: np.ndarray,
    delta: np.ndarray,
    target: pin.SE3,
    steps: int,
    S: np.ndarray | None = None,
    tol: float = 1e-12,
    singular_threshold: float = 1e-3,
) -> NewtonMicro:
    """Newton steps on the micro joints that bring the deflected tip to the pose ``target``:
    the 6-D counterpart of :meth:`mmm.Arm.newton_micro` (unchecked, lean: the inner loop of
    :func:`compensate_pose` and of the closed loop's exact compensation of a pose-task arm).

    Each step solves ``(S J_m) dq = S e`` (``e`` the 6-D error of the deflected tip, ``J_m``
    its LOCAL_WORLD_ALIGNED micro Jacobian, damped below ``singular_threshold``), halving the
    step while ``|S e|`` does not fall; it stops after ``steps`` steps, below ``tol`` or
    without descent.

    Args:
        arm: the arm (any task; the pose is the tip frame's).
        q: the starting joint vector (n_joints,), rad (macro joints kept).
        delta: the deflection ``[eps; alpha]`` (n_deflection,), m and rad.
        target: the tip pose to reach (world).
        steps: the most Newton steps (>= 0).
        S: the task normalisation ``diag(1, 1, 1, L, L, L)`` as a (6,) vector (default: the
            orientation scale of :func:`orientation_scale`).
        tol: normalised residual ``|S e|`` at which to stop, m.
        singular_threshold: smallest singular value of ``S J_m`` (m/rad) before damping.

    Returns:
        A :class:`~mmm.kinematics.arm.NewtonMicro` (``residual`` = ``|S e|``, m).
    """
    from .arm import NewtonMicro

    S = _scale(arm, None) if S is None else S
    dm, dd, fid, idx_v = arm._dmodel, arm._ddata, arm.tip_frame_id, arm._idx_v
    to_pin, micro = arm._fast_to_pin, arm.micro_idx
    arm._set_deflection(delta)

    def error(qv: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(dm, dd, to_pin(qv))
        return S * pose_error(dd.oMf[fid], target)

    def jacobian(qv: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(dm, dd, to_pin(qv), fid, _LWA)[:, idx_v]
        return S[:, None] * J[:, micro]

    out = damped_newton(error, jacobian, q, micro, steps, tol, singular_threshold)
    return NewtonMicro(
        q=out.x, residual=out.residual, steps=out.steps, damped=out.damped, sigma_min=out.sigma_min
    )


@dataclass(frozen=True)
class PoseIKSolution:
    """Result of :func:`split_ik_pose`.

    Attributes:
        q: the joint vector (n_joints,), rad.
        division_point: the achieved division point (3,), m.
        tip: the achieved tip pose (``pinocchio.SE3``).
        position_residual: ``|p_tip - p|``, m.
        orientation_residual: ``|log3(R_tip R^T)|``, rad.
    """

    q: np.ndarray
    division_point: np.ndarray
    tip: pin.SE3
    position_residual: float
    orientation_residual: float


def _micro_pose_newton(
    arm: Arm, q: np.ndarray, target: pin.SE3, S: np.ndarray, iters: int = 60
) -> tuple[np.ndarray, float]:
    """Damped Gauss-Newton on the micro joints for the 6-D pose; returns (q, |S e|)."""
    micro = arm.micro_idx
    lo, hi = arm.lower[micro], arm.upper[micro]
    qc = q.copy()
    qc[micro] = np.clip(qc[micro], lo, hi)
    arm._forward(qc)
    e = pose_error(arm.data.oMf[arm.tip_frame_id], target)
    res = float(np.linalg.norm(S * e))
    mu = 1e-4
    for _ in range(iters):
        if res < 1e-13:
            break
        J = S[:, None] * pose_jacobian(arm, qc)[:, micro]
        A = J.T @ J + mu * np.eye(len(micro))
        dq = np.linalg.solve(A, J.T @ (S * e))
        dq *= min(1.0, 0.5 / max(float(np.max(np.abs(dq))), 1e-300))
        trial = qc.copy()
        trial[micro] = np.clip(qc[micro] - dq, lo, hi)
        arm._forward(trial)
        e_t = pose_error(arm.data.oMf[arm.tip_frame_id], target)
        r_t = float(np.linalg.norm(S * e_t))
        if r_t < res:
            qc, e, res, mu = trial, e_t, r_t, max(mu / 3.0, 1e-12)
        else:
            mu *= 4.0
            if mu > 1e6:
                break
    return qc, res


def split_ik_pose(
    arm: Arm,
    p: ArrayLike,
    R: ArrayLike,
    p_M: ArrayLike,
    q_seed: ArrayLike | None = None,
    macro_branch: int = 1,
    L: float | None = None,
) -> PoseIKSolution:
    """Split IK of a pose task: the macro puts the division point on ``p_M`` (eq. 15/17, the
    redundancy rule of docs/redundancy.md for a redundant macro), the micro then puts the tip
    on the pose ``(p, R)``.

    The micro is solved by damped Gauss-Newton on the normalised 6-D error ``S e`` from
    ``q_seed`` and the micro's deterministic seed set; of the converged solutions within the
    joint limits the one closest to ``q_seed`` in the eq. (33) metric is returned (a 6R micro
    has up to 8 solutions for a pose; closest-to-seed keeps a path on one of them).

    Args:
        arm: the arm.
        p: tip position (3,), m.
        R: tip orientation, rotation matrix (3, 3) (:func:`check_rotation`).
        p_M: division point (3,), m.
        q_seed: seed and reference (n_joints,), rad; default zeros.
        macro_branch: the macro's aspect (+1 or -1; ignored by a redundant macro).
        L: orientation scale of the normalisation, m/rad (default :func:`orientation_scale`).

    Returns:
        The :class:`PoseIKSolution`.

    Raises:
        InputError: malformed arguments.
        UnreachableError: the macro cannot reach ``p_M`` or no micro solution reaches the pose
            within 1e-10 (normalised) inside the joint limits.
    """
    p = checked_array(p, (3,), "p", " (tip position, m)", InputError)
    p_M = checked_array(p_M, (3,), "p_M", " (division point, m)", InputError)
    R = check_rotation(R)
    S = _scale(arm, L)
    seed = arm.neutral() if q_seed is None else arm.check_q(q_seed, "q_seed")
    q = solve_sub_arm(arm, "macro", p_M, seed, macro_branch, q_seed=seed)
    target = pin.SE3(R, p)
    starts = [seed[arm.micro_idx], *default_seeds(arm, "micro")[:32]]
    best, best_d = None, np.inf
    for s in starts:
        qs = q.copy()
        qs[arm.micro_idx] = s
        sol, res = _micro_pose_newton(arm, qs, target, S)
        if res > 1e-10:
            continue
        d = arm.energy(sol, seed, lam=1.0)
        if d < best_d:
            best, best_d = sol, d
            if s is starts[0]:
                break  # the warm start converged: the solution continuous with the seed
    if best is None:
        raise UnreachableError(
            f"pose IK: no micro solution puts the tip on position {p.tolist()} with orientation "
            f"{R.tolist()} from division point {p_M.tolist()} within the joint limits",
            point=p,
        )
    M = tip_pose(arm, best)
    e = pose_error(M, target)
    return PoseIKSolution(
        q=best,
        division_point=arm.division_point(best),
        tip=M,
        position_residual=float(np.linalg.norm(e[:3])),
        orientation_residual=float(np.linalg.norm(e[3:])),
    )
