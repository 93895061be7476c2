"""Closed-loop simulation of a plan on the flexible arm: :func:`simulate` (one call),
:class:`Simulator` (one run), the control laws, and the :class:`Simulation` result."""

from .compensation import EndpointCompensation, locked_modes, modal_filters, modal_projector
from .control import (
    CompensationMaps,
    ComputedTorque,
    ControlLaw,
    FoldedCompensation,
    Gains,
    OneStepCompensation,
    PlanTracking,
    SaturatedCompensation,
    compensation_maps,
    default_gains,
    default_rotor_inertia,
    rigid_configuration,
)
from .disturbance import Disturbance, sinusoid
from .pose_tracking import PoseTracking, pose_tracking
from .reference import Reference
from .result import Simulation
from .simulator import EXTEND, INTEGRATORS, STRATEGIES, SimulationOptions, Simulator, simulate
from .stability import ModeSelection, loop_growth, select_modes

__all__ = [
    "EXTEND",
    "INTEGRATORS",
    "STRATEGIES",
    "CompensationMaps",
    "ComputedTorque",
    "ControlLaw",
    "Disturbance",
    "EndpointCompensation",
    "FoldedCompensation",
    "Gains",
    "ModeSelection",
    "OneStepCompensation",
    "PlanTracking",
    "PoseTracking",
    "Reference",
    "SaturatedCompensation",
    "Simulation",
    "SimulationOptions",
    "Simulator",
    "compensation_maps",
    "default_gains",
    "default_rotor_inertia",
    "locked_modes",
    "loop_growth",
    "modal_filters",
    "modal_projector",
    "pose_tracking",
    "rigid_configuration",
    "select_modes",
    "simulate",
    "sinusoid",
]
