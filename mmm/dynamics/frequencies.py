"""``natural_frequencies(arm, q)``: flexural modes of the whole arm with every joint locked."""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

from .model import FlexibleModel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm

__all__ = ["natural_frequencies"]

# flexible models per arm and segment count (a weak key: the cache lives as long as the arm)
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def natural_frequencies(arm: Arm, q: ArrayLike, n_segments: int = 20) -> np.ndarray:
    """Natural frequencies (rad/s, ascending) of ``arm`` at joint angles ``q`` (rad), all joints
    locked: one per assumed mode, from the :class:`~mmm.dynamics.FlexibleModel` with
    ``n_segments`` segments per link (cached per arm).  Divide by ``2 pi`` for Hz.

    Args:
        arm: the arm.
        q: joint angles (n_joints,), rad.
        n_segments: rigid segments per flexible link of the model.

    Returns:
        Frequencies (n_modes,), rad/s, ascending (empty for a rigid arm).

    Raises:
        InputError: ``q`` is not a valid joint vector.
        SegmentModelError: ``n_segments`` is not an integer >= 1.
        ModesError: a link has more modes than segments.
    """
    models = _CACHE.setdefault(arm, {})
    if n_segments not in models:
        models[n_segments] = FlexibleModel(arm, n_segments=n_segments)
    return models[n_segments].natural_frequencies(q)
