"""The objective for any arm: batched numeric split IK, then batched compensability."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..kinematics import batch_split_ik
from .objective import Evaluation, Evaluator, Fitness, Previous

if TYPE_CHECKING:
    from ..kinematics import Arm
    from .region import Region

__all__ = ["GeneralEvaluator"]


class GeneralEvaluator(Evaluator):
    """Objective through the Pinocchio-backed :class:`~mmm.Arm` (any arm).

    Batched numeric split IK (:func:`mmm.kinematics.batch_split_ik`, seeded with the previous
    configuration; for the first sample, which has none, with the ``"coarse"`` seed grid), then
    one batched compensability call (:attr:`mmm.Arm.batch`) and the eq. (33) energy with
    wrapped differences.
    """

    def __init__(self, arm: Arm):
        self.arm = arm

    def previous(self, q_prev) -> Previous:
        return Previous(self.arm.check_q(q_prev, "q_prev"))

    def _ik(self, p, points, branches, prev):
        seed = prev.q if prev is not None else self.arm.neutral()
        P = np.repeat(np.asarray(p)[None], len(points), 0)
        # warm (previous sample) seed: the fast 2-seed search; cold first sample: coarse grid
        search = "fast" if prev is not None else "coarse"
        return batch_split_ik(self.arm, P, points, branches, seed, search=search)

    def solve(self, p, point, branch, prev: Previous | None) -> np.ndarray:
        """The configuration the objective was evaluated at (same IK as :meth:`evaluate_points`)."""
        r = self._ik(p, np.asarray(point)[None], np.asarray(branch)[None], prev)
        if r.ok[0] and r.residual[0] < 1e-9:
            return r.q[0]
        seed = prev.q if prev is not None else None
        return self.arm.ik(p, point, branch=tuple(int(b) for b in branch), q_seed=seed).q

    def commit(self, p, point, branch, prev: Previous | None) -> Previous:
        return self.previous(self.solve(p, point, branch, prev))

    def configurations(self, points, division_points, branches) -> np.ndarray:
        out = np.empty((len(points), self.arm.n_joints))
        prev = None
        for i, (p, pM, br) in enumerate(zip(points, division_points, branches, strict=True)):
            out[i] = self.solve(p, pM, br, prev)
            prev = self.previous(out[i])
        return out

    def evaluate_points(self, p, points, branches, prev, a1, a2, lam) -> Evaluation:
        arm = self.arm
        points = np.atleast_2d(points)
        branches = np.atleast_2d(branches)
        n = len(points)
        r = self._ik(p, points, branches, prev)
        ok = r.ok & (r.residual < 1e-9)
        ic = np.full(n, np.nan)
        ie = np.zeros(n)
        ic[ok] = arm.batch.compensability(r.q[ok])
        if prev is not None:
            d = arm.joint_difference(r.q, prev.q)
            ie = lam * (d * d) @ arm.weights
        ie = np.where(ok, ie, np.nan)
        fit = np.where(ok, a2 * np.nan_to_num(ie) - a1 * np.nan_to_num(ic), np.inf)
        return Evaluation(fit, ic, ie)

    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        p = region.point
        a2 = a2 if prev is not None else 0.0

        def fitness(genomes):
            g = np.asarray(genomes)
            uniq, inv = np.unique(g, return_inverse=True)
            ev = self.evaluate_points(
                p, region.division_points(uniq), region.branches_of(uniq), prev, a1, a2, lam
            )
            return ev.fitness[inv]

        return fitness
