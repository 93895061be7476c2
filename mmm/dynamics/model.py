"""``FlexibleModel``: the assumed-modes equations of motion of a flexible macro-micro arm.

State ``x = [q; delta]``: the arm's joint angles ``q`` (rad, mmm order) and the modal
coordinates ``delta`` (m, tip deflection per mode, see :mod:`mmm.dynamics.modes`).  Equations::

    M(x) xdd + h(x, xd) + K x + D xd = S tau + f_ext

with ``M = T^T M_seg T`` and ``h = T^T h_seg`` from Pinocchio's CRBA and RNEA
(``nonLinearEffects``) on the segment model (:mod:`mmm.dynamics.segments`) at
``q_seg = T x``, ``K = T^T K_seg T`` from the segment springs, ``D`` modal damping
(``2 zeta omega m`` per clamped mode, ``zeta`` the link's ``damping`` ratio) and ``S`` the
joint selection.  Because ``q_seg = T x`` is a constant linear map, this is exact Lagrangian
mechanics of the constrained segment chain (no term is dropped): the energy of the undamped,
torque-free motion is conserved, and an arm without flexible links reduces to the rigid
Pinocchio model exactly (``T`` is then the identity).

Why this design (docs/design.md, "Flexible dynamics"): Pinocchio does all the rigid-body algebra (centrifugal,
Coriolis and gravity coupling of modes and joints included, for any URDF tree), the flexible
physics is only springs and rods, and the reduced system is small (joints + a few modes), so a
fixed-step RK4 at the control rate is stable and cheap.  The cost per evaluation is one CRBA and
one RNEA on a chain of ``nq + (n_s + 1) * planes * n_flexible`` joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import scipy.linalg
from scipy.linalg.lapack import dposv

from ..errors import ModelError, not_positive_definite
from ..linalg import checked_array
from .modes import ModeBasis, clamped_modes
from .segments import SegmentModel, build_segment_model

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..description import FlexibleLink
    from ..kinematics import Arm

__all__ = ["Energy", "FlexibleModel"]


@dataclass(frozen=True)
class Energy:
    """Energies (J): kinetic, elastic (springs), gravity (potential, 0 at the base height) and
    their sum ``total``."""

    kinetic: float
    elastic: float
    gravity: float

    @property
    def total(self) -> float:
        """``kinetic + elastic + gravity``, J."""
        return self.kinetic + self.elastic + self.gravity


class FlexibleModel:
    """Assumed-modes model of ``arm`` (see the module docstring).

    ``n_segments``: rigid segments per flexible link (accuracy, docs/dynamics.md); ``q_basis``:
    joint angles (rad) at which the clamped modes are computed (default ``arm.neutral()``);
    ``tip_load``: ``"body"`` or ``"lumped"`` (:func:`~mmm.dynamics.modes.clamped_modes`);
    ``gravity``: world gravity vector (m/s^2), default none; ``rotor_inertia``: motor rotor
    inertia (kg m^2) about each joint axis, on its output side (scalar or (nq,), default none);
    ``modes``: assumed modes per link and plane (default: the URDF's ``modes``).

    Attributes: ``n_joints``, ``n_modes``, ``nx = n_joints + n_modes``, ``K``, ``D`` (nx, nx),
    ``S`` (nx, n_joints), ``basis`` (:class:`~mmm.dynamics.modes.ModeBasis`), ``segments``
    (:class:`~mmm.dynamics.segments.SegmentModel`).  Hot-path helpers for the integrators of
    :mod:`mmm.dynamics.stepping` (unchecked): ``TT`` (contiguous ``T^T``), ``KD`` (``[K D]``),
    ``KDT`` (``[K D T^T]``), ``linear_configuration`` (the segment configuration is ``T x``),
    ``planar_layout`` (``(n_flexible, n_s + 1, dx)`` for planar arms, else ``None``) and
    :meth:`segment_q`.
    """

    def __init__(
        self,
        arm: Arm,
        n_segments: int = 10,
        q_basis: ArrayLike | None = None,
        tip_load: str = "body",
        gravity: ArrayLike | None = None,
        rotor_inertia: ArrayLike | None = None,
        modes: int | None = None,
    ) -> None:
        """Build the segment model, the clamped modes and the reduced matrices of ``arm``.

        Args:
            arm: the arm.
            n_segments: rigid segments per flexible link.
            q_basis: joint angles (n_joints,) rad at which the clamped modes are computed
                (default ``arm.neutral()``).
            tip_load: ``"body"`` or ``"lumped"`` (:func:`~mmm.dynamics.modes.clamped_modes`).
            gravity: world gravity vector (3,), m/s^2 (default none).
            rotor_inertia: motor rotor inertia about each joint axis, kg m^2: a scalar or
                (n_joints,) (default none).
            modes: assumed modes per link and bending plane (default: each link's
                ``modes`` annotation).

        Raises:
            ModelError: ``gravity`` is not a finite (3,) vector.
            SegmentModelError: ``n_segments`` or ``rotor_inertia`` is invalid.
            ModesError: ``tip_load`` or ``modes`` is invalid, or a link has more modes than
                segments.
            InputError: ``q_basis`` is not a valid joint vector.
        """
        self.arm = arm
        self.rotor_inertia = rotor_inertia
        self.segments: SegmentModel = build_segment_model(arm, n_segments, rotor_inertia)
        self.basis: ModeBasis = clamped_modes(arm, self.segments, q_basis, tip_load, modes)
        seg = self.segments
        g = np.zeros(3) if gravity is None else np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ModelError(f"gravity = {gravity!r}; expected a finite world vector (3,) m/s^2")
        seg.model.gravity = pin.Motion(g, np.zeros(3))
        self.gravity = g
        self.n_joints = arm.n_joints
        self.n_modes = self.basis.n_modes
        self.nx = self.n_joints + self.n_modes
        T = self.basis.T
        self.T = T
        k_seg = np.zeros(seg.nv)
        for lk in seg.links:
            k_seg[lk.v_idx.reshape(-1)] = lk.stiffness.reshape(-1)
        self.k_seg = k_seg
        self.K = T.T @ (k_seg[:, None] * T)
        self.K[np.abs(self.K) < 1e-12 * max(np.abs(self.K).max(), 1e-300)] = 0.0
        self.D = np.zeros((self.nx, self.nx))
        for f, lm in zip(self._link_of_blocks(), self.basis.links, strict=True):
            c = self.n_joints + lm.columns
            self.D[c, c] = 2.0 * f.damping * lm.omega * lm.modal_mass
        self.S = np.zeros((self.nx, self.n_joints))
        self.S[: self.n_joints] = np.eye(self.n_joints)
        # hot-path helpers
        self._bend_q = seg.bend_q
        self._bend = self.basis.bend
        self._q0 = pin.neutral(seg.model)
        c = seg.continuous
        self._cont = np.flatnonzero(c)
        self._lin = np.flatnonzero(~c)
        self._jq_cos = seg.joint_q[c]
        self._jq_sin = seg.joint_q[c] + 1
        self._jq_lin = seg.joint_q[~c]
        self._jv = seg.joint_v
        self._bend_v = seg.bend_v
        self.TT = np.ascontiguousarray(T.T)
        # qp = _qp0 + _P @ [cos q_c; sin q_c; q_lin; delta]: one product per evaluation
        nc, nl = len(self._cont), len(self._lin)
        self._P = np.zeros((seg.model.nq, 2 * nc + nl + self.n_modes))
        self._qp0 = self._q0.copy()
        self._qp0[self._jq_cos] = 0.0
        self._qp0[self._jq_sin] = 0.0
        self._qp0[self._jq_lin] = 0.0
        self._qp0[self._bend_q] = 0.0
        self._P[self._jq_cos, np.arange(nc)] = 1.0
        self._P[self._jq_sin, nc + np.arange(nc)] = 1.0
        self._P[self._jq_lin, 2 * nc + np.arange(nl)] = 1.0
        self._P[self._bend_q, 2 * nc + nl :] = self._bend
        self.KD = np.hstack([self.K, self.D])
        self.KDT = np.hstack([self.K, self.D, self.TT])
        # [K D T^T] @ [x; xd; h_seg]
        # qp = _qp0 + _Pall @ [cos x; sin x; x]
        self._Pall = np.zeros((seg.model.nq, 3 * self.nx))
        self._Pall[:, self._cont] = self._P[:, :nc]
        self._Pall[:, self.nx + self._cont] = self._P[:, nc : 2 * nc]
        self._Pall[:, 2 * self.nx + self._lin] = self._P[:, 2 * nc : 2 * nc + nl]
        self._Pall[:, 2 * self.nx + self.n_joints :] = self._P[:, 2 * nc + nl :]
        # every segment joint one angle (nq == nv, same order): q_seg = T x exactly
        self.linear_configuration = False
        x_probe = np.linspace(0.1, 0.7, self.nx)
        self.linear_configuration = seg.model.nq == seg.model.nv and np.allclose(
            self.segment_q(x_probe), T @ x_probe, atol=1e-14
        )
        # planar arms: the bending rows of T are link by link, station by station
        self.planar_layout: tuple[int, int, np.ndarray] | None = None
        if arm.planes_per_link == 1 and arm.flexible:
            dx = np.array([lk.dx for lk in seg.links])
            self.planar_layout = (len(arm.flexible), seg.n_segments + 1, dx)
        self.measure_frames = [
            (seg.model_joint(f.joint_id), f.beam_rotation, f.tip_point, lk.tip_joint)
            for f, lk in zip(arm.flexible, seg.links, strict=True)
        ]

    def _link_of_blocks(self) -> list[FlexibleLink]:
        k = self.arm.planes_per_link
        return [f for f in self.arm.flexible for _ in range(k)]

    # ------------------------------------------------------------------ state conversion
    def check_state(self, x: ArrayLike, name: str = "x") -> np.ndarray:
        """``x`` as a float state vector, or a clear :class:`~mmm.errors.ModelError`.

        Args:
            x: a state ``[q; delta]`` (or its rate) (nx,): rad and m (rad/s and m/s).
            name: the argument's name, for the message.

        Returns:
            ``x`` as a float array (nx,).

        Raises:
            ModelError: ``x`` has another shape or contains NaN or inf.
        """
        what = f" = {self.n_joints} joint angles + {self.n_modes} modal coordinates"
        return checked_array(x, (self.nx,), name, what, ModelError)

    def state(self, q: ArrayLike, delta: ArrayLike | None = None) -> np.ndarray:
        """``x = [q; delta]`` from joint angles (rad) and modal coordinates (m, default 0).

        Args:
            q: joint angles (n_joints,), rad.
            delta: modal coordinates (n_modes,), m (``None``: zero).

        Returns:
            The state (nx,).

        Raises:
            InputError: ``q`` is not a valid joint vector.
            ModelError: ``delta`` has the wrong shape.
        """
        q = self.arm.check_q(q)
        d = np.zeros(self.n_modes) if delta is None else np.asarray(delta, dtype=float)
        if d.shape != (self.n_modes,):
            raise ModelError(f"delta has shape {d.shape}; expected ({self.n_modes},)")
        return np.concatenate([q, d])

    def segment_configuration(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio configuration of the segment model for the state ``x``.

        Args:
            x: state ``[q; delta]`` (nx,), rad and m (unchecked).

        Returns:
            The segment model's configuration (nq_seg,) (cos/sin pairs for unbounded joints).
        """
        qp = self._q0.copy()
        q = x[: self.n_joints]
        if self._lin.size:
            qp[self._jq_lin] = q[self._lin]
        qc = q[self._cont]
        qp[self._jq_cos] = np.cos(qc)
        qp[self._jq_sin] = np.sin(qc)
        qp[self._bend_q] = self._bend @ x[self.n_joints :]
        return qp

    def segment_velocity(self, xd: np.ndarray) -> np.ndarray:
        """Segment-model velocity ``T xd``.

        Args:
            xd: state rate ``[qd; delta_d]`` (nx,), rad/s and m/s.

        Returns:
            The segment model's velocity (nv_seg,), rad/s (and m/s for prismatic joints).
        """
        return self.T @ xd

    # ------------------------------------------------------------------ dynamics terms
    def mass(self, x: ArrayLike) -> np.ndarray:
        """``M(x)`` (nx, nx), kg m^2 / kg m / kg blocks.

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.

        Returns:
            The reduced mass matrix ``T^T M_seg T`` (nx, nx).

        Raises:
            ModelError: ``x`` is not a valid state.
        """
        x = self.check_state(x)
        return self._mass(self.segment_configuration(x))

    def _mass(self, qp: np.ndarray) -> np.ndarray:
        Ms = pin.crba(self.segments.model, self.segments.data, qp)
        return self.TT @ Ms @ self.T

    def bias(self, x: ArrayLike, xd: ArrayLike) -> np.ndarray:
        """``h(x, xd)``: centrifugal, Coriolis and gravity generalized forces (N m, N).

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.
            xd: its rate (nx,), rad/s and m/s.

        Returns:
            ``h = T^T h_seg`` (nx,): N m on the joints, N on the modal coordinates.

        Raises:
            ModelError: ``x`` or ``xd`` is not a valid state.
        """
        x = self.check_state(x)
        xd = self.check_state(xd, "xd")
        qp = self.segment_configuration(x)
        hs = pin.nonLinearEffects(
            self.segments.model, self.segments.data, qp, self.segment_velocity(xd)
        )
        return self.TT @ hs

    def forward_dynamics(
        self, x: ArrayLike, xd: ArrayLike, tau: ArrayLike, f_ext: ArrayLike | None = None
    ) -> np.ndarray:
        """``xdd`` for joint torques ``tau`` (nq,) N m and extra generalized forces ``f_ext``
        (nx,).

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.
            xd: its rate (nx,), rad/s and m/s.
            tau: joint torques (n_joints,), N m (N for prismatic joints).
            f_ext: extra generalized forces (nx,), N m / N (``None``: none).

        Returns:
            ``xdd`` (nx,), rad/s^2 and m/s^2.

        Raises:
            ModelError: a state or ``tau`` has the wrong shape, or ``M(x)`` is not positive
                definite.
        """
        x = self.check_state(x)
        xd = self.check_state(xd, "xd")
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n_joints,):
            raise ModelError(f"tau has shape {tau.shape}; expected ({self.n_joints},)")
        f = np.zeros(self.nx)
        f[: self.n_joints] = tau
        if f_ext is not None:
            f = f + np.asarray(f_ext, dtype=float)
        return self.rhs(x, xd, f)

    def segment_q(self, x: np.ndarray) -> np.ndarray:
        """Unchecked hot path of :meth:`segment_configuration` (one product).

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.

        Returns:
            The segment model's configuration (nq_seg,).
        """
        if self.linear_configuration:
            return self.T @ x
        return self._qp0 + self._Pall @ np.concatenate((np.cos(x), np.sin(x), x))

    def rhs(self, x: np.ndarray, xd: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Unchecked hot path: ``xdd`` for generalized forces ``f`` (nx,) (torques + external):
        one CRBA and one RNEA on the segment model, one Cholesky solve (LAPACK ``dposv``).

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.
            xd: its rate (nx,), rad/s and m/s.
            f: generalized forces (nx,), N m / N.

        Returns:
            ``xdd`` (nx,), rad/s^2 and m/s^2.

        Raises:
            ModelError: ``M(x)`` is not positive definite.
        """
        model, data = self.segments.model, self.segments.data
        qp = self.segment_q(x)
        T, TT = self.T, self.TT
        hs = pin.nonLinearEffects(model, data, qp, T @ xd)
        Ms = pin.crba(model, data, qp)
        b = f - self.KDT @ np.concatenate((x, xd, hs))
        _, sol, info = dposv(TT @ Ms @ T, b)
        if info != 0:
            raise not_positive_definite(x)
        return sol

    def energy(self, x: ArrayLike, xd: ArrayLike) -> Energy:
        """Kinetic, elastic and gravity energy (J) of the state.

        Args:
            x: state ``[q; delta]`` (nx,), rad and m.
            xd: its rate (nx,), rad/s and m/s.

        Returns:
            The :class:`Energy`, J.

        Raises:
            ModelError: ``x`` or ``xd`` is not a valid state.
        """
        x = self.check_state(x)
        xd = self.check_state(xd, "xd")
        M = self.mass(x)
        qp = self.segment_configuration(x)
        pot = pin.computePotentialEnergy(self.segments.model, self.segments.data, qp)
        return Energy(
            kinetic=float(0.5 * xd @ M @ xd),
            elastic=float(0.5 * x @ self.K @ x),
            gravity=float(pot),
        )

    def natural_frequencies(
        self, q: ArrayLike, preload: bool = False, joints: str = "locked"
    ) -> np.ndarray:
        """Flexural natural frequencies (rad/s, ascending) of the whole arm at joint angles
        ``q``: with every joint locked, eigenvalues of ``K_dd w^2 = M_dd(q)`` over the modes.

        Args:
            q: joint angles (n_joints,), rad.
            preload: linearise about the links' static equilibrium under the model's gravity
                (:func:`~mmm.dynamics.equilibrium.static_equilibrium`: the sag and the
                geometric stiffening or softening of the axial load) instead of about the
                straight links.
            joints: ``"locked"`` (default), ``"free"`` (every joint torque-free: the modal
                mass is condensed, ``M_dd - M_dq M_qq^-1 M_qd``) or ``"macro-free"`` (macro
                joints free, micro locked); the model's rotor inertias count.

        Returns:
            Frequencies (n_modes,), rad/s, ascending (empty without modes).

        Raises:
            InputError: ``q`` is not a valid joint vector.
            ModelError: bad ``joints``; ``preload`` with free joints (they would fall) or
                with no stable static equilibrium (the links buckle).
        """
        if joints not in ("locked", "free", "macro-free"):
            raise ModelError(f"joints = {joints!r}; valid: ['locked', 'free', 'macro-free']")
        if preload and joints != "locked":
            raise ModelError(
                f"preload with joints = {joints!r}: a free joint under gravity is not in "
                "equilibrium; use joints='locked'"
            )
        x = self.state(q)
        if self.n_modes == 0:
            return np.zeros(0)
        if joints != "locked":
            n = self.n_joints
            free = np.arange(n) if joints == "free" else np.asarray(self.arm.macro_idx)
            Mx = self.mass(x)
            d = np.arange(n, self.nx)
            Mqq = Mx[np.ix_(free, free)]
            Mqd = Mx[np.ix_(free, d)]
            try:
                M_eff = Mx[np.ix_(d, d)] - Mqd.T @ np.linalg.solve(Mqq, Mqd)
            except np.linalg.LinAlgError:
                raise ModelError(
                    f"joints = {joints!r}: the free joints' inertia is singular (a joint with "
                    "nothing outboard); free fewer joints or give them rotor inertia"
                ) from None
            w2 = scipy.linalg.eigh(self.K[np.ix_(d, d)], M_eff, eigvals_only=True)
            return np.sqrt(np.maximum(w2, 0.0))
        if preload:
            from .equilibrium import static_equilibrium

            eq = static_equilibrium(self, x[: self.n_joints])
            M, Kd = eq.mass, eq.stiffness
        else:
            M = self.mass(x)[self.n_joints :, self.n_joints :]
            Kd = self.K[self.n_joints :, self.n_joints :]
        w2 = scipy.linalg.eigh(Kd, M, eigvals_only=True)
        if preload and w2[0] < -1e-9 * abs(w2[-1]):
            raise ModelError(
                f"the links buckle under gravity {self.gravity.tolist()} m/s^2 at q = "
                f"{x[: self.n_joints].tolist()}: the preloaded stiffness has a negative "
                f"eigenvalue ({w2[0]:.3g} 1/s^2)"
            )
        return np.sqrt(np.maximum(w2, 0.0))
