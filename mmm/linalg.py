"""Small linear-algebra helpers: damped pseudo-inverse, damped Newton, angle wrapping."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "DampedInverse",
    "NewtonSteps",
    "checked_array",
    "checked_real",
    "damped_newton",
    "damped_pinv",
    "is_real",
    "wrap_angle",
]


@dataclass(frozen=True)
class DampedInverse:
    """A (possibly damped) pseudo-inverse and the singular values it saw.

    ``matrix`` is J^+ (or the damped-least-squares inverse J^T (J J^T + mu^2 I)^-1 when
    ``damped``), shape (n, m) for a J of shape (m, n); ``sigma_min``/``sigma_max`` are J's
    extreme singular values (same units as J).
    """

    matrix: np.ndarray
    damped: bool
    sigma_min: float
    sigma_max: float


def damped_pinv(J: np.ndarray, threshold: float = 1e-3) -> DampedInverse:
    """Pseudo-inverse of ``J``, damped when its smallest singular value is below ``threshold``.

    Below the threshold the damped-least-squares inverse with damping ``mu = threshold`` is
    returned, whose gain is bounded by ``1 / (2 mu)``: near a singularity it trades a small
    residual for bounded joint motion instead of a huge jump.  A ``J`` of less than full rank
    (fewer singular values than ``min(J.shape)``) is damped as well.

    Args:
        J: the matrix, shape (m, n), e.g. a Jacobian in m/rad.
        threshold: smallest singular value (units of ``J``) for the undamped pseudo-inverse;
            also the damping ``mu`` below it.

    Returns:
        A :class:`DampedInverse`: the inverse, shape (n, m), whether it was damped and ``J``'s
        extreme singular values.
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


@dataclass(frozen=True)
class NewtonSteps:
    """Result of :func:`damped_newton`: the final ``x``, its residual norm, the steps taken,
    whether a damped inverse was used and the smallest singular value seen (``inf`` without a
    step)."""

    x: np.ndarray
    residual: float
    steps: int
    damped: bool
    sigma_min: float


def damped_newton(
    error: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    x: np.ndarray,
    idx: np.ndarray,
    steps: int,
    tol: float,
    threshold: float,
) -> NewtonSteps:
    """Newton steps on the entries ``idx`` of ``x`` that drive ``error(x)`` to zero.

    Each step solves ``jacobian(x) dx = error(x)`` with :func:`damped_pinv` (damped below
    ``threshold``) and halves the step while it does not reduce ``|error|`` (down to 1e-3);
    it stops after ``steps`` steps, below ``tol`` or without descent.  Unchecked (hot path).

    Args:
        error: the residual vector of ``x`` (m,).
        jacobian: ``d error / d x[idx]`` at ``x`` (m, len(idx)).
        x: the start (copied).
        idx: the entries that move.
        steps: the most steps (>= 0).
        tol: ``|error|`` at which to stop.
        threshold: smallest singular value of the Jacobian before damping.

    Returns:
        The :class:`NewtonSteps`.
    """
    xc = np.array(x, dtype=float)
    e = error(xc)
    res = float(np.linalg.norm(e))
    done, damped, smin = 0, False, np.inf
    while done < steps and res > tol:
        inv = damped_pinv(jacobian(xc), threshold)
        damped |= inv.damped
        smin = min(smin, inv.sigma_min)
        dx = inv.matrix @ e
        step = 1.0
        while True:
            trial = xc.copy()
            trial[idx] -= step * dx
            e_trial = error(trial)
            if np.linalg.norm(e_trial) < res or step < 1e-3:
                break
            step *= 0.5
        done += 1
        if np.linalg.norm(e_trial) >= res:
            break  # no descent: the residual cannot fall further from here
        xc, e = trial, e_trial
        res = float(np.linalg.norm(e))
    return NewtonSteps(x=xc, residual=res, steps=done, damped=bool(damped), sigma_min=smin)


def wrap_angle(a: ArrayLike) -> np.ndarray:
    """Wrap angles (rad) into (-pi, pi].

    Args:
        a: angles, rad, any shape (a scalar gives a 0-d array).

    Returns:
        The wrapped angles, rad, same shape as ``a``.
    """
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def checked_array(
    value: ArrayLike,
    shape: tuple[int, ...],
    name: str,
    expected: str,
    error: type[Exception],
) -> np.ndarray:
    """``value`` as a float array of ``shape``; otherwise raise ``error`` naming ``name``.

    ``expected`` follows the expected shape in the message (what the entries are).  NaN and inf
    are refused, never passed on.

    Args:
        value: the array-like to check (units as the caller's quantity).
        shape: the required shape, e.g. ``(n_joints,)``.
        name: the argument's name, for the message.
        expected: text appended to the expected shape in the message (what the entries are).
        error: the exception class to raise (called with the message only).

    Returns:
        ``value`` as a float array of shape ``shape``.

    Raises:
        error: ``value`` is not real numbers (complex, booleans, text), has another shape or
            contains NaN or inf.
    """
    raw = np.asarray(value)
    if raw.dtype.kind not in "iuf":
        what = {"c": "complex", "b": "boolean", "U": "text", "S": "bytes", "O": "objects"}
        raise error(
            f"{name} holds {what.get(raw.dtype.kind, raw.dtype.name)} values; expected real "
            f"numbers of shape {shape}{expected}"
        )
    arr = raw.astype(float)
    if arr.shape != shape:
        raise error(f"{name} has shape {arr.shape}; expected {shape}{expected}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} = {arr.tolist()} contains NaN or inf")
    return arr


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number: an ``int``/``float`` or numpy integer/floating
    scalar, not a ``bool``, a string, a complex or a container.

    Args:
        value: anything.

    Returns:
        True for real numbers (NaN and inf included: check finiteness separately).
    """
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, int | float | np.integer | np.floating)


def checked_real(value: object, name: str, error: type[Exception], expected: str) -> float:
    """``value`` as a float if it is a real number (:func:`is_real`), else raise ``error``.

    Args:
        value: the argument.
        name: its name (for the message).
        error: the exception class to raise.
        expected: what would be valid (for the message), e.g. ``"a control period > 0 s"``.

    Returns:
        ``float(value)`` (range and finiteness are the caller's to check).

    Raises:
        error: ``value`` is a bool, a string, a complex, a container, ...
    """
    if not is_real(value):
        raise error(f"{name} = {value!r} ({type(value).__name__}); expected {expected}")
    return float(value)  # type: ignore[arg-type]
