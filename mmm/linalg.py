"""Small linear-algebra helpers: damped pseudo-inverse, angle wrapping."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DampedInverse", "checked_array", "damped_pinv", "wrap_angle"]


@dataclass(frozen=True)
class DampedInverse:
    """A (possibly damped) pseudo-inverse and the singular values it saw.

    ``matrix`` is J^+ (or the damped-least-squares inverse J^T (J J^T + mu^2 I)^-1 when
    ``damped``); ``sigma_min``/``sigma_max`` are J's extreme singular values (same units as J).
    """

    matrix: np.ndarray
    damped: bool
    sigma_min: float
    sigma_max: float


def damped_pinv(J: np.ndarray, threshold: float = 1e-3) -> DampedInverse:
    """Pseudo-inverse of ``J``, damped when its smallest singular value is below ``threshold``.

    Below the threshold the damped-least-squares inverse with damping ``mu = threshold`` is
    returned, whose gain is bounded by ``1 / (2 mu)``: near a singularity it trades a small
    residual for bounded joint motion instead of a huge jump.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smin = float(s[-1]) if s.size else 0.0
    smax = float(s[0]) if s.size else 0.0
    rank_needed = min(J.shape)
    if smin >= threshold and s.size == rank_needed:
        inv = (Vt.T / s) @ U.T
        return DampedInverse(inv, False, smin, smax)
    gains = s / (s**2 + threshold**2)
    return DampedInverse((Vt.T * gains) @ U.T, True, smin, smax)


def wrap_angle(a):
    """Wrap angles (rad) into (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def checked_array(value, shape: tuple, name: str, expected: str, error: type) -> np.ndarray:
    """``value`` as a float array of ``shape``; otherwise raise ``error`` naming ``name``.

    ``expected`` follows the expected shape in the message (what the entries are).  NaN and inf
    are refused, never passed on.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise error(f"{name} has shape {arr.shape}; expected {shape}{expected}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} = {arr.tolist()} contains NaN or inf")
    return arr
