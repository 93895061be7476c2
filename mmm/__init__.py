"""mmm: flexible macro-micro manipulators on Pinocchio.

Load an annotated URDF (:func:`load`), compensate measured deflections with the micro arm
(:meth:`Arm.compensate`), measure compensability (:meth:`Arm.compensability`, eq. 32) and solve
the split inverse kinematics of task space division (:func:`split_ik`, eqs. 14-20).
"""

from . import paths
from .annotations import NAMESPACE, Annotations, ArmSpec, FlexibleSpec, JointSpec
from .arm import Arm, Compensation, FlexibleLink, InputError, Jacobians, JointInfo
from .compose import ComposeError, compose
from .dynamics import FlexibleModel, natural_frequencies
from .errors import (
    AnnotationError,
    ArmMismatchError,
    MissingFileError,
    MmmError,
    SingularityWarning,
    UnreachableError,
)
from .ik import IKSolution, Reach, reach, split_ik
from .load import UrdfError, example_robot_data_dir, load
from .paths import Path
from .plan import Plan
from .planner import plan, plan_baseline
from .simulation import Simulation, simulate
from .view import View, view

__version__ = "0.1.0"

__all__ = [
    "NAMESPACE",
    "AnnotationError",
    "Annotations",
    "Arm",
    "ArmMismatchError",
    "ArmSpec",
    "Compensation",
    "ComposeError",
    "FlexibleLink",
    "FlexibleModel",
    "FlexibleSpec",
    "IKSolution",
    "InputError",
    "Jacobians",
    "JointInfo",
    "JointSpec",
    "MissingFileError",
    "MmmError",
    "Path",
    "Plan",
    "Reach",
    "Simulation",
    "SingularityWarning",
    "UnreachableError",
    "UrdfError",
    "View",
    "__version__",
    "compose",
    "example_robot_data_dir",
    "load",
    "natural_frequencies",
    "paths",
    "plan",
    "plan_baseline",
    "reach",
    "simulate",
    "split_ik",
    "view",
]
