"""Fixed-step integrators of a :class:`~mmm.dynamics.model.FlexibleModel` on the stacked state
``y = [x; xd]`` (the hot path of :func:`mmm.simulate`).

Every call here is unchecked: :func:`mmm.simulate` validates once at its entry point.  The
cost of a step is mostly the number of numpy and Pinocchio calls (about 1 us each on the
development machine), so each method is written to make few of them:

``"rk4"``: classical RK4, every stage one RNEA (``nonLinearEffects``) and one CRBA on the
segment model, one projection ``T^T M_s T`` and one Cholesky solve (exact; fourth order).

``"rk4-frozen-mass"``: RK4 with ``M`` factored once per step (one CRBA, four RNEA; first order
in ``h``, kept for comparison: ``"rk4-extrapolated"`` is both faster and more accurate).

``"rk4-extrapolated"``: the configuration-dependent terms, the reduced mass matrix ``M`` and
bias ``h`` (Coriolis, centrifugal, gravity), are evaluated once per step at its start and
linearly extrapolated to the step's midpoint from the previous step's values
(``1.5 v_n - 0.5 v_(n-1)``, second order; the first step uses the start values); the linear
spring, damping and torque terms, which carry the fast flexural dynamics, are integrated by
the RK4 polynomial of the resulting constant-coefficient system
``y' = A y + b`` (``A = [[0, I], [-M^-1 K, -M^-1 D]]``).  One CRBA, one RNEA and one solve
per step instead of four; second order in ``h`` with a small constant because ``M`` and ``h``
change slowly compared with the elastic terms (tests/simulation/test_simulate.py measures it against a
DOP853 reference at ``rtol = 1e-12``).

Scopes: open loop (a :class:`Stepper` integrating the model under given forces, no controller)
the default is the exact ``"rk4"``: torque-free on the paper arm its angular momentum about
joint 1 drifts by about 1e-10 kg m^2/s in 2 s (tests/dynamics/test_integrators.py), whereas
``"rk4-extrapolated"`` drifts by 1e-4 and its energy can grow, because the extrapolated mass
matrix breaks the symmetry that conserves them.  Inside :func:`mmm.simulate`'s feedback loop
the PD control holds the state and ``"rk4-extrapolated"`` stays within about 1e-6 rad of RK4,
so it is the closed-loop default only: constructing it without ``closed_loop=True`` issues an
:class:`~mmm.errors.IntegratorWarning`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, NoReturn

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv, dpotrf, dpotrs

from ..errors import IntegratorWarning, ModelError, not_positive_definite

if TYPE_CHECKING:
    from .model import FlexibleModel

__all__ = ["METHODS", "RK4_STEP_LIMIT", "Stepper", "stable_substeps"]

METHODS = ("rk4", "rk4-extrapolated", "rk4-frozen-mass")

#: largest ``omega h`` :func:`stable_substeps` allows: RK4 is stable on an undamped oscillator
#: up to ``omega h = 2 sqrt(2) = 2.83``; the rest is margin for configurations between the
#: sampled ones
RK4_STEP_LIMIT = 2.5


def stable_substeps(
    fm: FlexibleModel, q_samples: np.ndarray, dt: float, limit: float = RK4_STEP_LIMIT
) -> int:
    """The fewest integration steps per control period ``dt`` that keep RK4 stable on the
    model's fastest free mode: ``ceil(omega_max dt / limit)``, at least 1.

    Between two control updates the torque is held, so the integrator sees the model with
    every joint free (:meth:`~mmm.dynamics.FlexibleModel.natural_frequencies` with
    ``joints="free"``, rotor inertias included); ``omega_max`` is its highest frequency over
    ``q_samples``.  The model's damping is left out (it only widens the stable range).

    Args:
        fm: the flexible model.
        q_samples: joint vectors to check (k, n_joints), rad (e.g. a few of the plan's).
        dt: the control period, s.
        limit: the largest ``omega h`` allowed (default :data:`RK4_STEP_LIMIT`).

    Returns:
        The number of substeps (>= 1).
    """
    if fm.n_modes == 0:
        return 1
    w = max(float(fm.natural_frequencies(q, joints="free").max()) for q in q_samples)
    return max(1, int(np.ceil(w * dt / limit - 1e-12)))


class Stepper:
    """One integration step ``y -> y(t + h)`` under a generalized force ``f`` (nx,) held over
    the step (N m / N): ``step(y, f)`` returns a new array.  ``method`` in :data:`METHODS`.

    Attributes:
        step: ``step(y, f) -> y_next``: stacked state ``y = [x; xd]`` (2 nx,) (rad, m, rad/s,
            m/s) and generalized force ``f`` (nx,) N m / N to the state ``h`` s later (2 nx,),
            a new array (unchecked; raises :class:`~mmm.errors.ModelError` where the mass
            matrix is not positive definite).
    """

    def __init__(
        self, fm: FlexibleModel, h: float, method: str = "rk4", *, closed_loop: bool = False
    ) -> None:
        """A stepper of ``fm`` with step ``h``.

        Args:
            fm: the flexible model.
            h: step, s.
            method: one of :data:`METHODS` (default ``"rk4"``, exact: the open-loop scheme).
            closed_loop: the caller closes a feedback loop around the steps (as
                :func:`mmm.simulate` does); ``"rk4-extrapolated"`` without it warns.

        Raises:
            ModelError: ``method`` is not one of :data:`METHODS`.

        Warns:
            IntegratorWarning: ``"rk4-extrapolated"`` without ``closed_loop``.
        """
        if method not in METHODS:
            raise ModelError(f"method = {method!r}; valid: {list(METHODS)}")
        if method == "rk4-extrapolated" and not closed_loop:
            warnings.warn(
                "method='rk4-extrapolated' is accurate inside a feedback loop only: open loop "
                "its angular momentum and energy drift (1e-4 kg m^2/s in 2 s on the paper arm); "
                "use method='rk4', or pass closed_loop=True if a controller closes the loop",
                IntegratorWarning,
                stacklevel=2,
            )
        self.fm, self.h, self.method = fm, float(h), method
        n = fm.nx
        self.n = n
        seg = fm.segments
        self._model, self._data = seg.model, seg.data
        self._T, self._TT = fm.T, fm.TT
        self._KDT = fm.KDT
        self._linear = fm.linear_configuration
        N = seg.model.nv
        self._N = N
        T2 = np.zeros((2 * N, 2 * n))
        T2[:N, :n] = fm.T
        T2[N:, n:] = fm.T
        self._T2 = T2
        self._k = np.zeros((4, 2 * n))
        self._w = self.h * np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
        # rk4-extrapolated: A = [[0, I], [-M^-1 K, -M^-1 D]], b = [0; M^-1 (f - h)]
        self._A = np.zeros((2 * n, 2 * n))
        self._A[:n, n:] = np.eye(n)
        self._b = np.zeros(2 * n)
        self._R = np.zeros((n, 1 + 2 * n))
        self._R[:, 1:] = -fm.KD
        self._h1, self._h2, self._h3, self._h4 = (np.float64(h / i) for i in (1, 2, 3, 4))
        self._X = np.zeros((N, N + 1))
        self._prev: np.ndarray | None = None
        self.step: Callable[[np.ndarray, np.ndarray], np.ndarray] = {
            "rk4": self._rk4,
            "rk4-extrapolated": self._extrapolated,
            "rk4-frozen-mass": self._frozen_mass,
        }[method]

    def reset(self) -> None:
        """Forget the previous step (``rk4-extrapolated`` restarts with start values)."""
        self._prev = None

    def _qv(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._linear:
            Y = self._T2.dot(y)
            return Y[: self._N], Y[self._N :]
        return self.fm.segment_q(y[: self.n]), self._T @ y[self.n :]

    def _fail(self, y: np.ndarray) -> NoReturn:
        raise not_positive_definite(y[: self.n])

    def acceleration(self, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        """``xdd`` at ``y`` (one RNEA, one CRBA, one Cholesky solve).

        Args:
            y: stacked state ``[x; xd]`` (2 nx,), rad, m, rad/s, m/s (unchecked).
            f: generalized force (nx,), N m / N.

        Returns:
            ``xdd`` (nx,), rad/s^2 and m/s^2.

        Raises:
            ModelError: the mass matrix is not positive definite.
        """
        qp, v = self._qv(y)
        hs = pin.nonLinearEffects(self._model, self._data, qp, v)
        Ms = pin.crba(self._model, self._data, qp)
        M = self._TT.dot(Ms).dot(self._T)
        _, sol, info = dposv(M, f - self._KDT.dot(np.concatenate((y, hs))))
        if info:
            self._fail(y)
        return sol

    def _rk4(self, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        n, k, hh = self.n, self._k, 0.5 * self.h
        acc = self.acceleration
        k[0, :n] = y[n:]
        k[0, n:] = acc(y, f)
        y2 = y + hh * k[0]
        k[1, :n] = y2[n:]
        k[1, n:] = acc(y2, f)
        y3 = y + hh * k[1]
        k[2, :n] = y3[n:]
        k[2, n:] = acc(y3, f)
        y4 = y + self.h * k[2]
        k[3, :n] = y4[n:]
        k[3, n:] = acc(y4, f)
        return y + self._w.dot(k)

    def _frozen_mass(self, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        """RK4 with ``M`` factored once at the start of the step (one CRBA, four RNEA), as
        the reference of tests/reference_integrators.py with ``frozen_mass=True``."""
        n, k, hh = self.n, self._k, 0.5 * self.h
        qp, _ = self._qv(y)
        Ms = pin.crba(self._model, self._data, qp)
        chol, info = dpotrf(self._TT.dot(Ms).dot(self._T))
        if info:
            self._fail(y)
        model, data, KDT = self._model, self._data, self._KDT

        def acc(yi):  # not annotated: annotations would cost an operation per step
            qi, vi = self._qv(yi)
            hs = pin.nonLinearEffects(model, data, qi, vi)
            return dpotrs(chol, f - KDT.dot(np.concatenate((yi, hs))))[0]

        k[0, :n] = y[n:]
        k[0, n:] = acc(y)
        y2 = y + hh * k[0]
        k[1, :n] = y2[n:]
        k[1, n:] = acc(y2)
        y3 = y + hh * k[1]
        k[2, :n] = y3[n:]
        k[2, n:] = acc(y3)
        y4 = y + self.h * k[2]
        k[3, :n] = y4[n:]
        k[3, n:] = acc(y4)
        return y + self._w.dot(k)

    def _extrapolated(self, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        n, N = self.n, self._N
        if self._linear:
            Y = self._T2.dot(y)
            qp, v = Y[:N], Y[N:]
        else:
            qp, v = self._qv(y)
        X = self._X
        X[:, N] = pin.nonLinearEffects(self._model, self._data, qp, v)
        X[:, :N] = pin.crba(self._model, self._data, qp)
        Z = self._TT.dot(X)  # [T^T M_s | T^T h_s]
        prev = self._prev
        self._prev = Z
        if prev is not None:
            Z = Z + 0.5 * (Z - prev)  # to the step's midpoint
        R = self._R
        R[:, 0] = f - Z[:, N]
        _, sol, info = dposv(Z[:, :N].dot(self._T), R)
        if info:
            self._fail(y)
        A, b = self._A, self._b
        A[n:] = sol[:, 1:]
        b[n:] = sol[:, 0]
        # RK4 on y' = A y + b: y + h (I + hA/2 + (hA)^2/6 + (hA)^3/24) (A y + b), Horner form
        Ad = A.dot
        z = Ad(y) + b
        w = z + self._h4 * Ad(z)
        w = z + self._h3 * Ad(w)
        w = z + self._h2 * Ad(w)
        return y + self._h1 * w
