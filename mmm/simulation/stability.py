"""Linear stability of the compensating closed loop, and how many modes the micro may cancel.

At a configuration ``q`` of the plan the closed loop, linearised at rest (velocity and
gravity terms dropped), is

    M(q) x'' + D x' + K x = S M_rigid(q) a,    a = -Kc [x; x']

with the flexible model's ``M``, ``D``, ``K`` (joints and modal coordinates), the computed
torque's rigid mass matrix ``M_rigid`` and the law's gain ``Kc``: the PD on every joint, minus
on the micro rows ``Kp`` / ``Kd`` times the compensation ``D_k F_r C`` of the modal
coordinates (and ``H_k`` of the macro joints, see :mod:`mmm.simulation.compensation`).  It is
sampled like the controller (zero-order hold over ``dt``, the exponential of the augmented
matrix),
so its eigenvalues ``z`` give the growth rate ``log|z| / dt`` (1/s) of every closed-loop mode.

Cancelling a flexural mode with a stiff micro can destabilise it: the micro's reaction on the
beam tip acts as a negative inertia on the modes whose tip motion the micro follows.  On the
paper arm with the default 20 Hz micro, cancelling the first two locked-joint modes (about 1.4
and 3 Hz) is stable, cancelling the third (about 18 Hz) grows at 28 1/s: the loop diverges in
a fraction of a second (docs/dynamics.md, "Endpoint compensation").
:func:`select_modes` keeps the most modes that leave the loop stable along the plan, and
drops the macro-error term where even that is unstable (a near-singular micro, whose damped
inverse still has a gain of hundreds of rad/m: the ``"tip"`` baseline).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .compensation import locked_modes

if TYPE_CHECKING:
    from ..dynamics import FlexibleModel
    from ..kinematics import Arm
    from .control import CompensationMaps, ComputedTorque, Gains

__all__ = [
    "GROWTH_TOLERANCE",
    "ModeSelection",
    "TrackingStability",
    "loop_growth",
    "select_modes",
    "tracking_stability",
]

#: growth rate (1/s) counted as not growing: round-off on an undamped model's modes
GROWTH_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ModeSelection:
    """What the micro cancels, and why: the result of :func:`select_modes`.

    Attributes:
        count: the flexural modes cancelled (the first ``count`` locked-joint modes).
        macro_error: whether the macro joints' tracking error is cancelled too.
        growth: the largest closed-loop growth rate over the sampled plan configurations,
            1/s (negative: every mode decays), shape (2, n_modes + 1): row 0 without, row 1
            with the macro-error term (``nan`` where not analysed), column ``r`` cancelling
            ``r`` modes.
        reference_growth: the same for the loop that cancels nothing (plan tracking), 1/s.
        frequencies_hz: the locked-joint modes' frequencies at the first sample, Hz.
        samples: the number of plan configurations analysed.
    """

    count: int
    macro_error: bool
    growth: np.ndarray
    reference_growth: float
    frequencies_hz: np.ndarray
    samples: int


def _expm(X: np.ndarray) -> np.ndarray:
    """``exp(X)`` of a small matrix by scaling and squaring of its Taylor series (order 12,
    scaled to norm 1/2: truncation below 1e-14 relative), in plain matrix products: for the
    20 x 20 matrices here a few times faster than :func:`scipy.linalg.expm`."""
    norm = float(np.abs(X).sum(axis=1).max())
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    Y = X / 2.0**s
    E = np.eye(len(X))
    term = np.eye(len(X))
    for i in range(1, 13):
        term = term @ Y / i
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def _open_loop(fm: FlexibleModel, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(Phi, Gamma)`` of ``M x'' + D x' + K x = S tau``."""
    nx, n = fm.nx, fm.n_joints
    M = fm.mass(fm.state(q))
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * nx + n, 2 * nx + n))
    A[:nx, nx : 2 * nx] = np.eye(nx)
    A[nx : 2 * nx, :nx] = -Minv @ fm.K
    A[nx : 2 * nx, nx : 2 * nx] = -Minv @ fm.D
    A[nx : 2 * nx, 2 * nx :] = Minv @ fm.S
    E = _expm(A * dt)
    return E[: 2 * nx, : 2 * nx], E[: 2 * nx, 2 * nx :]


def loop_growth(
    fm: FlexibleModel,
    phi_gamma: tuple[np.ndarray, np.ndarray],
    M_rigid: np.ndarray,
    kpd: np.ndarray,
    micro: np.ndarray,
    gains: Gains,
    compensation: np.ndarray,
    macro_map: np.ndarray | None,
    macro: np.ndarray,
    dt: float,
) -> float:
    """The largest growth rate (1/s) of the sampled, linearised closed loop at one
    configuration.

    Args:
        fm: the flexible model.
        phi_gamma: :func:`_open_loop` of the configuration.
        M_rigid: the computed torque's mass matrix there (n_joints, n_joints), kg m^2.
        kpd: ``[Kp Kd]`` on the state (n_joints, 2 nx).
        micro: micro joint indices.
        gains: the PD gains.
        compensation: micro correction per modal coordinate, ``D_k F_r C`` (n_micro, n_modes),
            rad/m.
        macro_map: ``H_k`` (n_micro, n_macro), or ``None`` without macro-error cancelling.
        macro: macro joint indices.
        dt: the control period, s.

    Returns:
        ``max log|z| / dt`` over the closed loop's eigenvalues ``z``, 1/s.
    """
    n, nx = fm.n_joints, fm.nx
    Kc = kpd.copy()
    kp, kd = gains.kp[micro, None], gains.kd[micro, None]
    rows = micro[:, None]
    Kc[rows, n + np.arange(fm.n_modes)] -= kp * compensation
    Kc[rows, nx + n + np.arange(fm.n_modes)] -= kd * compensation
    if macro_map is not None:
        Kc[rows, macro] -= kp * macro_map
        Kc[rows, nx + macro] -= kd * macro_map
    Phi, Gamma = phi_gamma
    z = np.linalg.eigvals(Phi - Gamma @ M_rigid @ Kc)
    return float(np.max(np.log(np.maximum(np.abs(z), 1e-300))) / dt)


def _pd_gains(fm: FlexibleModel, gains: Gains) -> np.ndarray:
    """``[Kp Kd]`` on the state ``[x; xd]`` (n_joints, 2 nx): the PD of every joint."""
    n, nx = fm.n_joints, fm.nx
    kpd = np.zeros((n, 2 * nx))
    kpd[np.arange(n), np.arange(n)] = gains.kp
    kpd[np.arange(n), nx + np.arange(n)] = gains.kd
    return kpd


def _tracking_growth(
    fm: FlexibleModel, torque: ComputedTorque, gains: Gains, q: np.ndarray, dt: float
) -> float:
    """:func:`loop_growth` of the loop that cancels nothing (plan tracking) at ``q``."""
    micro, macro = fm.arm.micro_idx, fm.arm.macro_idx
    none = np.zeros((len(micro), fm.n_modes))
    pg = _open_loop(fm, q, dt)
    return loop_growth(
        fm, pg, torque.mass(q), _pd_gains(fm, gains), micro, gains, none, None, macro, dt
    )


@dataclass(frozen=True)
class TrackingStability:
    """Whether the sampled plan-tracking loop is stable: the result of
    :func:`tracking_stability`.

    Attributes:
        growth: the largest growth rate over the configurations checked, 1/s (> 0: unstable).
        stable: ``growth <= GROWTH_TOLERANCE``.
        dt: the control period checked, s.
        stable_dt: where unstable, the largest ``dt / 2^k`` (k <= 10) at which the loop is
            stable at every configuration checked (``None``: none found, or stable at ``dt``).
    """

    growth: float
    stable: bool
    dt: float
    stable_dt: float | None


def tracking_stability(
    fm: FlexibleModel,
    torque: ComputedTorque,
    gains: Gains,
    q_samples: np.ndarray,
    dt: float,
) -> TrackingStability:
    """Is the joint controller alone (computed torque on the rigid model + PD, sampled with a
    zero-order hold over ``dt``, no compensation) stable on the flexible model?

    It fails when a joint's high-frequency inertia in the flexible model (its rotor and the
    bare root of its link) is small against the rigid model's inertia that the computed
    torque multiplies the PD's rate term by: the velocity feedback then overshoots within one
    period.  No compensation can mend that, so :class:`~mmm.simulation.Simulator` checks it
    before a run (docs/dynamics.md, "Simulation").

    Args:
        fm: the flexible model (its rotor inertias count).
        torque: the computed-torque law (for its rigid mass matrix).
        gains: the PD gains.
        q_samples: joint vectors to check (k, n_joints), rad.
        dt: the control period, s.

    Returns:
        The :class:`TrackingStability`.
    """

    def worst(h: float) -> float:
        return max(_tracking_growth(fm, torque, gains, q, h) for q in q_samples)

    growth = worst(dt)
    stable = growth <= GROWTH_TOLERANCE
    stable_dt = None
    if not stable:
        for k in range(1, 11):
            if worst(dt / 2**k) <= GROWTH_TOLERANCE:
                stable_dt = dt / 2**k
                break
    return TrackingStability(growth=growth, stable=stable, dt=float(dt), stable_dt=stable_dt)


def select_modes(
    arm: Arm,
    fm: FlexibleModel,
    torque: ComputedTorque,
    gains: Gains,
    q_plan: np.ndarray,
    maps: CompensationMaps,
    C: np.ndarray,
    macro_error: bool,
    dt: float,
    samples: int = 24,
) -> ModeSelection:
    """The most the micro can cancel with the loop stable along the plan.

    Every candidate law (cancelling the first ``r = 0 ... n_modes`` locked-joint modes, with
    and, if ``macro_error``, without the macro-error term) is linearised (module docstring)
    at ``samples`` configurations spread along the plan.  A candidate is accepted when its
    slowest-decaying closed-loop mode still decays at least half as fast as in the loop that
    cancels nothing (plan tracking): compensating must not undamp the arm.  The choice is the
    largest accepted ``r`` with the macro-error term, else the largest without (``r = 0``
    without it *is* plan tracking, always accepted).

    Args:
        arm: the arm.
        fm: the flexible model.
        torque: the computed-torque law (for its rigid mass matrix).
        gains: the PD gains.
        q_plan: the planned joint angles at every control step (T, n_joints), rad.
        maps: the compensation maps along the plan.
        C: ``d [eps; alpha] / d modal coordinates`` (n_deflection, n_modes).
        macro_error: whether the law may cancel the macro joints' tracking error.
        dt: the control period, s.
        samples: plan configurations analysed (spread evenly; a third more at the gains'
            peaks).

    Returns:
        The :class:`ModeSelection`.
    """
    nm = fm.n_modes
    kpd = _pd_gains(fm, gains)
    # spread along the plan, plus where the maps' gains peak (a near-singular micro)
    T = len(q_plan)
    gain = np.linalg.norm(maps.deflection, axis=(1, 2)) + np.linalg.norm(maps.macro, axis=(1, 2))
    peaks = np.argsort(gain)[::-1][: max(1, samples // 3)]
    idx = np.unique(np.concatenate([np.linspace(0, T - 1, samples).round().astype(int), peaks]))
    C_pinv = np.linalg.pinv(C)
    micro, macro = arm.micro_idx, arm.macro_idx
    growth = np.full((2, nm + 1), np.nan)
    growth[0] = -np.inf
    if macro_error:
        growth[1] = -np.inf
    reference = -np.inf
    no_comp = np.zeros((len(micro), nm))
    for k in idx:
        q = q_plan[k]
        pg = _open_loop(fm, q, dt)
        Mr = torque.mass(q)
        reference = max(
            reference, loop_growth(fm, pg, Mr, kpd, micro, gains, no_comp, None, macro, dt)
        )
        M_ff, Phi = locked_modes(fm, q)
        for r in range(nm + 1):
            P = Phi[:, :r] @ Phi[:, :r].T @ M_ff
            comp = maps.deflection[k] @ C @ P @ C_pinv @ C
            for row in (0, 1) if macro_error else (0,):
                H = maps.macro[k] if row else None
                g = loop_growth(fm, pg, Mr, kpd, micro, gains, comp, H, macro, dt)
                growth[row, r] = max(growth[row, r], g)
    limit = 0.5 * min(reference, 0.0) + GROWTH_TOLERANCE
    choice = (0, 0)
    for row in (1, 0) if macro_error else (0,):
        ok = [r for r in range(nm + 1) if growth[row, r] <= limit]
        if ok:
            choice = (row, max(ok))
            break
    freqs = fm.natural_frequencies(q_plan[idx[0]]) / (2 * np.pi) if nm else np.zeros(0)
    return ModeSelection(
        count=choice[1],
        macro_error=bool(choice[0]),
        growth=growth,
        reference_growth=float(reference),
        frequencies_hz=freqs,
        samples=len(idx),
    )
