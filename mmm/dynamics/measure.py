"""Deflection measurement: ``eps_i``, ``alpha_i`` of each flexible link from the modal state.

Convention of :mod:`mmm.arm`: the tip frame of link ``i`` relative to its undeformed beam frame
``B_i`` is a small displacement ``v`` (beam axes) and rotation ``w``; ``eps = v . n1`` and
``alpha = w . n2`` for bending plane 1, ``eps = v . n2`` and ``alpha = -w . n1`` for plane 2.
:func:`deflection` reads that displacement exactly from the segment model's forward kinematics
(the last bending joint's frame is the deflected ``B_i``), so ``arm.tip(q, eps, alpha)`` and
``arm.compensate(q, eps, alpha)`` apply unchanged; they differ from the segment model's tip only
by second-order terms (axial foreshortening of the bent link).  :func:`deflection_map` is the
linear map at zero deflection, used for rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["Deflection", "deflection", "deflection_map"]


@dataclass(frozen=True)
class Deflection:
    """``eps`` (m) and ``alpha`` (rad): shape (F,) for planar arms, (F, 2) for spatial ones."""

    eps: np.ndarray
    alpha: np.ndarray

    def vector(self) -> np.ndarray:
        """``[eps; alpha]`` flattened as :meth:`mmm.Arm.deflection_vector` stacks it."""
        return np.concatenate([self.eps.reshape(-1), self.alpha.reshape(-1)])


def deflection(fm, x, forward: bool = True) -> Deflection:
    """Exact tip deflection of every flexible link for the state ``x`` of ``fm``
    (a :class:`~mmm.dynamics.model.FlexibleModel`).  ``forward=False`` reuses the forward
    kinematics already in ``fm.segments.data``."""
    arm, seg = fm.arm, fm.segments
    model, data = seg.model, seg.data
    if forward:
        pin.forwardKinematics(model, data, fm.segment_configuration(x))
    k = arm.planes_per_link
    nf = len(arm.flexible)
    eps = np.zeros((nf, k))
    alpha = np.zeros((nf, k))
    for i, (f, lk) in enumerate(zip(arm.flexible, seg.links, strict=True)):
        root = data.oMi[seg.model_joint(f.joint_id)] * f.beam_frame
        X = root.actInv(data.oMi[lk.tip_joint])
        v, w = X.translation, pin.log3(X.rotation)
        eps[i, 0], alpha[i, 0] = v[1], w[2]
        if k == 2:
            eps[i, 1], alpha[i, 1] = v[2], -w[1]
    if k == 1:
        return Deflection(eps[:, 0], alpha[:, 0])
    return Deflection(eps, alpha)


def deflection_map(fm) -> np.ndarray:
    """``d [eps; alpha] / d delta`` at zero deflection, shape (n_deflection, n_modes).

    Every mode is scaled to a unit tip deflection, so the ``eps`` rows are 0/1; the ``alpha``
    rows are each mode's tip slope (rad/m): the sum of its bending angles.
    """
    nf, k = len(fm.arm.flexible), fm.arm.planes_per_link
    C = np.zeros((2 * nf * k, fm.n_modes))
    for b, lm in enumerate(fm.basis.links):
        C[b, lm.columns] = 1.0
        C[nf * k + b, lm.columns] = lm.angles.sum(axis=0)
    return C
