"""Closed-form planar 2R sub-arms (paper eqs. 17-18): the law of cosines, batched.

A planar sub-arm with two revolute joints about the plane normal has two IK solutions per
reachable target, its *branches* ``+1``/``-1`` (the sign of the elbow's relative angle).  Its
reach is the annulus ``|a - b| <= r <= a + b`` (eqs. 19-20).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..linalg import wrap_angle

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["TwoLink", "solve_two_link", "two_link_models"]


@dataclass(frozen=True)
class TwoLink:
    """A planar 2R sub-arm in closed form.

    Attributes:
        a: length of segment 1 (joint 1 -> joint 2), m.
        b: length of segment 2 (joint 2 -> the sub-arm's end), m.
        beta0: relative angle of segment 2 w.r.t. segment 1 at zero joint angles, rad.
        s1: sense (+-1) of joint 1's axis w.r.t. the plane normal.
        s2: sense (+-1) of joint 2's axis.
        joints: chain indices of the two joints.
    """

    a: float
    b: float
    beta0: float
    s1: float
    s2: float
    joints: tuple[int, int]

    @property
    def r_min(self) -> float:
        """Inner reach radius ``|a - b|``, m."""
        return abs(self.a - self.b)

    @property
    def r_max(self) -> float:
        """Outer reach radius ``a + b``, m."""
        return self.a + self.b


def solve_two_link(
    link: TwoLink,
    base: ArrayLike,
    phi1: float | np.ndarray,
    target: ArrayLike,
    branch: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form 2R IK, batched over leading axes.

    Args:
        link: the sub-arm.
        base: position of joint 1 (..., 2), m.
        phi1: world angle of segment 1 at zero joint angles (...), rad.
        target: where the sub-arm's end must go (..., 2), m.
        branch: +1 or -1 (arrays broadcast), shape (...).

    Returns:
        ``(q1, q2, missing)``, each of shape (...): the joint angles (rad, wrapped into
        (-pi, pi]) and the distance (m, >= 0) by which the target misses the reach annulus
        (0 when reachable; otherwise the angles point the stretched or folded sub-arm at the
        target).
    """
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


def _angle(v: np.ndarray) -> float:
    return float(np.arctan2(v[1], v[0]))


def two_link_models(arm: Arm) -> tuple[TwoLink | None, TwoLink | None]:
    """Closed-form models of (macro, micro), each ``None`` where not a planar 2R sub-arm.

    Use the cached :attr:`mmm.Arm.two_link` instead of calling this directly.

    Args:
        arm: the arm.

    Returns:
        ``(macro, micro)``: a :class:`TwoLink` for each sub-arm of a planar arm with two
        revolute (or continuous) joints and non-zero segments, else ``None``.
    """
    ch = arm.planar_chain
    if ch is None:
        return None, None
    out: list[TwoLink | None] = [None, None]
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
    return out[0], out[1]
