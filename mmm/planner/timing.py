"""Joint velocities and accelerations of a plan, and its joint velocity / acceleration limits.

A plan gives joint angles ``q`` (N, n) at the path's sample times ``t`` (N,).  The motion
between the samples is the cubic spline through them (:func:`joint_spline`): *clamped* (zero
velocity at both ends) when the path starts and ends at rest (its time law is
``"minimum-jerk"``, :mod:`mmm.paths`), *not-a-knot* otherwise.  :func:`motion_profile`
evaluates its velocities and accelerations and their peaks *between* the samples too;
:func:`limit_violations` compares the peaks with the joints' velocity limits (the URDF's,
:attr:`mmm.description.JointInfo.velocity_limit`) and an acceleration limit
(:data:`DEFAULT_MAX_ACCELERATION` unless given); :func:`minimum_duration` is the shortest
duration for which the same samples, retimed, respect them all; :func:`check_limits` raises
:class:`~mmm.errors.LimitError` for the worst violation.

Units: rad, rad/s, rad/s^2 for revolute and continuous joints; m, m/s, m/s^2 for prismatic
ones; s for times.

**Scaling.**  Retiming the samples by ``t -> s t`` (the same path, duration ``s T``) maps the
spline to ``q(t / s)`` exactly (both end conditions are invariant under a change of time
scale), so its velocities scale as ``1 / s`` and its accelerations as ``1 / s^2``.  That
makes :func:`minimum_duration` closed-form and exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import InputError, LimitError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm

__all__ = [
    "DEFAULT_MAX_ACCELERATION",
    "LimitViolation",
    "MotionProfile",
    "check_limits",
    "joint_spline",
    "limit_violations",
    "minimum_duration",
    "motion_profile",
]

#: Default joint acceleration limit, rad/s^2 (m/s^2 for prismatic joints), the same for every
#: joint (a URDF has no acceleration limits): 30 rad/s^2.
#:
#: Measured on the paper arm (``urdf/paper_4dof.urdf``) with the default planner (whole-path
#: optimisation, s-curve time law): the reproduction circle (centre (0.6, 0.3) m, start
#: (0.6, 0.05) m, 120 samples over 4 s) peaks at 5.9, 4.0, 5.7, 4.8 rad/s^2 (joints 1-4, the
#: clamped spline of :func:`motion_profile`; peak velocities 1.65, 1.08, 0.46, 0.74 rad/s
#: against the URDF limits 3, 3, 6, 6), and 24 random reachable circles of 4 s
#: (``mmm.paths.random_circles``, seeds 0-2, radius 0.1-0.25 m) at 4.5 rad/s^2 (median) and
#: 12.3 rad/s^2 (worst).  30 rad/s^2 keeps a margin of 2.4x over the worst of them, while a
#: plan whose division point zig-zags between the cells of a grid (the paper's GA without
#: off-grid refinement: 75-80 rad/s^2 on the reproduction circle) or jumps (energy ignored,
#: ``a1 = 1, a2 = 0``: 14 000 rad/s^2) is refused, and so is a too short duration (the same
#: circle in 0.3 s: about 1000 rad/s^2).
DEFAULT_MAX_ACCELERATION: float = 30.0

#: a peak counts as a violation only above ``limit * (1 + _RTOL)``: a plan retimed to
#: :func:`minimum_duration` sits on its limit up to rounding and must pass
_RTOL = 1e-9

_KINDS = ("velocity", "acceleration")


def _samples(t: ArrayLike, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validated sample times (N,) and joint values (N, n)."""
    try:
        tt = np.asarray(t, dtype=float)
        qq = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"t and q must be numeric arrays: {exc}") from None
    if tt.ndim != 1 or len(tt) < 2:
        raise InputError(f"t has shape {tt.shape}; expected (N,) with N >= 2 sample times (s)")
    if qq.ndim != 2 or len(qq) != len(tt):
        raise InputError(
            f"q has shape {qq.shape}; expected ({len(tt)}, n_joints): one row per sample time"
        )
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(qq))):
        raise InputError("t and q must be finite (no NaN or inf)")
    if np.any(np.diff(tt) <= 0):
        raise InputError("t must be strictly increasing")
    return tt, qq


def joint_spline(t: ArrayLike, q: ArrayLike, at_rest: bool) -> CubicSpline:
    """The cubic spline through the plan's samples, the joint motion between them.

    Args:
        t: sample times, shape (N,), s, strictly increasing, N >= 2.
        q: joint values at the samples, shape (N, n), rad (m for prismatic joints).
        at_rest: the motion starts and ends at rest: zero end velocities (``bc_type=
            "clamped"``); otherwise ``"not-a-knot"`` (the end velocities follow the samples).

    Returns:
        A :class:`scipy.interpolate.CubicSpline` ``q(t)`` along axis 0 (call it with ``nu=1``
        / ``nu=2`` for velocities / accelerations).

    Raises:
        InputError: malformed ``t`` or ``q``.
    """
    tt, qq = _samples(t, q)
    return CubicSpline(tt, qq, axis=0, bc_type="clamped" if at_rest else "not-a-knot")


@dataclass(frozen=True, eq=False)
class MotionProfile:
    """Joint velocities and accelerations of a plan (the spline of :func:`joint_spline`).

    Attributes:
        t: sample times, shape (N,), s.
        qd: joint velocities at the samples, shape (N, n), rad/s (m/s).
        qdd: joint accelerations at the samples, shape (N, n), rad/s^2 (m/s^2).
        peak_velocity: max |velocity| per joint over the whole motion, between the samples
            included, shape (n,), rad/s (m/s).
        peak_acceleration: max |acceleration| per joint over the whole motion, shape (n,),
            rad/s^2 (m/s^2).
        peak_velocity_time: when each joint reaches its peak velocity, shape (n,), s.
        peak_acceleration_time: when each joint reaches its peak acceleration, shape (n,), s.
        at_rest: the spline's end condition (``True``: clamped, zero end velocities).
    """

    t: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    peak_velocity: np.ndarray
    peak_acceleration: np.ndarray
    peak_velocity_time: np.ndarray
    peak_acceleration_time: np.ndarray
    at_rest: bool

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])


def motion_profile(t: ArrayLike, q: ArrayLike, at_rest: bool) -> MotionProfile:
    """Velocities and accelerations of the motion through the samples, with their peaks.

    The peaks are exact for the cubic spline: its acceleration is piecewise linear, so
    ``|qdd|`` peaks at a sample; its velocity is piecewise quadratic, so ``|qd|`` peaks at a
    sample or where the acceleration crosses zero inside an interval, which is evaluated too
    (a dense evaluation, e.g. 20 points per interval, can only find less).

    Args:
        t: sample times, shape (N,), s, strictly increasing, N >= 2.
        q: joint values at the samples, shape (N, n), rad (m for prismatic joints).
        at_rest: the motion starts and ends at rest (:func:`joint_spline`).

    Returns:
        The :class:`MotionProfile`.

    Raises:
        InputError: malformed ``t`` or ``q``.
    """
    spline = joint_spline(t, q, at_rest)
    tt = np.asarray(spline.x, dtype=float)
    qd = np.asarray(spline(tt, 1))
    qdd = np.asarray(spline(tt, 2))
    n = qd.shape[1]
    cols = np.arange(n)
    # accelerations: piecewise linear, extremes at the samples
    ka = np.argmax(np.abs(qdd), axis=0)
    peak_a = np.abs(qdd[ka, cols])
    time_a = tt[ka]
    # velocities: the samples, and the vertex of each interval's quadratic
    kv = np.argmax(np.abs(qd), axis=0)
    peak_v = np.abs(qd[kv, cols])
    time_v = tt[kv]
    c3, c2, c1 = spline.c[0], spline.c[1], spline.c[2]  # (N-1, n): c3 h^3 + c2 h^2 + c1 h + c0
    dx = np.diff(tt)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -c2 / (3.0 * c3)
    inside = (c3 != 0) & (h > 0) & (h < dx)
    v_in = np.where(inside, np.abs(3.0 * c3 * h * h + 2.0 * c2 * h + c1), -np.inf)
    iv = np.argmax(v_in, axis=0)
    best_in = v_in[iv, cols]
    better = best_in > peak_v
    peak_v = np.where(better, best_in, peak_v)
    time_v = np.where(better, tt[iv] + np.where(inside[iv, cols], h[iv, cols], 0.0), time_v)
    return MotionProfile(
        t=tt,
        qd=qd,
        qdd=qdd,
        peak_velocity=peak_v,
        peak_acceleration=peak_a,
        peak_velocity_time=time_v,
        peak_acceleration_time=time_a,
        at_rest=bool(at_rest),
    )


@dataclass(frozen=True)
class LimitViolation:
    """The worst excess of one joint over one limit.

    Attributes:
        joint: the joint's name.
        kind: ``"velocity"`` or ``"acceleration"``.
        time: when it peaks, s.
        value: its peak magnitude, rad/s or rad/s^2 (m/s, m/s^2 for prismatic joints).
        limit: the limit it exceeds, same unit.
    """

    joint: str
    kind: str
    time: float
    value: float
    limit: float

    @property
    def ratio(self) -> float:
        """``value / limit`` (> 1)."""
        return self.value / self.limit


def _limits(arm: Arm, value: float | ArrayLike | None, name: str) -> np.ndarray:
    """Per-joint limits (n,) from a scalar, an array or ``None`` (the URDF velocity limits)."""
    n = arm.n_joints
    if value is None:
        if name != "max_velocity":
            raise InputError(f"{name} = None; expected a positive number or one per joint")
        return np.array([j.velocity_limit for j in arm.joints], dtype=float)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} = {value!r}; expected a positive number or {n} of them (one per joint)"
        ) from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(
            f"{name} has shape {arr.shape}; expected a number or ({n},), one per joint of "
            f"arm {arm.name!r}"
        )
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise InputError(f"{name} = {arr.tolist()}; expected positive limits (inf for no limit)")
    return arr


def _check_profile(arm: Arm, profile: MotionProfile) -> None:
    if not isinstance(profile, MotionProfile):
        raise InputError(f"expected a MotionProfile, got {type(profile).__name__}")
    if profile.peak_velocity.shape != (arm.n_joints,):
        raise InputError(
            f"the profile has {profile.peak_velocity.size} joints but arm {arm.name!r} has "
            f"{arm.n_joints}"
        )


def limit_violations(
    arm: Arm,
    profile: MotionProfile,
    max_velocity: float | ArrayLike | None = None,
    max_acceleration: float | ArrayLike = DEFAULT_MAX_ACCELERATION,
) -> list[LimitViolation]:
    """Every joint whose peak velocity or acceleration exceeds its limit, worst first.

    Args:
        arm: the arm the profile belongs to (joint names, velocity limits).
        profile: its :class:`MotionProfile`.
        max_velocity: velocity limits, rad/s (m/s): one number for every joint or one per
            joint (``inf``: no limit); ``None`` uses the joints' own
            :attr:`~mmm.description.JointInfo.velocity_limit` (the URDF's).
        max_acceleration: acceleration limits, rad/s^2 (m/s^2), a number or one per joint.

    Returns:
        One :class:`LimitViolation` per joint and kind that exceeds its limit (by more than a
        relative 1e-9, rounding), at its peak, sorted by ``value / limit``, largest first;
        empty when the plan respects every limit.

    Raises:
        InputError: a limit that is not positive, NaN, or of the wrong shape; a profile of
            another number of joints.
    """
    _check_profile(arm, profile)
    limits = {
        "velocity": _limits(arm, max_velocity, "max_velocity"),
        "acceleration": _limits(arm, max_acceleration, "max_acceleration"),
    }
    peaks = {
        "velocity": (profile.peak_velocity, profile.peak_velocity_time),
        "acceleration": (profile.peak_acceleration, profile.peak_acceleration_time),
    }
    out: list[LimitViolation] = []
    for kind in _KINDS:
        value, when = peaks[kind]
        for j, joint in enumerate(arm.joints):
            lim = float(limits[kind][j])
            if float(value[j]) > lim * (1.0 + _RTOL):
                out.append(LimitViolation(joint.name, kind, float(when[j]), float(value[j]), lim))
    out.sort(key=lambda v: v.ratio, reverse=True)
    return out


def _scale(
    arm: Arm,
    profile: MotionProfile,
    max_velocity: float | ArrayLike | None,
    max_acceleration: float | ArrayLike,
) -> float:
    """The smallest time scale ``s`` (duration ``s T``) at which every limit holds."""
    vmax = _limits(arm, max_velocity, "max_velocity")
    amax = _limits(arm, max_acceleration, "max_acceleration")
    rv = float(np.max(profile.peak_velocity / vmax))
    ra = float(np.max(profile.peak_acceleration / amax))
    return max(rv, math.sqrt(ra))


def minimum_duration(
    arm: Arm,
    t: ArrayLike,
    q: ArrayLike,
    at_rest: bool,
    max_velocity: float | ArrayLike | None = None,
    max_acceleration: float | ArrayLike = DEFAULT_MAX_ACCELERATION,
) -> float:
    """The shortest duration at which the same samples, retimed, respect every limit.

    Retiming scales the sample times by ``s = T' / T``; velocities scale as ``1 / s`` and
    accelerations as ``1 / s^2`` (module docstring), so ``T' = T max(max_j v_j / vmax_j,
    sqrt(max_j a_j / amax_j))``, exactly.  For a path of :mod:`mmm.paths` this is
    ``path.retimed(T')`` with the same time law (same points at the same relative times).

    Args:
        arm: the arm (joint velocity limits).
        t: sample times, shape (N,), s.
        q: joint values, shape (N, n), rad (m).
        at_rest: the motion starts and ends at rest (:func:`joint_spline`).
        max_velocity: velocity limits (:func:`limit_violations`; ``None``: the URDF's).
        max_acceleration: acceleration limits, rad/s^2 (m/s^2).

    Returns:
        The minimum duration ``T'``, s: below the current duration if the plan has room to
        spare, 0 for a plan that does not move (or has no finite limit).

    Raises:
        InputError: malformed samples or limits.
    """
    profile = motion_profile(t, q, at_rest)
    _check_profile(arm, profile)
    return profile.duration * _scale(arm, profile, max_velocity, max_acceleration)


def _ceil_sig(x: float, digits: int = 3) -> float:
    """``x`` rounded up to ``digits`` significant digits (a duration safe to plan with)."""
    if not (x > 0 and math.isfinite(x)):
        return x
    r = float(f"{x:.{digits}g}")
    if r < x:
        r = float(f"{r + 10.0 ** (math.floor(math.log10(r)) - digits + 1):.{digits}g}")
    return r


def _pair(value: float, limit: float) -> tuple[str, str]:
    """``value`` and ``limit`` printed with enough digits to tell them apart."""
    for d in (3, 6, 10):
        a, b = f"{value:.{d}g}", f"{limit:.{d}g}"
        if a != b:
            break
    return a, b


def check_limits(
    arm: Arm,
    t: ArrayLike,
    q: ArrayLike,
    at_rest: bool,
    max_velocity: float | ArrayLike | None = None,
    max_acceleration: float | ArrayLike = DEFAULT_MAX_ACCELERATION,
) -> MotionProfile:
    """Raise :class:`~mmm.errors.LimitError` unless the motion respects every joint limit.

    Args:
        arm: the arm (joint names, units and velocity limits).
        t: sample times, shape (N,), s.
        q: joint values, shape (N, n), rad (m).
        at_rest: the motion starts and ends at rest (:func:`joint_spline`).
        max_velocity: velocity limits (:func:`limit_violations`; ``None``: the URDF's).
        max_acceleration: acceleration limits, rad/s^2 (m/s^2).

    Returns:
        The :class:`MotionProfile` (when no limit is broken).

    Raises:
        InputError: malformed samples or limits.
        LimitError: for the worst violation (largest ``value / limit``): a one-line message
            with the joint, kind, time, value, limit and the :func:`minimum_duration`
            (rounded up to 3 digits; the attribute ``minimum_duration`` holds it exactly).
    """
    profile = motion_profile(t, q, at_rest)
    found = limit_violations(arm, profile, max_velocity, max_acceleration)
    if not found:
        return profile
    worst = found[0]
    joint = next(j for j in arm.joints if j.name == worst.joint)
    unit = "m/s" if joint.kind == "prismatic" else "rad/s"
    if worst.kind == "acceleration":
        unit += "^2"
    t_min = profile.duration * _scale(arm, profile, max_velocity, max_acceleration)
    value, limit = _pair(worst.value, worst.limit)
    more = f" (and {len(found) - 1} more violations)" if len(found) > 1 else ""
    raise LimitError(
        f"joint {worst.joint!r} reaches {value} {unit} at t = {worst.time:.3g} s, above its "
        f"{worst.kind} limit {limit} {unit}{more}; plan a duration of at least "
        f"{_ceil_sig(t_min):.3g} s (duration='auto' picks it)",
        joint=worst.joint,
        kind=worst.kind,
        time=worst.time,
        value=worst.value,
        limit=worst.limit,
        minimum_duration=t_min,
    )
