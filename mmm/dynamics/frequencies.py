"""Locked-joint natural frequencies that say how converged they are.

:func:`frequency_report` evaluates the flexural modes of the whole arm (every joint locked) on
the model with ``modes`` assumed modes per link and ``n_segments`` segments, and estimates
each frequency's error against a refined evaluation: one more mode per link, and a
Richardson extrapolation in the number of segments (the segment chain converges as
``1 / n_s^2``: ``w* = w(2 n_s) + (w(2 n_s) - w(n_s)) / 3``, both with the extra mode); the
estimate is ``|w - w*|`` plus the size of that extrapolation.  On the paper arm ``w*`` is within
0.2 % of an independent beam FEM on the first four modes and every estimate covers the model's
actual error (tests/dynamics/test_frequencies.py).
:func:`natural_frequencies` returns the frequencies whose estimate is within a tolerance
(default 1 %) and drops the others.  With ``gravity`` both evaluations are linearised about
the links' static equilibrium under gravity (:mod:`mmm.dynamics.equilibrium`).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ModelError
from .model import FlexibleModel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm

__all__ = ["Frequencies", "frequency_report", "natural_frequencies"]

#: default relative tolerance of :func:`natural_frequencies`
TOLERANCE = 0.01

# flexible models per arm, (segment count, modes, gravity) (a weak key: the cache lives as
# long as the arm)
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Frequencies:
    """Locked-joint flexural frequencies of one model, with per-mode error estimates.

    Attributes:
        omega: the frequencies of the model with ``modes`` per link and ``n_segments``
            segments (n_modes,), rad/s, ascending: those a simulation with these settings
            vibrates at.
        reference: the refined estimate of the same modes (one more mode per link,
            Richardson-extrapolated in the segment count) (n_modes,), rad/s.
        error: estimated relative error of ``omega`` (n_modes,):
            ``(|omega - reference| + |w(2 n_s) - w(n_s)| / 3) / reference``, the distance to
            the refined estimate plus the size of its extrapolation (a bound on its own error).
        tolerance: relative tolerance of :attr:`converged`.
        n_segments: segments per flexible link of the model.
        modes: assumed modes per link and plane (``None``: the URDF's).
        preloaded: linearised about the static equilibrium under gravity.
    """

    omega: np.ndarray
    reference: np.ndarray
    error: np.ndarray
    tolerance: float
    n_segments: int
    modes: int | None
    preloaded: bool

    @property
    def converged(self) -> np.ndarray:
        """Per mode: the error estimate is within :attr:`tolerance` (n_modes,) bool."""
        return self.error <= self.tolerance

    @property
    def hz(self) -> np.ndarray:
        """:attr:`omega` in Hz (n_modes,)."""
        return self.omega / (2 * np.pi)

    @property
    def reference_hz(self) -> np.ndarray:
        """:attr:`reference` in Hz (n_modes,)."""
        return self.reference / (2 * np.pi)

    def table(self) -> str:
        """One line per mode: frequency (Hz), refined estimate (Hz), error estimate (%)."""
        rows = ["mode  f (Hz)     refined (Hz)  error est.  converged"]
        for i, (f, r, e, c) in enumerate(
            zip(self.hz, self.reference_hz, self.error, self.converged, strict=True)
        ):
            rows.append(
                f"{i + 1:4d}  {f:9.4g}  {r:12.4g}  {100 * e:8.3g} %  {'yes' if c else 'NO'}"
            )
        return "\n".join(rows)


def _model(arm: Arm, n_segments: int, modes: int | None, gravity: tuple) -> FlexibleModel:
    models = _CACHE.setdefault(arm, {})
    key = (n_segments, modes, gravity)
    if key not in models:
        g = None if gravity == (0.0, 0.0, 0.0) else np.array(gravity)
        models[key] = FlexibleModel(arm, n_segments=n_segments, modes=modes, gravity=g)
    return models[key]


def _gravity_key(gravity: ArrayLike | None) -> tuple[float, float, float]:
    if gravity is None:
        return (0.0, 0.0, 0.0)
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ModelError(
            f"gravity = {gravity!r}; expected None or a finite world vector (3,) m/s^2"
        )
    return (float(g[0]), float(g[1]), float(g[2]))


def frequency_report(
    arm: Arm,
    q: ArrayLike,
    n_segments: int = 20,
    *,
    modes: int | None = None,
    gravity: ArrayLike | None = None,
    tolerance: float = TOLERANCE,
    joints: str = "locked",
) -> Frequencies:
    """Locked-joint frequencies of ``arm`` at ``q`` with a per-mode error estimate.

    Args:
        arm: the arm.
        q: joint angles (n_joints,), rad.
        n_segments: rigid segments per flexible link of the evaluated model.
        modes: assumed modes per link and plane (default: each link's URDF ``modes``).
        gravity: world gravity vector (3,), m/s^2: linearise about the links' static
            equilibrium under it (preload: sag and axial stiffening); ``None``: straight links.
        tolerance: relative error beyond which a mode is not :attr:`~Frequencies.converged`.
        joints: ``"locked"`` (default), ``"free"`` or ``"macro-free"`` (torque-free joints,
            no rotor inertia; :meth:`~mmm.dynamics.FlexibleModel.natural_frequencies`).

    Returns:
        The :class:`Frequencies`.

    Raises:
        InputError: ``q`` is not a valid joint vector.
        SegmentModelError: ``n_segments`` is not an integer >= 1.
        ModesError: ``modes`` is invalid, or a link has more modes than segments.
        ModelError: bad ``gravity`` or ``tolerance``, or the links buckle under ``gravity``.
    """
    if not (isinstance(tolerance, float | int) and np.isfinite(tolerance) and tolerance > 0):
        raise ModelError(f"tolerance = {tolerance!r}; expected a relative error > 0")
    gkey = _gravity_key(gravity)
    preload = gravity is not None
    base = _model(arm, n_segments, modes, gkey)
    omega = base.natural_frequencies(q, preload=preload, joints=joints)
    n = len(omega)
    if n == 0:
        return Frequencies(omega, omega.copy(), omega.copy(), float(tolerance), n_segments,
                           modes, preload)  # fmt: skip
    more = max(f.modes for f in arm.flexible) + 2 if modes is None else modes + 2
    n_fine = max(int(n_segments), more)
    w1 = _model(arm, n_fine, more, gkey).natural_frequencies(q, preload, joints)[:n]
    w2 = _model(arm, 2 * n_fine, more, gkey).natural_frequencies(q, preload, joints)[:n]
    reference = w2 + (w2 - w1) / 3.0
    # the estimate also carries the extrapolation's own size, a bound on the reference's error
    error = (np.abs(omega - reference) + np.abs(w2 - w1) / 3.0) / reference
    return Frequencies(omega, reference, error, float(tolerance), int(n_segments), modes, preload)


def natural_frequencies(
    arm: Arm,
    q: ArrayLike,
    n_segments: int = 20,
    *,
    modes: int | None = None,
    gravity: ArrayLike | None = None,
    tolerance: float = TOLERANCE,
    joints: str = "locked",
) -> np.ndarray:
    """Natural frequencies (rad/s, ascending) of ``arm`` at joint angles ``q`` (rad), all joints
    locked, that are converged within ``tolerance``: the modes of the
    :class:`~mmm.dynamics.FlexibleModel` with ``modes`` per link and ``n_segments`` segments
    whose error estimate (:func:`frequency_report`) exceeds ``tolerance`` are dropped (on the
    paper arm the URDF's two modes per link resolve three frequencies; ``modes=3`` four).
    Divide by ``2 pi`` for Hz.

    Args:
        arm: the arm.
        q: joint angles (n_joints,), rad.
        n_segments: rigid segments per flexible link of the model.
        modes: assumed modes per link and plane (default: each link's URDF ``modes``).
        gravity: world gravity vector (3,), m/s^2, to linearise about the static equilibrium
            under it (default: straight links, no preload).
        tolerance: relative error estimate beyond which a mode is dropped.
        joints: ``"locked"`` (default), ``"free"`` or ``"macro-free"`` (torque-free joints).

    Returns:
        Frequencies (n_converged,), rad/s, ascending (empty for a rigid arm).

    Raises:
        InputError: ``q`` is not a valid joint vector.
        SegmentModelError: ``n_segments`` is not an integer >= 1.
        ModesError: a link has more modes than segments.
        ModelError: bad ``gravity`` or ``tolerance``, or the links buckle under ``gravity``.
    """
    rep = frequency_report(
        arm, q, n_segments, modes=modes, gravity=gravity, tolerance=tolerance, joints=joints
    )
    return rep.omega[rep.converged]
