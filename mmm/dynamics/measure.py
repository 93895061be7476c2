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

__all__ = ["Deflection", "deflection", "deflection_map", "deflection_vector"]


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
    vec = deflection_vector(fm, x, forward)
    nf, k = len(fm.arm.flexible), fm.arm.planes_per_link
    if k == 1:
        return Deflection(vec[:nf], vec[nf:])
    return Deflection(vec[: nf * k].reshape(nf, k), vec[nf * k :].reshape(nf, k))


def deflection_vector(fm, x, forward: bool = True) -> np.ndarray:
    """:func:`deflection` as the stacked vector ``[eps; alpha]`` (the simulator's hot path)."""
    if fm.arm.planes_per_link == 1 and fm._planar_measure is not None:
        return _planar(fm, x)
    seg = fm.segments
    data = seg.data
    if forward:
        pin.forwardKinematics(seg.model, data, fm._qp(x))
    k = fm.arm.planes_per_link
    nf = len(fm.arm.flexible)
    out = np.zeros(2 * nf * k)
    for i, (jroot, R_B, p_B, jtip) in enumerate(fm._measure):
        Mr, Mt = data.oMi[jroot], data.oMi[jtip]
        R0 = Mr.rotation @ R_B
        v = R0.T @ (Mt.translation - (Mr.rotation @ p_B + Mr.translation))
        R = R0.T @ Mt.rotation
        if k == 1:
            out[i] = v[1]
            out[nf + i] = np.arctan2(R[1, 0], R[0, 0])
        else:
            w = pin.log3(R)
            out[2 * i], out[2 * i + 1] = v[1], v[2]
            out[2 * nf + 2 * i], out[2 * nf + 2 * i + 1] = w[2], -w[1]
    return out


def _planar(fm, x) -> np.ndarray:
    """Planar arms, exact and without kinematics: each bending joint turns the rest of the link
    about the plane normal, so with ``phi`` the running sum of the bending angles the tip slope
    is ``phi`` at the tip and the lateral tip displacement ``sum_k dx sin(phi_k)``."""
    nf, n1, dx = fm._planar_measure
    phi = np.cumsum((fm._bend @ x[fm.nq :]).reshape(nf, n1), axis=1)
    return np.concatenate((dx * np.sin(phi[:, :-1]).sum(axis=1), phi[:, -1]))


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
