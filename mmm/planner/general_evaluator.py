"""The objective for any arm: batched numeric split IK, then batched compensability."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, InternalError
from ..kinematics import BatchIK, batch_split_ik, self_motion_seeds
from ..kinematics.ypp_ik import ypp_structure
from ..kinematics.ypp_split import ClosedFormSplit
from .objective import Evaluation, Evaluator, Fitness, Previous

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm
    from .region import Region

__all__ = ["GeneralEvaluator"]


def _q_of(prev: Previous) -> np.ndarray:
    """The configuration of a :class:`Previous` made by :meth:`GeneralEvaluator.previous`."""
    if prev.q is None:
        raise InternalError("GeneralEvaluator got a previous sample without its configuration")
    return prev.q


class GeneralEvaluator(Evaluator):
    """Objective through the Pinocchio-backed :class:`~mmm.Arm` (any arm).

    Batched numeric split IK (:func:`mmm.kinematics.batch_split_ik`, seeded with the previous
    configuration; for the first sample, which has none, with the ``"coarse"`` seed grid), then
    one batched compensability call (:attr:`mmm.Arm.batch`) and the eq. (33) energy with
    wrapped differences.

    An arm with a redundant sub-arm (docs/redundancy.md): every sample's self-motion is the
    one closest to the previous configuration, except on the cold first sample, where it is
    free: there each candidate is solved from every row of
    :func:`~mmm.kinematics.self_motion_seeds` and the solution of largest ``Ic`` is kept
    (:attr:`self_motion_seeds`).
    """

    def __init__(self, arm: Arm) -> None:
        """The numeric evaluator of ``arm``.

        Args:
            arm: any macro-micro arm.
        """
        self.arm = arm
        #: both sub-arms have a closed-form IK (:mod:`mmm.kinematics.ypp_ik`)
        self.closed_form = all(ypp_structure(arm, w) is not None for w in ("macro", "micro"))
        #: the fused closed-form IK + ``Ic`` (:mod:`mmm.kinematics.ypp_split`), or ``None``
        self.fused = ClosedFormSplit.of(arm) if self.closed_form else None
        #: seeds of the first sample's self-motion search ((1, n_joints) without redundancy)
        self.self_motion_seeds = self_motion_seeds(arm)

    #: largest region (2^genome_bits genomes) evaluated whole when the IK is in closed form
    TABLE_LIMIT = 1 << 16

    def previous(self, q_prev: ArrayLike) -> Previous:
        """The :class:`Previous` of a configuration (its checked joint vector).

        Args:
            q_prev: joint angles (n_joints,), rad.

        Returns:
            ``Previous(q_prev)``.

        Raises:
            InputError: ``q_prev`` is not a valid joint vector of the arm.
        """
        return Previous(self.arm.check_q(q_prev, "q_prev"))

    def _ik(
        self, p: ArrayLike, points: np.ndarray, branches: np.ndarray, prev: Previous | None
    ) -> BatchIK:
        if prev is None and len(self.self_motion_seeds) > 1:
            return self._self_motion_search(
                np.repeat(np.asarray(p)[None], len(points), 0), points, branches
            )
        seed = _q_of(prev) if prev is not None else self.arm.neutral()
        P = np.repeat(np.asarray(p)[None], len(points), 0)
        # warm (previous sample) seed: the fast 2-seed search; cold first sample: coarse grid
        search = "fast" if prev is not None else "coarse"
        return batch_split_ik(self.arm, P, points, branches, seed, search=search)

    def _self_motion_search(
        self, P: np.ndarray, points: np.ndarray, branches: np.ndarray
    ) -> BatchIK:
        """Cold split IK of an arm with a redundant sub-arm: each row (task point ``P``,
        division point, branches) solved from every self-motion seed (each its own
        reference), the converged solution of largest ``Ic`` kept (not ok where none
        converges)."""
        arm = self.arm
        q = np.full((len(points), arm.n_joints), np.nan)
        best = np.full(len(points), -np.inf)
        res = np.full(len(points), np.inf)
        for seed in self.self_motion_seeds:
            r = batch_split_ik(arm, P, points, branches, seed, search="fast")
            ok = r.ok & (r.residual < 1e-9)
            ic = np.full(len(points), -np.inf)
            if ok.any():
                ic[ok] = arm.batch.compensability(r.q[ok])
            take = ok & (ic > best)
            q[take], best[take], res[take] = r.q[take], ic[take], r.residual[take]
        found = np.isfinite(best)
        return BatchIK(q=np.where(found[:, None], q, 0.0), ok=found, residual=res)

    def solve(
        self, p: ArrayLike, point: ArrayLike, branch: ArrayLike, prev: Previous | None
    ) -> np.ndarray:
        """The configuration the objective was evaluated at (same IK as :meth:`evaluate_points`).

        Falls back to :meth:`mmm.Arm.ik` where the batched IK misses.

        Args:
            p: task point (task_dim,), m.
            point: division point (task_dim,), m.
            branch: IK branches (2,) (macro, micro), each +1 or -1.
            prev: the previous sample (its ``q`` seeds the IK; ``None``: cold start).

        Returns:
            Joint angles (n_joints,), rad.
        """
        br = np.asarray(branch)
        if self.fused is not None:
            start = _q_of(prev) if prev is not None else self.arm.neutral()
            t = self.fused.candidates(
                np.asarray(p, dtype=float)[None], np.asarray(point, dtype=float)[None],
                br[None], start[None],
            )  # fmt: skip
            if t.ok[0]:
                return t.q[0]
        else:
            r = self._ik(p, np.asarray(point)[None], br[None], prev)
            if r.ok[0] and r.residual[0] < 1e-9:
                return r.q[0]
        seed = prev.q if prev is not None else None
        return self.arm.ik(p, point, branch=tuple(int(b) for b in br), q_seed=seed).q

    def commit(
        self, p: ArrayLike, point: ArrayLike, branch: ArrayLike, prev: Previous | None
    ) -> Previous:
        """Solve the candidate's split IK (:meth:`solve`) and return its :class:`Previous`.

        Args:
            p: task point (task_dim,), m.
            point: the chosen division point (task_dim,), m.
            branch: the chosen IK branches (2,) (macro, micro), each +1 or -1.
            prev: the previous sample (``None`` for the first).

        Returns:
            The :class:`Previous` of the solved configuration (``q`` set).
        """
        return self.previous(self.solve(p, point, branch, prev))

    def configurations(
        self, points: ArrayLike, division_points: ArrayLike, branches: ArrayLike
    ) -> np.ndarray:
        """Joint trajectory by :meth:`solve`, each sample seeded with the one before.

        Args:
            points: task points (N, task_dim), m.
            division_points: division points (N, task_dim), m.
            branches: IK branches (N, 2) (macro, micro), each +1 or -1.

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
        """Objective terms at arbitrary division points, by batched numeric split IK.

        Args:
            p: task point (task_dim,), m.
            points: division points (n, task_dim), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            prev: the previous sample (``None``: no energy term, ``Ie = 0``).
            a1: weight of ``Ic`` (eq. 32).
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            ``G = a2 Ie - a1 Ic`` (``+inf`` where the IK fails), ``Ic`` and ``Ie`` (lam
            included, rad^2; both ``nan`` where the IK fails), each (n,).
        """
        arm = self.arm
        points = np.atleast_2d(points)
        branches = np.atleast_2d(branches)
        n = len(points)
        if self.fused is not None:
            seed = _q_of(prev) if prev is not None else arm.neutral()
            t = self.fused.candidates(
                np.broadcast_to(np.asarray(p, dtype=float), (n, 3)),
                np.asarray(points, dtype=float),
                branches,
                np.broadcast_to(seed, (n, arm.n_joints)),
            )
            q, ok, ic = t.q, t.ok, t.ic
        else:
            r = self._ik(p, points, branches, prev)
            q, ok = r.q, r.ok & (r.residual < 1e-9)
            ic = np.full(n, np.nan)
            ic[ok] = arm.batch.compensability(r.q[ok])
        return Evaluation.of_solved(
            arm, q, ic, ok, None if prev is None else _q_of(prev), a1, a2, lam
        )

    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """A callable genomes -> ``G`` over ``region``: :meth:`evaluate_points` on the unique
        genomes of each batch.

        Args:
            region: the task point's discretised division region.
            prev: the previous sample (``None`` for the first: no energy term).
            a1: weight of ``Ic`` (eq. 32).
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            A function mapping genomes (n,) int64 to ``G`` (n,) (``+inf`` where infeasible).
        """
        p = region.point
        a2 = a2 if prev is not None else 0.0
        if self.closed_form and (1 << region.genome_bits) <= self.TABLE_LIMIT:
            # closed-form IK: every legal genome in one batch, then lookups (same values)
            table = np.full(1 << region.genome_bits, np.inf)
            g_all = region.all_genomes()
            if self.fused is not None and region.n_branches == 4:
                # one macro solve per cell for its four branch codes (cell-major, codes 0-3)
                seed = _q_of(prev) if prev is not None else self.arm.neutral()
                t = self.fused.region(p, region.centres[region.legal_cells], seed)
                nq = self.arm.n_joints
                ev = Evaluation.of_solved(
                    self.arm, t.q.reshape(-1, nq), t.ic.ravel(), t.ok.ravel(),
                    None if prev is None else seed, a1, a2, lam,
                )  # fmt: skip
            else:
                ev = self.evaluate_points(
                    p, region.division_points(g_all), region.branches_of(g_all), prev, a1, a2, lam
                )
            table[g_all] = ev.fitness

            def lookup(genomes: np.ndarray) -> np.ndarray:
                return table[np.asarray(genomes)]

            return lookup

        def fitness(genomes: np.ndarray) -> np.ndarray:
            g = np.asarray(genomes)
            uniq, inv = np.unique(g, return_inverse=True)
            ev = self.evaluate_points(
                p, region.division_points(uniq), region.branches_of(uniq), prev, a1, a2, lam
            )
            return ev.fitness[inv]

        return fitness

    def candidates(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        seed: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Configurations and ``Ic`` of arbitrary candidates by batched numeric split IK, one
        task point per row allowed, without raising on infeasible ones (see
        :meth:`~mmm.planner.objective.Evaluator.candidates`).

        The same IK as :meth:`evaluate_points`: seeded with ``seed`` (the ``"fast"`` 2-seed
        search, the solution of the branch closest to ``seed``), or cold (``seed=None``: the
        ``"coarse"`` seed grid from the neutral configuration).

        Args:
            p: task point(s), (task_dim,) or (n, task_dim), m.
            points: division points (n, task_dim), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            seed: joint vector(s) (n_joints,) or (n, n_joints), rad, or ``None``.

        Returns:
            ``(q, ic, ok)``: joint angles (n, n_joints) rad, ``Ic`` of eq. (32) (n,) and
            ``ok`` (n,): the IK converged in the branches within the joint limits (tip
            residual below 1e-9 m); ``q`` and ``ic`` are ``nan`` where not ``ok``.

        Raises:
            InputError: arrays of the wrong shape.
        """
        arm = self.arm
        d = arm.task_dim
        pts = np.asarray(points, dtype=float)
        br = np.asarray(branches)
        n = len(pts) if pts.ndim == 2 else -1
        if pts.ndim != 2 or pts.shape[1] != d or br.shape != (n, 2):
            raise InputError(
                f"points {pts.shape} and branches {br.shape}: expected (n, {d}) and (n, 2)"
            )
        P = np.asarray(p, dtype=float)
        if P.shape not in ((d,), (n, d)):
            raise InputError(f"p has shape {P.shape}; expected ({d},) or ({n}, {d})")
        if seed is None:
            q_seed, search = arm.neutral(), "coarse"
        else:
            q_seed, search = np.asarray(seed, dtype=float), "fast"
            if q_seed.shape not in ((arm.n_joints,), (n, arm.n_joints)):
                raise InputError(
                    f"seed has shape {q_seed.shape}; expected ({arm.n_joints},) or "
                    f"({n}, {arm.n_joints})"
                )
        q = np.full((n, arm.n_joints), np.nan)
        ic = np.full(n, np.nan)
        if n == 0:
            return q, ic, np.zeros(0, dtype=bool)
        if self.fused is not None:
            t = self.fused.candidates(
                np.broadcast_to(P, (n, d)), pts, br, np.broadcast_to(q_seed, (n, arm.n_joints))
            )
            q, ic, ok = t.q, t.ic, t.ok
        else:
            if seed is None and len(self.self_motion_seeds) > 1:  # as evaluate_points does
                r = self._self_motion_search(np.broadcast_to(P, (n, d)), pts, br)
            else:
                r = batch_split_ik(arm, np.broadcast_to(P, (n, d)), pts, br, q_seed, search=search)
            ok = r.ok & (r.residual < 1e-9)
            q[ok] = r.q[ok]
            if ok.any():
                ic[ok] = arm.batch.compensability(r.q[ok])
        ok &= np.isfinite(ic)
        q[~ok] = np.nan
        return q, ic, ok
