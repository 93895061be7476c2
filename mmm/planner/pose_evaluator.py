"""The objective of a pose-task arm (``task="pose"``, docs/pose.md) for the batched planners.

**Task points carry the orientation.**  A pose evaluator's task point is one row of 12
numbers, ``[x, y, z, R00, R01, ..., R22]``: the tip position (m) then the row-major rotation
matrix (world from tip) of the sample (:func:`mmm.kinematics.pose_batch.pose_points`;
:meth:`PoseEvaluator.task_points` builds them from a path with orientations).  Everything
that only routes task points (the GA, grid and DE steps, :func:`mmm.plan`'s sample loop, the
whole-path optimiser :func:`~mmm.planner.whole_path.optimize_path`) passes them through
unchanged; the geometry stays 3-D: :func:`~mmm.planner.region.division_region` builds the
region from the position (the first three numbers) and keeps the whole point as
:attr:`~mmm.planner.region.Region.task_point`, and division points are 3-D.  Position-task
evaluators and their code paths are untouched (their task point is the region's point).

Per candidate (division point ``p_M``, macro branch): the macro's IK to ``p_M`` (closed form
for a yaw-pitch-pitch macro), the micro's 6-D IK warm-started from the seed (the previous
sample's configuration, or ``q_start`` for the first sample), the micro's seed set where the
warm start misses; then the 6-D compensability with the orientation scale ``L``
(:func:`mmm.kinematics.pose.pose_compensability`) and the energy of eq. (33): the same values
as :func:`mmm.kinematics.pose.split_ik_pose` + ``pose_compensability`` + :meth:`mmm.Arm.energy`
per candidate (:func:`mmm.kinematics.pose_batch.batch_split_ik_pose`, all candidates of a call
in one batch).  Solved candidates are memoised (the GA re-evaluates genomes; the whole-path
optimiser re-solves the GA's final populations), so no candidate is solved twice from the same
seed.  Infeasible candidates get ``G = +inf``.

:func:`mmm.planner.plan_pose` stays the exhaustive per-candidate reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, InternalError, UnreachableError
from ..kinematics.pose import orientation_scale
from ..kinematics.pose_batch import (
    POSE_POINT_DIM,
    batch_pose_compensability,
    batch_split_ik_pose,
    pose_points,
    unpack_pose_points,
)
from .objective import Evaluation, Evaluator, Fitness, Previous

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from ..paths import Path
    from .region import Region

__all__ = ["PoseEvaluator"]

#: memoised candidates kept before the memo is cleared
_MEMO_LIMIT = 200_000


class PoseEvaluator(Evaluator):
    """Objective of a pose-task arm: batched 6-D split IK and 6-D compensability (module
    docstring).

    Args:
        arm: an arm with ``task="pose"`` (a spatial arm, 6-joint micro).
        q_start: the first sample's seed and reference (n_joints,), rad; default the neutral
            configuration.
        L: orientation scale of the 6-D normalisation, m/rad (default
            :func:`mmm.kinematics.pose.orientation_scale`).

    Raises:
        InputError: the arm's task is not ``"pose"``, or a malformed ``q_start`` or ``L``.
    """

    def __init__(self, arm: Arm, q_start: ArrayLike | None = None, L: float | None = None) -> None:
        why = self.unsupported(arm)
        if why is not None:
            raise InputError(why)
        self.arm = arm
        L = orientation_scale(arm) if L is None else L
        if isinstance(L, bool) or not isinstance(L, int | float | np.floating):
            raise InputError(f"orientation scale L = {L!r}; expected a positive number (m/rad)")
        if not (np.isfinite(L) and L > 0):
            raise InputError(f"orientation scale L = {L!r}; expected a positive number (m/rad)")
        #: orientation scale of the normalisation, m/rad
        self.L = float(L)
        #: the first sample's seed and reference (n_joints,), rad
        self.q_start = arm.neutral() if q_start is None else arm.check_q(q_start, "q_start")
        self._memo: dict[bytes, tuple[np.ndarray, float, bool]] = {}

    #: largest region (legal genomes) solved whole on the first fitness call; larger ones are
    #: solved genome by genome as the optimiser asks (each once)
    TABLE_LIMIT = 4096

    @staticmethod
    def unsupported(arm: Arm) -> str | None:
        """Why this evaluator cannot handle ``arm`` (``None`` when it can).

        Args:
            arm: the arm.

        Returns:
            A message, or ``None``.
        """
        if getattr(arm, "task", "position") != "pose":
            return (
                f"arm {arm.name!r} has task={getattr(arm, 'task', 'position')!r}; the pose "
                "evaluator needs task='pose' (docs/pose.md)"
            )
        return None

    @property
    def point_dim(self) -> int:
        """12: position (m) then the row-major rotation matrix."""
        return POSE_POINT_DIM

    def task_points(self, path: Path) -> np.ndarray:
        """Pose task points (N, 12) of a path with orientations (module docstring).

        Args:
            path: the task path (:meth:`mmm.Path.with_orientations`).

        Returns:
            Rows ``[x, y, z, R.ravel()]``.

        Raises:
            InputError: the path has no orientations.
        """
        if path.orientations is None:
            raise InputError(
                f"arm {self.arm.name!r} has a pose task: the path needs a tip orientation per "
                "sample (path.with_orientations(R) with rotation matrices or (x, y, z, w) "
                "quaternions; mmm plan --orientation QX QY QZ QW)"
            )
        return pose_points(path.points, path.orientations)

    # ------------------------------------------------------------------ the batched solve
    def _rows(self, p: ArrayLike, n: int) -> np.ndarray:
        P = np.asarray(p, dtype=float)
        if P.shape not in ((POSE_POINT_DIM,), (n, POSE_POINT_DIM)):
            raise InputError(
                f"p has shape {P.shape}; expected (12,) or ({n}, 12): a pose task point "
                "(position m, then the row-major rotation matrix; PoseEvaluator.task_points)"
            )
        return np.broadcast_to(P, (n, POSE_POINT_DIM))

    def _solve(
        self, P: np.ndarray, pts: np.ndarray, brs: np.ndarray, seeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q (n, nq), Ic (n,), ok (n,)) of rows; ``nan`` where not ok; memoised per row."""
        n, nq = len(pts), self.arm.n_joints
        q = np.full((n, nq), np.nan)
        ic = np.full(n, np.nan)
        ok = np.zeros(n, dtype=bool)
        if n == 0:
            return q, ic, ok
        key_rows = np.concatenate([P, pts, brs[:, :1].astype(float), seeds], axis=1)
        keys = [r.tobytes() for r in key_rows]
        todo: list[int] = []
        first: dict[bytes, int] = {}
        dup: list[tuple[int, int]] = []
        for i, k in enumerate(keys):
            hit = self._memo.get(k)
            if hit is not None:
                q[i], ic[i], ok[i] = hit
            elif k in first:
                dup.append((i, first[k]))
            else:
                first[k] = i
                todo.append(i)
        if todo:
            t = np.array(todo)
            p3, R = unpack_pose_points(P[t])
            qt, okt = batch_split_ik_pose(self.arm, p3, R, pts[t], seeds[t], brs[t, 0], L=self.L)
            ict = np.full(len(t), np.nan)
            if okt.any():
                ict[okt] = batch_pose_compensability(self.arm, qt[okt], self.L)
            okt &= np.isfinite(ict)
            qt[~okt], ict[~okt] = np.nan, np.nan
            q[t], ic[t], ok[t] = qt, ict, okt
            if len(self._memo) + len(t) > _MEMO_LIMIT:
                self._memo.clear()
            for j, i in enumerate(todo):
                self._memo[keys[i]] = (qt[j], float(ict[j]), bool(okt[j]))
        for i, j in dup:
            q[i], ic[i], ok[i] = q[j], ic[j], ok[j]
        return q, ic, ok

    def _seed(self, prev: Previous | None) -> np.ndarray:
        if prev is None:
            return self.q_start
        if prev.q is None:
            raise InternalError("PoseEvaluator got a previous sample without its configuration")
        return prev.q

    # ------------------------------------------------------------------ the protocol
    def previous(self, q_prev: ArrayLike) -> Previous:
        """The :class:`Previous` of a configuration (its checked joint vector).

        Args:
            q_prev: joint angles (n_joints,), rad.

        Returns:
            ``Previous(q_prev)``.
        """
        return Previous(self.arm.check_q(q_prev, "q_prev"))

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
        """Objective terms at division points of one pose task point.

        Args:
            p: pose task point (12,) (module docstring).
            points: division points (n, 3), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1 (micro ignored).
            prev: the previous sample (``None``: no energy term; the IK seeded by
                ``q_start``).
            a1: weight of the 6-D ``Ic``.
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            ``G = a2 Ie - a1 Ic`` (``+inf`` where infeasible), ``Ic`` and ``Ie`` (lam
            included, rad^2; both ``nan`` where infeasible), each (n,).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        br = np.atleast_2d(np.asarray(branches))
        n = len(pts)
        seed = np.broadcast_to(self._seed(prev), (n, self.arm.n_joints))
        q, ic, ok = self._solve(self._rows(p, n), pts, br, seed)
        q_prev = None if prev is None else self._seed(prev)
        return Evaluation.of_solved(self.arm, q, ic, ok, q_prev, a1, a2, lam)

    def solve(
        self, p: ArrayLike, point: ArrayLike, branch: ArrayLike, prev: Previous | None
    ) -> np.ndarray:
        """The configuration the objective was evaluated at.

        Args:
            p: pose task point (12,).
            point: division point (3,), m.
            branch: IK branches (2,) (macro, micro).
            prev: the previous sample (``None``: seeded by ``q_start``).

        Returns:
            Joint angles (n_joints,), rad.

        Raises:
            UnreachableError: the candidate is infeasible.
        """
        br = np.asarray(branch).reshape(1, 2)
        seed = self._seed(prev)
        q, _, ok = self._solve(
            self._rows(p, 1), np.asarray(point, dtype=float).reshape(1, 3), br, seed[None]
        )
        if ok[0]:
            return q[0]
        p3, R = unpack_pose_points(np.asarray(p, dtype=float))
        raise UnreachableError(
            f"pose IK: no configuration puts the division point on {np.asarray(point).tolist()} "
            f"(macro branch {int(br[0, 0])}) and the tip on position {p3.tolist()} with "
            f"orientation {R.tolist()} within the joint limits",
            point=p3,
        )

    def commit(
        self, p: ArrayLike, point: ArrayLike, branch: ArrayLike, prev: Previous | None
    ) -> Previous:
        """Solve the chosen candidate (:meth:`solve`) and return its :class:`Previous`.

        Args:
            p: pose task point (12,).
            point: the chosen division point (3,), m.
            branch: its IK branches (2,).
            prev: the previous sample (``None`` for the first).

        Returns:
            The :class:`Previous` of the solved configuration.
        """
        return self.previous(self.solve(p, point, branch, prev))

    def configurations(
        self, points: ArrayLike, division_points: ArrayLike, branches: ArrayLike
    ) -> np.ndarray:
        """Joint trajectory by :meth:`solve`, each sample seeded with the one before.

        Args:
            points: pose task points (N, 12).
            division_points: division points (N, 3), m.
            branches: IK branches (N, 2).

        Returns:
            Joint angles (N, n_joints), rad.
        """
        P, PM, BR = np.asarray(points), np.asarray(division_points), np.asarray(branches)
        out = np.empty((len(P), self.arm.n_joints))
        prev = None
        for i, (p, pM, br) in enumerate(zip(P, PM, BR, strict=True)):
            out[i] = self.solve(p, pM, br, prev)
            prev = self.previous(out[i])
        return out

    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """A callable genomes -> ``G`` over ``region`` (its :attr:`~mmm.planner.region.\
Region.task_point` the pose task point), each genome solved once: the whole region in one
        batch when it has at most :attr:`TABLE_LIMIT` legal genomes, else a lazily filled table.

        Args:
            region: the division region of a pose task point.
            prev: the previous sample (``None`` for the first: no energy term).
            a1: weight of ``Ic``.
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            A function mapping genomes (n,) int64 to ``G`` (n,) (``+inf`` where infeasible).

        Raises:
            InputError: the region was not built from a pose task point.
        """
        if region.task_point is None:
            raise InputError(
                "the region has no pose task point: build it with division_region(arm, p) "
                "from a pose task point (12,) (PoseEvaluator.task_points)"
            )
        p = region.task_point
        a2 = a2 if prev is not None else 0.0
        table: dict[int, float] = {}
        g_all = region.all_genomes()
        if len(g_all) <= self.TABLE_LIMIT:  # the whole region in one batch (the GA visits most)
            ev = self.evaluate_points(
                p, region.division_points(g_all), region.branches_of(g_all), prev, a1, a2, lam
            )
            table.update(zip(g_all.tolist(), ev.fitness.tolist(), strict=True))

        def fitness(genomes: np.ndarray) -> np.ndarray:
            g = np.asarray(genomes)
            uniq, inv = np.unique(g, return_inverse=True)
            new = np.array([int(x) for x in uniq if int(x) not in table], dtype=np.int64)
            if new.size:
                ev = self.evaluate_points(
                    p, region.division_points(new), region.branches_of(new), prev, a1, a2, lam
                )
                table.update(zip(new.tolist(), ev.fitness.tolist(), strict=True))
            vals = np.array([table[int(x)] for x in uniq])
            return vals[inv].reshape(g.shape)

        return fitness

    def candidates(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        seed: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Configurations and 6-D ``Ic`` of arbitrary candidates, one pose task point per row
        allowed (see :meth:`~mmm.planner.objective.Evaluator.candidates`).

        Args:
            p: pose task point(s), (12,) or (n, 12).
            points: division points (n, 3), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            seed: joint vector(s) (n_joints,) or (n, n_joints), rad; ``None``: ``q_start``.

        Returns:
            ``(q, ic, ok)``: joint angles (n, n_joints) rad, 6-D ``Ic`` (n,) and feasibility
            (n,) bool; ``q`` and ``ic`` are ``nan`` where not ``ok``.

        Raises:
            InputError: arrays of the wrong shape.
        """
        arm = self.arm
        pts = np.asarray(points, dtype=float)
        br = np.asarray(branches)
        n = len(pts) if pts.ndim == 2 else -1
        if pts.ndim != 2 or pts.shape[1] != 3 or br.shape != (n, 2):
            raise InputError(
                f"points {pts.shape} and branches {br.shape}: expected (n, 3) and (n, 2)"
            )
        P = self._rows(p, n)
        q_seed = self.q_start if seed is None else np.asarray(seed, dtype=float)
        if q_seed.shape not in ((arm.n_joints,), (n, arm.n_joints)):
            raise InputError(
                f"seed has shape {q_seed.shape}; expected ({arm.n_joints},) or "
                f"({n}, {arm.n_joints})"
            )
        return self._solve(P, pts, br, np.broadcast_to(q_seed, (n, arm.n_joints)))
