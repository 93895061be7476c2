"""The registry of objective evaluators and the rule that picks one for an arm."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import InputError
from .general_evaluator import GeneralEvaluator
from .objective import Evaluator
from .planar_evaluator import PlanarEvaluator

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["EVALUATORS", "make_evaluator"]

#: name -> evaluator class
EVALUATORS: dict[str, type[Evaluator]] = {"planar": PlanarEvaluator, "general": GeneralEvaluator}


def make_evaluator(arm: Arm, kind: str = "auto") -> Evaluator:
    """The evaluator ``kind`` for ``arm``.

    Args:
        arm: the arm.
        kind: ``"planar"`` (closed form, batched), ``"general"`` (numeric IK, any arm) or
            ``"auto"`` (planar whenever the arm allows it).

    Returns:
        A new :class:`~mmm.planner.objective.Evaluator`.

    Raises:
        InputError: ``kind`` is not one of the names above, or ``"planar"`` for an arm the
            planar evaluator cannot handle.
    """
    if kind == "auto":
        kind = "planar" if PlanarEvaluator.unsupported(arm) is None else "general"
    if kind not in EVALUATORS:
        raise InputError(f"evaluator = {kind!r}; valid: {['auto', *EVALUATORS]}")
    return EVALUATORS[kind](arm)
