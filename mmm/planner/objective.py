"""The planner's objective: minimise ``G = a2 * Ie - a1 * Ic`` (docs/design.md, "Compensability,
energy, objective").

``Ic`` is the compensability of eq. (32) (larger = less micro motion per unit deflection, so it
is rewarded) and ``Ie`` the energy index of eq. (33) against the previous sample's
configuration, with wrapped angle differences (so it is penalised).  The paper prints
``G = a1 Ic + a2 Ie`` but calls for compensability to grow with ``a1``; only the signed form is
consistent with its text and figures.

An :class:`Evaluator` computes ``G`` for a batch of candidates (division point + IK branches);
the registry :data:`mmm.planner.evaluators.EVALUATORS` holds the two implementations:

* :class:`~mmm.planner.planar_evaluator.PlanarEvaluator`, for planar arms whose macro and micro
  are closed-form 2R sub-arms: everything in closed form on complex numbers (the hot path);
* :class:`~mmm.planner.general_evaluator.GeneralEvaluator`, for every other position-task
  arm: batched numeric split IK, then the batched compensability of :attr:`mmm.Arm.batch`;
* :class:`~mmm.planner.pose_evaluator.PoseEvaluator`, for pose-task arms (docs/pose.md): the
  batched 6-D split IK and 6-D compensability; its task points carry the orientation
  (:meth:`Evaluator.task_points`).

Both agree (tests compare them, and both with :meth:`mmm.Arm.compensability` /
:meth:`mmm.Arm.energy`); infeasible candidates (IK failure, joint limits) get ``G = +inf``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from ..paths import Path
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

    @classmethod
    def of_solved(
        cls,
        arm: Arm,
        q: np.ndarray,
        ic: np.ndarray,
        ok: np.ndarray,
        q_prev: np.ndarray | None,
        a1: float,
        a2: float,
        lam: float,
    ) -> Evaluation:
        """``G``, ``Ic``, ``Ie`` of solved candidates: joint vectors ``q`` (n, n_joints) rad,
        their ``Ic`` (n,) and feasibility ``ok`` (n,); ``Ie`` of eq. (33) against ``q_prev``
        (``None``: the first sample, ``Ie = 0``).  ``G = +inf``, ``Ic = Ie = nan`` where not
        ``ok``."""
        ie = np.zeros(len(q))
        if q_prev is not None:
            d = arm.joint_difference(q, q_prev)
            # a row-wise sum, not BLAS: the same bits whatever the batch's memory layout
            ie = lam * np.sum(d * d * arm.weights, axis=-1)
        ie = np.where(ok, ie, np.nan)
        fit = np.where(ok, a2 * np.nan_to_num(ie) - a1 * np.nan_to_num(ic), np.inf)
        return cls(fit, ic, ie)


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
    """Computes the objective for one arm; one instance serves one planning run.

    Conventions of ``G``, ``Ic`` and ``Ie``: docs/design.md, "Compensability, energy,
    objective".
    """

    arm: Arm

    @property
    def point_dim(self) -> int:
        """Numbers per task point ``p`` this evaluator takes: the arm's ``task_dim`` (a pose
        evaluator: 12)."""
        return self.arm.task_dim

    def task_points(self, path: Path) -> np.ndarray:
        """The task points (N, :attr:`point_dim`) of a path, as this evaluator takes them
        (the path's positions; a pose evaluator adds the orientations).

        Args:
            path: the task path.

        Returns:
            The task points, m.
        """
        return path.points

    @abstractmethod
    def __init__(self, arm: Arm) -> None:
        """An evaluator for ``arm``.

        Args:
            arm: the macro-micro arm to plan for.

        Raises:
            InputError: where the evaluator cannot handle ``arm``.
        """

    @abstractmethod
    def previous(self, q_prev: ArrayLike) -> Previous:
        """The :class:`Previous` of a configuration.

        Args:
            q_prev: joint angles (n_joints,), rad.

        Returns:
            The state the energy term of the next sample is measured against.
        """

    @abstractmethod
    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """A callable genomes -> ``G`` over ``region`` (the optimisers' hot path).

        Args:
            region: the task point's discretised division region.
            prev: the previous sample (``None`` for the first: no energy term).
            a1: weight of the compensability ``Ic`` (eq. 32), >= 0.
            a2: weight of the energy index ``Ie`` (eq. 33), >= 0.
            lam: energy scale ``lam`` of ``Ie``, > 0.

        Returns:
            A function mapping genomes (n,) int64 to ``G = a2 Ie - a1 Ic`` (n,) (``+inf``
            where infeasible).
        """

    @abstractmethod
    def evaluate_points(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        prev: Previous | None,
        a1: float,
        a2: float,
        lam: float,
    ) -> Evaluation:
        """Objective terms at arbitrary division points and IK branches.

        Args:
            p: task point (task_dim,), m.
            points: division points (n, task_dim), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            prev: the previous sample (``None``: no energy term, ``Ie = 0``).
            a1: weight of ``Ic`` (eq. 32).
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            ``G``, ``Ic`` and ``Ie`` (each (n,)).
        """

    @abstractmethod
    def commit(
        self, p: ArrayLike, point: ArrayLike, branch: ArrayLike, prev: Previous | None
    ) -> Previous:
        """Accept ``point``/``branch`` as the plan at task point ``p``: the next sample's
        :class:`Previous` (with ``q`` when this evaluator solved it).

        Args:
            p: task point (task_dim,), m.
            point: the chosen division point (task_dim,), m.
            branch: the chosen IK branches (2,) (macro, micro), each +1 or -1.
            prev: the previous sample's :class:`Previous` (``None`` for the first sample).

        Returns:
            The :class:`Previous` of the committed candidate.
        """

    @abstractmethod
    def configurations(
        self, points: ArrayLike, division_points: ArrayLike, branches: ArrayLike
    ) -> np.ndarray:
        """Joint trajectory of committed candidates, for samples whose ``q`` was not solved
        during planning.

        Args:
            points: task points (N, task_dim), m.
            division_points: division points (N, task_dim), m.
            branches: IK branches (N, 2) (macro, micro), each +1 or -1.

        Returns:
            Joint angles (N, n_joints), rad.
        """

    def candidates(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        seed: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Configurations and compensabilities of arbitrary candidates, without raising on
        infeasible ones (the whole-path optimiser's batch primitive, :mod:`.whole_path`).

        Unlike :meth:`evaluate_points` every row may have its own task point, and the energy
        term is left to the caller (it needs the neighbouring samples' configurations).

        Args:
            p: task point(s), (task_dim,) or one per row (n, task_dim), m.
            points: division points (n, task_dim), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            seed: joint vector(s) (n_joints,) or (n, n_joints), rad, that seed a numeric IK
                and pick, among several solutions of a branch, the one closest to it (eq. 33
                metric); ``None``: a cold start.  A closed-form evaluator ignores it.

        Returns:
            ``(q, ic, ok)``: joint angles (n, n_joints) rad, ``Ic`` of eq. (32) (n,) and
            feasibility (n,) bool (both sub-arms reach, IK converged); ``q`` and ``ic`` are
            ``nan`` where not ``ok``.

        Raises:
            InputError: this evaluator does not provide candidates, or malformed arguments.
        """
        raise InputError(f"{type(self).__name__} does not provide candidates()")
