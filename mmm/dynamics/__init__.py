"""Flexible-link dynamics on Pinocchio: segment model, assumed modes, reduced equations of
motion, integrators, deflection measurement, natural frequencies, quasi-static deflection.

:class:`FlexibleModel` is the entry point; :func:`natural_frequencies` the converged
locked-joint modes (:func:`frequency_report`: with per-mode error estimates, optionally about
the static equilibrium under gravity, :func:`static_equilibrium`); :data:`ACCURACY` the
accuracy levels; :func:`measure_deflection` measures ``eps``, ``alpha`` from a modal state.
See docs/dynamics.md.
"""

from .accuracy import ACCURACY, AccuracyLevel, accuracy_level
from .equilibrium import StaticEquilibrium, static_equilibrium
from .frequencies import Frequencies, frequency_report, natural_frequencies
from .measure import (
    DeflectionTrack,
    PlanarMeasure,
    TipDeflection,
    deflection_map,
    measure_deflection,
    measured_deflection,
    planar_tip_map,
    segment_tips,
)
from .model import Energy, FlexibleModel
from .modes import LinkModes, ModeBasis, clamped_modes
from .quasi_static import quasi_static_deflection
from .segments import SegmentLink, SegmentModel, build_segment_model, rotor_inertias
from .stepping import METHODS, Stepper

__all__ = [
    "ACCURACY",
    "METHODS",
    "AccuracyLevel",
    "DeflectionTrack",
    "Energy",
    "FlexibleModel",
    "Frequencies",
    "LinkModes",
    "ModeBasis",
    "PlanarMeasure",
    "SegmentLink",
    "SegmentModel",
    "StaticEquilibrium",
    "Stepper",
    "TipDeflection",
    "accuracy_level",
    "build_segment_model",
    "clamped_modes",
    "deflection_map",
    "frequency_report",
    "measure_deflection",
    "measured_deflection",
    "natural_frequencies",
    "planar_tip_map",
    "quasi_static_deflection",
    "rotor_inertias",
    "segment_tips",
    "static_equilibrium",
]
