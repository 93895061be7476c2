"""The planner's objective (docs/design.md, "The objective"): minimise ``G = a2 * Ie - a1 * Ic``.

``Ic`` is the compensability of eq. (32) (larger = less micro motion per unit deflection, so it
is rewarded) and ``Ie`` the energy index of eq. (33) against the previous sample's
configuration, with wrapped angle differences (so it is penalised).  The paper prints
``G = a1 Ic + a2 Ie`` but calls for compensability to grow with ``a1``; only the signed form is
consistent with its text and figures.

An :class:`Evaluator` computes ``G`` for a batch of candidates (division point + IK branches);
the registry :data:`mmm.planner.evaluators.EVALUATORS` holds the two implementations:

* :class:`~mmm.planner.planar_evaluator.PlanarEvaluator`, for planar arms whose macro and micro
  are closed-form 2R sub-arms: everything in closed form on complex numbers (the hot path);
* :class:`~mmm.planner.general_evaluator.GeneralEvaluator`, for every other arm: batched
  numeric split IK, then the batched compensability of :attr:`mmm.Arm.batch`.

Both agree (tests compare them, and both with :meth:`mmm.Arm.compensability` /
:meth:`mmm.Arm.energy`); infeasible candidates (IK failure, joint limits) get ``G = +inf``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..kinematics import Arm
    from .region import Region

__all__ = ["Evaluation", "Evaluator", "Fitness", "Previous"]

#: a batch of genomes (n,) int64 -> objective G (n,)
Fitness = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Evaluation:
    """Objective terms for a batch of n candidates.

    Attributes:
        fitness: ``G = a2 Ie - a1 Ic`` (n,) (``+inf`` where infeasible).
        compensability: ``Ic`` (n,).
        energy: ``Ie`` including ``lam`` (n,), rad^2.
    """

    fitness: np.ndarray
    compensability: np.ndarray
    energy: np.ndarray


@dataclass(frozen=True)
class Previous:
    """The previous sample's state, for the energy term of the next sample.

    Attributes:
        q: its configuration (n_joints,) rad, or ``None`` where the evaluator did not need to
            solve it (the planar evaluator solves the whole path at the end).
        cache: evaluator-specific precomputation.
    """

    q: np.ndarray | None
    cache: Any = None


class Evaluator(ABC):
    """Computes the objective for one arm; one instance serves one planning run."""

    arm: Arm

    @abstractmethod
    def previous(self, q_prev) -> Previous:
        """The :class:`Previous` of a configuration ``q_prev`` (n_joints,) rad."""

    @abstractmethod
    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """A callable genomes -> ``G`` over ``region`` (the optimisers' hot path)."""

    @abstractmethod
    def evaluate_points(
        self, p, points, branches, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Evaluation:
        """Objective terms at arbitrary division points (n, task_dim) m and branches (n, 2)."""

    @abstractmethod
    def commit(self, p, point, branch, prev: Previous | None) -> Previous:
        """Accept ``point``/``branch`` as the plan at task point ``p``: the next sample's
        :class:`Previous` (with ``q`` when this evaluator solved it)."""

    @abstractmethod
    def configurations(self, points, division_points, branches) -> np.ndarray:
        """Joint trajectory (N, n_joints) rad of committed candidates (task points and
        division points (N, task_dim) m, branches (N, 2)), for samples whose ``q`` was not
        solved during planning."""
