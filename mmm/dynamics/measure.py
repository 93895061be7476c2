"""Deflection measurement: ``eps_i``, ``alpha_i`` of each flexible link from the modal state.

Convention of :mod:`mmm.kinematics.arm` (docs/design.md, "Deflection coordinates"): the tip
frame of link ``i`` relative to its undeformed beam frame ``B_i`` is a small displacement ``v``
(beam axes) and rotation ``w``; ``eps = v . n1`` and ``alpha = w . n2`` for bending plane 1,
``eps = v . n2`` and ``alpha = -w . n1`` for plane 2.
:func:`measure_deflection` reads that displacement exactly from the segment model's forward kinematics
(the last bending joint's frame is the deflected ``B_i``), so ``arm.tip(q, eps, alpha)`` and
``arm.compensate(q, eps, alpha)`` apply unchanged; they differ from the segment model's tip only
by second-order terms (axial foreshortening of the bent link).  :func:`deflection_map` is the
linear map at zero deflection, used for rates.  :class:`PlanarMeasure` and
:func:`planar_tip_map` are the batched closed forms for planar arms (the simulator's hot path);
:class:`DeflectionTrack` holds tip deflections over time (what the viewer draws).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InputError

if TYPE_CHECKING:
    from .model import FlexibleModel

__all__ = [
    "DeflectionTrack",
    "PlanarMeasure",
    "TipDeflection",
    "deflection_map",
    "measure_deflection",
    "measured_deflection",
    "planar_tip_map",
    "segment_tips",
]


@dataclass(frozen=True)
class TipDeflection:
    """The tip deflections of every flexible link at one instant.

    Attributes:
        eps: tip displacements (m), shape (F,) for planar arms, (F, 2) for spatial ones.
        alpha: tip slopes (rad), same shape.
    """

    eps: np.ndarray
    alpha: np.ndarray

    def vector(self) -> np.ndarray:
        """``[eps; alpha]`` flattened as :meth:`mmm.Arm.stack_deflection` stacks it.

        Returns:
            ``delta = [eps; alpha]`` (n_deflection,): m, then rad.
        """
        return np.concatenate([self.eps.reshape(-1), self.alpha.reshape(-1)])


@dataclass(frozen=True)
class DeflectionTrack:
    """Tip deflections over time.

    Attributes:
        eps: tip displacements (m), shape (T, F) for planar arms, (T, F, 2) for spatial ones.
        alpha: tip slopes (rad), same shape.
        source: where they come from: "zero", "quasi-static", "simulation" or "user".
    """

    eps: np.ndarray
    alpha: np.ndarray
    source: str


def measure_deflection(fm: FlexibleModel, x: np.ndarray, forward: bool = True) -> TipDeflection:
    """Exact tip deflection of every flexible link for the state ``x`` of ``fm``.

    Conventions of ``eps`` and ``alpha``: docs/design.md, "Deflection coordinates".

    Args:
        fm: the flexible model.
        x: its state ``[q; delta]`` (nx,), rad and m (unchecked).
        forward: run the forward kinematics (``False`` reuses what is already in
            ``fm.segments.data``).

    Returns:
        The tip deflections: ``eps`` (m) and ``alpha`` (rad), each (F,) for planar arms and
        (F, 2) for spatial ones.
    """
    vec = measured_deflection(fm, x, forward)
    nf, k = len(fm.arm.flexible), fm.arm.planes_per_link
    if k == 1:
        return TipDeflection(vec[:nf], vec[nf:])
    return TipDeflection(vec[: nf * k].reshape(nf, k), vec[nf * k :].reshape(nf, k))


def measured_deflection(fm: FlexibleModel, x: np.ndarray, forward: bool = True) -> np.ndarray:
    """:func:`measure_deflection` as the stacked vector ``[eps; alpha]`` (the hot path).

    Args:
        fm: the flexible model.
        x: its state ``[q; delta]`` (nx,), rad and m (unchecked).
        forward: run the forward kinematics (spatial arms; ``False`` reuses
            ``fm.segments.data``).

    Returns:
        ``[eps; alpha]`` (n_deflection,): m, then rad (stacked as
        :meth:`mmm.Arm.stack_deflection`).
    """
    layout = fm.planar_layout
    if fm.arm.planes_per_link == 1 and layout is not None:
        return _planar(fm, x, layout)
    seg = fm.segments
    data = seg.data
    if forward:
        pin.forwardKinematics(seg.model, data, fm.segment_q(x))
    k = fm.arm.planes_per_link
    nf = len(fm.arm.flexible)
    out = np.zeros(2 * nf * k)
    for i, (jroot, R_B, p_B, jtip) in enumerate(fm.measure_frames):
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


def _planar(fm: FlexibleModel, x: np.ndarray, layout: tuple[int, int, np.ndarray]) -> np.ndarray:
    """Planar arms, exact and without kinematics: each bending joint turns the rest of the link
    about the plane normal, so with ``phi`` the running sum of the bending angles the tip slope
    is ``phi`` at the tip and the lateral tip displacement ``sum_k dx sin(phi_k)``."""
    nf, n1, dx = layout
    phi = np.cumsum((fm.basis.bend @ x[fm.n_joints :]).reshape(nf, n1), axis=1)
    return np.concatenate((dx * np.sin(phi[:, :-1]).sum(axis=1), phi[:, -1]))


def deflection_map(fm: FlexibleModel) -> np.ndarray:
    """``d [eps; alpha] / d delta`` at zero deflection, shape (n_deflection, n_modes).

    Every mode is scaled to a unit tip deflection, so the ``eps`` rows are 0/1; the ``alpha``
    rows are each mode's tip slope (rad/m): the sum of its bending angles.

    Args:
        fm: the flexible model.

    Returns:
        The map (n_deflection, n_modes): m/m on the ``eps`` rows, rad/m on the ``alpha`` rows.
    """
    nf, k = len(fm.arm.flexible), fm.arm.planes_per_link
    C = np.zeros((2 * nf * k, fm.n_modes))
    for b, lm in enumerate(fm.basis.links):
        C[b, lm.columns] = 1.0
        C[nf * k + b, lm.columns] = lm.angles.sum(axis=0)
    return C


class PlanarMeasure:
    """``[eps; alpha]`` of a planar arm from its modal coordinates ``delta`` (m) in five numpy
    calls, the closed form of :func:`measured_deflection`: with ``phi`` the
    running sum of the bending angles, ``eps = sum_k dx sin(phi_k)`` (stations before the tip)
    and ``alpha = phi`` at the tip."""

    def __init__(self, fm: FlexibleModel) -> None:
        """Precompute the three matrices of the closed form for ``fm``.

        Args:
            fm: the flexible model of a planar arm with flexible links.

        Raises:
            InputError: ``fm`` has no planar layout.
        """
        if fm.planar_layout is None:
            raise InputError("PlanarMeasure needs a planar arm with flexible links")
        nf, n1, dx = fm.planar_layout
        P = fm.basis.bend.reshape(nf, n1, -1).cumsum(axis=1).reshape(nf * n1, -1)
        W = np.zeros((2 * nf, nf * n1))
        S = np.zeros((2 * nf, nf * n1))
        for i in range(nf):
            W[i, i * n1 : (i + 1) * n1 - 1] = dx[i]
            S[nf + i, (i + 1) * n1 - 1] = 1.0
        self.P, self.W, self.SP = P, W, S @ P

    def __call__(self, delta: np.ndarray) -> np.ndarray:
        """``[eps; alpha]`` for modal coordinates ``delta``.

        Args:
            delta: modal coordinates (n_modes,), m.

        Returns:
            ``[eps; alpha]`` (n_deflection,): m, then rad.
        """
        return self.W.dot(np.sin(self.P.dot(delta))) + self.SP.dot(delta)

    def batch(self, deltas: np.ndarray) -> np.ndarray:
        """The same for modal coordinates ``deltas`` (T, n_modes) -> (T, n_deflection).

        Args:
            deltas: modal coordinates (T, n_modes), m.

        Returns:
            ``[eps; alpha]`` per row (T, n_deflection): m, then rad.
        """
        return np.sin(deltas @ self.P.T) @ self.W.T + deltas @ self.SP.T


def planar_tip_map(
    fm: FlexibleModel, plane: np.ndarray | None, atol: float = 1e-10
) -> Callable[[np.ndarray], np.ndarray] | None:
    """Batched tip position of the segment model for planar arms, or ``None`` when the closed
    form does not apply: a function ``X (T, nx) -> tip (T, 2)`` (task coordinates, m).

    Every joint from the root to the tip frame turns about the plane normal, so the tip is
    ``p_0 + sum_k R(theta_k) r_k`` with ``theta_k`` the running sum of the joint angles and
    ``r_k`` the joint-to-joint offsets at zero angles.  Checked against Pinocchio's forward
    kinematics at three random states (``atol`` m) before it is returned.

    Args:
        fm: the flexible model.
        plane: the arm's plane basis (3, 2) (:attr:`mmm.Arm.plane`; ``None`` for spatial arms).
        atol: tolerance of the check against Pinocchio, m.

    Returns:
        The map from states (T, nx) to tip positions (T, 2) m, or ``None`` (spatial arm,
        nonlinear segment configuration, a joint with more than one coordinate, or the check
        failed).
    """
    seg = fm.segments
    model = seg.model
    if plane is None or not fm.linear_configuration:
        return None
    data = model.createData()
    fid = seg.tip_frame
    chain = [int(j) for j in model.supports[model.frames[fid].parentJoint]][1:]
    if any(model.nqs[j] != 1 for j in chain):
        return None
    cols = np.array([model.idx_qs[j] for j in chain])
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    pin.updateFramePlacements(model, data)
    P = np.array([data.oMi[j].translation for j in chain] + [data.oMf[fid].translation])
    r = np.diff(P, axis=0) @ plane
    z = r[:, 0] + 1j * r[:, 1]
    p0 = P[0] @ plane
    base = p0[0] + 1j * p0[1]
    Tq = np.ascontiguousarray(fm.T[cols].T)
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (3, fm.nx)) * np.r_[np.full(fm.n_joints, 2.0), np.full(fm.n_modes, 0.05)]
    ref_rows = []
    for x in X:
        pin.forwardKinematics(model, data, fm.segment_q(x))
        ref_rows.append(pin.updateFramePlacement(model, data, fid).translation @ plane)
    ref = np.array(ref_rows)
    for sign in (1.0, -1.0):

        def tips(Xs: np.ndarray, sign: float = sign) -> np.ndarray:
            w = base + np.exp(1j * sign * np.cumsum(Xs @ Tq, axis=1)) @ z
            return np.stack((w.real, w.imag), axis=-1)

        if np.abs(tips(X) - ref).max() < atol:
            return tips
    return None


def segment_tips(fm: FlexibleModel, states: np.ndarray) -> np.ndarray:
    """Tip positions (T, task_dim) m of the segment model for states ``states`` (T, nx):
    the batched closed form of :func:`planar_tip_map` for planar arms, Pinocchio's forward
    kinematics otherwise.

    Args:
        fm: the flexible model.
        states: states ``[q; delta]`` (T, nx), rad and m.

    Returns:
        Tip positions (T, task_dim), m (plane coordinates for planar arms).
    """
    plane = fm.arm.plane
    tips = planar_tip_map(fm, plane)
    if tips is not None:
        return tips(states)
    seg = fm.segments
    out = []
    for x in states:
        pin.forwardKinematics(seg.model, seg.data, fm.segment_q(x))
        p = pin.updateFramePlacement(seg.model, seg.data, seg.tip_frame).translation
        out.append(p @ plane if plane is not None else p.copy())
    return np.array(out)
