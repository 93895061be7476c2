"""The registry of objective evaluators and the rule that picks one for an arm."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import InputError
from .general_evaluator import GeneralEvaluator
from .objective import Evaluator
from .planar_evaluator import PlanarEvaluator
from .pose_evaluator import PoseEvaluator

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["EVALUATORS", "make_evaluator"]

#: name -> evaluator class
EVALUATORS: dict[str, type[Evaluator]] = {
    "planar": PlanarEvaluator,
    "general": GeneralEvaluator,
    "pose": PoseEvaluator,
}


def make_evaluator(arm: Arm, kind: str = "auto", **kwargs: Any) -> Evaluator:
    """The evaluator ``kind`` for ``arm``.

    Args:
        arm: the arm.
        kind: ``"planar"`` (closed form, batched), ``"general"`` (numeric IK, any
            position-task arm), ``"pose"`` (the 6-D pose task, ``task="pose"`` arms) or
            ``"auto"`` (pose for a pose-task arm, else planar whenever the arm allows it).
        **kwargs: further arguments of the evaluator's constructor (the pose evaluator's
            ``q_start`` and ``L``).

    Returns:
        A new :class:`~mmm.planner.objective.Evaluator`.

    Raises:
        InputError: ``kind`` is not one of the names above, a position evaluator for a
            pose-task arm (it would ignore the orientations), ``"pose"`` for a position-task
            arm, or ``"planar"`` for an arm the planar evaluator cannot handle.
    """
    pose = getattr(arm, "task", "position") == "pose"
    if kind == "auto":
        if pose:
            kind = "pose"
        else:
            kind = "planar" if PlanarEvaluator.unsupported(arm) is None else "general"
    if kind not in EVALUATORS:
        raise InputError(f"evaluator = {kind!r}; valid: {['auto', *EVALUATORS]}")
    if pose and kind != "pose":
        raise InputError(
            f"evaluator = {kind!r} for arm {arm.name!r}, which has a pose task: it would ignore "
            "the orientations; valid: 'auto' or 'pose'"
        )
    return EVALUATORS[kind](arm, **kwargs)
