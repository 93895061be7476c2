"""Static equilibrium of the links under gravity with the joints locked, and the preloaded
(linearised) stiffness about it.

With the joints locked at ``q`` the modal coordinates ``delta`` (m) are in equilibrium where
``K_dd delta + g_d(q, delta) = 0`` (``g = T^T g_seg``, Pinocchio's generalized gravity on the
segment model).  Linearising about that equilibrium gives the stiffness
``K_dd + d g_d / d delta``: the second term is the geometric stiffening (tension) or softening
(compression) of the beams under the axial part of their own and their payload's weight, which
the segment chain carries exactly through its kinematics (Pinocchio's
``computeGeneralizedGravityDerivatives``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import ModelError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .model import FlexibleModel

__all__ = ["StaticEquilibrium", "static_equilibrium"]


@dataclass(frozen=True)
class StaticEquilibrium:
    """The links' static equilibrium under gravity at locked joint angles.

    Attributes:
        q: joint angles (n_joints,), rad.
        delta: modal coordinates of the equilibrium (n_modes,), m.
        stiffness: preloaded modal stiffness ``K_dd + d g_d / d delta`` (n_modes, n_modes), N/m.
        mass: modal mass matrix ``M_dd`` at the equilibrium (n_modes, n_modes), kg.
        residual: largest modal force left, N.
        iterations: Newton iterations used.
    """

    q: np.ndarray
    delta: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray
    residual: float
    iterations: int

    @property
    def state(self) -> np.ndarray:
        """``x = [q; delta]`` (n_joints + n_modes,), rad and m."""
        return np.concatenate([self.q, self.delta])


def _gravity_terms(fm: FlexibleModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reduced generalized gravity ``g(x)`` (nx,) and its Jacobian (nx, nx)."""
    seg = fm.segments
    qp = fm.segment_configuration(x)
    g = pin.computeGeneralizedGravity(seg.model, seg.data, qp).copy()
    dg = pin.computeGeneralizedGravityDerivatives(seg.model, seg.data, qp)
    return fm.TT @ g, fm.TT @ dg @ fm.T


def static_equilibrium(
    fm: FlexibleModel, q: ArrayLike, tol: float = 1e-12, max_iterations: int = 30
) -> StaticEquilibrium:
    """Newton solve of ``K_dd delta + g_d(q, delta) = 0`` with the joints locked at ``q``, under
    the model's gravity (``fm.gravity``; none gives ``delta = 0``).

    Args:
        fm: the flexible model.
        q: joint angles (n_joints,), rad.
        tol: convergence threshold on the Newton step, m.
        max_iterations: Newton iterations before giving up.

    Returns:
        The :class:`StaticEquilibrium`.

    Raises:
        InputError: ``q`` is not a valid joint vector.
        ModelError: no equilibrium found (the links buckle or the sag leaves the model).
    """
    x = fm.state(q)
    n = fm.n_joints
    K = fm.K[n:, n:]
    # a modal coordinate is a tip deflection: beyond the longest link the sag left the model
    bound = 2.0 * max((f.length for f in fm.arm.flexible), default=1.0)
    iterations = 0
    residual = 0.0
    converged = False
    while iterations < max_iterations:
        iterations += 1
        g, dg = _gravity_terms(fm, x)
        r = K @ x[n:] + g[n:]
        residual = float(np.max(np.abs(r), initial=0.0))
        try:
            step = np.linalg.solve(K + dg[n:, n:], -r) if r.size else r
        except np.linalg.LinAlgError:
            break  # singular stiffness: at the buckling load
        x[n:] += step
        if not np.all(np.isfinite(x)) or np.max(np.abs(x[n:]), initial=0.0) > bound:
            break
        if np.max(np.abs(step), initial=0.0) <= tol:
            converged = True
            break
    if not converged and iterations >= max_iterations:
        raise ModelError(
            f"no static equilibrium under gravity {fm.gravity.tolist()} m/s^2 at q = "
            f"{np.asarray(q).tolist()} after {max_iterations} Newton steps (modal force "
            f"{residual:.3g} N left); the links buckle or sag beyond the model"
        )
    if not converged:
        raise ModelError(
            f"no static equilibrium under gravity {fm.gravity.tolist()} m/s^2 at q = "
            f"{np.asarray(q).tolist()}: Newton diverged (modal coordinates beyond {bound:g} m "
            "or a singular stiffness); the links buckle or sag beyond the model"
        )
    g, dg = _gravity_terms(fm, x)
    r = K @ x[n:] + g[n:]
    M = fm.mass(x)[n:, n:]
    return StaticEquilibrium(
        q=x[:n].copy(),
        delta=x[n:].copy(),
        stiffness=0.5 * ((K + dg[n:, n:]) + (K + dg[n:, n:]).T),
        mass=M,
        residual=float(np.max(np.abs(r), initial=0.0)),
        iterations=iterations,
    )
