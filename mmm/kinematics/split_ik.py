"""Split inverse kinematics of task space division (paper eqs. 14-20).

The macro places the division point ``p_M`` (eq. 15/17), the micro then puts the tip on the task
point ``p`` (eq. 16/18).  Planar sub-arms with two revolute joints are solved in closed form
(law of cosines, two branches ``+1``/``-1``: the sign of the elbow's relative angle); any other
sub-arm (spatial, prismatic, ...) is solved numerically by :mod:`mmm.kinematics.numeric_ik`: all solutions
are found from a deterministic seed set, the branch ``+1``/``-1`` is the sign of the sub-arm's
Jacobian determinant (its aspect) and, within a branch, the solution closest to ``q_seed``
(eq. 33 metric) is returned.  Reachability (eqs. 19-20, with inner radii such as ``|l1 - l2|``) is
checked first; an unreachable request raises :class:`~mmm.errors.UnreachableError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, InternalError, UnreachableError
from .numeric_ik import solve_sub_arm
from .two_link import solve_two_link

if TYPE_CHECKING:
    from .arm import Arm
    from .planar import PlanarChain

__all__ = ["IKSolution", "split_ik"]


def _angle(v: np.ndarray) -> float:
    return float(np.arctan2(v[1], v[0]))


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`split_ik`: joint vector ``q`` (nq,), the branch used, the achieved
    division point and tip (task space, m) and the tip residual ``|tip - p|`` (m).

    Attributes:
        q: the joint vector, shape (nq,), rad (m for prismatic joints).
        branch: the ``(macro, micro)`` branch used, as given (each +1 or -1).
        division_point: the achieved division point ``p_M``, shape (task_dim,), m.
        tip: the achieved tip, shape (task_dim,), m.
        residual: ``|tip - p|``, m.
    """

    q: np.ndarray
    branch: tuple[int, ...]
    division_point: np.ndarray
    tip: np.ndarray
    residual: float


def _fit_limits(arm: Arm, q: np.ndarray, idx: np.ndarray) -> bool:
    """Shift revolute angles by 2 pi into their limits; False if impossible."""
    for k in idx:
        j = arm.joints[k]
        if j.kind != "revolute" or (q[k] >= j.lower and q[k] <= j.upper):
            continue
        for shift in (2 * np.pi, -2 * np.pi):
            if j.lower <= q[k] + shift <= j.upper:
                q[k] += shift
                break
        else:
            return False
    return True


def _planar_chain(arm: Arm) -> PlanarChain:
    """The planar chain of an arm with a closed-form sub-arm (closed forms are planar)."""
    ch = arm.planar_chain
    if ch is None:
        raise InternalError(f"arm {arm.name!r} has a closed-form sub-arm but no planar chain")
    return ch


def split_ik(
    arm: Arm,
    p: ArrayLike,
    p_M: ArrayLike,
    branch: Sequence[int] = (1, 1),
    q_seed: ArrayLike | None = None,
) -> IKSolution:
    """Joint angles putting the division point on ``p_M`` and the tip on ``p`` (eqs. 14-18).

    ``branch = (macro, micro)``, each +1 or -1, selects the elbow of a closed-form planar 2R
    sub-arm, or the aspect (sign of det of the sub-arm Jacobian) of a numeric sub-arm, whose
    solution closest to ``q_seed`` (default zeros) within that aspect is returned
    (:mod:`mmm.kinematics.numeric_ik`).
    Raises :class:`UnreachableError` naming the sub-arm, the point and the missing distance.

    Args:
        arm: the arm.
        p: the task point (tip), shape (task_dim,), m.
        p_M: the division point, shape (task_dim,), m.
        branch: ``(macro, micro)``, each +1 or -1.
        q_seed: joint vector, shape (nq,), rad or m: the start of the numeric solve and the
            reference for choosing among a branch's solutions; default zeros.  Closed-form
            sub-arms ignore it, other entries keep its values.

    Returns:
        The :class:`IKSolution`; angles of revolute joints shifted by 2 pi into their limits.

    Raises:
        InputError: malformed ``p``, ``p_M``, ``branch`` or ``q_seed``.
        UnreachableError: ``p_M`` out of the macro's reach (eq. 19), ``p`` out of the micro's
            reach from ``p_M`` (eq. 20), no solution of the branch (numeric sub-arms), joint
            limits violated, or a numeric solve that did not converge (1e-6 m).
    """
    p = arm.check_point(p, "p")
    p_M = arm.check_point(p_M, "p_M")
    for b in branch:
        if b not in (1, -1):
            raise InputError(f"branch = {branch!r}; each entry must be +1 or -1")
    macro, micro = arm.two_link
    q = np.zeros(arm.n_joints) if q_seed is None else arm.check_q(q_seed, "q_seed").copy()
    if macro is not None:
        ch = _planar_chain(arm)
        k1, k2 = macro.joints
        base = ch.r0[k1]
        phi1 = _angle(ch.r0[k2] - ch.r0[k1])
        q1, q2, miss = solve_two_link(macro, base, phi1, p_M, branch[0])
        if miss > 1e-12:
            r = float(np.linalg.norm(p_M - base))
            raise UnreachableError(
                f"division point {p_M.tolist()} is out of the macro's reach: distance {r:.6g} m "
                f"from its base, reach [{macro.r_min:.6g}, {macro.r_max:.6g}] m (eq. 19), "
                f"missing {float(miss):.6g} m",
                point=p_M,
                missing=float(miss),
            )
        q[k1], q[k2] = q1, q2
    else:
        q = solve_sub_arm(arm, "macro", p_M, q, branch[0])
    if micro is not None:
        ch = _planar_chain(arm)
        pts = ch.points(q)
        k1, k2 = micro.joints
        base = pts.joints[k1]
        # world angle of segment 1 with the micro joints at zero (theta includes s1 q[k1])
        phi1 = float(pts.theta[k1] - ch.signs[k1] * q[k1]) + _angle(ch.r0[k2] - ch.r0[k1])
        q3, q4, miss = solve_two_link(micro, base, phi1, p, branch[1])
        if miss > 1e-12:
            r = float(np.linalg.norm(p - base))
            raise UnreachableError(
                f"task point {p.tolist()} is out of the micro's reach from division point "
                f"{p_M.tolist()}: distance {r:.6g} m, reach [{micro.r_min:.6g}, "
                f"{micro.r_max:.6g}] m (eq. 20), missing {float(miss):.6g} m",
                point=p,
                missing=float(miss),
            )
        q[k1], q[k2] = q3, q4
    else:
        q = solve_sub_arm(arm, "micro", p, q, branch[1])
    if not (_fit_limits(arm, q, arm.macro_idx) and _fit_limits(arm, q, arm.micro_idx)):
        raise UnreachableError(
            f"task point {p.tolist()} with division point {p_M.tolist()} and branch {branch} "
            f"needs joint angles {q.tolist()} outside the joint limits "
            f"{list(zip(arm.lower.tolist(), arm.upper.tolist(), strict=True))}",
            point=p,
        )
    div = arm.division_point(q)
    tip = arm.tip(q)
    res = float(np.linalg.norm(tip - p))
    if res > 1e-6 or np.linalg.norm(div - p_M) > 1e-6:
        raise UnreachableError(
            f"numeric IK did not converge: tip {tip.tolist()} vs {p.tolist()}, division point "
            f"{div.tolist()} vs {p_M.tolist()}",
            point=p,
            missing=res,
        )
    return IKSolution(q=q, branch=tuple(branch), division_point=div, tip=tip, residual=res)
