"""Deflected shapes of flexible links, for drawing.

A flexible link's deflection is known at its tip only (``eps`` m, ``alpha`` rad per bending plane,
see :mod:`mmm.kinematics.arm`).  The viewer draws the beam as the cubic through the clamped root and that tip
state (Hermite interpolation: ``w(0) = w'(0) = 0``, ``w(L) = eps``, ``w'(L) = alpha``), which is
the exact small-deflection shape of a cantilever loaded by a tip force and a tip moment.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from ..description import FlexibleLink

__all__ = ["beam_points", "beam_transform", "shape"]


def shape(s: ArrayLike, length: float, eps: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubic beam shape: lateral displacement ``w(s)`` (m) and slope ``w'(s)`` (rad).

    ``s`` (m) along the undeformed link from its root; the clamped root has ``w = w' = 0`` and
    the tip ``w(L) = eps``, ``w'(L) = alpha``.

    Args:
        s: arc length(s) along the undeformed link from its root, m (scalar or any shape).
        length: the link length ``L``, m.
        eps: tip displacement in the bending plane, m.
        alpha: tip slope in the bending plane, rad.

    Returns:
        ``w`` (m) and ``w'`` (rad), arrays of the shape of ``s``.
    """
    xi = np.asarray(s, dtype=float) / length
    w = eps * (3 * xi**2 - 2 * xi**3) + alpha * length * (xi**3 - xi**2)
    dw = eps * (6 * xi - 6 * xi**2) / length + alpha * (3 * xi**2 - 2 * xi)
    return w, dw


def _planes(eps: ArrayLike, alpha: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    e = np.atleast_1d(np.asarray(eps, dtype=float))
    a = np.atleast_1d(np.asarray(alpha, dtype=float))
    return np.pad(e, (0, 2 - e.size)), np.pad(a, (0, 2 - a.size))


def beam_transform(flex: FlexibleLink, s: float, eps: ArrayLike, alpha: ArrayLike) -> pin.SE3:
    """Rigid displacement, in the link's joint frame, of a body attached at ``s`` (m) on the beam.

    ``eps``/``alpha``: scalars (planar) or pairs (two bending planes).  At ``s = L`` this is the
    tip displacement :class:`mmm.Arm` applies in its deflected kinematics
    (:meth:`mmm.Arm.deflected_joint_placements`).

    Args:
        flex: the flexible link.
        s: where the body is attached, m along the undeformed link from its root.
        eps: tip displacement(s), m: a scalar (planar) or a pair (planes n1, n2).
        alpha: tip slope(s), rad: the same shape as ``eps``.

    Returns:
        The displacement of the body in the link's joint frame.
    """
    e, a = _planes(eps, alpha)
    w1, d1 = shape(s, flex.length, e[0], a[0])
    w2, d2 = shape(s, flex.length, e[1], a[1])
    R = flex.beam_rotation
    u = R[:, 0]
    base = pin.SE3(R, s * u)
    moved = pin.SE3(R @ pin.exp3(np.array([0.0, -d2, d1])), s * u + w1 * R[:, 1] + w2 * R[:, 2])
    return moved * base.inverse()


def beam_points(flex: FlexibleLink, eps: ArrayLike, alpha: ArrayLike, n: int = 16) -> np.ndarray:
    """``n + 1`` points (m, joint frame of the link) along the deflected beam, root to tip.

    Args:
        flex: the flexible link.
        eps: tip displacement(s), m: a scalar (planar) or a pair (planes n1, n2).
        alpha: tip slope(s), rad: the same shape as ``eps``.
        n: the number of intervals.

    Returns:
        The points (n + 1, 3), m, in the link's joint frame.
    """
    e, a = _planes(eps, alpha)
    s = np.linspace(0.0, flex.length, n + 1)
    w1, _ = shape(s, flex.length, e[0], a[0])
    w2, _ = shape(s, flex.length, e[1], a[1])
    R = flex.beam_rotation
    return s[:, None] * R[:, 0] + w1[:, None] * R[:, 1] + w2[:, None] * R[:, 2]
