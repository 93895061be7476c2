"""Tip pose errors of a simulation of a pose-task arm (docs/pose.md).

:class:`~mmm.simulation.result.Simulation` records the tip's position; for a pose task the
orientation matters too.  :func:`pose_tracking` rebuilds the simulated tip pose from the
recorded joints and deflections (``tip_pose(q, eps, alpha)``) and compares it with the rigid
pose of the plan's joint reference ``q_plan`` (what the flexible arm should reproduce).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..kinematics.pose import pose_error, tip_pose

if TYPE_CHECKING:
    from ..kinematics import Arm
    from .result import Simulation

__all__ = ["PoseTracking", "pose_tracking"]


@dataclass(frozen=True)
class PoseTracking:
    """Tip pose errors along a simulation.

    Attributes:
        t: the evaluated times (K,), s.
        position: ``|p - p_plan|`` (K,), m.
        orientation: ``|log3(R R_plan^T)|`` (K,), rad.
    """

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray

    @property
    def position_rms(self) -> float:
        """RMS of the position error, m."""
        return float(np.sqrt(np.mean(self.position**2)))

    @property
    def orientation_rms(self) -> float:
        """RMS of the orientation error, rad."""
        return float(np.sqrt(np.mean(self.orientation**2)))


def pose_tracking(arm: Arm, sim: Simulation, every: int = 10) -> PoseTracking:
    """The simulated tip pose against the plan's rigid pose, every ``every`` control steps.

    Args:
        arm: the simulated arm.
        sim: the simulation.
        every: stride over the control steps (>= 1).

    Returns:
        The :class:`PoseTracking`.
    """
    idx = np.arange(0, len(sim.t), max(1, int(every)))
    pos, ori = np.empty(len(idx)), np.empty(len(idx))
    for i, k in enumerate(idx):
        e = pose_error(
            tip_pose(arm, sim.q[k], sim.eps[k], sim.alpha[k]), tip_pose(arm, sim.q_plan[k])
        )
        pos[i], ori[i] = np.linalg.norm(e[:3]), np.linalg.norm(e[3:])
    return PoseTracking(t=sim.t[idx].copy(), position=pos, orientation=ori)
