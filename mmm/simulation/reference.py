"""The reference a simulation tracks: the plan's joint trajectory sampled at the control steps.

The plan's samples are interpolated by a C2 cubic spline in time (positions, velocities and
accelerations; with zero end velocities when the plan starts and ends at rest,
:func:`mmm.planner.timing.joint_spline`); past the plan's last sample the reference holds it
(``extend="hold"``).

**Vibration-aware timing** (:func:`shaped_times`, beyond the paper).  Input shaping (Singer and
Seering, 1990) convolves a command with a few impulses spaced by half the period of a mode so
that the vibration they excite cancels; shaping the joint references directly would move the
tip off the path (an averaged circle lies inside the circle), so mmm shapes the *time law*
instead: the path parameter ``u(t)`` is convolved with the ZV or ZVD impulses of the arm's
first flexural mode, and the plan's samples (fixed points of the path) get the new times at
which the shaped ``u`` reaches them.  The geometry is unchanged, the motion still starts and
ends at rest, and it lasts half a period (ZV) or one period (ZVD) longer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import SimulationError
from ..paths import path_fraction
from ..planner.timing import joint_spline

__all__ = ["SHAPERS", "Reference", "shaped_times", "shaper_impulses"]

#: input shapers: zero vibration (two impulses) and zero vibration and derivative (three)
SHAPERS = ("zv", "zvd")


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
        at_rest: bool = False,
    ) -> Reference:
        """Spline through the samples at steps of ``dt`` s for ``duration`` s.

        Args:
            t_plan: sample times (N,), s, increasing.
            q_samples: joint angles at the samples (N, n_joints), rad.
            tip_samples: desired tip positions at the samples (N, task_dim), m.
            dt: control period, s.
            duration: time span of the reference, s (past the last sample it holds it).
            at_rest: the samples start and end at rest (zero end velocities of the spline).

        Returns:
            The :class:`Reference` at ``T = round(duration / dt) + 1`` steps.
        """
        t_plan = np.asarray(t_plan, dtype=float)
        n_steps = round(duration / dt)
        t = t_plan[0] + dt * np.arange(n_steps + 1)
        spline = joint_spline(t_plan, q_samples, at_rest)
        tip_spline = joint_spline(t_plan, tip_samples, at_rest)
        tc = np.minimum(t, t_plan[-1])
        qd = spline(tc, 1)
        qdd = spline(tc, 2)
        after = t > t_plan[-1]
        qd[after] = 0.0
        qdd[after] = 0.0
        return cls(t=t, q=spline(tc), qd=qd, qdd=qdd, tip=tip_spline(tc))


def shaper_impulses(kind: str, frequency_hz: float, damping: float = 0.0):
    """Times (s) and amplitudes (summing to 1) of a ZV or ZVD input shaper.

    Args:
        kind: ``"zv"`` or ``"zvd"``.
        frequency_hz: the mode's undamped natural frequency, Hz.
        damping: its damping ratio.

    Returns:
        ``(times, amplitudes)``: impulses at 0, half a damped period (and one period for ZVD).
    """
    if kind not in SHAPERS:
        raise SimulationError(f"shaping = {kind!r}; valid: {[None, *SHAPERS]}")
    if not (np.isfinite(frequency_hz) and frequency_hz > 0):
        raise SimulationError(f"shaping frequency = {frequency_hz!r} Hz; expected > 0")
    z = float(damping)
    wd = 2 * np.pi * frequency_hz * np.sqrt(1.0 - z * z)
    half = np.pi / wd
    K = np.exp(-z * np.pi / np.sqrt(1.0 - z * z))
    if kind == "zv":
        return np.array([0.0, half]), np.array([1.0, K]) / (1.0 + K)
    return np.array([0.0, half, 2 * half]), np.array([1.0, 2 * K, K * K]) / (1.0 + K) ** 2


def shaped_times(
    t: ArrayLike, time_law: str, kind: str, frequency_hz: float, damping: float = 0.0
) -> np.ndarray:
    """New sample times for the time law convolved with an input shaper (module docstring).

    Args:
        t: the plan's sample times (N,), s, uniform from 0 to T (a path's samples).
        time_law: the path's time law (:data:`mmm.paths.TIME_LAWS`).
        kind: ``"zv"`` or ``"zvd"``.
        frequency_hz: the mode to cancel, Hz.
        damping: its damping ratio.

    Returns:
        The shaped times (N,), s: increasing, from 0 to T plus the shaper's length.
    """
    t = np.asarray(t, dtype=float)
    T = float(t[-1] - t[0])
    ti, ai = shaper_impulses(kind, frequency_hz, damping)
    u = path_fraction((t - t[0]) / T, time_law)

    def shaped(x):
        return sum(a * path_fraction((x - s) / T, time_law) for s, a in zip(ti, ai, strict=True))

    lo = np.zeros_like(u)
    hi = np.full_like(u, T + ti[-1])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = shaped(mid) < u
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    out = 0.5 * (lo + hi)
    out[0], out[-1] = 0.0, T + ti[-1]
    return t[0] + np.maximum.accumulate(out)
