"""Compensability ``Ic`` (paper eqs. 27-32) from the Jacobians, batched: the one reference.

``Jt = T_m J_delta T_delta^-1`` with ``J_delta = -J_m^+ J_defl`` (the micro motion that cancels
the first-order tip error of a unit deflection; eq. 22 with the sign of docs/design.md,
"Compensation"), ``T_m = diag(cost)^-1`` over the micro joints (eq. 30) and
``T_delta^-1 = diag(eps_max..., alpha_max...)`` (eq. 28);
``Ic = 1 / ||Jt Jt^T||_2 = 1 / sigma_max(Jt)^2``.  Larger is better: less cost-weighted micro
motion per unit of normalised deflection (docs/design.md, "Compensability, energy,
objective").

:meth:`mmm.Arm.compensability` and both batched chains (:mod:`mmm.kinematics.planar`,
:mod:`mmm.kinematics.serial`) call :func:`compensability_from_jacobians`; the planner's
closed-form planar hot path (:mod:`mmm.planner.planar_evaluator`) is tested against it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["compensability_from_jacobians", "largest_eigenvalue_sym3"]

#: relative smallest singular value of ``J_m`` below which the micro counts as singular
RANK_TOLERANCE = 1e-10
#: ``1 + cos(3 phi)`` below which :func:`largest_eigenvalue_sym3` falls back to ``eigvalsh``
_DOUBLE_TOP = 1e-6


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for stacked 3-vectors (..., 3) (componentwise: cheaper than ``np.cross`` on
    small stacks).

    Args:
        a, b: vectors, broadcastable shapes (..., 3) (any units u, v).

    Returns:
        The cross products, shape (..., 3), unit u v.
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _rank_and_inverse_3x3(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rank test and inverse of 3x3 matrices (..., 3, 3) without a LAPACK call per matrix.

    ``sigma_min / sigma_max >= |det| / sigma_max^3 >= |det| / ||J||_F^3``, so rows with
    ``|det| > RANK_TOLERANCE ||J||_F^3`` pass the test of the SVD for sure; the others (near
    singular) get the SVD.  The inverse is the adjugate over the determinant (zero where the
    test fails).
    """
    r0, r1, r2 = J[..., 0, :], J[..., 1, :], J[..., 2, :]
    c0, c1, c2 = cross3(r1, r2), cross3(r2, r0), cross3(r0, r1)
    det = r0[..., 0] * c0[..., 0] + r0[..., 1] * c0[..., 1] + r0[..., 2] * c0[..., 2]
    fro = np.sqrt(np.einsum("...ij,...ij->...", J, J))
    ok = np.abs(det) > RANK_TOLERANCE * fro**3
    unsure = ~ok & (fro > 0)
    if unsure.any():
        s = np.linalg.svd(J[unsure], compute_uv=False)
        ok[unsure] = s[..., -1] > RANK_TOLERANCE * np.maximum(s[..., 0], 1e-300)
    inv = np.stack([c0, c1, c2], axis=-1) / np.where(ok, det, 1.0)[..., None, None]
    return ok, np.where(ok[..., None, None], inv, 0.0)


def largest_eigenvalue_sym3(A: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric 3x3 matrices (..., 3, 3), in closed form.

    The trigonometric solution of the characteristic cubic: with ``m = tr A / 3``,
    ``B = A - m I`` and ``s = sqrt(tr(B^2) / 6)``, the eigenvalues are
    ``m + 2 s cos(phi + 2 pi j / 3)`` where ``cos(3 phi) = det(B) / (2 s^3)``; the largest is
    ``j = 0``.  Its error is a few ulps of ``||A||`` (an argument ``det / (2 s^3)`` pushed outside
    ``[-1, 1]`` by rounding is clipped).  Near a double largest eigenvalue (``cos(3 phi)``
    within :data:`_DOUBLE_TOP` of -1) the formula loses accuracy (its derivative grows like
    ``1 / sqrt(1 + cos(3 phi))``): those rows get LAPACK's ``eigvalsh``, so the error stays
    within about 1e3 ulps of ``||A||`` (tests: against ``eigvalsh``, 1e-12 relative).  Only
    the upper triangle is read.

    Args:
        A: symmetric matrices, shape (..., 3, 3) (any unit u).

    Returns:
        The largest eigenvalues, shape (...), unit u.
    """
    shape = A.shape[:-2]
    A = A.reshape(-1, 3, 3)
    a00, a11, a22 = A[..., 0, 0], A[..., 1, 1], A[..., 2, 2]
    a01, a02, a12 = A[..., 0, 1], A[..., 0, 2], A[..., 1, 2]
    m = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - m, a11 - m, a22 - m
    off = a01 * a01 + a02 * a02 + a12 * a12
    s = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
    det += a02 * (a01 * a12 - b11 * a02)
    safe = np.where(s > 0, s, 1.0)
    r = np.clip(np.where(s > 0, det / (2.0 * safe**3), 1.0), -1.0, 1.0)
    lam = m + 2.0 * s * np.cos(np.arccos(r) / 3.0)
    near = r < _DOUBLE_TOP - 1.0
    if near.any():
        lam[near] = np.linalg.eigvalsh(A[near])[..., -1]
    return lam.reshape(shape)


def compensability_from_jacobians(
    J_micro: ArrayLike,
    J_deflection: ArrayLike,
    micro_costs: ArrayLike,
    deflection_scale: ArrayLike,
) -> np.ndarray:
    """``Ic`` for a batch of configurations.

    Args:
        J_micro: tip Jacobian w.r.t. the micro joints, shape (..., task_dim, m), m/rad.
        J_deflection: tip error per unit deflection (:meth:`mmm.Arm.deflection_jacobian`),
            shape (..., task_dim, n_deflection).
        micro_costs: joint costs of eq. (30), shape (m,).
        deflection_scale: ``eps_max`` then ``alpha_max`` per deflection entry (eq. 28), shape
            (n_deflection,).

    Returns:
        ``Ic`` of shape (...): 0 where ``J_micro`` is rank deficient in the task space (an error
        along its singular direction cannot be compensated), ``inf`` where ``Jt`` is zero.
        Units: 1 / (normalised micro motion)^2.
    """
    Jm = np.asarray(J_micro, dtype=float)
    Jdef = np.asarray(J_deflection, dtype=float)
    d, m = Jm.shape[-2], Jm.shape[-1]
    costs = np.asarray(micro_costs, dtype=float)
    scale = np.asarray(deflection_scale, dtype=float)
    if m == d == 3:
        # Jt Jt^T does not see the sign of J_delta; T_m scales the rows of the inverse
        ok, inv = _rank_and_inverse_3x3(Jm)
        Jt = (inv / costs[:, None]) @ (Jdef if np.all(scale == 1.0) else Jdef * scale)
        return _from_jt(Jt, ok)
    s = np.linalg.svd(Jm, compute_uv=False)
    ok = s[..., -1] > RANK_TOLERANCE * np.maximum(s[..., 0], 1e-300)
    if s.shape[-1] < d:
        ok = np.zeros(Jm.shape[:-2], dtype=bool)
    if m == d:
        safe = np.where(ok[..., None, None], Jm, np.eye(d))
        Jd = -np.linalg.solve(safe, Jdef)
    else:
        Jd = -np.linalg.pinv(Jm) @ Jdef
    return _from_jt(Jd * scale / costs[:, None], ok)


def _from_jt(Jt: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``Ic = 1 / lambda_max(Jt Jt^T)`` (``inf`` where it is 0), 0 where not ``ok``."""
    JJ = Jt @ np.swapaxes(Jt, -1, -2)
    d = JJ.shape[-1]
    lam = largest_eigenvalue_sym3(JJ) if d == 3 else np.linalg.eigvalsh(JJ)[..., -1]
    with np.errstate(divide="ignore"):
        ic = np.where(lam > 0, 1.0 / np.where(lam > 0, lam, 1.0), np.inf)
    return np.where(ok, ic, 0.0)
