"""Closed-loop tracking simulation of a plan on the flexible (assumed-modes) arm.

Every control period ``dt`` (default 1 ms): the deflections ``eps``, ``alpha`` are measured from
the modal state (:func:`mmm.dynamics.measured_deflection`), the control law
(:mod:`mmm.simulation.control`) corrects the micro reference by the paper's compensation and
computes the joint torques by computed torque on the *rigid* model plus PD; the torques are
held over the period while the flexible model is integrated by a fixed-step scheme
(:class:`mmm.dynamics.Stepper`, ``substeps`` per period).

:class:`Simulator` holds one run's arm, plan, options and model; :func:`simulate` is the
one-call convenience, which also builds the baseline plans of the ``"fixed"`` and ``"tip"``
strategies.  Strategies: ``"none"`` (plan, no compensation), ``"full"`` (plan + compensation,
the paper's scheme), ``"fixed"`` (the ``fixed`` baseline plan, micro held, no compensation),
``"tip"`` (the ``tip`` baseline plan: division point on the task point, micro only
compensates, through a damped inverse near its singularity).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from scipy.signal import butter, filtfilt

from ..dynamics import (
    ACCURACY,
    FlexibleModel,
    PlanarMeasure,
    Stepper,
    deflection_map,
    measured_deflection,
    rotor_inertias,
    segment_tips,
)
from ..dynamics.stepping import stable_substeps
from ..errors import (
    CompensationWarning,
    InputError,
    ModelError,
    SimulationError,
    SingularityWarning,
    ValidityWarning,
)
from ..linalg import checked_real
from ..paths import AT_REST
from ..planner import plan_baseline
from ..progress import Progress
from .advice import motion_advice
from .compensation import EndpointCompensation, modal_filters
from .control import (
    CompensationMaps,
    ComputedTorque,
    ControlLaw,
    FoldedCompensation,
    Gains,
    OneStepCompensation,
    PlanTracking,
    SaturatedCompensation,
    compensation_maps,
    default_gains,
    default_rotor_inertia,
)
from .disturbance import Disturbance, tip_force_generalized
from .gravity import StaticSag, static_sag
from .reference import SHAPERS, Reference, shaped_times
from .result import Simulation, check_memory
from .stability import ModeSelection, select_modes, tracking_stability
from .validity import MODES as VALIDITY_MODES
from .validity import ValidityLimits, check_validity

if TYPE_CHECKING:
    from ..kinematics import Arm
    from ..planner import Plan

__all__ = ["EXTEND", "INTEGRATORS", "STRATEGIES", "SimulationOptions", "Simulator", "simulate"]

STRATEGIES = ("full", "none", "fixed", "tip")
EXTEND = ("hold",)
INTEGRATORS = ("rk4", "rk4-extrapolated", "rk4-frozen-mass")
#: low-pass cut-off of the predicted compensation (Hz): the feed-forward carries the motion's
#: own frequencies, not the links' higher modes
FEEDFORWARD_CUTOFF_HZ = 5.0


@dataclass(frozen=True)
class SimulationOptions:
    """Options of a closed-loop simulation (validated on construction).

    Attributes:
        duration: simulated time, s (default: the plan's span; longer needs ``extend``).
        dt: control period, s.
        gains: PD gains (:func:`~mmm.simulation.control.default_gains` when ``None``).
        substeps: integration steps per control period, or ``"auto"`` (default): the fewest
            that keep RK4 stable on the model's fastest free mode along the plan
            (:func:`mmm.dynamics.stepping.stable_substeps`; 1 on the paper arm at 1 ms).
        n_segments: rigid segments per flexible link of the model built for the run.
        rotor_inertia: reflected motor rotor inertias (kg m^2, scalar or per joint), ``None``
            for none, or ``"default"``: the arm's declared ones (``<mmm:joint
            rotor_inertia=...>``), the 10:1 load rule elsewhere
            (:func:`~mmm.simulation.control.default_rotor_inertia`).
        gravity: False, True (9.81 m/s^2 along -y of the task plane, or -z for spatial arms) or
            a task-space vector, m/s^2.
        disturbance: optional :class:`~mmm.simulation.disturbance.Disturbance`.
        extend: ``"hold"``: past the plan's last sample, hold it.
        integrator: ``"rk4-extrapolated"`` (default: ``M`` and ``h`` once per step,
            extrapolated to its midpoint; second order, about 2x faster than exact RK4 and
            within 1e-6 rad of it in closed loop), ``"rk4"`` (exact RK4, four CRBA + RNEA per
            step) or ``"rk4-frozen-mass"`` (first order; kept for comparison); see
            :mod:`mmm.dynamics.stepping` and docs/dynamics.md.  ``"rk4-extrapolated"`` is
            the closed-loop default only (open loop its momentum and energy drift; a bare
            :class:`~mmm.dynamics.Stepper` defaults to ``"rk4"``).
        iterations: 1 = the linear one-step compensation (paper eq. 11) only; ``k > 1``
            (default 2) adds ``k - 1`` warm-started Newton steps on the exact deflected
            kinematics every ``exact_period`` steps (:mod:`mmm.simulation.compensation`).
        exact_period: control steps between two exact (Newton) updates of the
            compensation; the remainder is extrapolated linearly in between.
        macro_error: the micro also cancels the macro joints' tracking error (default; the
            paper compensates the measured deflection only; never for the ``"tip"``
            baseline, whose folded micro cannot, and which also runs ``iterations=1``).
        modes: the locked-joint flexural modes whose deflection the micro cancels:
            ``"auto"`` (default: the most that keep the linearised loop stable along the
            plan, :func:`~mmm.simulation.stability.select_modes`), a count, or ``None``
            for the raw measurement (every mode, as the paper).
        rate_correction: also correct the micro rate by the deflection rate.
        feedforward: the micro's correction also carries the deflection the model predicts
            along the plan (one offline run of the same closed loop), with its rate and
            acceleration, so that the micro does not lag the beams; the measured deflection
            corrects the prediction's error (``Simulator._feedforward``; measured gains in
            docs/dynamics.md).
        max_correction: largest micro correction (rad): a correction that would exceed it is
            scaled down to it (its rate set to zero).  ``"auto"`` (default): 0.3 rad for the
            ``"tip"`` strategy, whose folded micro is singular by construction
            (:class:`~mmm.simulation.control.SaturatedCompensation`), no bound for ``"full"``
            (whose fast folded loop needs none); ``None``: no bound; a number: that bound for
            both (e.g. 1.5 rad keeps a micro that runs out of reach from spinning: see
            docs/dynamics.md, "Endpoint compensation").
        shaping: vibration-aware timing (:mod:`mmm.simulation.reference`): ``"zv"`` or
            ``"zvd"`` convolves the plan's time law with an input shaper of the arm's first
            flexural mode (the path is unchanged; the motion lasts half a period or a period
            longer); ``None`` (default) runs the plan's own timing.
        shaping_frequency: the mode to shape against, Hz (default: the median over the plan
            of the model's lowest locked-joint frequency).
        validity: what the validity monitor (:mod:`mmm.simulation.validity`) does when a link
            leaves the model's small-deflection range or the state diverges: ``"error"``
            (default: raise :class:`~mmm.errors.SimulationError` saying when, how far and what
            to change), ``"warn"`` (finish, issue a :class:`~mmm.errors.ValidityWarning` and
            mark the result invalid) or ``"off"``; a diverged state always raises.
        validity_limits: the monitor's :class:`~mmm.simulation.validity.ValidityLimits`
            (default: 10 % of the link length, 0.2 rad).
        singular_threshold: smallest micro singular value (m/rad) below which the compensation
            uses a damped inverse.
        gravity_compensation: with gravity, compensate the links' static sag
            (:mod:`mmm.simulation.gravity`): start from the static equilibrium, add the
            flexible model's gravity torques to the computed torque, and let the micro cancel
            the whole sag (default; no effect without gravity).
        accuracy: ``"fast"``, ``"default"`` or ``"fine"`` (:data:`mmm.dynamics.ACCURACY`):
            the model's segment count and modes per link, with a stated tolerance on the
            locked frequencies (fast: 4 % on the first three, default = ``n_segments=8``:
            1 %, fine: 0.5 % on the first four); it replaces ``n_segments``.  ``None``
            (default): ``n_segments`` and the URDF's modes.

    Raises:
        SimulationError: a field out of range (on construction).
    """

    duration: float | None = None
    dt: float = 1e-3
    gains: Gains | None = None
    substeps: int | str = "auto"
    n_segments: int = 8
    rotor_inertia: Any = "default"
    gravity: Any = False
    disturbance: Disturbance | None = None
    extend: str | None = None
    integrator: str = "rk4-extrapolated"
    iterations: int = 2
    exact_period: int = 10
    macro_error: bool = True
    modes: int | str | None = "auto"
    rate_correction: bool = True
    singular_threshold: float = 1e-3
    feedforward: bool = False
    max_correction: float | str | None = "auto"
    shaping: str | None = None
    shaping_frequency: float | None = None
    validity: str = "error"
    validity_limits: ValidityLimits | None = None
    gravity_compensation: bool = True
    accuracy: str | None = None

    def __post_init__(self) -> None:
        mc = self.max_correction
        if not (
            mc is None
            or mc == "auto"
            or (not isinstance(mc, bool | str) and np.isfinite(float(mc)) and float(mc) > 0)
        ):
            raise SimulationError(
                f"max_correction = {mc!r}; expected 'auto', None or a bound > 0 rad"
            )
        checked_real(self.dt, "dt", SimulationError, "a control period > 0 s")
        if self.duration is not None:
            checked_real(self.duration, "duration", SimulationError, "None or seconds > 0")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise SimulationError(f"dt = {self.dt!r}; expected a control period > 0 s")
        if self.substeps != "auto" and (
            not isinstance(self.substeps, int | np.integer)
            or isinstance(self.substeps, bool)
            or self.substeps < 1
        ):
            raise SimulationError(
                f"substeps = {self.substeps!r}; expected 'auto' or an integer >= 1"
            )
        if self.integrator not in INTEGRATORS:
            raise SimulationError(f"integrator = {self.integrator!r}; valid: {list(INTEGRATORS)}")
        if (
            isinstance(self.iterations, bool)
            or int(self.iterations) != self.iterations
            or self.iterations < 1
        ):
            raise SimulationError(f"iterations = {self.iterations!r}; expected an integer >= 1")
        if (
            isinstance(self.exact_period, bool)
            or int(self.exact_period) != self.exact_period
            or self.exact_period < 1
        ):
            raise SimulationError(
                f"exact_period = {self.exact_period!r}; expected an integer >= 1 (control steps)"
            )
        if not (
            self.modes is None
            or self.modes == "auto"
            or (
                not isinstance(self.modes, bool)
                and isinstance(self.modes, int | np.integer)
                and self.modes >= 0
            )
        ):
            raise SimulationError(
                f"modes = {self.modes!r}; expected 'auto', None (every mode) or a count >= 0"
            )
        if self.shaping is not None and self.shaping not in SHAPERS:
            raise SimulationError(f"shaping = {self.shaping!r}; valid: {[None, *SHAPERS]}")
        if self.accuracy is not None and self.accuracy not in ACCURACY:
            raise SimulationError(f"accuracy = {self.accuracy!r}; valid: {[None, *ACCURACY]}")
        if self.validity not in VALIDITY_MODES:
            raise SimulationError(f"validity = {self.validity!r}; valid: {list(VALIDITY_MODES)}")
        if self.extend is not None and self.extend not in EXTEND:
            raise SimulationError(f"extend = {self.extend!r}; valid: {[None, *EXTEND]}")
        if self.duration is not None and not (np.isfinite(self.duration) and self.duration > 0):
            raise SimulationError(f"duration = {self.duration!r}; expected > 0 s")
        if not (np.isfinite(self.singular_threshold) and self.singular_threshold > 0):
            raise SimulationError(
                f"singular_threshold = {self.singular_threshold!r}; expected a positive number"
                " (m/rad)"
            )

    @property
    def paper_law(self) -> bool:
        """Whether these options run the paper's law: one-step correction of the raw
        measured deflection, no macro-error cancelling."""
        return self.iterations == 1 and not self.macro_error and self.modes is None

    @classmethod
    def paper(cls, arm: Arm, **changes: Any) -> SimulationOptions:
        """The paper's compensation (eq. 11): the one-step correction of the measured
        deflection of every mode, no macro-error cancelling, with the 2 Hz micro gains it is
        stable with (:func:`~mmm.simulation.control.default_gains`).

        Args:
            arm: the arm (for the gains).
            **changes: other fields to set.

        Returns:
            The options.
        """
        fields: dict[str, Any] = {
            "iterations": 1,
            "macro_error": False,
            "modes": None,
            "gains": default_gains(arm, macro_hz=2.0, micro_hz=2.0),
        }
        fields.update(changes)
        return cls(**fields)


#: the ``"tip"`` strategy's default bound on its micro correction, rad
TIP_MAX_CORRECTION = 0.3


def _gravity_vector(arm: Arm, gravity: Any) -> np.ndarray:
    if gravity is False or gravity is None:
        return np.zeros(3)
    if gravity is True:
        if arm.plane is not None:
            return -9.81 * arm.plane[:, 1]
        return np.array([0.0, 0.0, -9.81])
    g = np.asarray(gravity, dtype=float)
    if g.shape != (arm.task_dim,) or not np.all(np.isfinite(g)):
        raise SimulationError(
            f"gravity = {gravity!r}; expected False, True (9.81 m/s^2 along -y of the task "
            f"plane, or -z for spatial arms) or a task-space vector of shape ({arm.task_dim},)"
        )
    return arm.from_task(g) if arm.plane is not None else g


def _first_mode_hz(fm: FlexibleModel, q_samples: np.ndarray) -> float:
    """The arm's first flexural frequency along the plan (Hz): the median over five samples of
    the lowest locked-joint frequency of the model (:meth:`FlexibleModel.natural_frequencies`)."""
    idx = np.linspace(0, len(q_samples) - 1, 5).round().astype(int)
    w = [fm.natural_frequencies(q_samples[i])[0] for i in idx]
    return float(np.median(w) / (2 * np.pi))


def _check_plan(arm: Arm, plan: Any) -> None:
    check = getattr(plan, "check_arm", None)
    if callable(check):
        check(arm)
    else:
        arm.check_hash(getattr(plan, "arm_hash", None), "plan")


class Simulator:
    """One closed-loop run of ``plan`` on the flexible model of ``arm``.

    Args:
        arm: the arm.
        plan: a :class:`~mmm.planner.Plan` (or an object with ``arm_hash``, ``t``, ``q``,
            ``path`` and ``strategy``) made for ``arm``; for the ``"fixed"`` and ``"tip"``
            strategies it must be the matching baseline plan (:func:`simulate` builds it).
        strategy: one of :data:`STRATEGIES`.
        options: the :class:`SimulationOptions`.
        model: a :class:`~mmm.dynamics.FlexibleModel` of ``arm`` to reuse (default: built with
            ``options.n_segments``, the options' gravity and rotor inertias).

    Raises:
        SimulationError: bad strategy, options, gains, gravity or plan samples.
        ArmMismatchError: ``plan`` or ``model`` made for another arm.
    """

    def __init__(
        self,
        arm: Arm,
        plan: Plan,
        strategy: str = "full",
        options: SimulationOptions | None = None,
        model: FlexibleModel | None = None,
    ) -> None:
        if strategy not in STRATEGIES:
            raise SimulationError(f"strategy = {strategy!r}; valid: {list(STRATEGIES)}")
        opts = options if options is not None else SimulationOptions()
        _check_plan(arm, plan)
        if strategy in ("fixed", "tip") and getattr(plan, "strategy", None) != strategy:
            raise SimulationError(
                f"strategy {strategy!r} runs the {strategy!r} baseline plan, but this plan's "
                f"strategy is {getattr(plan, 'strategy', None)!r}; use mmm.simulate (which "
                f"builds it) or mmm.plan_baseline(arm, path, {strategy!r})"
            )
        t_plan = np.asarray(plan.t, dtype=float)
        q_samples = np.asarray(plan.q, dtype=float)
        n = arm.n_joints
        if q_samples.ndim != 2 or q_samples.shape[1] != n or len(t_plan) != len(q_samples):
            raise SimulationError(
                f"plan.q has shape {q_samples.shape} for {len(t_plan)} times; expected "
                f"({len(t_plan)}, {n})"
            )
        if len(t_plan) < 2:
            raise SimulationError("the plan has fewer than 2 samples; nothing to interpolate")
        gains = opts.gains if opts.gains is not None else default_gains(arm)
        kp = np.broadcast_to(np.asarray(gains.kp, dtype=float), (n,)).copy()
        kd = np.broadcast_to(np.asarray(gains.kd, dtype=float), (n,)).copy()
        if np.any(kp < 0) or np.any(kd < 0) or not np.all(np.isfinite(kp + kd)):
            raise SimulationError(f"gains kp={kp.tolist()}, kd={kd.tolist()} must be finite, >= 0")
        g_world = _gravity_vector(arm, opts.gravity)
        rotor = opts.rotor_inertia
        if isinstance(rotor, str) and rotor == "default":
            rotor = default_rotor_inertia(arm)
        if model is None:
            n_seg, modes = opts.n_segments, None
            if opts.accuracy is not None:
                level = ACCURACY[opts.accuracy]
                n_seg, modes = level.n_segments, level.modes(arm)
            model = FlexibleModel(
                arm, n_segments=n_seg, gravity=g_world, rotor_inertia=rotor, modes=modes
            )
        else:
            arm.check_hash(model.arm.hash, "flexible model")
        model.segments.model.gravity = pin.Motion(g_world, np.zeros(3))
        time_law = getattr(plan.path, "time_law", None) or "constant"
        self.shaping_frequency = None
        if opts.shaping is not None:
            f = opts.shaping_frequency or _first_mode_hz(model, q_samples)
            damping = min((fl.damping for fl in arm.flexible), default=0.0)
            t_plan = shaped_times(t_plan, time_law, opts.shaping, f, damping)
            self.shaping_frequency = float(f)
        span = float(t_plan[-1] - t_plan[0])
        duration = span if opts.duration is None else float(opts.duration)
        if duration > span + 1e-9 and opts.extend is None:
            raise SimulationError(
                f"duration = {duration:g} s is longer than the plan's time span {span:g} s; "
                f"pass extend='hold' to hold the last planned configuration, or duration <= "
                f"{span:g}"
            )
        self.arm, self.plan, self.strategy, self.options = arm, plan, strategy, opts
        self.model = model
        self.gains = Gains(kp, kd)
        self.gravity = g_world
        self.duration = duration
        self._advice_text: str | None = None
        steps = round(duration / opts.dt) + 1
        if steps < 3:
            raise SimulationError(
                f"dt = {opts.dt:g} s gives {steps} sample(s) over {duration:g} s; give dt <= "
                f"{duration / 2:g} s"
            )
        check_memory(steps, arm.n_joints, model.n_modes, arm.n_deflection, arm.task_dim)
        self.reference = Reference.from_samples(
            t_plan, q_samples, plan.path.points, opts.dt, duration, at_rest=time_law in AT_REST
        )
        self.torque = ComputedTorque(arm, model.rotor_inertia, g_world)
        checked = self.reference.q[np.linspace(0, len(self.reference.q) - 1, 5).round().astype(int)]
        #: integration steps per control period (``options.substeps`` resolved)
        self.substeps = (
            stable_substeps(model, checked, opts.dt)
            if opts.substeps == "auto"
            else int(opts.substeps)
        )
        #: the plan-tracking loop's stability at ``dt`` (checked before every run)
        self.tracking = tracking_stability(model, self.torque, self.gains, checked, opts.dt)
        if not self.tracking.stable and opts.validity != "off" and arm.flexible:
            self._unstable_tracking(opts.validity == "error")
        self.disturbance = opts.disturbance or Disturbance()
        self.measure = PlanarMeasure(model) if model.planar_layout is not None else None
        self.mode_selection: ModeSelection | None = None
        # the tip baseline's folded micro can neither cancel the macro's tracking error (its
        # damped inverse, with gains of hundreds of rad/m, saturates and the loop diverges)
        # nor take exact corrections (near its singularity the exact correction jumps by
        # large angles): it runs the linear correction of the deflection only
        self.macro_error = bool(opts.macro_error) and strategy != "tip"
        self.iterations = 1 if strategy == "tip" else int(opts.iterations)
        mc = opts.max_correction
        if mc == "auto":
            mc = TIP_MAX_CORRECTION if strategy == "tip" else None
        #: the bound on the micro correction this run applies (rad), ``None`` for none
        self.max_correction: float | None = None if mc is None else float(mc)
        # --- gravity (issue 15): the static sag along the reference, or None without gravity
        self.sag: StaticSag | None = None
        if opts.gravity_compensation and np.any(g_world != 0) and arm.flexible:
            self.sag = static_sag(
                model, self.torque, self.reference.q, compensate=strategy == "full"
            )
        self.law = self._control_law()
        if self.sag is not None:
            self._gravity_feedforward(self.law, self.sag)

    def _control_law(self) -> ControlLaw:
        arm, fm, opts, ref = self.arm, self.model, self.options, self.reference
        kp, kd = self.gains.kp, self.gains.kd
        n, nx = arm.n_joints, fm.nx
        kpd = np.zeros((n, 2 * nx))
        kpd[np.arange(n), np.arange(n)] = kp
        kpd[np.arange(n), nx + np.arange(n)] = kd
        base = ref.qdd + kd * ref.qd + kp * ref.q
        if self.strategy not in ("full", "tip"):
            return PlanTracking(base, kpd, ref.q)
        # with gravity: linearised at the micro's static compensation of the sag
        q_lin = ref.q if self.sag is None else self.sag.q
        maps = compensation_maps(arm, q_lin, opts.singular_threshold)
        if maps.damped:
            warnings.warn(
                f"strategy {self.strategy!r}: the micro Jacobian is near singular along "
                "the plan; the compensation uses a damped inverse there",
                SingularityWarning,
                stacklevel=3,
            )
        C = deflection_map(fm)
        law: ControlLaw
        if opts.paper_law:
            law = self._paper_law(base, kpd, maps, C)
        else:
            filters, macro_error = self._modal_filters(maps, C)
            measure = self.measure if self.disturbance.deflection is None else None
            law = EndpointCompensation(
                base, kpd, ref.q, ref.qd, self.gains, arm, maps, filters, C, measure,
                macro_error=macro_error, iterations=self.iterations,
                exact_period=int(opts.exact_period),
                max_correction=self.max_correction,
                singular_threshold=opts.singular_threshold,
            )  # fmt: skip
        if opts.feedforward:
            ff = self._feedforward(law, maps.deflection, C)
            law.base = base + ff
            if isinstance(law, EndpointCompensation) and law.folded:
                law.base_folded = law.base_folded + ff
        return law

    def _gravity_feedforward(self, law: ControlLaw, sag: StaticSag) -> None:
        """Compensate the static sag (:mod:`mmm.simulation.gravity`): the flexible model's
        gravity torques on top of the rigid computed torque (every law); for the endpoint law
        of ``"full"`` the micro's exact static compensation as a feed-forward (with its rate
        and acceleration), the feedback on the dynamic part of the deflection, and the sag's
        foreshortening in the Newton target."""
        off = law.torque_offset
        law.torque_offset = sag.torque if off is None else off + sag.torque
        if not isinstance(law, EndpointCompensation):
            return  # the other laws measure the whole deflection, static part included
        if law.tip_plan is not None:  # the Newton remainder: aim short of the foreshortening
            law.tip_plan = law.tip_plan - sag.tip_offset
        if self.strategy != "full":
            return
        # the micro's exact static compensation c_s = q_c - q_plan is fed forward and the
        # linear feedback acts on the dynamic part only: c = c_s + D F (d - d_s) + H e + r.
        # Its rate: c_s' + D F (d' - d_s'): the maps' change along the plan multiplies the
        # small dynamic part only (and the modal filter's steps do not jump the correction)
        dt, mi = self.options.dt, self.arm.micro_idx
        d_s = sag.deflection
        c_s = sag.q[:, mi] - self.reference.q[:, mi]
        c_s1 = np.gradient(c_s, dt, axis=0)
        c_s2 = np.gradient(c_s1, dt, axis=0)
        c = c_s - np.einsum("tij,tj->ti", law.DF, d_s)
        c_rate = c_s1 - np.einsum("tij,tj->ti", law.DF, np.gradient(d_s, dt, axis=0))
        rest = d_s if law.F is None else d_s - np.einsum("tij,tj->ti", law.F, d_s)
        law.set_static(rest, c, c_rate, d_s, sag.tip_gain)
        law.base = law.base.copy()
        law.base[:, mi] += c_s2
        if law.folded:
            law.base_folded = law.base_folded.copy()
            law.base_folded[:, mi] += self.gains.kp[mi] * c + self.gains.kd[mi] * c_rate + c_s2

    def _paper_law(
        self, base: np.ndarray, kpd: np.ndarray, maps: CompensationMaps, C: np.ndarray
    ) -> ControlLaw:
        """The paper's one-step law (:meth:`SimulationOptions.paper`)."""
        arm, opts, ref = self.arm, self.options, self.reference
        D = maps.deflection
        if self.strategy == "tip":
            return SaturatedCompensation(
                base, kpd, ref.q, D, self.gains, C, arm.micro_idx, opts.rate_correction,
                max_correction=np.inf if self.max_correction is None else self.max_correction,
            )  # fmt: skip
        if self.measure is not None and self.disturbance.deflection is None:
            return FoldedCompensation(
                base, kpd, ref.q, D, self.gains, C, arm.micro_idx, self.measure,
                opts.rate_correction,
            )  # fmt: skip
        return OneStepCompensation(
            base, kpd, ref.q, D, self.gains, C, arm.micro_idx, opts.rate_correction
        )

    def _modal_filters(
        self, maps: CompensationMaps, C: np.ndarray
    ) -> tuple[np.ndarray | None, bool]:
        """The modal filters of the endpoint law (``None``: the raw measurement) and whether
        it cancels the macro error; with ``modes="auto"`` the
        :class:`~mmm.simulation.stability.ModeSelection` is kept in ``self.mode_selection``."""
        fm, opts, ref = self.model, self.options, self.reference
        if opts.modes is None or fm.n_modes == 0:
            return None, self.macro_error
        if opts.modes != "auto":
            count = int(opts.modes)
            if count > fm.n_modes:
                raise SimulationError(
                    f"modes = {count}; the flexible model has {fm.n_modes} modes (0 ... "
                    f"{fm.n_modes}, 'auto' or None)"
                )
            return modal_filters(fm, ref.q, count, C), self.macro_error
        sel = select_modes(
            self.arm, fm, self.torque, self.gains, ref.q, maps, C, self.macro_error, opts.dt
        )
        self.mode_selection = sel
        if sel.count == 0 and not sel.macro_error:
            what = "nothing: the micro only tracks the plan"
        elif sel.macro_error != self.macro_error:
            what = f"the deflection of {sel.count} of {fm.n_modes} modes, not the macro error"
        else:
            what = None
        if what is not None:
            growth = np.nanmin(np.where(np.isfinite(sel.growth), sel.growth, np.nan))
            warnings.warn(
                f"strategy {self.strategy!r}: the linearised closed loop is unstable with more "
                f"compensation along this plan, so it cancels {what} (least growth "
                f"{growth:.3g} 1/s vs {sel.reference_growth:.3g} 1/s uncompensated); lower "
                "the micro gains, or plan away from micro singularities",
                CompensationWarning,
                stacklevel=4,
            )
        return modal_filters(fm, ref.q, sel.count, C), sel.macro_error

    def _feedforward(self, law: ControlLaw, maps: np.ndarray, C: np.ndarray) -> np.ndarray:
        """The feed-forward change of ``base`` (T, n_joints) for ``feedforward=True``.

        The model predicts the deflection along the planned motion by running this closed loop
        once on the flexible model (the joints are PD-controlled, not prescribed: a prescribed
        motion bends the links far more than the controlled arm does); the micro's reference
        then carries the one-step compensation of that prediction, low-passed without phase lag
        (:data:`FEEDFORWARD_CUTOFF_HZ`), with its rate and acceleration, and the measured
        deflection corrects only the prediction's error.
        """
        micro = self.arm.micro_idx
        kp, kd = self.gains.kp, self.gains.kd
        rec = self._integrate(law, progress=None, monitor=False)
        if isinstance(law, EndpointCompensation):
            c, c_rate = law.corrections.copy(), law.rates.copy()
            law.reset()
        else:
            defl = rec["deflections"]
            rate = rec["y"][:, self.model.nx + self.arm.n_joints :] @ C.T
            c = np.einsum("tij,tj->ti", maps, defl)
            c_rate = np.einsum("tij,tj->ti", maps, rate)
        dt = self.options.dt
        b, a = butter(2, FEEDFORWARD_CUTOFF_HZ * 2 * dt)
        c0 = filtfilt(b, a, c, axis=0)
        c1 = np.gradient(c0, dt, axis=0)
        c2 = np.gradient(c1, dt, axis=0)
        delta = np.zeros_like(law.base)
        delta[:, micro] = kp[micro] * (c0 - c) + kd[micro] * (c1 - c_rate) + c2
        return delta

    def _measure(self, y: np.ndarray) -> np.ndarray:
        fm = self.model
        if self.measure is not None:
            return self.measure(y[fm.n_joints : fm.nx])
        return measured_deflection(fm, y[: fm.nx], forward=True)

    def _deflection_bound(self) -> np.ndarray:
        """Per entry of ``[eps; alpha]``: the value beyond which the model does not hold."""
        arm = self.arm
        lim = self.options.validity_limits or ValidityLimits()
        k = arm.planes_per_link
        eps = np.repeat([lim.deflection_ratio * f.length for f in arm.flexible], k)
        return np.concatenate([eps, np.full(len(eps), lim.slope)])

    def _records(self, k: int, rec_y: np.ndarray, rec_defl: np.ndarray, per_step: bool):
        """The deflections recorded up to step ``k`` (T', n_deflection)."""
        if per_step:
            return rec_defl[: k + 1]
        rows = rec_y[: k + 1, : self.model.nx]
        rows = rows[np.all(np.isfinite(rows), axis=1)]
        if self.measure is not None:
            return self.measure.batch(rows[:, self.model.n_joints :])
        return np.array([measured_deflection(self.model, x) for x in rows]).reshape(len(rows), -1)

    def _verdict(self, k: int, rec_y: np.ndarray, rec_defl: np.ndarray, per_step: bool):
        defl = self._records(k, rec_y, rec_defl, per_step)
        t = self.reference.t[: len(defl)]
        return check_validity(
            self.arm, t, defl, self.options.validity_limits, self.duration, self._advice
        )

    def _advice(self) -> str:
        """What to change when the run leaves the model's range (too fast a motion, the arm's
        weight, or the closed loop: :func:`~mmm.simulation.advice.motion_advice`)."""
        if self._advice_text is None:  # two quasi-static passes: once per run at most
            lim = self.options.validity_limits or ValidityLimits()
            self._advice_text = motion_advice(self.arm, self.plan.t, self.plan.q, lim)
        return self._advice_text

    def _unstable_tracking(self, error: bool) -> None:
        """Refuse (``error``) or warn about a run whose joint controller alone is unstable
        (:func:`~mmm.simulation.stability.tracking_stability`)."""
        tr, opts = self.tracking, self.options
        rotor = np.round(rotor_inertias(self.arm, self.model.rotor_inertia), 4).tolist()
        fix = (
            f"a smaller dt (stable at {tr.stable_dt:.3g} s)"
            if tr.stable_dt is not None
            else "a much smaller dt"
        )
        msg = (
            f"the joint controller alone (computed torque on the rigid model + PD, no "
            f"compensation) is unstable on the flexible model at dt = {opts.dt:g} s: it grows "
            f"at {tr.growth:.3g} 1/s along this plan, whatever the strategy.  The joints' rotor "
            f"inertias {rotor} kg m^2 are small against the rigid inertias the computed torque "
            f"scales the PD by; use {fix}, larger rotor_inertia (your motors' reflected "
            "inertias, or the default rule's smaller load_ratio: "
            "mmm.simulation.default_rotor_inertia), or lower gains (validity='off' runs "
            "anyway)"
        )
        if error:
            raise SimulationError(msg)
        warnings.warn(msg, ValidityWarning, stacklevel=4)

    def _loop_hint(self) -> str:
        """What to say about the compensation when a run fails: cancelling modes the stability
        analysis was not asked about can make the loop itself unstable."""
        opts = self.options
        if self.strategy not in ("full", "tip") or opts.paper_law or opts.modes == "auto":
            return ""
        what = "every mode" if opts.modes is None else f"{opts.modes} mode(s)"
        return (
            f"; the micro cancels {what} (modes={opts.modes!r}): a loop that diverges within "
            "a fraction of a second is unstable, and modes='auto' keeps the modes it can "
            "cancel stably (mmm.simulation.select_modes)"
        )

    def _diverged(self, k: int, rec_y: np.ndarray, rec_defl: np.ndarray, per_step: bool):
        """Raise the error of a run that left the model (non-finite state, or a mass matrix
        that stopped being positive definite), with what the monitor saw up to then."""
        verdict = self._verdict(k, rec_y, rec_defl, per_step)
        seen = verdict.message if not verdict.valid else (
            "no link had left the small-deflection range before; reduce dt or the gains, or "
            "raise substeps"
        )  # fmt: skip
        raise SimulationError(
            f"the simulation diverged at t = {self.reference.t[k]:.4g} s (the flexible model's "
            f"state left its range); {seen}{self._loop_hint()}"
        )

    def _integrate(
        self,
        law: ControlLaw,
        progress: Callable[[float, float], Any] | Progress | None = None,
        monitor: bool = True,
    ) -> dict[str, Any]:
        """The closed loop of ``law`` over the reference: the records of the run (state ``y``
        (T, 2 nx), torques, deflections (T, n_deflection), tip offsets of an injected
        deflection, wall time).  ``monitor``: stop early when the validity monitor fires."""
        arm, fm, opts, ref = self.arm, self.model, self.options, self.reference
        offset = law.torque_offset
        n, nx, nd = arm.n_joints, fm.nx, arm.n_deflection
        t = ref.t
        T = len(t)
        stepper = Stepper(fm, opts.dt / self.substeps, opts.integrator, closed_loop=True)
        dist_defl, dist_force = self.disturbance.deflection, self.disturbance.tip_force
        per_step = law.needs_measurement or dist_defl is not None
        # with gravity: from the static equilibrium, the micro at its static compensation
        q0 = ref.q[0] if self.sag is None else self.sag.q[0]
        delta0 = np.zeros(fm.n_modes) if self.sag is None else self.sag.delta[0]
        y = np.concatenate([q0, delta0, ref.qd[0], np.zeros(fm.n_modes)])
        rec_y = np.zeros((T, 2 * nx))
        rec_tau = np.zeros((T, n))
        rec_defl = np.zeros((T, nd))
        # tip offsets of an injected deflection (no rows without one)
        rec_tip_extra = np.zeros((T if dist_defl is not None else 0, arm.task_dim))
        f = np.zeros(nx)
        delta = rate_extra = np.zeros(nd)
        extra_prev = rate_extra
        next_report = 0.1
        report = progress
        # the validity monitor: a cheap in-loop test every 20 steps, the verdict on the records
        monitor = monitor and opts.validity != "off" and bool(arm.flexible)
        bound = self._deflection_bound()
        wall0 = time.perf_counter()
        for k in range(T):
            if per_step:
                delta = self._measure(y)
                if dist_defl is not None:
                    extra = np.asarray(dist_defl(t[k]), dtype=float)
                    if extra.shape != (nd,):
                        raise SimulationError(
                            f"disturbance.deflection(t) has shape {extra.shape}; expected "
                            f"({nd},) = [eps; alpha]"
                        )
                    delta = delta + extra
                    rec_tip_extra[k] = arm.deflection_jacobian(y[:n]) @ extra
                    # its rate, as a controller would get it: backward difference
                    rate_extra = (extra - extra_prev) / opts.dt if k else np.zeros_like(extra)
                    extra_prev = extra
                rec_defl[k] = delta
            a_cmd = law.command(k, y, delta, rate_extra)
            tau = self.torque(y[:n], y[nx : nx + n], a_cmd)
            if offset is not None:
                tau = tau + offset[k]
            rec_y[k] = y
            rec_tau[k] = tau
            if k == T - 1:
                break
            # integrate over control period k with the torque held
            f[:n] = tau
            f_ext = f
            if dist_force is not None:
                f_ext = f + tip_force_generalized(arm, fm, dist_force, t[k], y[:nx])
            try:
                for _ in range(self.substeps):
                    y = stepper.step(y, f_ext)
            except ModelError:
                self._diverged(k, rec_y, rec_defl, per_step)
            if k % 20 == 19:
                if not np.isfinite(y).all():
                    self._diverged(k, rec_y, rec_defl, per_step)
                if monitor and np.any(np.abs(self._measure(y)) > bound):
                    verdict = self._verdict(k, rec_y, rec_defl, per_step)
                    if opts.validity == "error" and not verdict.valid:
                        raise SimulationError(verdict.message + self._loop_hint())
                    monitor = opts.validity == "error"  # "warn": report once, at the end
            if report is not None and (k + 1) / T >= next_report and next_report < 0.95:
                next_report = _report(report, (k + 1) / T, t[k], next_report)
        if report is not None:
            _report(report, 1.0, t[-1], next_report)
            if isinstance(report, Progress):
                report.done()
        if not np.isfinite(rec_y).all():
            self._diverged(T - 1, rec_y, rec_defl, per_step)
        if isinstance(law, EndpointCompensation):
            law.replay(rec_y)
        rec_x = rec_y[:, :nx]
        if not per_step:  # deflections recorded in one batch
            if self.measure is not None:
                rec_defl = self.measure.batch(rec_x[:, n:])
            else:
                rec_defl = np.array([measured_deflection(fm, x) for x in rec_x]).reshape(T, nd)
        return {
            "y": rec_y,
            "tau": rec_tau,
            "deflections": rec_defl,
            "tip_extra": rec_tip_extra if dist_defl is not None else None,
            "wall": time.perf_counter() - wall0,
        }

    def run(self, progress: bool | Callable[[float, float], Any] = False) -> Simulation:
        """Run the simulation.

        Args:
            progress: ``True`` shows a :class:`~mmm.Progress` bar on stderr (ETA; a plain line
            every 5 s when piped); a callable gets ``(fraction, t_s)`` every 10 %.

        Returns:
            The :class:`~mmm.simulation.result.Simulation`.

        Raises:
            SimulationError: the run diverged, left the model's range (with ``validity="error"``),
                or a disturbance has the wrong shape.
        """
        arm, fm, opts, ref, law = self.arm, self.model, self.options, self.reference, self.law
        n, nx = arm.n_joints, fm.nx
        t = ref.t
        T = len(t)
        rec = self._integrate(law, _progress(progress, self.strategy))
        rec_y, rec_tau, rec_defl = rec["y"], rec["tau"], rec["deflections"]
        rec_x, rec_xd = rec_y[:, :nx], rec_y[:, nx:]
        validity = check_validity(
            arm, t, rec_defl, opts.validity_limits, self.duration, self._advice
        )
        if not validity.valid and opts.validity == "error":
            raise SimulationError(validity.message + self._loop_hint())
        if not validity.valid and opts.validity == "warn":
            warnings.warn(validity.message, ValidityWarning, stacklevel=2)
        rec_tip = segment_tips(fm, rec_x)
        if rec["tip_extra"] is not None:
            rec_tip += rec["tip_extra"]
        wall = rec["wall"]
        nf, kk = len(arm.flexible), arm.planes_per_link
        shape = (T, nf) if kk == 1 else (T, nf, kk)
        settings = {
            "dt": opts.dt,
            "substeps": int(self.substeps),
            "n_segments": fm.segments.n_segments,
            "accuracy": opts.accuracy,
            "n_modes": int(fm.n_modes),
            "integrator": opts.integrator,
            "kp": self.gains.kp.tolist(),
            "kd": self.gains.kd.tolist(),
            "gravity": self.gravity.tolist(),
            "iterations": int(self.iterations),
            "exact_period": int(opts.exact_period),
            "macro_error": bool(opts.macro_error),
            "modes": opts.modes if opts.modes in (None, "auto") else int(opts.modes),
            "compensated_modes": (
                None if self.mode_selection is None else int(self.mode_selection.count)
            ),
            "macro_error_cancelled": (
                self.macro_error
                if self.mode_selection is None
                else bool(self.mode_selection.macro_error)
            ),
            "mode_growth_per_s": (
                None if self.mode_selection is None else self.mode_selection.growth.tolist()
            ),
            "feedforward": bool(opts.feedforward),
            "validity_mode": opts.validity,
            "shaping": opts.shaping,
            "shaping_frequency_hz": self.shaping_frequency,
            "extend": opts.extend,
            "n_micro": int(arm.n_micro),
            "plan_strategy": getattr(self.plan, "strategy", None),
        }
        return Simulation(
            t=t,
            q=rec_x[:, :n].copy(),
            qd=rec_xd[:, :n].copy(),
            eps=rec_defl[:, : nf * kk].reshape(shape),
            alpha=rec_defl[:, nf * kk :].reshape(shape),
            tip=rec_tip,
            tip_desired=ref.tip,
            q_ref=law.reference(rec_defl),
            q_plan=ref.q,
            tau=rec_tau,
            modal=rec_x[:, n:].copy(),
            strategy=self.strategy,
            arm_hash=arm.hash,
            settings=settings,
            wall_time=wall,
            validity=validity.to_dict(),
            joint_names=arm.joint_names,
        )


def _progress(
    progress: bool | Callable[[float, float], Any] | None, strategy: str
) -> Callable[[float, float], Any] | Progress | None:
    """What reports the run's progress: ``True`` a :class:`~mmm.Progress` bar on stderr (ETA;
    plain lines when piped), a callable itself, ``False``/``None`` nothing."""
    if progress is True:
        return Progress(f"mmm.simulate [{strategy}]")
    if progress is False or progress is None:
        return None
    if not callable(progress):
        raise InputError(
            f"progress = {progress!r}; expected True, False or a callable(fraction, t_s)"
        )
    return progress


def _report(
    progress: Callable[[float, float], Any] | Progress,
    frac: float,
    t: float,
    next_report: float,
) -> float:
    """Report ``frac`` done at simulated time ``t`` (s): to a :class:`~mmm.Progress` in
    percent (with the simulated time as its note), to a callable as ``(fraction, t)``."""
    if isinstance(progress, Progress):
        progress(round(100 * frac), 100, f"t = {t:.2f} s")
    else:
        progress(frac, t)
    return next_report + 0.1


_OPTION_NAMES = tuple(f.name for f in dataclasses.fields(SimulationOptions))


def simulate(
    arm: Arm,
    plan: Plan,
    strategy: str = "full",
    options: SimulationOptions | None = None,
    *,
    model: FlexibleModel | None = None,
    seed: int = 0,
    progress: bool | Callable[[float, float], Any] = False,
    **overrides: Any,
) -> Simulation:
    """Run ``plan`` on the flexible arm in closed loop (the one-call form of :class:`Simulator`).

    Args:
        arm: the arm.
        plan: a plan made for ``arm`` (:func:`mmm.plan`).  For the ``"fixed"`` and ``"tip"``
            strategies the matching baseline is planned along ``plan.path`` unless ``plan``
            already is one.
        strategy: ``"full"`` (the paper's scheme), ``"none"``, ``"fixed"`` or ``"tip"``.
        options: :class:`SimulationOptions`; ``overrides`` (its field names as keywords, e.g.
            ``duration=2.0, dt=5e-4, integrator="rk4"``) replace single fields.
        model: a :class:`~mmm.dynamics.FlexibleModel` of ``arm`` to reuse.
        seed: seed of the baseline planning (``"fixed"``).
        progress: ``True`` shows a :class:`~mmm.Progress` bar on stderr (ETA; a plain line
            every 5 s when piped); a callable gets ``(fraction, t_s)`` every 10 %.

    Returns:
        The :class:`~mmm.simulation.result.Simulation`.

    Raises:
        SimulationError: bad options, or a diverged run.
        ArmMismatchError: ``plan`` or ``model`` made for another arm.
    """
    unknown = sorted(set(overrides) - set(_OPTION_NAMES))
    if unknown:
        raise SimulationError(
            f"unknown simulation option(s) {unknown}; valid: {sorted(_OPTION_NAMES)}"
        )
    opts = options if options is not None else SimulationOptions()
    if overrides:
        opts = dataclasses.replace(opts, **overrides)
    if strategy not in STRATEGIES:
        raise SimulationError(f"strategy = {strategy!r}; valid: {list(STRATEGIES)}")
    _check_plan(arm, plan)
    if strategy in ("fixed", "tip") and getattr(plan, "strategy", None) != strategy:
        plan = plan_baseline(arm, plan.path, strategy=strategy, seed=seed)
    return Simulator(arm, plan, strategy, opts, model=model).run(progress=progress)
