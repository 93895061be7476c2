"""Flexible-link dynamics on Pinocchio: segment model, assumed modes, reduced equations of motion.

:class:`FlexibleModel` is the entry point; :func:`natural_frequencies` the locked-joint modes;
:func:`deflection` measures ``eps``, ``alpha`` from a modal state.  See docs/dynamics.md.
"""

from .frequencies import natural_frequencies
from .measure import Deflection, deflection, deflection_map
from .model import Energy, FlexibleModel, ModelError
from .modes import LinkModes, ModeBasis, ModesError, clamped_modes
from .segments import SegmentModel, SegmentModelError, build_segment_model
from .stepping import Stepper

__all__ = [
    "Deflection",
    "Energy",
    "FlexibleModel",
    "LinkModes",
    "ModeBasis",
    "ModelError",
    "ModesError",
    "SegmentModel",
    "SegmentModelError",
    "Stepper",
    "build_segment_model",
    "clamped_modes",
    "deflection",
    "deflection_map",
    "natural_frequencies",
]
