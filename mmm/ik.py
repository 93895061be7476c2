"""Split inverse kinematics of task space division (paper eqs. 14-20).

The macro places the division point ``p_M`` (eq. 15/17), the micro then puts the tip on the task
point ``p`` (eq. 16/18).  Planar sub-arms with two revolute joints are solved in closed form
(law of cosines, two branches ``+1``/``-1``: the sign of the elbow's relative angle); any other
sub-arm (spatial, prismatic, ...) is solved numerically by :mod:`mmm.spatial_ik`: all solutions
are found from a deterministic seed set, the branch ``+1``/``-1`` is the sign of the sub-arm's
Jacobian determinant (its aspect) and, within a branch, the solution closest to ``q_seed``
(eq. 33 metric) is returned.  Reachability (eqs. 19-20, with inner radii such as ``|l1 - l2|``) is
checked first; an unreachable request raises :class:`~mmm.errors.UnreachableError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import MmmError, UnreachableError
from .linalg import wrap_angle
from .spatial_ik import solve_sub_arm

__all__ = ["IKSolution", "Reach", "TwoLink", "reach", "solve_two_link", "split_ik"]


@dataclass(frozen=True)
class Reach:
    """Reach annuli (m) of the sub-arms: macro (base -> division point, eq. 19) and micro
    (first micro joint -> tip, eq. 20).  ``closed_form`` says whether each is a planar 2R arm,
    for which the annulus is exact; otherwise the radii are bounds from the link lengths."""

    macro_min: float
    macro_max: float
    micro_min: float
    micro_max: float
    closed_form: tuple[bool, bool]


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`split_ik`: joint vector ``q`` (nq,), the branch used, the achieved
    division point and tip (task space, m) and the tip residual ``|tip - p|`` (m)."""

    q: np.ndarray
    branch: tuple[int, int]
    division_point: np.ndarray
    tip: np.ndarray
    residual: float


@dataclass(frozen=True)
class TwoLink:
    """A planar 2R sub-arm in closed form: segment lengths ``a``, ``b`` (m), the zero-angle
    relative angle ``beta0`` of segment 2 w.r.t. segment 1 (rad), the axis senses ``s1``, ``s2``
    and the chain indices of its joints."""

    a: float
    b: float
    beta0: float
    s1: float
    s2: float
    joints: tuple[int, int]

    @property
    def r_min(self) -> float:
        return abs(self.a - self.b)

    @property
    def r_max(self) -> float:
        return self.a + self.b


def solve_two_link(link: TwoLink, base, phi1, target, branch):
    """Closed-form 2R IK, batched: returns (q1, q2, missing) with ``missing`` >= 0 the distance
    (m) by which the target misses the annulus.  ``phi1``: world angle of segment 1 at zero
    joint angles (rad); ``branch``: +1 or -1 (arrays broadcast)."""
    d = np.asarray(target, dtype=float) - np.asarray(base, dtype=float)
    r = np.linalg.norm(d, axis=-1)
    missing = np.maximum(np.maximum(r - link.r_max, link.r_min - r), 0.0)
    c = np.clip((r**2 - link.a**2 - link.b**2) / (2 * link.a * link.b), -1.0, 1.0)
    gamma = np.asarray(branch) * np.arccos(c)
    psi = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(
        link.b * np.sin(gamma), link.a + link.b * np.cos(gamma)
    )
    q1 = wrap_angle(link.s1 * (psi - phi1))
    q2 = wrap_angle(link.s2 * (gamma - link.beta0))
    return q1, q2, missing


def _angle(v) -> float:
    return float(np.arctan2(v[1], v[0]))


def two_link_models(arm):
    """Closed-form models of (macro, micro), each ``None`` where not a planar 2R sub-arm."""
    cached = getattr(arm, "_two_link_cache", None)
    if cached is not None:
        return cached
    out = [None, None]
    if arm.plane is not None:
        from .planar import PlanarChain

        ch = PlanarChain.from_arm(arm)
        for s, idx, end in ((0, arm.macro_idx, ch.div0), (1, arm.micro_idx, ch.tip0)):
            if len(idx) != 2 or ch.prismatic[idx].any():
                continue
            k1, k2 = int(idx[0]), int(idx[1])
            seg1 = ch.r0[k2] - ch.r0[k1]
            seg2 = end - ch.r0[k2]
            a, b = float(np.linalg.norm(seg1)), float(np.linalg.norm(seg2))
            if a < 1e-9 or b < 1e-9:
                continue
            out[s] = TwoLink(
                a=a,
                b=b,
                beta0=float(wrap_angle(_angle(seg2) - _angle(seg1))),
                s1=float(ch.signs[k1]),
                s2=float(ch.signs[k2]),
                joints=(k1, k2),
            )
        arm._planar_chain = ch
    arm._two_link_cache = tuple(out)
    return arm._two_link_cache


def reach(arm) -> Reach:
    """Reach annuli of the macro and micro (eqs. 19-20)."""
    macro, micro = two_link_models(arm)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(arm.neutral()))
    pts = [data.oMi[j.joint_id].translation for j in arm.joints]

    def bound(idx, end):
        chain = [pts[k] for k in idx] + [end]
        lengths = [np.linalg.norm(chain[i + 1] - chain[i]) for i in range(len(chain) - 1)]
        prism = sum(
            max(abs(arm.joints[k].lower), abs(arm.joints[k].upper))
            for k in idx
            if arm.joints[k].kind == "prismatic"
        )
        total = float(sum(lengths) + prism)
        return 0.0, total

    div = data.oMf[arm._div_fid].translation
    tip = data.oMf[arm._tip_fid].translation
    mmin, mmax = (macro.r_min, macro.r_max) if macro else bound(arm.macro_idx, div)
    umin, umax = (micro.r_min, micro.r_max) if micro else bound(arm.micro_idx, tip)
    return Reach(mmin, mmax, umin, umax, (macro is not None, micro is not None))


def _fit_limits(arm, q: np.ndarray, idx) -> bool:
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


def split_ik(arm, p, p_M, branch=(1, 1), q_seed=None) -> IKSolution:
    """Joint angles putting the division point on ``p_M`` and the tip on ``p`` (eqs. 14-18).

    ``branch = (macro, micro)``, each +1 or -1, selects the elbow of a closed-form planar 2R
    sub-arm, or the aspect (sign of det of the sub-arm Jacobian) of a numeric sub-arm, whose
    solution closest to ``q_seed`` (default zeros) within that aspect is returned
    (:mod:`mmm.spatial_ik`).
    Raises :class:`UnreachableError` naming the sub-arm, the point and the missing distance.
    """
    p = arm.check_point(p, "p")
    p_M = arm.check_point(p_M, "p_M")
    for b in branch:
        if b not in (1, -1):
            raise MmmError(f"branch = {branch!r}; each entry must be +1 or -1")
    macro, micro = two_link_models(arm)
    q = np.zeros(arm.nq) if q_seed is None else arm.check_q(q_seed, "q_seed").copy()
    if macro is not None:
        ch = arm._planar_chain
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
        ch = arm._planar_chain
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
