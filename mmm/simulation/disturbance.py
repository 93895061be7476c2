"""Disturbances of a simulation: a tip force and an injected deflection (the paper's Fig. 5)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import SimulationError

if TYPE_CHECKING:
    from ..dynamics import FlexibleModel
    from ..kinematics import Arm

__all__ = ["Disturbance", "sinusoid", "tip_force_generalized"]


@dataclass(frozen=True)
class Disturbance:
    """Optional disturbances, callables of time ``t`` (s).

    Attributes:
        tip_force: ``tip_force(t)``: force (N) on the tip, task-space vector (task_dim,).
        deflection: ``deflection(t)``: extra ``[eps; alpha]`` (n_deflection,) added to the
            measured deflection and, to first order, to the tip (the paper's Fig. 5 test: a
            sinusoid of amplitude 0.05).
    """

    tip_force: Callable[[float], Any] | None = None
    deflection: Callable[[float], Any] | None = None


def sinusoid(
    amplitude: ArrayLike, frequency_hz: float, phase: float = 0.0
) -> Callable[[float], np.ndarray]:
    """``t -> amplitude * sin(2 pi f t + phase)``.

    Args:
        amplitude: scalar or vector, in the unit of the disturbed quantity (e.g. N for a tip
            force, m and rad for an injected ``[eps; alpha]``).
        frequency_hz: frequency, Hz.
        phase: phase, rad.

    Returns:
        A function of the time ``t`` (s) giving an array of the shape of ``amplitude``.
    """
    a = np.asarray(amplitude, dtype=float)
    w = 2 * np.pi * float(frequency_hz)
    return lambda t: a * np.sin(w * t + phase)


def tip_force_generalized(
    arm: Arm, fm: FlexibleModel, force: Callable[[float], Any], t: float, x: np.ndarray
) -> np.ndarray:
    """Generalized forces of the task-space tip force ``force(t)`` at state ``x``.

    Args:
        arm: the arm.
        fm: the flexible model of ``arm``.
        force: ``force(t)``: the tip force (task_dim,), N.
        t: the time, s.
        x: the flexible model's configuration ``[q; delta]`` (nx,) (rad, m).

    Returns:
        The generalized forces (nx,) (N m on the joints, N on the modes).

    Raises:
        SimulationError: ``force(t)`` is not of shape (task_dim,).
    """
    F = np.asarray(force(t), dtype=float)
    if F.shape != (arm.task_dim,):
        raise SimulationError(
            f"disturbance.tip_force(t) has shape {F.shape}; expected ({arm.task_dim},) N"
        )
    Fw = arm.plane @ F if arm.plane is not None else F
    seg = fm.segments
    J = pin.computeFrameJacobian(
        seg.model, seg.data, fm.segment_q(x), seg.tip_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )[:3]
    return fm.T.T @ (J.T @ Fw)
