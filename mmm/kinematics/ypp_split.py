"""Closed-form split IK and compensability of arms with two yaw-pitch-pitch sub-arms, fused.

For an arm whose macro and micro both have the form of :mod:`mmm.kinematics.ypp_ik` (the UR5,
``urdf/spatial_6dof.urdf``) the planner needs, for many candidates (task point, division point,
branches), the configuration of :func:`~mmm.kinematics.numeric_ik.batch_split_ik` (the
closest-to-seed solution of each requested branch), its tip residual and ``Ic`` (eq. 32).
:class:`ClosedFormSplit` computes them with one walk of each sub-arm's joints: the macro walk
gives the micro's base frame and the beam frames of the flexible links, the micro walk the tip
and the micro Jacobian, and ``Ic`` follows from
:func:`~mmm.kinematics.compensability.compensability_from_jacobians` (the same values as
``batch_split_ik`` then ``arm.batch.compensability``, tested).  :meth:`ClosedFormSplit.region`
shares the work between a division point's four branch combinations: one macro solve per
point, one micro solve per macro branch.

Two backends compute the same: ``"numpy"``, the batched arrays of this module (the reference,
built on the functions the rest of mmm uses), and ``"compiled"`` (the default when numba is
installed), one compiled loop over the candidates (:mod:`mmm.kinematics.ypp_kernel`; tested
against the reference).  :attr:`ClosedFormSplit.backend` selects.
"""

from __future__ import annotations

import importlib.util
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .compensability import compensability_from_jacobians
from .numeric_ik import closest_per_aspect
from .ypp_ik import RESIDUAL_TOL, YPPStructure, ypp_structure

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["ClosedFormSplit", "SplitTerms"]

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class SplitTerms:
    """Configurations and compensability of candidates.

    Attributes:
        q: joint angles (..., n_joints), rad (``nan`` where not ``ok``).
        ic: ``Ic`` of eq. (32) (...), ``nan`` where not ``ok``.
        ok: (...) bool: both sub-arms solved in the requested branches within the joint limits,
            tip residual below :data:`~mmm.kinematics.ypp_ik.RESIDUAL_TOL`.
    """

    q: np.ndarray
    ic: np.ndarray
    ok: np.ndarray


@dataclass(frozen=True)
class _Frames:
    """A macro walk: the micro's base frame (R (m, 3, 3), o (m, 3) m) and the beam frames."""

    R: np.ndarray
    o: np.ndarray
    beams: list[tuple[np.ndarray, np.ndarray]]


class ClosedFormSplit:
    """Fused closed-form split IK and ``Ic`` of an arm with two yaw-pitch-pitch sub-arms.

    Args:
        arm: the arm; use :meth:`of`, which returns ``None`` for other arms.
        macro, micro: the sub-arms' :class:`~mmm.kinematics.ypp_ik.YPPStructure`.
    """

    def __init__(self, arm: Arm, macro: YPPStructure, micro: YPPStructure) -> None:
        self.arm = arm
        self.chain = arm.serial_chain
        self.structures = (macro, micro)
        self.idx = (np.asarray(arm.macro_idx), np.asarray(arm.micro_idx))
        self.n_macro = int(self.chain.div_joint + 1)
        self.costs = arm.costs[arm.micro_idx]
        self.scale = arm.deflection_scale()
        #: ``"compiled"`` (the numba kernel, :mod:`mmm.kinematics.ypp_kernel`) or ``"numpy"``
        #: (the reference implementation of this module)
        self.backend = "compiled" if importlib.util.find_spec("numba") is not None else "numpy"
        self._params: tuple[np.ndarray, ...] | None = None

    @staticmethod
    def of(arm: Arm) -> ClosedFormSplit | None:
        """The arm's fused closed form (cached per arm), ``None`` when a sub-arm has not the
        yaw-pitch-pitch form, the task is not 3-D or the arm has no flexible link.

        Args:
            arm: the arm.

        Returns:
            The :class:`ClosedFormSplit` or ``None``.
        """
        if arm not in _CACHE:
            s = (ypp_structure(arm, "macro"), ypp_structure(arm, "micro"))
            ok = s[0] is not None and s[1] is not None and arm.plane is None and arm.flexible
            _CACHE[arm] = ClosedFormSplit(arm, s[0], s[1]) if ok else None  # type: ignore[arg-type]
        return _CACHE[arm]

    def _best(
        self, which: int, target: np.ndarray, ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`~mmm.kinematics.numeric_ik.closest_per_aspect` of sub-arm ``which`` (0 macro,
        1 micro): (q (m, 2, 3) rad, ok (m, 2)), aspects +1 then -1."""
        return closest_per_aspect(self.arm, self.structures[which], self.idx[which], target, ref)

    def _macro_frames(self, q: np.ndarray) -> _Frames:
        """Walk the macro joints of ``q`` (m, n_joints) from the base."""
        rots: list[np.ndarray] = []
        R = np.broadcast_to(np.eye(3), (len(q), 3, 3))
        org, _, R, o = self.chain._walk(q, 0, self.n_macro, R, np.zeros((len(q), 3)), rots)
        return _Frames(R, o, self.chain.beam_frames(rots, org))

    def _terms(self, q: np.ndarray, frames: _Frames, p: np.ndarray, ok: np.ndarray) -> SplitTerms:
        """Walk the micro joints of ``q`` (m, n_joints) from ``frames`` (broadcast), then the
        tip residual against ``p`` (m, 3) and ``Ic`` of the ``ok`` rows."""
        ch = self.chain
        org, ax, R, o = ch._walk(q, self.n_macro, ch.n_joints, frames.R, frames.o)
        tip = o + R @ ch.tip_offset
        ok = ok & (np.linalg.norm(tip - p, axis=-1) < RESIDUAL_TOL)
        Jm = np.swapaxes(np.cross(ax, tip[:, None, :] - org), -1, -2)
        beams = [(RB[ok], oB[ok]) for RB, oB in frames.beams]
        Jdef = ch.deflection_columns(beams, tip[ok])
        ic = np.full(len(q), np.nan)
        ic[ok] = compensability_from_jacobians(Jm[ok], Jdef, self.costs, self.scale)
        return SplitTerms(np.where(ok[:, None], q, np.nan), ic, ok)

    def _compiled(
        self, p: np.ndarray, p_M: np.ndarray, seed: np.ndarray, want: np.ndarray
    ) -> SplitTerms:
        """The kernel on rows (p, p_M (n, 3) m, seed (n, n_joints) rad) for the wanted branch
        codes ``want`` (n, 4) bool; the :class:`SplitTerms` of shape (n, 4)."""
        from . import ypp_kernel  # numba: imported (and compiled or loaded) on first use

        if self._params is None:
            self._params = ypp_kernel.pack(self)
        n, nq = len(p), self.arm.n_joints
        q, ic, ok = np.empty((n, 4, nq)), np.empty((n, 4)), np.empty((n, 4), dtype=bool)
        f = np.ascontiguousarray
        kernel: Any = ypp_kernel.solve  # a numba dispatcher
        kernel(f(p, float), f(p_M, float), f(seed, float), f(want), *self._params, q, ic, ok)
        return SplitTerms(q, ic, ok)

    def candidates(
        self, p: np.ndarray, p_M: np.ndarray, branch: np.ndarray, seed: np.ndarray
    ) -> SplitTerms:
        """Candidates row by row, as ``batch_split_ik`` then ``arm.batch.compensability``.

        Args:
            p: task points (n, 3), m.
            p_M: division points (n, 3), m.
            branch: (macro, micro) aspects (n, 2), each +1 or -1.
            seed: seeds and references (n, n_joints), rad.

        Returns:
            The :class:`SplitTerms` of the n rows.
        """
        rows = np.arange(len(p))
        col = (1 - np.asarray(branch)) // 2  # aspect +1 -> 0, -1 -> 1
        if self.backend == "compiled":
            code = 2 * col[:, 0] + col[:, 1]
            want = np.zeros((len(p), 4), dtype=bool)
            want[rows, code] = True
            t = self._compiled(p, p_M, seed, want)
            return SplitTerms(t.q[rows, code], t.ic[rows, code], t.ok[rows, code])
        q = np.array(seed, dtype=float)
        im, iu = self.idx
        qm, okm = self._best(0, p_M, q[:, im])
        q[:, im] = qm[rows, col[:, 0]]
        frames = self._macro_frames(q)
        local = np.einsum("bji,bj->bi", frames.R, p - frames.o)
        qu, oku = self._best(1, local, q[:, iu])
        q[:, iu] = qu[rows, col[:, 1]]
        return self._terms(q, frames, p, okm[rows, col[:, 0]] & oku[rows, col[:, 1]])

    def region(self, p: np.ndarray, points: np.ndarray, seed: np.ndarray) -> SplitTerms:
        """Every branch combination of each division point, one macro solve per point.

        Args:
            p: the task point (3,), m.
            points: division points (n, 3), m.
            seed: the seed and reference (n_joints,), rad.

        Returns:
            The :class:`SplitTerms` of shape (n, 4): branch codes (macro, micro) = (+1, +1),
            (+1, -1), (-1, +1), (-1, -1) in that order (the order of
            :meth:`mmm.planner.region.Region.branches_of` for codes 0-3).
        """
        n = len(points)
        if self.backend == "compiled":
            P = np.broadcast_to(np.asarray(p, dtype=float), (n, 3))
            S = np.broadcast_to(np.asarray(seed, dtype=float), (n, self.arm.n_joints))
            return self._compiled(P, points, S, np.ones((n, 4), dtype=bool))
        im, iu = self.idx
        q = np.repeat(np.asarray(seed, dtype=float)[None], 2 * n, axis=0)
        qm, okm = self._best(0, points, q[:n, im])
        q[:, im] = qm.reshape(2 * n, 3)  # rows (point, macro aspect)
        frames = self._macro_frames(q)
        local = np.einsum("bji,bj->bi", frames.R, p - frames.o)
        qu, oku = self._best(1, local, q[:, iu])
        q = np.repeat(q, 2, axis=0)  # rows (point, macro aspect, micro aspect)
        q[:, iu] = qu.reshape(4 * n, 3)
        twice = _Frames(
            np.repeat(frames.R, 2, axis=0),
            np.repeat(frames.o, 2, axis=0),
            [(np.repeat(RB, 2, axis=0), np.repeat(oB, 2, axis=0)) for RB, oB in frames.beams],
        )
        ok = np.repeat(okm.ravel(), 2) & oku.ravel()
        t = self._terms(q, twice, np.broadcast_to(p, (4 * n, 3)), ok)
        return SplitTerms(t.q.reshape(n, 4, -1), t.ic.reshape(n, 4), t.ok.reshape(n, 4))
