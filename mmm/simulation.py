"""Closed-loop tracking simulation of a plan on the flexible (assumed-modes) arm.

Every control period ``dt`` (default 1 ms): the deflections ``eps``, ``alpha`` are measured from
the modal state (:func:`mmm.dynamics.measure.deflection`), the micro reference is corrected by the
paper's compensation (eq. 11 with the brief's sign, ``dq_m = -J_m^+ J_defl delta`` evaluated at
the planned configuration; the rate correction from the measured deflection rate), and the joint
torques come from computed torque on the *rigid* model plus PD::

    tau = M_rigid(q) (qdd_ref + Kd (qd_ref - qd) + Kp (q_ref - q)) + h_rigid(q, qd)

(one Pinocchio RNEA).  The torques are held over the period while the flexible model is integrated
by fixed-step RK4 (``substeps`` per period; :mod:`mmm.dynamics.stepping`: ``"rk4"`` exact, or
``"rk4-extrapolated"``, mass matrix and bias once per step, about twice as fast, second order).
Speed: inputs are validated once here; in the loop the planar measurement is folded into the
control law (``a_cmd = base_k - KG_k y + GW_k sin(P y)``, with every per-sample matrix
precomputed along the plan) and the tip, deflection and reference records are computed in one
batch after it.  The plan's joint trajectory is a C2 cubic spline in
time through its samples.  Strategies: ``"none"`` (plan, no compensation), ``"full"`` (plan +
compensation, the paper's scheme), ``"fixed"`` (the ``fixed`` baseline plan, micro held, no
compensation), ``"tip"`` (the ``tip`` baseline plan: division point on the task point, micro
only compensates, through a damped inverse near its singularity).
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from .dynamics.segments import rotor_inertias
from .dynamics.stepping import PlanarMeasure, Stepper, planar_tip_map
from .errors import ArmMismatchError, MmmError, SingularityWarning

__all__ = [
    "Disturbance",
    "Gains",
    "Simulation",
    "SimulationError",
    "default_gains",
    "default_rotor_inertia",
    "simulate",
    "sinusoid",
]

STRATEGIES = ("full", "none", "fixed", "tip")
EXTEND = ("hold",)
INTEGRATORS = ("rk4", "rk4-extrapolated", "rk4-frozen-mass")


class SimulationError(MmmError, ValueError):
    """Bad simulation request (strategy, duration, gains, disturbance)."""


@dataclass(frozen=True)
class Gains:
    """Joint-space PD gains of the computed-torque law: ``kp`` (1/s^2), ``kd`` (1/s), (nq,)."""

    kp: np.ndarray
    kd: np.ndarray


def default_rotor_inertia(arm, macro: float = 0.02, micro: float = 1e-3) -> np.ndarray:
    """Motor rotor inertias (kg m^2, reflected through the gearbox) assumed when the URDF has
    none: 0.02 on macro joints (e.g. a 2e-6 kg m^2 rotor behind a 100:1 gear), 1e-3 on micro
    joints.  Without any, a joint torque acts on the bare root of a flexible link, whose
    high-frequency inertia (joint free, modes free) is about 2e-4 kg m^2 on the paper arm, and
    a 1 kHz sampled joint controller with useful gains is unstable (docs/dynamics.md)."""
    J = np.full(arm.nq, float(macro))
    J[arm.micro_idx] = float(micro)
    return J


def default_gains(arm, macro_hz: float = 2.0, micro_hz: float = 2.0) -> Gains:
    """Critically damped error dynamics ``e'' + 2 w e' + w^2 e = 0`` with natural frequency
    ``macro_hz`` for the macro joints (about twice the arm's first flexural mode, so the loop
    does not fight the flexible links) and ``micro_hz`` for the stiff micro joints."""
    w = np.full(arm.nq, 2 * np.pi * macro_hz)
    w[arm.micro_idx] = 2 * np.pi * micro_hz
    return Gains(kp=w**2, kd=2 * w)


@dataclass(frozen=True)
class Disturbance:
    """Optional disturbances, callables of time ``t`` (s).

    tip_force(t): force (N) on the tip, task-space vector (task_dim,);
    deflection(t): extra ``[eps; alpha]`` (n_deflection,) added to the measured deflection and,
    to first order, to the tip (the paper's Fig. 5 test: a sinusoid of amplitude 0.05).
    """

    tip_force: object = None
    deflection: object = None


def sinusoid(amplitude, frequency_hz: float, phase: float = 0.0):
    """``t -> amplitude * sin(2 pi f t + phase)`` (``amplitude`` scalar or vector)."""
    a = np.asarray(amplitude, dtype=float)
    w = 2 * np.pi * float(frequency_hz)
    return lambda t: a * np.sin(w * t + phase)


@dataclass
class Simulation:
    """Result of :func:`simulate`, sampled at every control step (T samples).

    t (T,) s; q (T, nq) joint angles (rad); qd (T, nq) rad/s; eps (T, F) m and alpha (T, F) rad
    ((T, F, 2) for spatial arms); tip, tip_desired (T, task_dim) m; q_ref (T, nq) the joint
    reference after compensation; q_plan (T, nq) before it; tau (T, nq) N m; modal (T, n_modes)
    m; strategy; arm_hash; settings (dict).  Metrics (m): ``tip_error_rms``, ``tip_error_max``;
    micro correction (rad) ``micro_correction_rms`` and its rate ``micro_rate_rms`` (rad/s).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    eps: np.ndarray
    alpha: np.ndarray
    tip: np.ndarray
    tip_desired: np.ndarray
    q_ref: np.ndarray
    q_plan: np.ndarray
    tau: np.ndarray
    modal: np.ndarray
    strategy: str
    arm_hash: str
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - tip_desired| (T,) m."""
        return np.linalg.norm(self.tip - self.tip_desired, axis=-1)

    @property
    def tip_error_rms(self) -> float:
        return float(np.sqrt(np.mean(self.tip_error**2)))

    @property
    def tip_error_max(self) -> float:
        return float(np.max(self.tip_error))

    @property
    def micro_correction(self) -> np.ndarray:
        """q_ref - q_plan over the micro joints (T, m) rad (zero where the plan is not
        corrected)."""
        n = self.q.shape[1] - self._n_micro
        return (self.q_ref - self.q_plan)[:, n:]

    @property
    def _n_micro(self) -> int:
        return int(self.settings.get("n_micro", 0))

    @property
    def micro_correction_rms(self) -> float:
        c = self.micro_correction
        return float(np.sqrt(np.mean(np.sum(c**2, axis=1)))) if c.size else 0.0

    @property
    def micro_rate_rms(self) -> float:
        """RMS of the micro joints' measured velocity minus the plan's (rad/s)."""
        n = self.q.shape[1] - self._n_micro
        dt = float(self.settings.get("dt", 1.0))
        plan_rate = np.gradient(self.q_plan[:, n:], dt, axis=0)
        r = self.qd[:, n:] - plan_rate
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if r.size else 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        span = float(self.t[-1] - self.t[0])
        return span / self.wall_time if self.wall_time > 0 else float("inf")

    def summary(self) -> dict:
        return {
            "strategy": self.strategy,
            "tip_error_rms_m": self.tip_error_rms,
            "tip_error_max_m": self.tip_error_max,
            "micro_correction_rms_rad": self.micro_correction_rms,
            "micro_rate_rms_rad_s": self.micro_rate_rms,
            "duration_s": float(self.t[-1] - self.t[0]),
        }

    _ARRAYS = ("t", "q", "qd", "eps", "alpha", "tip", "tip_desired", "q_ref", "q_plan", "tau")

    def save(self, filename) -> None:
        """Save to a ``.npz`` file (arrays + strategy, arm hash and settings as JSON)."""
        import json

        filename = str(filename)
        if not filename.endswith(".npz"):
            raise SimulationError(f"filename {filename!r}: Simulation.save writes .npz files")
        arrays = {k: getattr(self, k) for k in (*self._ARRAYS, "modal")}
        meta = {
            "strategy": self.strategy,
            "arm_hash": self.arm_hash,
            "settings": self.settings,
            "wall_time": self.wall_time,
        }
        np.savez_compressed(filename, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, filename) -> Simulation:
        import json
        import os

        filename = str(filename)
        if not os.path.isfile(filename):
            raise SimulationError(f"simulation file {filename!r} does not exist")
        with np.load(filename, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in (*cls._ARRAYS, "modal")}
        return cls(**arrays, **meta)

    def check_arm(self, arm) -> None:
        if self.arm_hash != arm.hash:
            raise ArmMismatchError(
                f"simulation was made for arm {self.arm_hash[:12]}..., not {arm.name!r} "
                f"({arm.hash[:12]}...)"
            )


# ---------------------------------------------------------------------- helpers
def _check_plan(arm, plan) -> None:
    check = getattr(plan, "check_arm", None)
    if callable(check):
        check(arm)
        return
    if getattr(plan, "arm_hash", None) != arm.hash:
        raise ArmMismatchError(
            f"plan was made for arm {str(getattr(plan, 'arm_hash', None))[:12]}..., not for "
            f"{arm.name!r} ({arm.hash[:12]}...)"
        )


def _plan_for(arm, plan, strategy, seed):
    if strategy in ("full", "none") or getattr(plan, "strategy", None) == strategy:
        return plan
    from .planner import plan_baseline

    return plan_baseline(arm, plan.path, strategy=strategy, seed=seed)


def _gravity_vector(arm, gravity) -> np.ndarray:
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


def _rigid_configuration(arm, rigid):
    """``q -> `` Pinocchio configuration of the rigid model in three numpy calls (continuous
    joints as (cos, sin) pairs): ``q0 + P [cos q; sin q; q]``."""
    nq = arm.nq
    if rigid.nq == 2 * nq and all(
        jt.kind == "continuous" and jt.idx_q == 2 * i for i, jt in enumerate(arm.joints)
    ):
        # [cos q0, sin q0, cos q1, ...] = cos(q[idx] - [0, pi/2, 0, pi/2, ...])
        idx = np.repeat(np.arange(nq), 2)
        off = np.tile([0.0, 0.5 * np.pi], nq)
        cos = np.cos
        return lambda q: cos(q[idx] - off)
    q0 = pin.neutral(rigid)
    P = np.zeros((rigid.nq, 3 * nq))
    for i, jt in enumerate(arm.joints):
        if jt.kind == "continuous":
            q0[jt.idx_q : jt.idx_q + 2] = 0.0
            P[jt.idx_q, i] = 1.0
            P[jt.idx_q + 1, nq + i] = 1.0
        else:
            q0[jt.idx_q] = 0.0
            P[jt.idx_q, 2 * nq + i] = 1.0
    Pdot, cos, sin, cat = P.dot, np.cos, np.sin, np.concatenate
    return lambda q: q0 + Pdot(cat((cos(q), sin(q), q)))


def _compensation_maps(arm, q_plan: np.ndarray, threshold: float) -> tuple[np.ndarray, bool]:
    """``-J_m^+ J_defl`` at every control step (T, m, n_deflection), damped like
    :func:`mmm.linalg.damped_pinv` where the micro Jacobian's smallest singular value is below
    ``threshold``.  Batched with :class:`mmm.planar.PlanarChain` for planar arms."""
    if arm.plane is not None:
        from .planar import PlanarChain

        chain = PlanarChain.from_arm(arm)
        pts = chain.points(q_plan)
        Jm = chain.tip_jacobian(q_plan, pts)[..., arm.n_macro :]
        Jd = chain.deflection_jacobian(q_plan, pts)
    else:
        Jm = np.stack([arm.jacobians(q).micro for q in q_plan])
        Jd = np.stack([arm.deflection_jacobian(q) for q in q_plan])
    U, sv, Vt = np.linalg.svd(Jm, full_matrices=False)
    full = sv.shape[-1] == min(arm.task_dim, arm.n_micro)
    damp = (sv[..., -1] < threshold) | (not full)
    gains = np.where(damp[..., None], sv / (sv**2 + threshold**2), 1.0 / np.where(sv > 0, sv, 1))
    inv = (np.swapaxes(Vt, -1, -2) * gains[..., None, :]) @ np.swapaxes(U, -1, -2)
    return -inv @ Jd, bool(damp.any())


# ---------------------------------------------------------------------- simulate
def simulate(
    arm,
    plan,
    duration: float | None = None,
    strategy: str = "full",
    dt: float = 1e-3,
    *,
    gains: Gains | None = None,
    substeps: int = 1,
    n_segments: int = 8,
    rotor_inertia="default",
    model=None,
    gravity=False,
    disturbance: Disturbance | None = None,
    extend: str | None = None,
    integrator: str = "rk4-extrapolated",
    iterations: int = 1,
    rate_correction: bool = True,
    singular_threshold: float = 1e-3,
    seed: int = 0,
    progress=False,
) -> Simulation:
    """Run ``plan`` on the flexible arm in closed loop (see the module docstring).

    duration: simulated time (s), default the plan's span; longer needs ``extend="hold"`` (the
    reference stays at the last sample).  dt: control period (s).  substeps: RK4 steps per
    period.  n_segments / model: the :class:`~mmm.dynamics.FlexibleModel` (built with
    ``n_segments`` segments per link unless given).  gravity: False, True or a task vector
    (m/s^2).  iterations: 1 = the paper's one-step compensation with maps precomputed along
    the plan; > 1 = :meth:`mmm.Arm.compensate` with Newton iterations every step (slower).
    integrator: ``"rk4-extrapolated"`` (default: ``M`` and ``h`` once per step, extrapolated
    to its midpoint; second order, about 2x faster than exact RK4 and within 1e-6 rad of it in
    closed loop), ``"rk4"`` (exact RK4, four CRBA + RNEA per step: the tightest setting) or
    ``"rk4-frozen-mass"`` (first order; kept for comparison), see
    :mod:`mmm.dynamics.stepping` and docs/dynamics.md.
    progress: True prints to stderr every 10 %; a callable gets ``(fraction, t)``.
    """
    from .dynamics.measure import deflection_map, deflection_vector
    from .dynamics.model import FlexibleModel

    if strategy not in STRATEGIES:
        raise SimulationError(f"strategy = {strategy!r}; valid: {list(STRATEGIES)}")
    if not (np.isfinite(dt) and dt > 0):
        raise SimulationError(f"dt = {dt!r}; expected a control period > 0 s")
    if int(substeps) != substeps or substeps < 1:
        raise SimulationError(f"substeps = {substeps!r}; expected an integer >= 1")
    if integrator not in INTEGRATORS:
        raise SimulationError(f"integrator = {integrator!r}; valid: {list(INTEGRATORS)}")
    if int(iterations) != iterations or iterations < 1:
        raise SimulationError(f"iterations = {iterations!r}; expected an integer >= 1")
    if extend is not None and extend not in EXTEND:
        raise SimulationError(f"extend = {extend!r}; valid: {[None, *EXTEND]}")
    _check_plan(arm, plan)
    plan = _plan_for(arm, plan, strategy, seed)
    t_plan = np.asarray(plan.t, dtype=float)
    q_samples = np.asarray(plan.q, dtype=float)
    if q_samples.ndim != 2 or q_samples.shape[1] != arm.nq or len(t_plan) != len(q_samples):
        raise SimulationError(
            f"plan.q has shape {q_samples.shape} for {len(t_plan)} times; expected "
            f"({len(t_plan)}, {arm.nq})"
        )
    if len(t_plan) < 2:
        raise SimulationError("the plan has fewer than 2 samples; nothing to interpolate")
    span = float(t_plan[-1] - t_plan[0])
    if duration is None:
        duration = span
    if not (np.isfinite(duration) and duration > 0):
        raise SimulationError(f"duration = {duration!r}; expected > 0 s")
    if duration > span + 1e-9 and extend is None:
        raise SimulationError(
            f"duration = {duration:g} s is longer than the plan's time span {span:g} s; pass "
            f"extend='hold' to hold the last planned configuration, or duration <= {span:g}"
        )
    gains = gains if gains is not None else default_gains(arm)
    kp = np.broadcast_to(np.asarray(gains.kp, dtype=float), (arm.nq,)).copy()
    kd = np.broadcast_to(np.asarray(gains.kd, dtype=float), (arm.nq,)).copy()
    if np.any(kp < 0) or np.any(kd < 0) or not np.all(np.isfinite(kp + kd)):
        raise SimulationError(f"gains kp={kp.tolist()}, kd={kd.tolist()} must be finite, >= 0")
    g_world = _gravity_vector(arm, gravity)
    if isinstance(rotor_inertia, str) and rotor_inertia == "default":
        rotor_inertia = default_rotor_inertia(arm)
    if model is None:
        model = FlexibleModel(
            arm, n_segments=n_segments, gravity=g_world, rotor_inertia=rotor_inertia
        )
    elif model.arm.hash != arm.hash:
        raise ArmMismatchError(
            f"model was built for arm {model.arm.name!r} ({model.arm.hash[:12]}...), not for "
            f"{arm.name!r} ({arm.hash[:12]}...)"
        )
    fm = model
    fm.segments.model.gravity = pin.Motion(g_world, np.zeros(3))
    rigid = pin.Model(arm.model)
    for jt, Jr in zip(arm.joints, rotor_inertias(arm, fm.rotor_inertia), strict=True):
        rigid.armature[jt.idx_v] += Jr
    rigid.gravity = pin.Motion(g_world, np.zeros(3))
    rdata = rigid.createData()

    # --- reference trajectory (C2 cubic spline in time), sampled at the control steps
    n_steps = round(duration / dt)
    t = t_plan[0] + dt * np.arange(n_steps + 1)
    spline = CubicSpline(t_plan, q_samples, axis=0)
    tip_spline = CubicSpline(t_plan, np.asarray(plan.path.points, dtype=float), axis=0)
    tc = np.minimum(t, t_plan[-1])
    q_plan = spline(tc)
    qd_plan = spline(tc, 1)
    qdd_plan = spline(tc, 2)
    tip_des = tip_spline(tc)
    after = t > t_plan[-1]
    qd_plan[after] = 0.0
    qdd_plan[after] = 0.0

    compensate = strategy in ("full", "tip")
    fast_comp = compensate and iterations == 1
    if fast_comp:
        maps, was_damped = _compensation_maps(arm, q_plan, singular_threshold)
        if was_damped:
            warnings.warn(
                f"strategy {strategy!r}: the micro Jacobian is near singular along the plan; "
                "the compensation uses a damped inverse there",
                SingularityWarning,
                stacklevel=2,
            )
    C = deflection_map(fm)
    nq, nm, nx = arm.nq, fm.n_modes, fm.nx
    nd = arm.n_deflection
    micro = arm.micro_idx
    idx_v = np.array([j.idx_v for j in arm.joints])
    identity_v = rigid.nv == nq and np.array_equal(idx_v, np.arange(nq))
    to_pin = _rigid_configuration(arm, rigid)

    dist = disturbance or Disturbance()
    plane = arm.plane
    measure = PlanarMeasure(fm) if fm._planar_measure is not None else None
    stepper = Stepper(fm, dt / substeps, integrator)

    # --- the control law in few calls per step (everything constant is precomputed):
    # a_cmd = [qdd_ref + Kd qd_ref + Kp q_ref]_plan - [Kp Kd] y + G_k [delta; xd_modes; rate]
    KPD = np.zeros((nq, 2 * nx))
    KPD[np.arange(nq), np.arange(nq)] = kp
    KPD[np.arange(nq), nx + np.arange(nq)] = kd
    KPDdot = KPD.dot
    base = qdd_plan + kd * qd_plan + kp * q_plan
    if fast_comp:
        # G_k: kp-weighted compensation of the deflection, kd-weighted of its rate (C xd_modes
        # from the modes, plus the disturbance's rate)
        G = np.zeros((len(t), nq, 2 * nd + nm))
        G[:, micro, :nd] = kp[micro, None] * maps
        if rate_correction:
            G[:, micro, nd : nd + nm] = kd[micro, None] * (maps @ C)
            G[:, micro, nd + nm :] = kd[micro, None] * maps
    # planar arms without a deflection disturbance: the measurement folded into the control law,
    # delta = W sin(P_y y) + S_y y, so a_cmd = base_k - KG_k y + GW_k sin(P_y y) (three matrix
    # products per step); the deflections are recorded in one batch after the loop
    fast = (
        measure is not None
        and dist.deflection is None
        and (fast_comp or not compensate)
        and identity_v
    )
    if fast and fast_comp:
        Py = np.zeros((measure.P.shape[0], 2 * nx))
        Py[:, nq:nx] = measure.P
        Sy = np.zeros((nd, 2 * nx))
        Sy[:, nq:nx] = measure.SP
        Cy = np.zeros((nm, 2 * nx))
        Cy[:, nx + nq :] = np.eye(nm)
        G1, G2 = G[:, :, :nd], G[:, :, nd : nd + nm]
        KG = KPD - G1 @ Sy - G2 @ Cy
        GW = G1 @ measure.W
        Pydot = Py.dot
        del G

    # --- state and records
    T = n_steps + 1
    y = np.concatenate([q_plan[0], np.zeros(nm), qd_plan[0], np.zeros(nm)])
    rec_y = np.zeros((T, 2 * nx))
    rec_qref = q_plan.copy()
    rec_tau = np.zeros((T, nq))
    rec_defl = np.zeros((T, nd))
    rec_tip_extra = None
    f = np.zeros(nx)
    next_report = 0.1
    wall0 = time.perf_counter()
    dist_defl, dist_force = dist.deflection, dist.tip_force
    extra_rate = np.zeros(nd)
    extra_prev = extra_rate
    if dist_defl is not None:
        rec_tip_extra = np.zeros((T, arm.task_dim))
    concat = np.concatenate
    rnea, step = pin.rnea, stepper.step

    def advance(k, y, tau):
        """Integrate over control period k with the torque held; divergence check, progress."""
        nonlocal next_report
        f[:nq] = tau
        f_ext = f
        if dist_force is not None:
            f_ext = f + _tip_force(arm, fm, dist_force, t[k], y[:nx])
        for _ in range(substeps):
            y = step(y, f_ext)
        if k % 50 == 49 and not np.isfinite(y).all():
            raise SimulationError(
                f"the simulation diverged at t = {t[k]:.4g} s; reduce dt or the gains, or raise "
                "substeps"
            )
        if progress and (k + 1) / T >= next_report and next_report < 0.95:
            next_report = _report(progress, strategy, (k + 1) / T, t[k], next_report)
        return y

    sin = np.sin
    for k in range(T):
        if fast:
            # measurement, compensation and computed torque (rigid model + PD) in few calls
            if fast_comp:
                a_cmd = base[k] - KG[k].dot(y) + GW[k].dot(sin(Pydot(y)))
            else:
                a_cmd = base[k] - KPDdot(y)
            tau = rnea(rigid, rdata, to_pin(y[:nq]), y[nx : nx + nq], a_cmd)
            rec_y[k] = y
            rec_tau[k] = tau
            if k == T - 1:
                break
            y = advance(k, y, tau)
            continue
        # general path: measurement: deflections from the modal state
        if measure is not None:
            delta = measure(y[nq:nx])
        else:
            delta = deflection_vector(fm, y[:nx], forward=True)
        if dist_defl is not None:
            extra = np.asarray(dist_defl(t[k]), dtype=float)
            if extra.shape != (nd,):
                raise SimulationError(
                    f"disturbance.deflection(t) has shape {extra.shape}; expected "
                    f"({nd},) = [eps; alpha]"
                )
            delta = delta + extra
            rec_tip_extra[k] = arm.deflection_jacobian(y[:nq]) @ extra
            # its rate, as a controller would get it: backward difference of the measurement
            extra_rate = (extra - extra_prev) / dt if k else np.zeros_like(extra)
            extra_prev = extra
        # reference, compensation and computed torque on the rigid model + PD
        a_cmd = base[k] - KPDdot(y)
        if fast_comp:
            a_cmd += G[k].dot(concat((delta, y[nx + nq :], extra_rate)))
        elif compensate:
            nf, kk = len(arm.flexible), arm.planes_per_link
            e = delta[: nf * kk].reshape((nf, kk) if kk > 1 else (nf,))
            a = delta[nf * kk :].reshape((nf, kk) if kk > 1 else (nf,))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SingularityWarning)
                comp = arm.compensate(q_plan[k], e, a, iterations=iterations)
            rec_qref[k] = comp.q
            a_cmd += kp * (comp.q - q_plan[k])
            if rate_correction:
                rate = C @ y[nx + nq :] + extra_rate
                a_cmd[micro] += kd[micro] * (arm.micro_deflection_map(q_plan[k]) @ rate)
        if identity_v:
            tau = pin.rnea(rigid, rdata, to_pin(y[:nq]), y[nx : nx + nq], a_cmd)
        else:
            vr = np.zeros(rigid.nv)
            vr[idx_v] = y[nx : nx + nq]
            ar = np.zeros(rigid.nv)
            ar[idx_v] = a_cmd
            tau = pin.rnea(rigid, rdata, to_pin(y[:nq]), vr, ar)[idx_v]
        rec_y[k] = y
        rec_tau[k] = tau
        rec_defl[k] = delta
        if k == T - 1:
            break
        y = advance(k, y, tau)
    if progress:
        _report(progress, strategy, 1.0, t[-1], next_report)
    if not np.isfinite(rec_y).all():
        raise SimulationError("the simulation diverged; reduce dt or the gains, or raise substeps")
    rec_x, rec_xd = rec_y[:, :nx], rec_y[:, nx:]
    if fast:
        rec_defl = measure.batch(rec_x[:, nq:])
    # records computed in batch: the compensated reference and the segment model's tip
    if fast_comp:
        rec_qref[:, micro] += np.einsum("tij,tj->ti", maps, rec_defl)
    rec_tip = _tips(fm, plane, rec_x)
    if rec_tip_extra is not None:
        rec_tip += rec_tip_extra
    wall = time.perf_counter() - wall0
    nf, kk = len(arm.flexible), arm.planes_per_link
    shape = (T, nf) if kk == 1 else (T, nf, kk)
    settings = {
        "dt": dt,
        "substeps": int(substeps),
        "n_segments": fm.segments.n_segments,
        "integrator": integrator,
        "kp": kp.tolist(),
        "kd": kd.tolist(),
        "gravity": g_world.tolist(),
        "iterations": int(iterations),
        "extend": extend,
        "n_micro": int(arm.n_micro),
        "plan_strategy": getattr(plan, "strategy", None),
    }
    return Simulation(
        t=t,
        q=rec_x[:, :nq].copy(),
        qd=rec_xd[:, :nq].copy(),
        eps=rec_defl[:, : nf * kk].reshape(shape),
        alpha=rec_defl[:, nf * kk :].reshape(shape),
        tip=rec_tip,
        tip_desired=tip_des,
        q_ref=rec_qref,
        q_plan=q_plan,
        tau=rec_tau,
        modal=rec_x[:, nq:].copy(),
        strategy=strategy,
        arm_hash=arm.hash,
        settings=settings,
        wall_time=wall,
    )


def _report(progress, strategy, frac, t, next_report) -> float:
    if callable(progress):
        progress(frac, t)
    else:
        print(f"mmm.simulate [{strategy}]: {100 * frac:3.0f} % (t = {t:.2f} s)", file=sys.stderr)
    return next_report + 0.1


def _tip_force(arm, fm, force, t, x) -> np.ndarray:
    """Generalized forces (nx,) of the task-space tip force ``force(t)`` (N) at state ``x``."""
    F = np.asarray(force(t), dtype=float)
    if F.shape != (arm.task_dim,):
        raise SimulationError(
            f"disturbance.tip_force(t) has shape {F.shape}; expected ({arm.task_dim},) N"
        )
    Fw = arm.plane @ F if arm.plane is not None else F
    seg = fm.segments
    J = pin.computeFrameJacobian(
        seg.model, seg.data, fm._qp(x), seg.tip_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )[:3]
    return fm.T.T @ (J.T @ Fw)


def _tips(fm, plane, X) -> np.ndarray:
    """Tip positions (T, task_dim) m of the segment model for the states ``X`` (T, nx):
    batched closed form for planar arms, Pinocchio's forward kinematics otherwise."""
    tips = planar_tip_map(fm, plane)
    if tips is not None:
        return tips(X)
    seg = fm.segments
    out = []
    for x in X:
        pin.forwardKinematics(seg.model, seg.data, fm._qp(x))
        p = pin.updateFramePlacement(seg.model, seg.data, seg.tip_frame).translation
        out.append(p @ plane if plane is not None else p.copy())
    return np.array(out)


def rk4_step(fm, x, xd, f, h, frozen_mass: bool = False):
    """One classical RK4 step of the flexible model under the generalized force ``f`` (held).

    ``frozen_mass``: factor ``M`` once at the start of the step and reuse it in the four stages
    (one CRBA per step instead of four; the bias, spring and damping forces are evaluated at every
    stage).  Its local error has an ``h^2 |dM/dt|`` term, so it is first order in ``h`` with a
    tiny constant; tests/test_simulate.py measures it against the exact RK4.
    """
    n = fm.nx
    if frozen_mass:
        chol = fm._mass_factor(x)
        rhs = fm._rhs_frozen

        def acc(y):
            return rhs(y[:n], y[n:], f, chol)
    else:
        rhs = fm._rhs

        def acc(y):
            return rhs(y[:n], y[n:], f)

    y = np.concatenate((x, xd))
    k1 = np.concatenate((xd, acc(y)))
    y2 = y + (0.5 * h) * k1
    k2 = np.concatenate((y2[n:], acc(y2)))
    y3 = y + (0.5 * h) * k2
    k3 = np.concatenate((y3[n:], acc(y3)))
    y4 = y + h * k3
    k4 = np.concatenate((y4[n:], acc(y4)))
    y = y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return y[:n], y[n:]


def _rk4(accel, K, D, x, xd, f, h):
    """RK4 step of ``xdd = accel(x, xd, f - K x - D xd)`` (kept for callers of ``_accel``)."""

    def acc(x_, xd_):
        return accel(x_, xd_, f - K @ x_ - D @ xd_)

    a1 = acc(x, xd)
    x2, v2 = x + 0.5 * h * xd, xd + 0.5 * h * a1
    a2 = acc(x2, v2)
    x3, v3 = x + 0.5 * h * v2, xd + 0.5 * h * a2
    a3 = acc(x3, v3)
    x4, v4 = x + h * v3, xd + h * a3
    a4 = acc(x4, v4)
    return x + (h / 6.0) * (xd + 2 * v2 + 2 * v3 + v4), xd + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
