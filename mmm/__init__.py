"""mmm: flexible macro-micro manipulators on Pinocchio.

Load an annotated URDF (:func:`load`), compensate measured deflections with the micro arm
(:meth:`Arm.compensate`), measure compensability (:meth:`Arm.compensability`, eq. 32), plan a
path by task space division (:func:`plan`, eqs. 14-34), run it through the flexible dynamics
(:func:`simulate`) and look at it in the browser (:func:`view`).  The layers, bottom up:
description -> kinematics -> {planner, dynamics} -> simulation -> viewer -> {reproduce, study} -> cli;
see README's "Architecture" section.  Library messages go to the ``mmm`` logger (at level info:
no output unless the application configures logging; the ``mmm`` command does, ``--verbose``).
"""

from . import paths
from ._version import __version__
from .description import (
    NAMESPACE,
    Annotations,
    ArmDescription,
    ArmSpec,
    FlexibleLink,
    FlexibleSpec,
    JointInfo,
    JointSpec,
    bundled,
    describe,
    example_robot_data_dir,
)
from .dynamics import FlexibleModel, Frequencies, frequency_report, natural_frequencies
from .errors import (
    AnnotationError,
    ArmMismatchError,
    BrowserError,
    CompensationWarning,
    ComposeError,
    InputError,
    IntegratorWarning,
    InternalError,
    LimitError,
    MissingFileError,
    MmmError,
    ModelError,
    ModesError,
    OutputError,
    PathError,
    PlanFileError,
    SegmentModelError,
    SimulationError,
    SimulationFileError,
    SingularityWarning,
    UnreachableError,
    UrdfError,
    ValidityWarning,
)
from .kinematics import (
    Arm,
    Compensation,
    IKSolution,
    Jacobians,
    Reach,
    Workspace,
    compose,
    load,
    split_ik,
)
from .paths import Path
from .planner import Plan, plan, plan_baseline
from .progress import Progress
from .simulation import Simulation, SimulationOptions, Simulator, simulate
from .study import SweepResult, SweepSpec, sweep
from .viewer import View, view

__all__ = [
    "NAMESPACE",
    "AnnotationError",
    "Annotations",
    "Arm",
    "ArmDescription",
    "ArmMismatchError",
    "ArmSpec",
    "BrowserError",
    "Compensation",
    "CompensationWarning",
    "ComposeError",
    "FlexibleLink",
    "FlexibleModel",
    "FlexibleSpec",
    "Frequencies",
    "IKSolution",
    "InputError",
    "IntegratorWarning",
    "InternalError",
    "Jacobians",
    "JointInfo",
    "JointSpec",
    "LimitError",
    "MissingFileError",
    "MmmError",
    "ModelError",
    "ModesError",
    "OutputError",
    "Path",
    "PathError",
    "Plan",
    "PlanFileError",
    "Progress",
    "Reach",
    "SegmentModelError",
    "Simulation",
    "SimulationError",
    "SimulationFileError",
    "SimulationOptions",
    "Simulator",
    "SingularityWarning",
    "SweepResult",
    "SweepSpec",
    "UnreachableError",
    "UrdfError",
    "ValidityWarning",
    "View",
    "Workspace",
    "__version__",
    "bundled",
    "compose",
    "describe",
    "example_robot_data_dir",
    "frequency_report",
    "load",
    "natural_frequencies",
    "paths",
    "plan",
    "plan_baseline",
    "simulate",
    "split_ik",
    "sweep",
    "view",
]
