"""The reproduction's scenario: the paper arm, the paper's (unreachable) circle and the reachable
variant used instead, the weightings of the paper's section 3, the Fig. 5 disturbance."""

from __future__ import annotations

from ..description import bundled
from ..kinematics import Arm, load
from ..paths import Path, circle

__all__ = [
    "CASES",
    "CASE_TITLES",
    "DISTURBANCE_AMPLITUDE",
    "DISTURBANCE_FREQUENCY",
    "PAPER_CIRCLE",
    "REPRODUCTION_CIRCLE",
    "VARIANT",
    "paper_arm",
    "reproduction_path",
]

PAPER_CIRCLE = {"center": (1.1, 0.5), "start": (1.1, 0.0)}
REPRODUCTION_CIRCLE = {"center": (0.6, 0.3), "start": (0.6, 0.05)}
#: Fig. 1/2 cases: label -> (a1, a2)
CASES = {"a": (1.0, 1.0), "b": (1.0, 0.0), "c": (0.0, 1.0)}
CASE_TITLES = {
    "a": "(a) compensability and energy (a1=1, a2=1)",
    "b": "(b) compensability only (a1=1, a2=0)",
    "c": "(c) energy only (a1=0, a2=1)",
}
DISTURBANCE_AMPLITUDE = 0.05  # on every entry of [eps; alpha] (m, rad), paper section 3
DISTURBANCE_FREQUENCY = 2.0  # Hz
VARIANT = "reachable variant of the paper's circle: centre (0.6, 0.3) m, start (0.6, 0.05) m"


def paper_arm() -> Arm:
    """The bundled paper arm (``urdf/paper_4dof.urdf``).

    Returns:
        The loaded :class:`~mmm.kinematics.Arm`.
    """
    return load(bundled("paper_4dof.urdf"))


def reproduction_path(
    samples: int = 120, duration: float = 4.0, time_law: str = "constant"
) -> Path:
    """The reachable variant of the paper's circle, one turn in ``duration`` s.

    Args:
        samples: samples along the circle.
        duration: time of the turn, s.
        time_law: the paper samples its circle uniformly in time (``"constant"``, default, for
            the paper's figures); mmm's own plans start and end at rest (``"s-curve"``).

    Returns:
        The circle :class:`~mmm.paths.Path` of :data:`REPRODUCTION_CIRCLE` (m).
    """
    return circle(
        center=REPRODUCTION_CIRCLE["center"],
        start=REPRODUCTION_CIRCLE["start"],
        samples=samples,
        duration=duration,
        time_law=time_law,
    )
