"""Closed-form inverse kinematics of a yaw-pitch-pitch sub-arm (spatial 3R), batched.

A spatial sub-arm of three revolute joints whose second and third axes are parallel (direction
``b``), perpendicular to the first (``a``), with the second axis line meeting the first at a
point ``P0``: the UR5's shoulder and elbow, the macro and micro of ``urdf/spatial_6dof.urdf``.
Its end point is ``P0 + Rot(a, q1) (h b + w(q2, q3))`` with ``h`` the constant offset along
``b`` and ``w`` a planar 2R arm in the plane ``(c, a)``, ``c = b x a``.  Writing vectors of a
plane as complex numbers: ``(x + i h) e^{i q1} = r`` (``r``: the target's component normal to
``a`` in the basis ``(c, b)``), two shoulder solutions ``x = +-sqrt(|r|^2 - h^2)``; then the 2R
law of cosines in the ``(c, a)`` plane (a rotation by ``q`` about ``b`` multiplies by
``e^{-iq}``), two elbow solutions: four in all.  :func:`ypp_solutions` returns them;
:func:`ypp_structure` says whether a sub-arm has this form (tests compare with the numeric IK
of :mod:`mmm.kinematics.numeric_ik`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..linalg import wrap_angle

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["YPPStructure", "ypp_solutions", "ypp_structure"]

_TOL = 1e-9
#: tip residual (m) above which a closed-form split IK candidate counts as not solved (the
#: planner's IK check; :mod:`mmm.kinematics.ypp_split`)
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class YPPStructure:
    """A yaw-pitch-pitch sub-arm in its parent frame (the frame of the joint before it), m.

    Attributes:
        which: ``"macro"`` or ``"micro"``.
        a, b, c: unit vectors: first axis, the pitch axis direction, ``b x a``.
        p0: where the second axis line meets the first, m.
        h: offset of the end along ``b`` from ``p0``, m.
        L2, L3: the planar link vectors (complex, ``c + i a`` coordinates), m.
        s1, s2, s3: senses (+-1) of the joint axes along ``a``, ``b``, ``b``.
        aspect: (4,) the aspect (sign of det of the sub-arm's task Jacobian) of each of the four
            solutions of :func:`ypp_solutions`: ``det J = (r . c(q1)) (b . (r2 x r3))`` has the
            sign of the shoulder choice times that of the elbow choice, up to a constant sign
            found once from the numeric aspect.
    """

    which: str
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    p0: np.ndarray
    h: float
    L2: complex
    L3: complex
    s1: float
    s2: float
    s3: float
    aspect: tuple[int, int, int, int] = (1, -1, -1, 1)


def ypp_structure(arm: Arm, which: str) -> YPPStructure | None:
    """The :class:`YPPStructure` of sub-arm ``which``, or ``None`` when it has not that form.

    Args:
        arm: the arm.
        which: ``"macro"`` or ``"micro"``.

    Returns:
        The structure (three revolute or continuous joints, axes 2 and 3 parallel and normal to
        axis 1, axis line 2 meeting axis line 1, within 1e-9), or ``None``.
    """
    if arm.task_dim != 3:
        return None
    idx = np.asarray(arm.macro_idx if which == "macro" else arm.micro_idx)
    if len(idx) != 3 or any(arm.joints[int(k)].kind == "prismatic" for k in idx):
        return None
    ch = arm.serial_chain
    k0, k1 = int(idx[0]), int(idx[-1]) + 1
    q0 = np.zeros(ch.n_joints)
    org, ax, R, o = ch._walk(q0, k0, k1, np.eye(3), np.zeros(3))
    end = o + R @ (ch.div_offset if which == "macro" else ch.tip_offset)
    a = ax[0] / np.linalg.norm(ax[0])
    b = ax[1] / np.linalg.norm(ax[1])
    if abs(a @ b) > _TOL or np.linalg.norm(np.cross(b, ax[2] / np.linalg.norm(ax[2]))) > _TOL:
        return None
    # closest points of the lines (org[0], a) and (org[1], b): a perpendicular, so they meet
    # when org[1] - org[0] has no component along a x b
    n = np.cross(a, b)
    d = org[1] - org[0]
    if abs(d @ n) > _TOL:
        return None
    p0 = org[0] + a * (d @ a)
    c = np.cross(b, a)

    def planar(v: np.ndarray) -> complex:
        return complex(v @ c, v @ a)

    out = YPPStructure(
        which=which,
        a=a,
        b=b,
        c=c,
        p0=p0,
        h=float((end - p0) @ b),
        L2=planar(org[2] - p0),
        L3=planar(end - org[2]),
        s1=1.0,
        s2=float(np.sign(ax[1] @ b)),
        s3=float(np.sign(ax[2] @ b)),
    )
    return _calibrated(arm, out, idx)


def _calibrated(arm: Arm, s: YPPStructure, idx: np.ndarray) -> YPPStructure | None:
    """``s`` with the constant sign of its aspect pattern, from the numeric aspect at a generic
    configuration (``None`` if the pattern does not hold there: not this structure)."""
    ch = arm.serial_chain
    q = np.zeros(arm.n_joints)
    q[idx] = [0.3, 0.7, 1.1]
    R, o = ch.base(q, s.which)
    pts = ch.points(q)
    end = pts.division if s.which == "macro" else pts.tip
    qs, ok = ypp_solutions(s, (R.T @ (end - o))[None])
    rows = np.repeat(q[None], 4, axis=0)
    rows[:, idx] = qs[0]
    det = np.linalg.det(ch.sub_jacobian(ch.points(rows), s.which))
    got = np.where(det < 0, -1, 1)  # numeric_ik.aspect
    pattern = np.array([1, -1, -1, 1])
    if not ok.all() or not (np.all(got == pattern) or np.all(got == -pattern)):
        return None
    sign = int(got[0])
    return replace(s, aspect=(sign, -sign, -sign, sign))


def ypp_solutions(s: YPPStructure, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All four solutions for targets in the sub-arm's parent frame.

    Args:
        s: the sub-arm's structure.
        target: end points in the parent frame, shape (B, 3), m.

    Returns:
        ``(q, ok)``: joint angles (B, 4, 3), rad, wrapped into (-pi, pi] (solutions ordered
        shoulder +/-, elbow +/-), and ``ok`` (B, 4): reachable (1e-12 m slack).
    """
    t = np.asarray(target, dtype=float) - s.p0
    z = t @ s.a
    r = t @ s.c + 1j * (t @ s.b)
    rho2 = (r * r.conj()).real
    x2 = rho2 - s.h * s.h
    ok_sh = x2 >= -1e-12
    x = np.sqrt(np.maximum(x2, 0.0))
    A2, B2 = abs(s.L2) ** 2, abs(s.L3) ** 2
    qs = np.empty((len(t), 4, 3))
    ok = np.empty((len(t), 4), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, sx in enumerate((1.0, -1.0)):
            xs = sx * x
            q1 = np.angle(r) - np.angle(xs + 1j * s.h)
            w = xs + 1j * z  # the planar target
            d2 = (w * w.conj()).real
            u = 0.5 + (A2 - B2) / (2 * d2)
            hh = A2 / d2 - u * u
            ok_el = (hh >= -1e-12) & (d2 > 1e-24)
            hq = np.sqrt(np.maximum(hh, 0.0))
            for j, se in enumerate((1.0, -1.0)):
                e = w * (u + 1j * se * hq)  # the elbow
                th2 = -np.angle(e / s.L2)  # rotation about b by theta: times e^{-i theta}
                th23 = -np.angle((w - e) / s.L3)
                k = 2 * i + j
                qs[:, k, 0] = s.s1 * q1
                qs[:, k, 1] = s.s2 * th2
                qs[:, k, 2] = s.s3 * (th23 - th2)
                ok[:, k] = ok_sh & ok_el
    qs = wrap_angle(qs)
    return qs, ok & np.isfinite(qs).all(axis=-1)
