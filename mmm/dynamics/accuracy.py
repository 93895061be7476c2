"""Accuracy levels of the flexible model: segment count and modes per link, with the tolerance
each meets on the paper arm's locked frequencies (tests/dynamics/test_accuracy.py).

``"fast"``: 4 segments, the URDF's modes; ``"default"``: 8 segments, the URDF's modes (what
:func:`mmm.simulate` uses unless told); ``"fine"``: 20 segments and one more mode per link
than the URDF asks.  The tolerances are relative errors of the first ``frequencies`` locked
frequencies against the refined estimate of :func:`~mmm.dynamics.frequency_report`, measured
on the paper arm at several configurations; on another arm check with ``frequency_report``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import ModelError

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["ACCURACY", "AccuracyLevel", "accuracy_level"]


@dataclass(frozen=True)
class AccuracyLevel:
    """One accuracy level of the flexible model.

    Attributes:
        name: ``"fast"``, ``"default"`` or ``"fine"``.
        n_segments: rigid segments per flexible link.
        extra_modes: assumed modes per link beyond the URDF's largest ``modes`` (0: the URDF's
            own, link by link).
        tolerance: relative error the first :attr:`frequencies` locked frequencies of the
            paper arm stay within.
        frequencies: how many frequencies :attr:`tolerance` covers.
    """

    name: str
    n_segments: int
    extra_modes: int
    tolerance: float
    frequencies: int

    def modes(self, arm: Arm) -> int | None:
        """Modes per link for ``arm`` (``None``: each link's URDF ``modes``).

        Args:
            arm: the arm.

        Returns:
            The ``modes`` argument of :class:`~mmm.dynamics.FlexibleModel`.
        """
        if self.extra_modes == 0 or not arm.flexible:
            return None
        return max(f.modes for f in arm.flexible) + self.extra_modes


#: the levels, by name
ACCURACY: dict[str, AccuracyLevel] = {
    "fast": AccuracyLevel("fast", 4, 0, 0.04, 3),
    "default": AccuracyLevel("default", 8, 0, 0.01, 3),
    "fine": AccuracyLevel("fine", 20, 1, 0.005, 4),
}


def accuracy_level(name: str) -> AccuracyLevel:
    """The :class:`AccuracyLevel` called ``name``.

    Args:
        name: one of :data:`ACCURACY`.

    Returns:
        The level.

    Raises:
        ModelError: unknown ``name``.
    """
    if name not in ACCURACY:
        raise ModelError(f"accuracy = {name!r}; valid: {list(ACCURACY)}")
    return ACCURACY[name]
