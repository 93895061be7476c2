"""Reach of the sub-arms (paper eqs. 19-20) and of the whole arm.

The macro places the division point within an annulus (spherical shell) about its base, the
micro places the tip within an annulus about the division point.  For a planar 2R sub-arm the
annulus is exact (``|a - b| <= r <= a + b``); for any other sub-arm the radii are bounds from
the link lengths.  The tip's workspace is the Minkowski sum of the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["Reach", "ReachGeometry", "Workspace", "reach", "reach_geometry", "workspace"]


@dataclass(frozen=True)
class Reach:
    """Reach annuli (m) of the sub-arms.

    Attributes:
        macro_min: inner radius of the macro's reach (base -> division point, eq. 19), m.
        macro_max: outer radius, m.
        micro_min: inner radius of the micro's reach (first micro joint -> tip, eq. 20), m.
        micro_max: outer radius, m.
        closed_form: (macro, micro): whether each is a planar 2R arm, for which the annulus is
            exact; otherwise the radii are bounds from the link lengths.
    """

    macro_min: float
    macro_max: float
    micro_min: float
    micro_max: float
    closed_form: tuple[bool, bool]


def reach(arm: Arm) -> Reach:
    """Reach annuli of the macro and micro (eqs. 19-20); cached as :meth:`mmm.Arm.reach`.

    Args:
        arm: the arm.

    Returns:
        The :class:`Reach`: exact for planar 2R sub-arms, else ``[0, sum of the link lengths
        (+ the largest prismatic strokes)]``, m.
    """
    macro, micro = arm.two_link
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(arm.neutral()))
    pts = [data.oMi[j.joint_id].translation for j in arm.joints]

    def bound(idx: np.ndarray, end: np.ndarray) -> tuple[float, float]:
        chain = [pts[k] for k in idx] + [end]
        lengths = [np.linalg.norm(chain[i + 1] - chain[i]) for i in range(len(chain) - 1)]
        prism = sum(
            max(abs(arm.joints[k].lower), abs(arm.joints[k].upper))
            for k in idx
            if arm.joints[k].kind == "prismatic"
        )
        total = float(sum(lengths) + prism)
        return 0.0, total

    div = data.oMf[arm.division_frame_id].translation
    tip = data.oMf[arm.tip_frame_id].translation
    mmin, mmax = (macro.r_min, macro.r_max) if macro else bound(arm.macro_idx, div)
    umin, umax = (micro.r_min, micro.r_max) if micro else bound(arm.micro_idx, tip)
    return Reach(mmin, mmax, umin, umax, (macro is not None, micro is not None))


@dataclass(frozen=True)
class ReachGeometry:
    """Macro base and sub-arm reach radii, as the planner's division regions use them.

    Attributes:
        base: the macro's first joint in task coordinates, m.
        macro_min, macro_max, micro_min, micro_max: the radii of :class:`Reach`, m.
        branch_bits: (macro, micro): 1 for a non-redundant sub-arm (two IK branches: the elbow
            sign of a planar 2R arm, the aspect of a numeric one), else 0.
    """

    base: np.ndarray
    macro_min: float
    macro_max: float
    micro_min: float
    micro_max: float
    branch_bits: tuple[int, int]


def reach_geometry(arm: Arm) -> ReachGeometry:
    """The :class:`ReachGeometry` of ``arm``; cached as :attr:`mmm.Arm.reach_geometry`.

    Args:
        arm: the arm.

    Returns:
        Its :class:`ReachGeometry` (base in task coordinates, m; radii of :func:`reach`, m).
    """
    r = arm.reach()
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(arm.neutral()))
    base = arm.to_task(data.oMi[arm.joints[int(arm.macro_idx[0])].joint_id].translation)
    return ReachGeometry(
        base=np.asarray(base, dtype=float),
        macro_min=float(r.macro_min),
        macro_max=float(r.macro_max),
        micro_min=float(r.micro_min),
        micro_max=float(r.micro_max),
        branch_bits=(int(arm.n_macro == arm.task_dim), int(arm.n_micro == arm.task_dim)),
    )


@dataclass(frozen=True)
class Workspace:
    """Reachable set of the tip in task space: an annulus (shell) about the macro ``base`` (m),
    the Minkowski sum of the macro (eq. 19) and micro (eq. 20) reach annuli."""

    base: np.ndarray
    r_min: float
    r_max: float

    def missing(self, points: ArrayLike) -> np.ndarray:
        """Distance (m) by which each point (..., task_dim) misses the workspace (0 inside).

        Args:
            points: task-space points, shape (..., task_dim), m.

        Returns:
            The distances, shape (...), m (>= 0).
        """
        r = np.linalg.norm(np.asarray(points, dtype=float) - self.base, axis=-1)
        return np.maximum(np.maximum(r - self.r_max, self.r_min - r), 0.0)


def workspace(arm: Arm) -> Workspace:
    """The tip workspace of ``arm`` from its sub-arm reach; :meth:`mmm.Arm.workspace`.

    Args:
        arm: the arm.

    Returns:
        The :class:`Workspace`: ``r_max = macro_max + micro_max``, ``r_min = max(0,
        macro_min - micro_max, micro_min - macro_max)``, m.
    """
    g = arm.reach_geometry
    r_max = g.macro_max + g.micro_max
    r_min = max(0.0, g.macro_min - g.micro_max, g.micro_min - g.macro_max)
    return Workspace(base=g.base, r_min=r_min, r_max=r_max)
