"""Division-point planning of a pose task (docs/pose.md): an exhaustive search per sample.

:func:`plan_pose` is the pose-task counterpart of ``mmm.plan(..., optimizer="grid")``: for every
sample of a path with orientations it evaluates every division point of the sample's coarse
division region (:func:`~mmm.planner.region.division_region`, ``bits`` per coordinate, the
macro's branch bit), solves the 6-D split IK there (:func:`mmm.kinematics.pose.split_ik_pose`,
warm-started from the previous sample) and keeps the candidate of least
``G = a2 Ie - a1 Ic`` (``Ic`` the 6-D compensability, ``Ie`` eq. (33) against the previous
sample; the first sample with ``a2 = 0``).  Per-candidate Pinocchio calls: slow (about 0.7 s
per sample on the boom + UR5).  It is the exhaustive *reference*: :func:`mmm.plan` plans pose
tasks with the batched :class:`~mmm.planner.pose_evaluator.PoseEvaluator` and every optimiser
(``optimizer="grid", refine=False`` with the same ``bits`` finds the same plan).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, UnreachableError
from ..kinematics.pose import pose_compensability, split_ik_pose
from .region import division_region
from .result import Plan

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from ..paths import Path

__all__ = ["PosePlan", "plan_pose"]


@dataclass(frozen=True)
class PosePlan:
    """Result of :func:`plan_pose`.

    Attributes:
        t: sample times (N,), s.
        q: joint vectors (N, n_joints), rad.
        division_points: the chosen division points (N, 3), m.
        compensability: 6-D ``Ic`` per sample (N,).
        energy: ``Ie`` of eq. (33) per sample (N,), rad^2 (0 for the first).
        position_error, orientation_error: planned tip against the path (N,), m and rad.
        candidates: division points evaluated per sample (N,).
    """

    t: np.ndarray
    q: np.ndarray
    division_points: np.ndarray
    compensability: np.ndarray
    energy: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    candidates: np.ndarray

    def to_plan(self, arm: Arm, path: Path) -> Plan:
        """This pose plan as a :class:`~mmm.planner.result.Plan` (branches +1, no optimiser
        history), e.g. for :func:`mmm.simulate`, whose compensation is 6-D for a pose-task
        arm (:func:`mmm.simulation.compensation_maps`).

        Args:
            arm: the arm it was planned for.
            path: the path it was planned on.

        Returns:
            The :class:`~mmm.planner.result.Plan` (strategy ``"full"``).
        """
        n = len(self.q)
        return Plan(
            arm_hash=arm.hash,
            path=path,
            q=self.q.copy(),
            division_points=self.division_points.copy(),
            branches=np.ones((n, 2), dtype=int),
            compensability=self.compensability.copy(),
            energy=self.energy.copy(),
            fitness_history=np.zeros((n, 0)),
            mean_fitness_history=np.zeros((n, 0)),
            settings={"n_macro": arm.n_macro, "optimizer": "plan_pose"},
            joint_names=arm.joint_names,
        )


def plan_pose(
    arm: Arm,
    path: Path,
    a1: float = 1.0,
    a2: float = 1.0,
    lam: float = 2.5,
    bits: int = 2,
    q_start: ArrayLike | None = None,
    L: float | None = None,
) -> PosePlan:
    """Plan a pose path by task space division (module docstring).

    Args:
        arm: an arm with ``task="pose"``.
        path: a 3-D path with orientations (:meth:`mmm.Path.with_orientations`).
        a1: weight of ``Ic``; a2: weight of ``Ie``; lam: the eq. (33) factor.
        bits: division-region bits per coordinate (coarse: 2 gives 4^3 cells).
        q_start: the first sample's seed and reference (n_joints,), rad; default zeros.
        L: orientation scale, m/rad (default :func:`mmm.kinematics.pose.orientation_scale`).

    Returns:
        The :class:`PosePlan`.

    Raises:
        InputError: the arm's task is not ``"pose"``, or the path has no orientations.
        UnreachableError: no candidate of a sample reaches its pose.
    """
    if arm.task != "pose":
        raise InputError(f"arm {arm.name!r} has task={arm.task!r}; plan_pose needs task='pose'")
    if path.orientations is None:
        raise InputError("the path has no orientations: use path.with_orientations(...)")
    prev = arm.neutral() if q_start is None else arm.check_q(q_start, "q_start")
    first = True
    rows: list[tuple[np.ndarray, np.ndarray, float, float, float, float, int]] = []
    for p, R in zip(path.points, path.orientations, strict=True):
        region = division_region(arm, p, bits=bits)
        g = region.all_genomes()
        best: tuple[float, np.ndarray, np.ndarray, float, float, float, float] | None = None
        for pM, br in zip(region.division_points(g), region.branches_of(g), strict=True):
            try:
                s = split_ik_pose(arm, p, R, pM, q_seed=prev, macro_branch=int(br[0]), L=L)
            except UnreachableError:
                continue
            ic = pose_compensability(arm, s.q, L)
            ie = 0.0 if first else arm.energy(s.q, prev, lam)
            G = (0.0 if first else a2 * ie) - a1 * ic
            if best is None or G < best[0]:
                best = (G, s.q, pM, ic, ie, s.position_residual, s.orientation_residual)
        if best is None:
            raise UnreachableError(
                f"pose planning: no division point of the region of {p.tolist()} reaches the "
                "sample's pose",
                point=p,
            )
        _, q, pM, ic, ie, ep, eo = best
        rows.append((q, pM, ic, ie, ep, eo, len(g)))
        prev, first = q, False
    return PosePlan(
        t=path.t.copy(),
        q=np.array([r[0] for r in rows]),
        division_points=np.array([r[1] for r in rows]),
        compensability=np.array([r[2] for r in rows]),
        energy=np.array([r[3] for r in rows]),
        position_error=np.array([r[4] for r in rows]),
        orientation_error=np.array([r[5] for r in rows]),
        candidates=np.array([r[6] for r in rows]),
    )
