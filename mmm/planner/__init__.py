"""Trajectory planning by task space division (paper sections 2-3).

:func:`plan` chooses, for every sample of a path, the division point ``p_M`` and the IK
branches that minimise ``G = a2 * Ie - a1 * Ic`` (the first sample with ``a1 = 1, a2 = 0``),
then solves the split IK; :func:`plan_baseline` gives the two comparison strategies of the
paper's Fig. 5; :class:`Plan` is the result and its files.  See docs/planning.md.
"""

from .evaluators import EVALUATORS, make_evaluator
from .ga import GAOptions, GAResult, run_ga
from .general_evaluator import GeneralEvaluator
from .objective import Evaluation, Evaluator, Previous
from .optimizers import OPTIMIZERS, StepResult
from .planar_evaluator import PlanarEvaluator
from .planning import plan, plan_baseline
from .pose_evaluator import PoseEvaluator
from .pose_planning import PosePlan, plan_pose
from .region import Region, division_region
from .result import Plan

__all__ = [
    "EVALUATORS",
    "OPTIMIZERS",
    "Evaluation",
    "Evaluator",
    "GAOptions",
    "GAResult",
    "GeneralEvaluator",
    "Plan",
    "PlanarEvaluator",
    "PoseEvaluator",
    "PosePlan",
    "Previous",
    "Region",
    "StepResult",
    "division_region",
    "make_evaluator",
    "plan",
    "plan_baseline",
    "plan_pose",
    "run_ga",
]
