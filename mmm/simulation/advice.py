"""What to change when a run leaves the model's range: a motion too fast, or the closed loop.

A link can leave the small-deflection range (:mod:`mmm.simulation.validity`) for two reasons:
the planned motion's own loads bend it that far (the motion is too fast), or the closed loop
excites it (gains, or a micro near a singularity whose corrections are large).  The plan's
*quasi-static* deflection tells them apart (:func:`mmm.dynamics.quasi_static_deflection`:
inertial and gravity loads on clamped cantilevers).  Its inertial part scales exactly with
``1 / T^2`` when the plan is retimed to duration ``T`` (velocities scale with ``1/T``,
accelerations with ``1/T^2``; the geometry of a time law does not depend on ``T``), its
gravity part not at all; evaluating it at ``T`` and ``2 T`` separates the two, and gives the
duration at which the motion's deflection is a safe fraction of the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..dynamics import quasi_static_deflection
from .validity import check_validity

if TYPE_CHECKING:
    from ..dynamics import DeflectionTrack
    from ..kinematics import Arm
    from .validity import ValidityLimits

__all__ = ["SAFE_FRACTION", "MotionLoad", "motion_advice", "motion_load"]

#: the fraction of the small-deflection range a motion's quasi-static deflection should stay
#: under (dynamic amplification measured up to 1.6x on the paper and De Luca arms)
SAFE_FRACTION = 0.3


@dataclass(frozen=True)
class MotionLoad:
    """The plan's quasi-static deflection as a fraction of the small-deflection range.

    Attributes:
        total: at the plan's duration (largest over links, planes and samples).
        static: its part that does not depend on the duration (gravity).
        inertial: its part due to the motion at the plan's duration (scales with 1/T^2).
        duration: the plan's duration, s.
    """

    total: float
    static: float
    inertial: float
    duration: float

    def at(self, duration: float) -> float:
        """The fraction at another duration (s) of the same time law (first order: the two
        parts' peaks added)."""
        return self.static + self.inertial * (self.duration / duration) ** 2

    def duration_for(self, fraction: float = SAFE_FRACTION) -> float | None:
        """The duration (s) at which the fraction falls to ``fraction``; ``None`` when the
        static part alone exceeds it (no duration does)."""
        if self.static >= fraction:
            return None
        if self.inertial <= 0:
            return self.duration
        return self.duration * math.sqrt(self.inertial / (fraction - self.static))


def _fraction(arm: Arm, t: np.ndarray, track: DeflectionTrack, limits: ValidityLimits) -> float:
    """The track's largest deflection as a fraction of the range: the validity monitor's own
    peaks (:func:`~mmm.simulation.validity.check_validity`) over their limits."""
    n = len(track.eps)
    stacked = np.hstack([track.eps.reshape(n, -1), track.alpha.reshape(n, -1)])
    v = check_validity(arm, t, stacked, limits)
    return float(
        max(
            np.max(v.peak_deflection_ratio) / limits.deflection_ratio,
            np.max(v.peak_slope) / limits.slope,
        )
    )


def motion_load(arm: Arm, t: np.ndarray, q: np.ndarray, limits: ValidityLimits) -> MotionLoad:
    """The quasi-static deflection of the planned motion ``q`` (T, n) rad at times ``t`` (s)
    as a fraction of the range ``limits``, split into its static and inertial parts.

    Args:
        arm: the arm (with at least one flexible link).
        t: the plan's times (T,), s.
        q: its joint angles (T, n), rad.
        limits: the small-deflection range.

    Returns:
        The :class:`MotionLoad`.
    """
    t = np.asarray(t, dtype=float)
    t2 = t[0] + 2.0 * (t - t[0])
    r1 = _fraction(arm, t, quasi_static_deflection(arm, t, q), limits)
    r2 = _fraction(arm, t2, quasi_static_deflection(arm, t2, q), limits)
    inertial = max(4.0 / 3.0 * (r1 - r2), 0.0)
    static = max(r1 - inertial, 0.0)
    return MotionLoad(r1, static, inertial, float(t[-1] - t[0]))


def motion_advice(arm: Arm, t: np.ndarray, q: np.ndarray, limits: ValidityLimits) -> str:
    """What to change, for the message of a run that left the small-deflection range.

    Args:
        arm: the arm.
        t: the plan's times (T,), s.
        q: its joint angles (T, n), rad.
        limits: the small-deflection range.

    Returns:
        One clause: the motion is too fast (and the duration that would do), the arm's own
        weight bends it too far, or the closed loop excites it.
    """
    if not arm.flexible or len(t) < 3:
        return "plan a longer duration or lower the controller gains"
    load = motion_load(arm, t, q, limits)
    pct = f"{100 * load.total:.0f} %"
    if load.total < SAFE_FRACTION:
        return (
            f"the planned motion's own (quasi-static) deflection stays within {pct} of that "
            "range, so the closed loop is what excites the arm: lower the controller gains, or "
            "plan with more compensability (mmm.plan(..., a1=...) or min_compensability=...) so "
            "that the micro's corrections stay small"
        )
    longer = load.duration_for()
    if longer is None:
        return (
            f"the arm's own weight alone bends it by {100 * load.static:.0f} % of that range "
            "(quasi-static, whatever the duration): stiffer links or a lighter payload"
        )
    T = math.ceil(longer * 10) / 10
    return (
        f"the motion is too fast for this flexible arm: its quasi-static deflection alone "
        f"reaches {pct} of that range; plan a longer duration (this one is "
        f"{load.duration:.3g} s; about {T:g} s keeps it under {100 * SAFE_FRACTION:.0f} %: "
        f"mmm.plan(..., duration={T:g}) or mmm plan --duration {T:g})"
    )
