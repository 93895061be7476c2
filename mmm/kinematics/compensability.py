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

__all__ = ["compensability_from_jacobians"]

#: relative smallest singular value of ``J_m`` below which the micro counts as singular
RANK_TOLERANCE = 1e-10


def _rank_and_inverse_3x3(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rank test and inverse of 3x3 matrices (..., 3, 3) without a LAPACK call per matrix.

    ``sigma_min / sigma_max >= |det| / sigma_max^3 >= |det| / ||J||_F^3``, so rows with
    ``|det| > RANK_TOLERANCE ||J||_F^3`` pass the test of the SVD for sure; the others (near
    singular) get the SVD.  The inverse is the adjugate over the determinant (zero where the
    test fails).
    """
    r0, r1, r2 = J[..., 0, :], J[..., 1, :], J[..., 2, :]
    c0, c1, c2 = np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)
    det = np.sum(r0 * c0, axis=-1)
    fro = np.sqrt(np.sum(J * J, axis=(-2, -1)))
    ok = np.abs(det) > RANK_TOLERANCE * fro**3
    unsure = ~ok & (fro > 0)
    if unsure.any():
        s = np.linalg.svd(J[unsure], compute_uv=False)
        ok[unsure] = s[..., -1] > RANK_TOLERANCE * np.maximum(s[..., 0], 1e-300)
    inv = np.stack([c0, c1, c2], axis=-1) / np.where(ok, det, 1.0)[..., None, None]
    return ok, np.where(ok[..., None, None], inv, 0.0)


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
    if m == d == 3:
        ok, inv = _rank_and_inverse_3x3(Jm)
        Jd = -(inv @ Jdef)
    else:
        s = np.linalg.svd(Jm, compute_uv=False)
        ok = s[..., -1] > RANK_TOLERANCE * np.maximum(s[..., 0], 1e-300)
        if s.shape[-1] < d:
            ok = np.zeros(Jm.shape[:-2], dtype=bool)
        if m == d:
            safe = np.where(ok[..., None, None], Jm, np.eye(d))
            Jd = -np.linalg.solve(safe, Jdef)
        else:
            Jd = -np.linalg.pinv(Jm) @ Jdef
    Jt = (
        Jd
        * np.asarray(deflection_scale, dtype=float)
        / np.asarray(micro_costs, dtype=float)[:, None]
    )
    lam = np.linalg.eigvalsh(Jt @ np.swapaxes(Jt, -1, -2))[..., -1]
    with np.errstate(divide="ignore"):
        ic = np.where(lam > 0, 1.0 / np.where(lam > 0, lam, 1.0), np.inf)
    return np.where(ok, ic, 0.0)
