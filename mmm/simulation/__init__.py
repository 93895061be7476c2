"""Closed-loop simulation of a plan on the flexible arm: :func:`simulate` (one call),
:class:`Simulator` (one run), the control laws, and the :class:`Simulation` result."""

from .control import (
    ComputedTorque,
    ControlLaw,
    FoldedCompensation,
    Gains,
    IteratedCompensation,
    OneStepCompensation,
    PlanTracking,
    compensation_maps,
    default_gains,
    default_rotor_inertia,
    rigid_configuration,
)
from .disturbance import Disturbance, sinusoid
from .reference import Reference
from .result import Simulation
from .simulator import EXTEND, INTEGRATORS, STRATEGIES, SimulationOptions, Simulator, simulate

__all__ = [
    "EXTEND",
    "INTEGRATORS",
    "STRATEGIES",
    "ComputedTorque",
    "ControlLaw",
    "Disturbance",
    "FoldedCompensation",
    "Gains",
    "IteratedCompensation",
    "OneStepCompensation",
    "PlanTracking",
    "Reference",
    "Simulation",
    "SimulationOptions",
    "Simulator",
    "compensation_maps",
    "default_gains",
    "default_rotor_inertia",
    "rigid_configuration",
    "simulate",
    "sinusoid",
]
