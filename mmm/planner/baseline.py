"""Baseline strategies for the figures (paper Fig. 5a, 5b).

* ``"fixed"``: the micro is held at a constant configuration and the macro alone tracks the
  tip (a flexible arm without macro-micro architecture).  The micro configuration defaults to
  the one the full planner picks for the first sample (``a1 = 1, a2 = 0``); the macro follows
  by Newton steps on the Pinocchio model from the previous sample.
* ``"tip"``: the division point is put on the task point (or as close as the micro's inner
  radius and the macro's reach allow) and the micro is folded (``p_m = 0``, eq. 14): it does
  not take part in the planning and only compensates.  A folded 2R micro with equal links is
  singular (``Ic = 0``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InternalError, UnreachableError
from ..kinematics import TwoLink, solve_two_link
from ..linalg import damped_pinv, wrap_angle

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from ..paths import Path

__all__ = ["REACH_SMOOTHING", "fixed_micro", "fixed_micro_search", "smooth_reach", "tip_division"]


def _macro_newton(
    arm: Arm, q: np.ndarray, p: np.ndarray, iters: int = 60, tol: float = 1e-12
) -> tuple[np.ndarray, float]:
    """Move the macro joints of ``q`` to put the tip on ``p`` (micro frozen)."""
    q = q.copy()
    M = arm.macro_idx
    err = p - arm.tip(q)
    for _ in range(iters):
        if np.linalg.norm(err) < tol:
            break
        J = arm.jacobians(q).tip_macro
        q[M] += damped_pinv(J, 1e-6).matrix @ err
        err = p - arm.tip(q)
    return q, float(np.linalg.norm(err))


def _fixed_two_link(arm: Arm, path: Path, q0: np.ndarray) -> np.ndarray:
    """Closed form for a planar 2R macro carrying a frozen micro: one effective 2R arm whose
    second link runs from the elbow joint to the tip."""
    macro, _ = arm.two_link
    ch = arm.planar_chain
    if macro is None or ch is None:
        raise InternalError(f"arm {arm.name!r}: the macro is not a closed-form planar 2R arm")
    k1, k2 = macro.joints
    qz = q0.copy()
    qz[[k1, k2]] = 0.0
    tip0 = ch.points(qz).tip
    seg1, seg2 = ch.r0[k2] - ch.r0[k1], tip0 - ch.r0[k2]
    ang = np.arctan2
    eff = TwoLink(
        a=float(np.linalg.norm(seg1)),
        b=float(np.linalg.norm(seg2)),
        beta0=float(wrap_angle(ang(seg2[1], seg2[0]) - ang(seg1[1], seg1[0]))),
        s1=macro.s1,
        s2=macro.s2,
        joints=macro.joints,
    )
    phi1 = float(ang(seg1[1], seg1[0]))
    # the branch that reproduces q0's macro at the first sample
    branch = 1
    for b in (1, -1):
        a1, a2, _ = solve_two_link(eff, ch.r0[k1], phi1, path.points[0], b)
        if np.allclose(np.cos([a1 - q0[k1], a2 - q0[k2]]), 1.0, atol=1e-9):
            branch = b
    q1, q2, miss = solve_two_link(eff, ch.r0[k1], phi1, path.points, branch)
    bad = np.flatnonzero(miss > 1e-9)
    if bad.size:
        i = int(bad[0])
        raise UnreachableError(
            f"fixed-micro baseline: path sample {i} at {path.points[i].tolist()} m is out of "
            f"reach of the macro with the micro held at {q0[arm.micro_idx].tolist()} rad "
            f"(effective reach [{eff.r_min:.4g}, {eff.r_max:.4g}] m, missing {miss[i]:.4g} m)",
            point=path.points[i],
            index=i,
            missing=float(miss[i]),
        )
    q = np.repeat(q0[None], len(path), axis=0)
    q[:, k1], q[:, k2] = q1, q2
    return q


def fixed_micro(arm: Arm, path: Path, q0: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Joint trajectory (N, nq) with the micro at ``q0``'s micro angles; returns (q, branches).

    A planar 2R macro is solved in closed form (the branch that reproduces ``q0``'s macro at
    the first sample); any other macro by damped Newton steps from the previous sample.

    Args:
        arm: the arm.
        path: the task path (N samples, m).
        q0: joint angles (nq,) rad: the micro's are held, the macro's seed the first sample.

    Returns:
        ``(q, branches)``: joint angles (N, nq) rad and IK branches (N, 2), all +1.

    Raises:
        UnreachableError: the macro cannot put the tip on a path sample with the micro held.
    """
    if arm.two_link[0] is not None:
        return _fixed_two_link(arm, path, np.asarray(q0, dtype=float)), np.ones(
            (len(path), 2), dtype=int
        )
    q = np.empty((len(path), arm.n_joints))
    cur = np.asarray(q0, dtype=float).copy()
    for i, p in enumerate(path.points):
        cur, res = _macro_newton(arm, cur, p)
        if res > 1e-9:
            raise UnreachableError(
                f"fixed-micro baseline: path sample {i} at {p.tolist()} m cannot be reached by "
                f"the macro with the micro held at {cur[arm.micro_idx].tolist()} rad "
                f"(residual {res:.3g} m)",
                point=p,
                index=i,
                missing=res,
            )
        q[i] = cur
    return q, np.ones((len(path), 2), dtype=int)


def fixed_micro_search(arm: Arm, path: Path, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fixed_micro` with the micro held at ``q0``'s micro angles if the macro then reaches
    the whole path; otherwise at the nearest micro configuration (eq. 33 metric to ``q0``'s)
    among the stretched micro and a 12-per-joint grid of micro angles that does.

    Args:
        arm: the arm.
        path: the task path.
        q0: joint angles (nq,) rad whose micro part is preferred.

    Returns:
        ``(q, branches)`` of :func:`fixed_micro`.

    Raises:
        UnreachableError: no tried micro configuration lets the macro reach every sample.
    """
    q0 = np.asarray(q0, dtype=float)
    micro = arm.micro_idx
    grid = np.linspace(-np.pi, np.pi, 12, endpoint=False)
    cands = [q0[micro], np.zeros(len(micro))]
    if arm.two_link[0] is not None:  # closed form: trying many is cheap
        mesh = np.stack(np.meshgrid(*([grid] * len(micro)), indexing="ij"), -1).reshape(
            -1, len(micro)
        )
        d = np.sum(arm.weights[micro] * wrap_angle(mesh - q0[micro]) ** 2, axis=1)
        cands += list(mesh[np.argsort(d, kind="stable")])
    first_error: UnreachableError | None = None
    for c in cands:
        qc = q0.copy()
        qc[micro] = c
        try:
            return fixed_micro(arm, path, qc)
        except UnreachableError as exc:
            first_error = first_error or exc
    raise first_error or UnreachableError("fixed-micro baseline: no micro configuration found")


#: margin and blend width of the ``tip`` baseline's division distance, as a fraction of the
#: macro's reach (:func:`smooth_reach`)
REACH_SMOOTHING = 0.05


def smooth_reach(distance: float, reach: float, width: float = REACH_SMOOTHING) -> float:
    """The ``tip`` baseline's division distance from the macro's base (m): the task point's
    distance ``d`` up to ``R_s - w``, then a C1 quadratic blend that saturates at
    ``R_s = R (1 - width)`` from ``d = R_s + w`` on (``w = width R``).

    The macro stays short of straight: a macro that straightens at its reach turns its
    elbow like ``sqrt(R - d)``, with unbounded joint acceleration where the path crosses it.

    Args:
        distance: distance of the task point from the macro's base, m.
        reach: the macro's reach ``R``, m.
        width: the margin and the blend's half-width as a fraction of ``reach``.

    Returns:
        The division point's distance from the base, m.
    """
    w = width * reach
    r_s = reach - w
    if distance <= r_s - w:
        return float(distance)
    if distance >= r_s + w:
        return float(r_s)
    return float(distance - (distance - (r_s - w)) ** 2 / (4 * w))


def tip_division(arm: Arm, path: Path, branch: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Division point on the task point, micro folded; returns (q, branches).

    Where the micro's inner radius forbids ``p_M = p``, the division point is the nearest
    point it allows; near and beyond the macro's reach its distance from the base saturates
    smoothly 5 % short of the reach (:func:`smooth_reach`), so the micro unfolds gradually
    there and the macro never straightens.

    Args:
        arm: the arm.
        path: the task path (N samples, m).
        branch: macro IK branch, +1 or -1.

    Returns:
        ``(q, branches)``: joint angles (N, nq) rad and IK branches (N, 2) (macro, micro).

    Raises:
        UnreachableError: a sample's division point has no inverse kinematics within the
            joint limits (with either macro branch).
        InternalError: a sample leaves the tip more than 1e-6 m off the path.
    """
    g = arm.reach_geometry
    _, micro = arm.two_link
    q = np.empty((len(path), arm.n_joints))
    branches = np.tile([branch, 1], (len(path), 1))
    prev = None

    def closest(p, pM, i):
        """The split IK of both micro branches nearest (eq. 33 metric) to the previous sample
        (the other macro branch only where ``branch`` has no solution within the limits)."""
        best, best_b, best_d = None, (branch, 1), np.inf
        for mb in (branch, -branch):
            for b in (1, -1):
                try:
                    sol = arm.ik(p, pM, branch=(mb, b), q_seed=prev)
                except UnreachableError:
                    continue
                d = 0.0 if prev is None else float(np.sum(arm.joint_difference(sol.q, prev) ** 2))
                if d < best_d:
                    best, best_b, best_d = sol.q, (mb, b), d
            if best is not None:
                break
        if best is None:
            raise UnreachableError(
                f"path sample {i} (of {len(path)}) at {np.round(p, 4).tolist()} m: the 'tip' "
                f"baseline's division point {np.round(pM, 4).tolist()} m (on the task point, or "
                "as near as the micro and macro allow) has no inverse kinematics within the "
                "joint limits; this baseline cannot follow this path",
                point=p,
                index=i,
            )
        return best, best_b

    for i, p in enumerate(path.points):
        pM = p.copy()
        v = g.base - p
        nv = float(np.linalg.norm(v))
        u = v / nv if nv > 0 else np.eye(arm.task_dim)[0]
        if g.micro_min > 0:
            # as close as possible: on the micro's inner circle, towards the macro base
            pM = p + g.micro_min * u
        # (and no further from the task point than the micro reaches)
        r_M = max(smooth_reach(nv, g.macro_max), nv - g.micro_max)
        if r_M < nv:
            # near or beyond the macro's reach: the division point stays short of it,
            # approached smoothly (a macro that straightens at its reach turns its elbow
            # with unbounded joint acceleration)
            pM = g.base - r_M * u
        if micro is not None and np.linalg.norm(pM - p) < 1e-12:
            # folded micro: its first joint as it would be when the micro starts to unfold
            # outwards (continuous with the samples beyond the macro's reach), the second joint
            # folded exactly
            qi, b = closest(p - 1e-4 * u, pM, i)
            k2 = micro.joints[1]
            qi[k2] = float(wrap_angle(micro.s2 * (np.pi - micro.beta0)))
        else:
            qi, b = closest(p, pM, i)
        branches[i] = b
        res = float(np.linalg.norm(arm.tip(qi) - p))
        if res > 1e-6:
            raise InternalError(
                f"tip-division baseline: sample {i} leaves the tip {res:.3g} m off the path"
            )
        q[i] = qi
        prev = qi
    return q, branches
