"""The reference a simulation tracks: the plan's joint trajectory sampled at the control steps.

The plan's samples are interpolated by a C2 cubic spline in time (positions, velocities and
accelerations); past the plan's last sample the reference holds it (``extend="hold"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

__all__ = ["Reference"]


@dataclass(frozen=True)
class Reference:
    """The reference at every control step (T steps).

    Attributes:
        t: times (T,), s.
        q, qd, qdd: joint angles (T, n_joints) rad, rates rad/s, accelerations rad/s^2.
        tip: the desired tip position (T, task_dim), m.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip: np.ndarray

    @classmethod
    def from_samples(
        cls,
        t_plan: ArrayLike,
        q_samples: ArrayLike,
        tip_samples: ArrayLike,
        dt: float,
        duration: float,
    ) -> Reference:
        """Spline through the samples at steps of ``dt`` s for ``duration`` s.

        Args:
            t_plan: sample times (N,), s, increasing.
            q_samples: joint angles at the samples (N, n_joints), rad.
            tip_samples: desired tip positions at the samples (N, task_dim), m.
            dt: control period, s.
            duration: time span of the reference, s (past the last sample it holds it).

        Returns:
            The :class:`Reference` at ``T = round(duration / dt) + 1`` steps.
        """
        t_plan = np.asarray(t_plan, dtype=float)
        n_steps = round(duration / dt)
        t = t_plan[0] + dt * np.arange(n_steps + 1)
        spline = CubicSpline(t_plan, np.asarray(q_samples, dtype=float), axis=0)
        tip_spline = CubicSpline(t_plan, np.asarray(tip_samples, dtype=float), axis=0)
        tc = np.minimum(t, t_plan[-1])
        qd = spline(tc, 1)
        qdd = spline(tc, 2)
        after = t > t_plan[-1]
        qd[after] = 0.0
        qdd[after] = 0.0
        return cls(t=t, q=spline(tc), qd=qd, qdd=qdd, tip=tip_spline(tc))
