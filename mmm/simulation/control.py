"""The controller of a simulation: computed torque on the rigid model plus PD, and the micro
compensation laws (paper eq. 11 with the sign of docs/design.md).

Every control period the law gives a joint acceleration command ``a_cmd``; the computed-torque
law turns it into torques on the *rigid* model (one Pinocchio RNEA)::

    tau = M_rigid(q) a_cmd + h_rigid(q, qd),
    a_cmd = qdd_ref + Kd (qd_ref - qd) + Kp (q_ref - q)

with ``q_ref`` the plan's reference, corrected on the micro joints by the compensation
``dq_m = -J_m^+ J_defl delta`` of the measured deflection ``delta`` (and its rate through
``Kd``).  The laws:

* :class:`PlanTracking`: no compensation (strategies ``"none"`` and ``"fixed"``);
* :class:`OneStepCompensation`: the paper's one step, maps precomputed along the plan;
* :class:`FoldedCompensation`: the same for planar arms with the measurement folded into the
  law (``a_cmd = base_k - KG_k y + GW_k sin(P y)``: three matrix products per step);
* :class:`SaturatedCompensation`: the one step bounded, for the ``"tip"`` baseline.

The default law of the compensating strategies is
:class:`~mmm.simulation.compensation.EndpointCompensation` (the micro cancels the macro's
whole tip error, modal-filtered, exact); the laws here are the paper's, run with
:meth:`~mmm.simulation.simulator.SimulationOptions.paper`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..dynamics import rotor_inertias
from ..errors import SimulationError
from ..kinematics.configuration import configuration_map
from ..kinematics.pose import pose_task_jacobians
from ..linalg import checked_real

if TYPE_CHECKING:
    from ..dynamics import PlanarMeasure
    from ..kinematics import Arm

__all__ = [
    "CompensationMaps",
    "ComputedTorque",
    "ControlLaw",
    "FoldedCompensation",
    "Gains",
    "OneStepCompensation",
    "PlanTracking",
    "SaturatedCompensation",
    "compensation_maps",
    "default_gains",
    "default_rotor_inertia",
    "rigid_configuration",
]


@dataclass(frozen=True)
class Gains:
    """Joint-space PD gains of the computed-torque law.

    Attributes:
        kp: proportional gains (n_joints,), 1/s^2.
        kd: derivative gains (n_joints,), 1/s.
    """

    kp: np.ndarray
    kd: np.ndarray


#: load-to-rotor inertia ratio of :func:`default_rotor_inertia`: the usual servo-sizing rule
#: keeps the load's inertia at most ten times the motor's reflected rotor inertia
LOAD_TO_ROTOR_RATIO = 10.0


def default_rotor_inertia(
    arm: Arm,
    macro: float = 0.02,
    micro: float = 1e-3,
    load_ratio: float = LOAD_TO_ROTOR_RATIO,
) -> np.ndarray:
    """Motor rotor inertias (kg m^2, reflected through the gearbox) of a simulation: those the
    arm declares (``<mmm:joint rotor_inertia=...>``, :attr:`mmm.Arm.declared_rotor_inertia`)
    as given, and for every other joint the larger of a floor (``macro`` = 0.02 on macro
    joints, e.g. a 2e-6 kg m^2 rotor behind a 100:1 gear; ``micro`` = 1e-3 on micro joints)
    and the joint's rigid load inertia over ``load_ratio`` (the diagonal of the rigid mass
    matrix at the neutral configuration; the servo-sizing rule of a load-to-rotor inertia
    ratio of at most 10:1).

    Without rotor inertia a joint torque acts on the bare root of a flexible link, whose
    high-frequency inertia (joint free, modes free) is about 2e-4 kg m^2 on the paper arm, and
    a 1 kHz sampled joint controller with useful gains is unstable (docs/dynamics.md).  The
    floors alone are sized for the paper arm (light links): the load rule scales them to heavy
    arms (on the boom + whole UR5 of ``examples/ur5_micro_boom.py``, loads up to 154 kg m^2,
    the floors left the 1 ms loop unstable).  On the paper arm only the first joint's value
    changes (0.047 instead of 0.02 kg m^2).

    Args:
        arm: the arm.
        macro: floor of every macro joint, kg m^2.
        micro: floor of every micro joint, kg m^2.
        load_ratio: largest load-to-rotor inertia ratio, > 0 (``inf``: the floors only).

    Returns:
        The rotor inertia of every joint (n_joints,), kg m^2.
    """
    ratio = checked_real(load_ratio, "load_ratio", SimulationError, "a ratio > 0")
    if not ratio > 0:
        raise SimulationError(
            f"load_ratio = {load_ratio!r}; expected a ratio > 0 (inf: the floors only)"
        )
    J = np.full(arm.n_joints, float(macro))
    J[arm.micro_idx] = float(micro)
    if not np.isinf(ratio):
        load = np.diag(ComputedTorque(arm, None, np.zeros(3)).mass(arm.neutral()))
        J = np.maximum(J, load / ratio)
    declared = arm.declared_rotor_inertia
    return np.where(np.isfinite(declared), declared, J)


def default_gains(arm: Arm, macro_hz: float = 2.0, micro_hz: float = 20.0) -> Gains:
    """Critically damped error dynamics ``e'' + 2 w e' + w^2 e = 0``.

    Args:
        arm: the arm.
        macro_hz: natural frequency of the macro joints' error dynamics, Hz (about twice the
            arm's first flexural mode, so the loop does not fight the flexible links).
        micro_hz: the same for the stiff micro joints, Hz: fast enough to follow the
            links' first modes (a 2 Hz micro lags the 1 Hz vibration by a fifth of its
            amplitude); the modal filter of :mod:`mmm.simulation.compensation` keeps the
            modes it would destabilise out of its correction.

    Returns:
        The :class:`Gains`: ``kp = w^2`` (1/s^2) and ``kd = 2 w`` (1/s) per joint (n_joints,).
    """
    w = np.full(arm.n_joints, 2 * np.pi * macro_hz)
    w[arm.micro_idx] = 2 * np.pi * micro_hz
    return Gains(kp=w**2, kd=2 * w)


@dataclass(frozen=True)
class CompensationMaps:
    """The linear compensation maps along a plan (eq. 11 with the sign of docs/design.md).

    Attributes:
        deflection: ``-J_m^+ J_defl`` (T, n_micro, n_deflection): rad/m on ``eps``, rad/rad
            on ``alpha``.
        macro: ``-J_m^+ J_M`` (T, n_micro, n_macro), rad/rad (rad/m on prismatic joints): the
            micro motion that cancels a macro joint error.
        damped: whether the micro Jacobian was near singular (damped inverse) at any step.
    """

    deflection: np.ndarray
    macro: np.ndarray
    damped: bool


def compensation_maps(arm: Arm, q_plan: np.ndarray, threshold: float) -> CompensationMaps:
    """``-J_m^+ J_defl`` and ``-J_m^+ J_M`` at every control step.

    For a pose-task arm (``arm.task == "pose"``) the Jacobians are the 6-D ones normalised by
    ``S = diag(1, 1, 1, L, L, L)`` (:func:`mmm.kinematics.pose.pose_task_jacobians`): the
    micro then cancels the first-order position *and* orientation error.

    Damped like :func:`mmm.linalg.damped_pinv` where the micro Jacobian's smallest singular
    value is below ``threshold`` (m/rad); batched with :attr:`mmm.Arm.batch`.

    Args:
        arm: the arm.
        q_plan: the planned joint angles at every control step (T, n_joints), rad.
        threshold: smallest micro singular value (m/rad) below which the inverse is damped.

    Returns:
        The :class:`CompensationMaps`.
    """
    if arm.task == "pose":  # the 6-D task, normalised (docs/pose.md)
        J, Jd = pose_task_jacobians(arm, q_plan)
    else:
        J = arm.batch.tip_jacobian(q_plan)
        Jd = arm.batch.deflection_jacobian(q_plan)
    Jm = J[..., arm.n_macro :]
    U, sv, Vt = np.linalg.svd(Jm, full_matrices=False)
    full = sv.shape[-1] == min(Jm.shape[-2], arm.n_micro)
    damp = (sv[..., -1] < threshold) | (not full)
    gains = np.where(damp[..., None], sv / (sv**2 + threshold**2), 1.0 / np.where(sv > 0, sv, 1))
    inv = (np.swapaxes(Vt, -1, -2) * gains[..., None, :]) @ np.swapaxes(U, -1, -2)
    return CompensationMaps(
        deflection=-inv @ Jd, macro=-inv @ J[..., : arm.n_macro], damped=bool(damp.any())
    )


def rigid_configuration(arm: Arm, rigid: pin.Model) -> Callable[[np.ndarray], np.ndarray]:
    """``q -> `` Pinocchio configuration of the rigid model in few numpy calls (continuous
    joints as (cos, sin) pairs): ``q0 + P [cos q; sin q; q]``.

    Args:
        arm: the arm.
        rigid: a Pinocchio model of the arm's rigid chain (``arm.model`` or a copy).

    Returns:
        A function of the joint angles ``q`` (n_joints,) rad giving the Pinocchio
        configuration (rigid.nq,).
    """
    return configuration_map(arm.joints, rigid)


class ComputedTorque:
    """``tau = M_rigid(q) a_cmd + h_rigid(q, qd)`` on the rigid arm (motor rotor inertias as
    Pinocchio's ``armature``), one RNEA per call.

    Args:
        arm: the arm.
        rotor_inertia: reflected rotor inertia per joint (kg m^2), as the flexible model's.
        gravity: world gravity vector (3,), m/s^2.
    """

    def __init__(self, arm: Arm, rotor_inertia: ArrayLike | None, gravity: ArrayLike) -> None:
        rigid = pin.Model(arm.model)
        for jt, Jr in zip(arm.joints, rotor_inertias(arm, rotor_inertia), strict=True):
            rigid.armature[jt.idx_v] += Jr
        rigid.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        self.model = rigid
        self.data = rigid.createData()
        self._to_pin = rigid_configuration(arm, rigid)
        self._idx_v = np.array([j.idx_v for j in arm.joints])
        self._identity = rigid.nv == arm.n_joints and np.array_equal(
            self._idx_v, np.arange(arm.n_joints)
        )

    def mass(self, q: np.ndarray) -> np.ndarray:
        """The rigid model's joint-space mass matrix with the rotor inertias.

        Args:
            q: joint angles (n_joints,), rad.

        Returns:
            ``M_rigid(q)`` (n_joints, n_joints), kg m^2.
        """
        M = pin.crba(self.model, self.data, self._to_pin(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self._idx_v, self._idx_v)]

    def __call__(self, q: np.ndarray, qd: np.ndarray, a_cmd: np.ndarray) -> np.ndarray:
        """Joint torques for a commanded joint acceleration.

        Args:
            q: joint angles (n_joints,), rad.
            qd: joint rates (n_joints,), rad/s.
            a_cmd: commanded joint accelerations (n_joints,), rad/s^2.

        Returns:
            The joint torques (n_joints,), N m (N on prismatic joints).
        """
        if self._identity:
            return pin.rnea(self.model, self.data, self._to_pin(q), qd, a_cmd)
        v = np.zeros(self.model.nv)
        v[self._idx_v] = qd
        a = np.zeros(self.model.nv)
        a[self._idx_v] = a_cmd
        return pin.rnea(self.model, self.data, self._to_pin(q), v, a)[self._idx_v]


class ControlLaw(ABC):
    """A joint acceleration command per control step, and the reference it tracked.

    Args:
        base: ``qdd_ref + Kd qd_ref + Kp q_ref`` of the plan at every step (T, n_joints).
        kpd: ``[Kp Kd]`` acting on the state ``y = [x; xd]``, shape (n_joints, 2 nx).
        q_plan: the plan's reference (T, n_joints), rad.
    """

    #: whether :meth:`command` needs the deflection measured at every step
    needs_measurement = True
    #: torques (T, n_joints) N m added to the computed torque at every step (feed-forward)
    torque_offset: np.ndarray | None = None

    def __init__(self, base: np.ndarray, kpd: np.ndarray, q_plan: np.ndarray) -> None:
        self.base = base
        self.kpd = kpd
        self.q_plan = q_plan

    @abstractmethod
    def command(
        self, k: int, y: np.ndarray, delta: np.ndarray, rate_extra: np.ndarray
    ) -> np.ndarray:
        """The joint acceleration command of control step ``k``.

        Args:
            k: the control step.
            y: the flexible model's state ``[x; xd]`` (2 nx,) (rad, m; rad/s, m/s).
            delta: the measured deflection ``[eps; alpha]`` (n_deflection,) (m, rad); used
                when :attr:`needs_measurement`.
            rate_extra: the rate of an injected deflection (n_deflection,) (m/s, rad/s); used
                when :attr:`needs_measurement`.

        Returns:
            ``a_cmd`` (n_joints,), rad/s^2.
        """

    def reference(self, deflections: np.ndarray) -> np.ndarray:
        """The corrected reference the law tracked.

        Args:
            deflections: the recorded deflections ``[eps; alpha]`` (T, n_deflection) (m, rad).

        Returns:
            ``q_ref`` (T, n_joints), rad (here the plan's reference, uncorrected).
        """
        return self.q_plan.copy()


class PlanTracking(ControlLaw):
    """PD tracking of the plan with no compensation."""

    needs_measurement = False

    def command(
        self,
        k: int,
        y: np.ndarray,
        delta: np.ndarray | None = None,
        rate_extra: np.ndarray | None = None,
    ) -> np.ndarray:
        """``a_cmd = base_k - [Kp Kd] y``: PD tracking of the plan.

        Args:
            k: the control step.
            y: the flexible model's state ``[x; xd]`` (2 nx,) (rad, m; rad/s, m/s).
            delta: not used (no measurement).
            rate_extra: not used.

        Returns:
            ``a_cmd`` (n_joints,), rad/s^2.
        """
        return self.base[k] - self.kpd.dot(y)


class OneStepCompensation(ControlLaw):
    """The paper's one-step compensation with the maps ``-J_m^+ J_defl`` precomputed.

    Args:
        base: ``qdd_ref + Kd qd_ref + Kp q_ref`` of the plan at every step (T, n_joints).
        kpd: ``[Kp Kd]`` acting on the state ``y = [x; xd]``, shape (n_joints, 2 nx).
        q_plan: the plan's reference (T, n_joints), rad.
        maps: ``-J_m^+ J_defl`` at every step (T, n_micro, n_deflection).
        gains: the PD gains (``kp`` weights the deflection, ``kd`` its rate).
        deflection_rate: ``d [eps; alpha] / d delta`` (n_deflection, n_modes), for rates.
        micro: micro joint indices (n_micro,).
        rate_correction: also correct the micro rate by the deflection rate.
    """

    def __init__(
        self,
        base: np.ndarray,
        kpd: np.ndarray,
        q_plan: np.ndarray,
        maps: np.ndarray,
        gains: Gains,
        deflection_rate: np.ndarray,
        micro: np.ndarray,
        rate_correction: bool = True,
    ) -> None:
        super().__init__(base, kpd, q_plan)
        self.maps = maps
        self.micro = micro
        nd, nm = deflection_rate.shape
        self.n_deflection, self.n_joints = nd, q_plan.shape[1]
        kp, kd = gains.kp, gains.kd
        # G_k: kp-weighted compensation of the deflection, kd-weighted of its rate (the
        # modes' rate through deflection_rate, plus an injected deflection's rate)
        G = np.zeros((len(q_plan), q_plan.shape[1], 2 * nd + nm))
        G[:, micro, :nd] = kp[micro, None] * maps
        if rate_correction:
            G[:, micro, nd : nd + nm] = kd[micro, None] * (maps @ deflection_rate)
            G[:, micro, nd + nm :] = kd[micro, None] * maps
        self.G = G

    def command(
        self, k: int, y: np.ndarray, delta: np.ndarray, rate_extra: np.ndarray
    ) -> np.ndarray:
        """``a_cmd = base_k - [Kp Kd] y + G_k [delta; modal rate; rate_extra]``.

        Args:
            k: the control step.
            y: the flexible model's state ``[x; xd]`` (2 nx,) (rad, m; rad/s, m/s).
            delta: the measured deflection ``[eps; alpha]`` (n_deflection,) (m, rad).
            rate_extra: the rate of an injected deflection (n_deflection,) (m/s, rad/s).

        Returns:
            ``a_cmd`` (n_joints,), rad/s^2.
        """
        nx2 = self.kpd.shape[1]
        modal_rate = y[nx2 // 2 + self.n_joints :]
        return (
            self.base[k]
            - self.kpd.dot(y)
            + self.G[k].dot(np.concatenate((delta, modal_rate, rate_extra)))
        )

    def reference(self, deflections: np.ndarray) -> np.ndarray:
        """The plan's reference with the micro joints corrected by the maps.

        Args:
            deflections: the recorded deflections ``[eps; alpha]`` (T, n_deflection) (m, rad).

        Returns:
            ``q_ref`` (T, n_joints), rad.
        """
        q_ref = self.q_plan.copy()
        q_ref[:, self.micro] += np.einsum("tij,tj->ti", self.maps, deflections)
        return q_ref


class SaturatedCompensation(OneStepCompensation):
    """:class:`OneStepCompensation` with the correction bounded: where the one-step
    correction ``maps_k delta`` exceeds ``max_correction`` (rad) on a micro joint, the
    correction and its rate are scaled down together.  For micros that pass near a
    singularity (the ``"tip"`` strategy folds the micro onto itself), whose damped inverse
    still asks for large motions the beams would answer with larger deflections."""

    def __init__(self, *args, max_correction: float = 0.3, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.max_correction = float(max_correction)
        self.corrections = np.zeros((len(self.q_plan), len(self.micro)))

    def command(
        self, k: int, y: np.ndarray, delta: np.ndarray, rate_extra: np.ndarray
    ) -> np.ndarray:
        """``a_cmd`` of :class:`OneStepCompensation` with the correction bounded."""
        nx2 = self.kpd.shape[1]
        modal_rate = y[nx2 // 2 + self.n_joints :]
        c = self.maps[k].dot(delta)
        scale = 1.0
        big = float(np.max(np.abs(c))) if c.size else 0.0
        if big > self.max_correction:
            scale = self.max_correction / big
        self.corrections[k] = scale * c
        a = self.base[k] - self.kpd.dot(y)
        G = self.G[k]
        nd = self.n_deflection
        a = a + scale * (
            G[:, :nd].dot(delta) + G[:, nd:].dot(np.concatenate((modal_rate, rate_extra)))
        )
        return a

    def reference(self, deflections: np.ndarray) -> np.ndarray:
        """The plan's reference with the (bounded) corrections applied at every step."""
        q_ref = self.q_plan.copy()
        q_ref[:, self.micro] += self.corrections
        return q_ref


class FoldedCompensation(OneStepCompensation):
    """:class:`OneStepCompensation` for planar arms with the measurement folded in.

    The planar measurement is ``delta = W sin(P y) + S y`` (:class:`mmm.dynamics.PlanarMeasure`),
    so ``a_cmd = base_k - KG_k y + GW_k sin(P y)``: three matrix products per step, no
    per-step measurement (deflections are recorded in one batch after the run).

    Args:
        base, kpd, q_plan, maps, gains, deflection_rate, micro: as :class:`OneStepCompensation`.
        measure: the planar measurement of the flexible model.
        rate_correction: also correct the micro rate by the deflection rate.
    """

    needs_measurement = False

    def __init__(
        self,
        base: np.ndarray,
        kpd: np.ndarray,
        q_plan: np.ndarray,
        maps: np.ndarray,
        gains: Gains,
        deflection_rate: np.ndarray,
        micro: np.ndarray,
        measure: PlanarMeasure,
        rate_correction: bool = True,
    ) -> None:
        super().__init__(base, kpd, q_plan, maps, gains, deflection_rate, micro, rate_correction)
        n, nx = q_plan.shape[1], kpd.shape[1] // 2
        nd, nm = deflection_rate.shape
        Py = np.zeros((measure.P.shape[0], 2 * nx))
        Py[:, n:nx] = measure.P
        Sy = np.zeros((nd, 2 * nx))
        Sy[:, n:nx] = measure.SP
        Cy = np.zeros((nm, 2 * nx))
        Cy[:, nx + n :] = np.eye(nm)
        G1, G2 = self.G[:, :, :nd], self.G[:, :, nd : nd + nm]
        self.KG = kpd - G1 @ Sy - G2 @ Cy
        self.GW = G1 @ measure.W
        self.Py = Py
        del self.G

    def command(
        self,
        k: int,
        y: np.ndarray,
        delta: np.ndarray | None = None,
        rate_extra: np.ndarray | None = None,
    ) -> np.ndarray:
        """``a_cmd = base_k - KG_k y + GW_k sin(P y)``: the measurement folded in.

        Args:
            k: the control step.
            y: the flexible model's state ``[x; xd]`` (2 nx,) (rad, m; rad/s, m/s).
            delta: not used (the measurement is folded into the law).
            rate_extra: not used.

        Returns:
            ``a_cmd`` (n_joints,), rad/s^2.
        """
        return self.base[k] - self.KG[k].dot(y) + self.GW[k].dot(np.sin(self.Py.dot(y)))
