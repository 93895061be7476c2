"""Kinematics of macro-micro arms: the :class:`Arm` (the Pinocchio-backed reference), batched
planar and serial chains, closed-form and numeric split inverse kinematics, reach.
"""

from .arm import Arm, Compensation, Jacobians, NewtonMicro
from .compensability import compensability_from_jacobians
from .loading import compose, load
from .numeric_ik import (
    BatchIK,
    SubArmSolutions,
    batch_split_ik,
    self_motion_seeds,
    solve_sub_arm,
    sub_arm_solutions,
)
from .planar import PlanarChain, PlanarPoints
from .reach import Reach, ReachGeometry, Workspace
from .redundant_ik import RedundantIK, is_redundant, solve_redundant
from .serial import BatchKinematics, ChainPoints, SerialChain
from .split_ik import IKSolution, split_ik
from .two_link import TwoLink, solve_two_link

__all__ = [
    "Arm",
    "BatchIK",
    "BatchKinematics",
    "ChainPoints",
    "Compensation",
    "IKSolution",
    "Jacobians",
    "NewtonMicro",
    "PlanarChain",
    "PlanarPoints",
    "Reach",
    "ReachGeometry",
    "RedundantIK",
    "SerialChain",
    "SubArmSolutions",
    "TwoLink",
    "Workspace",
    "batch_split_ik",
    "compensability_from_jacobians",
    "compose",
    "is_redundant",
    "load",
    "self_motion_seeds",
    "solve_redundant",
    "solve_sub_arm",
    "solve_two_link",
    "split_ik",
    "sub_arm_solutions",
]
