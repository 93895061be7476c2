"""Endpoint compensation: the micro cancels the macro's whole tip error, in closed loop.

The paper's law (eq. 11, :class:`~mmm.simulation.control.OneStepCompensation`) corrects the
micro by ``-J_m^+ J_defl delta`` of the measured deflection, linearised at the plan.  On
paths faster than the paper's circle three things limit it (docs/dynamics.md, "Endpoint
compensation", measured on random circles):

* **the macro joints' tracking error** ``e_M = q_M - q_M,ref``: a PD-controlled macro lags
  the plan, and that tip error ``J_M e_M`` is as large as the deflection's.  The micro
  cancels it too: ``dq_m = -J_m^+ (J_defl delta + J_M e_M)`` (what a macro-micro arm is for);
* **the micro's bandwidth**: a micro that tracks its correction at 2 Hz lags the 1 Hz
  vibration by a fifth of its amplitude; at 20 Hz it does not, but a stiff micro that
  cancels *every* flexural mode destabilises the high ones (its reaction on the beam tip is
  a negative inertia there: :mod:`mmm.simulation.stability`).  A **modal filter** keeps the
  modes the loop can cancel: the measured deflection is projected on the arm's first
  ``r`` locked-joint modes, ``delta_r = C P_r C^+ delta`` with ``P_r = Phi_r Phi_r^T M_ff``
  (no phase lag, unlike a low-pass filter), ``r`` chosen by the linearised loop's stability;
* **the linearisation**: at 2-3 cm of deflection the beam's slope turns the micro's base by
  0.1 rad, and the one-step correction leaves millimetres.  Every ``exact_period`` control
  steps a Newton step on the exact deflected kinematics (:meth:`mmm.Arm.newton_micro`,
  warm-started) gives the nonlinear remainder, extrapolated linearly between updates.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..errors import InternalError
from ..kinematics.pose import newton_micro_pose, orientation_scale, tip_pose
from .control import CompensationMaps, ControlLaw, Gains

if TYPE_CHECKING:
    from ..dynamics import FlexibleModel, PlanarMeasure
    from ..kinematics import Arm

__all__ = ["EndpointCompensation", "locked_modes", "modal_filters", "modal_projector"]


def locked_modes(fm: FlexibleModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The arm's flexural modes with every joint locked at ``q``.

    Args:
        fm: the flexible model.
        q: joint angles (n_joints,), rad.

    Returns:
        ``(M_ff, Phi)``: the modal block of the mass matrix (n_modes, n_modes) and the
        mode shapes in modal coordinates, mass-normalised (``Phi^T M_ff Phi = I``), by
        ascending frequency (columns of ``K_ff phi = w^2 M_ff phi``).
    """
    n = fm.n_joints
    M = fm.mass(fm.state(q))[n:, n:]
    _, Phi = scipy.linalg.eigh(fm.K[n:, n:], M)
    return M, Phi


def modal_projector(fm: FlexibleModel, q: np.ndarray, count: int) -> np.ndarray:
    """Projector of the modal coordinates on the arm's first ``count`` locked-joint modes.

    With the modes ``Phi`` of :func:`locked_modes`, ``P = Phi_r Phi_r^T M_ff`` keeps their
    part of a modal state: ``P`` is the identity on those modes and zero on the others.

    Args:
        fm: the flexible model.
        q: joint angles (n_joints,), rad.
        count: number of modes kept (0 ... ``fm.n_modes``).

    Returns:
        ``P``, shape (n_modes, n_modes).
    """
    M, Phi = locked_modes(fm, q)
    return Phi[:, :count] @ Phi[:, :count].T @ M


def modal_filters(
    fm: FlexibleModel, q_plan: np.ndarray, count: int, C: np.ndarray, every: int = 50
) -> np.ndarray:
    """The modal filter of the measured deflection at every control step.

    ``F_k = C P_k C^+`` maps a measured ``[eps; alpha]`` to the part of it that the first
    ``count`` locked-joint modes at ``q_plan[k]`` carry (:func:`modal_projector`, with ``C``
    the deflection map of the model's modal coordinates; ``C^+ delta`` is the modal state
    the measurement implies, exact where ``C`` is square).  Computed every ``every`` steps
    and held in between (the modes change slowly along a plan).

    Args:
        fm: the flexible model.
        q_plan: the planned joint angles at every control step (T, n_joints), rad.
        count: number of modes kept.
        C: ``d [eps; alpha] / d modal coordinates`` (n_deflection, n_modes).
        every: control steps between two eigen-decompositions.

    Returns:
        ``F`` (T, n_deflection, n_deflection).
    """
    T, nd = len(q_plan), C.shape[0]
    F = np.empty((T, nd, nd))
    C_pinv = np.linalg.pinv(C)
    for k0 in range(0, T, every):
        F[k0 : k0 + every] = C @ modal_projector(fm, q_plan[k0], count) @ C_pinv
    return F


class EndpointCompensation(ControlLaw):
    """The micro cancels the macro's tip error: modal-filtered deflection, macro tracking
    error, exact every ``exact_period`` steps (see the module docstring).

    The micro's reference is ``q_m,plan + c_k`` with

    ``c_k = D_k F_k delta + H_k e_M + r_k``, rate ``D_k F_k delta' + H_k e_M'``,

    ``D_k = -J_m^+ J_defl`` and ``H_k = -J_m^+ J_M`` (damped where the micro is near
    singular), ``F_k`` the modal filter, ``e_M`` the macro joints' tracking error and ``r_k``
    the Newton remainder; ``a_cmd = base_k - [Kp Kd] y + Kp c_k + Kd c_k'`` on the micro.
    For planar arms (``measure`` given) and no ``max_correction`` the measurement is folded
    into the law: ``a_cmd = base'_k - KG_k y + GW_k sin(P y) + Kp r_k``, three matrix
    products per step, and the corrections are recorded in one batch (:meth:`replay`).

    Args:
        base, kpd, q_plan: as :class:`~mmm.simulation.control.ControlLaw`.
        qd_plan: the plan's joint rates (T, n_joints), rad/s.
        gains: the PD gains.
        arm: the arm.
        maps: the compensation maps along the plan.
        filters: the modal filters (T, n_deflection, n_deflection), or ``None`` for none.
        deflection_rate: ``C = d [eps; alpha] / d modal coordinates`` (n_deflection, n_modes).
        measure: the planar measurement (then the deflection is computed from the state and
            :attr:`needs_measurement` is False) or ``None`` (measured by the simulator).
        macro_error: also cancel the macro joints' tracking error.
        iterations: 1: linear (one-step) correction only; ``k > 1``: ``k - 1`` Newton steps
            at every exact update.
        exact_period: control steps between exact updates.
        max_correction: bound on any micro correction (rad), scaling the correction and its
            rate down together; ``None`` for none.
        singular_threshold: smallest micro singular value (m/rad) before damping.
    """

    def __init__(
        self,
        base: np.ndarray,
        kpd: np.ndarray,
        q_plan: np.ndarray,
        qd_plan: np.ndarray,
        gains: Gains,
        arm: Arm,
        maps: CompensationMaps,
        filters: np.ndarray | None,
        deflection_rate: np.ndarray,
        measure: PlanarMeasure | None = None,
        macro_error: bool = True,
        iterations: int = 2,
        exact_period: int = 10,
        max_correction: float | None = None,
        singular_threshold: float = 1e-3,
    ) -> None:
        super().__init__(base, kpd, q_plan)
        self.arm = arm
        self.qd_plan = qd_plan
        self.measure = measure
        self.needs_measurement = measure is None
        self.micro = arm.micro_idx
        self.macro = arm.macro_idx
        self.n_joints = arm.n_joints
        self.nx = kpd.shape[1] // 2
        self.C = deflection_rate
        D = maps.deflection
        self.DF = D if filters is None else D @ filters
        self.F = filters
        self.H = maps.macro if macro_error else None
        self.kp_m = gains.kp[self.micro]
        self.kd_m = gains.kd[self.micro]
        self.iterations = int(iterations)
        self.exact_period = int(exact_period)
        self.max_correction = max_correction
        self.threshold = singular_threshold
        self.tip_plan = arm.batch.tip(q_plan) if self.iterations > 1 else None
        #: a pose-task arm's Newton steps are 6-D (:func:`mmm.kinematics.pose.newton_micro_pose`)
        #: with this normalisation ``S`` (6,), toward the plan's tip rotation; ``None``: 3-D
        self.pose_scale = (
            np.r_[np.ones(3), np.full(3, orientation_scale(arm))]
            if arm.task == "pose" and self.iterations > 1
            else None
        )
        T, m = len(q_plan), len(self.micro)
        #: the micro correction ``c_k`` (T, n_micro) rad and its rate (T, n_micro) rad/s
        #: (for the folded law: after :meth:`replay`)
        self.corrections = np.zeros((T, m))
        self.rates = np.zeros((T, m))
        #: the Newton remainder ``r_k`` applied at every step (T, n_micro), rad
        self.remainders = np.zeros((T, m))
        #: the static sag's part that the modal filter drops, ``(I - F_k) d_s`` (T,
        #: n_deflection), its correction ``D_k`` of it (T, n_micro) and the rate (gravity
        #: feed-forward, :meth:`set_static`; ``None`` without)
        self.static_rest: np.ndarray | None = None
        self.static_correction: np.ndarray | None = None
        self.static_rate: np.ndarray | None = None
        #: the Newton target's change per unit of ``[eps; alpha] - static_deflection``
        #: (T, task_dim, n_deflection) (the sag's foreshortening, :meth:`set_static`)
        self.tip_gain: np.ndarray | None = None
        self.static_deflection: np.ndarray | None = None
        self.folded = measure is not None and max_correction is None
        if self.folded:
            self._fold(base, kpd)
        self.reset()

    def _fold(self, base: np.ndarray, kpd: np.ndarray) -> None:
        """``base'``, ``KG`` and ``GW`` of the folded law (see the class docstring)."""
        meas = self.measure
        if meas is None:
            raise InternalError("the folded endpoint law needs a planar measurement")
        n, nx, mi = self.n_joints, self.nx, self.micro
        nd, _nm = self.C.shape
        kp, kd = self.kp_m[:, None], self.kd_m[:, None]
        Sy = np.zeros((nd, 2 * nx))
        Sy[:, n:nx] = meas.SP
        Cy = np.zeros((nd, 2 * nx))
        Cy[:, nx + n :] = self.C
        Py = np.zeros((meas.P.shape[0], 2 * nx))
        Py[:, n:nx] = meas.P
        gain = kp * (self.DF @ Sy) + kd * (self.DF @ Cy)  # (T, m, 2 nx)
        base = base.copy()
        if self.H is not None:
            ma = self.macro
            gain[:, :, ma] += kp * self.H
            gain[:, :, nx + ma] += kd * self.H
            base[:, mi] -= np.einsum("tij,tj->ti", kp * self.H, self.q_plan[:, ma])
            base[:, mi] -= np.einsum("tij,tj->ti", kd * self.H, self.qd_plan[:, ma])
        KG = np.broadcast_to(kpd, (len(base), *kpd.shape)).copy()
        KG[:, mi, :] -= gain
        GW = np.zeros((len(base), n, meas.W.shape[1]))
        GW[:, mi, :] = kp * (self.DF @ meas.W)
        self.base_folded, self.KG, self.GW, self.Py = base, KG, GW, Py

    def set_static(
        self,
        rest: np.ndarray,
        correction: np.ndarray,
        rate: np.ndarray,
        deflection: np.ndarray | None = None,
        tip_gain: np.ndarray | None = None,
    ) -> None:
        """Cancel a static deflection (gravity sag, :mod:`mmm.simulation.gravity`): ``rest``
        (T, n_deflection) joins the filtered deflection, ``correction`` (T, n_micro) rad and
        ``rate`` rad/s join the linear correction; with ``deflection`` (the static
        ``[eps; alpha]``, (T, n_deflection)) and ``tip_gain`` (T, task_dim, n_deflection) the
        Newton target moves by ``-tip_gain (d - deflection)``.  The folded law's
        ``base_folded`` must carry ``Kp correction + Kd rate`` (the caller adds it)."""
        self.static_rest, self.static_correction, self.static_rate = rest, correction, rate
        self.static_deflection, self.tip_gain = deflection, tip_gain

    def reset(self) -> None:
        """Forget the run's state (the Newton remainder) before another run."""
        m = len(self.micro)
        self._rem = np.zeros(m)
        self._slope = np.zeros(m)
        self._k_rem = -1

    def _linear(
        self, k: int, y: np.ndarray, d: np.ndarray, d_rate: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The linear correction and its rate at step ``k``."""
        DF = self.DF[k]
        corr = DF.dot(d)
        rate = DF.dot(d_rate)
        if self.H is not None:
            ma, nx = self.macro, self.nx
            corr = corr + self.H[k].dot(y[ma] - self.q_plan[k, ma])
            rate = rate + self.H[k].dot(y[nx + ma] - self.qd_plan[k, ma])
        if self.static_correction is not None and self.static_rate is not None:
            corr = corr + self.static_correction[k]
            rate = rate + self.static_rate[k]
        return corr, rate

    def command(
        self,
        k: int,
        y: np.ndarray,
        delta: np.ndarray | None = None,
        rate_extra: np.ndarray | None = None,
    ) -> np.ndarray:
        """The joint acceleration command of control step ``k``.

        Args:
            k: the control step.
            y: the flexible model's state ``[x; xd]`` (2 nx,) (rad, m; rad/s, m/s).
            delta: the measured deflection ``[eps; alpha]`` (n_deflection,) (m, rad), when
                :attr:`needs_measurement`.
            rate_extra: the rate of an injected deflection (n_deflection,) (m/s, rad/s).

        Returns:
            ``a_cmd`` (n_joints,), rad/s^2.
        """
        n, nx = self.n_joints, self.nx
        if self.folded:
            a = self.base_folded[k] - self.KG[k].dot(y) + self.GW[k].dot(np.sin(self.Py.dot(y)))
            if self.iterations > 1:
                if self._k_rem < 0 or k - self._k_rem >= self.exact_period:
                    d = self.measure(y[n:nx])  # type: ignore[misc]  # folded: measured
                    corr, _ = self._linear(k, y, d, d)
                    rem = self._update(k, y, d, corr)
                else:
                    rem = self._rem + self._slope * (k - self._k_rem)
                self.remainders[k] = rem
                a[self.micro] += self.kp_m * rem
            return a
        if self.measure is not None:
            d = self.measure(y[n:nx])
        elif delta is not None:
            d = delta
        else:
            raise InternalError("the endpoint law needs a measured deflection here")
        d_rate = self.C.dot(y[nx + n :])
        if rate_extra is not None:
            d_rate = d_rate + rate_extra
        corr, rate = self._linear(k, y, d, d_rate)
        if self.iterations > 1:
            if self._k_rem < 0 or k - self._k_rem >= self.exact_period:
                rem = self._update(k, y, d, corr)
            else:
                rem = self._rem + self._slope * (k - self._k_rem)
            self.remainders[k] = rem
            corr = corr + rem
        if self.max_correction is not None:
            big = float(np.max(np.abs(corr))) if corr.size else 0.0
            if big > self.max_correction:
                # held at the bound: scaled down, with no rate (the scaled correction's rate
                # pushed the micro on along the bound and the loop diverged)
                corr, rate = (self.max_correction / big) * corr, np.zeros_like(rate)
        self.corrections[k] = corr
        self.rates[k] = rate
        a = self.base[k] - self.kpd.dot(y)
        a[self.micro] += self.kp_m * corr + self.kd_m * rate
        return a

    def _update(self, k: int, y: np.ndarray, d: np.ndarray, linear: np.ndarray) -> np.ndarray:
        """A new Newton remainder ``r_k`` (exact minus linear correction) at step ``k``; the
        slope from the previous one extrapolates it until the next update."""
        mi = self.micro
        q = self.q_plan[k].copy()
        if self.H is not None:
            q[self.macro] = y[self.macro]
        q[mi] += linear + self._rem + self._slope * (k - self._k_rem)
        df = d if self.F is None else self.F[k].dot(d)
        if self.static_rest is not None:
            df = df + self.static_rest[k]
        target = self.tip_plan[k]  # type: ignore[index]
        if self.tip_gain is not None and self.static_deflection is not None:
            target = target - self.tip_gain[k].dot(d - self.static_deflection[k])
        if self.pose_scale is not None:
            goal = pin.SE3(tip_pose(self.arm, self.q_plan[k]).rotation, np.asarray(target))
            newton = newton_micro_pose(
                self.arm, q, df, goal, self.iterations - 1, self.pose_scale, 1e-12, self.threshold
            )
        else:
            newton = self.arm.newton_micro(
                q, df, target, self.iterations - 1, 1e-12, self.threshold
            )
        rem = newton.q[mi] - self.q_plan[k, mi] - linear
        if self._k_rem >= 0:
            self._slope = (rem - self._rem) / (k - self._k_rem)
        self._rem, self._k_rem = rem, k
        return rem

    def replay(self, states: np.ndarray) -> None:
        """Record the folded law's corrections and rates from the run's states (one batch).

        Args:
            states: the recorded states ``[x; xd]`` (T, 2 nx).
        """
        if not self.folded:
            return
        n, nx = self.n_joints, self.nx
        meas = self.measure
        if meas is None:
            raise InternalError("the folded endpoint law needs a planar measurement")
        d = meas.batch(states[:, n:nx])
        d_rate = states[:, nx + n :] @ self.C.T
        corr = np.einsum("tij,tj->ti", self.DF, d) + self.remainders
        rate = np.einsum("tij,tj->ti", self.DF, d_rate)
        if self.H is not None:
            ma = self.macro
            corr += np.einsum("tij,tj->ti", self.H, states[:, ma] - self.q_plan[:, ma])
            rate += np.einsum("tij,tj->ti", self.H, states[:, nx + ma] - self.qd_plan[:, ma])
        if self.static_correction is not None and self.static_rate is not None:
            corr += self.static_correction
            rate += self.static_rate
        self.corrections, self.rates = corr, rate

    def reference(self, deflections: np.ndarray) -> np.ndarray:
        """The plan's reference with the micro corrections the law applied (after
        :meth:`replay` for the folded law).

        Args:
            deflections: the recorded deflections (not used: the corrections are recorded).

        Returns:
            ``q_ref`` (T, n_joints), rad.
        """
        q_ref = self.q_plan.copy()
        q_ref[:, self.micro] += self.corrections
        return q_ref
