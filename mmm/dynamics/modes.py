"""Assumed modes: clamped link modes with the actual outboard load, and the basis ``T``.

The bending angles of the segment model are projected on a few shapes per link and bending
plane: ``q_seg = T x`` with ``x = [q; delta]`` (joint angles, modal coordinates).  The shapes are
the *clamped-with-load* modes of each link: the eigenvectors of ``K_ii phi = w^2 M_ii phi``,
where ``M_ii`` is the block of the segment model's mass matrix (Pinocchio CRBA) for the bending
joints of link ``i`` and plane ``p`` at a reference configuration ``q_basis``, every other
coordinate locked.  The inboard arm is then a clamp and everything outboard (hubs, the other
links held straight, the micro arm, the payload) rides on the link tip as one rigid body with
its true mass, first moment and inertia: the clamped-mass modes of De Luca & Siciliano (1991),
computed rather than assumed.  With a tip payload as heavy as the link, clamped-*free* shapes
miss the second frequency by 1.8 % (docs/design.md); these shapes are exact for the
segment chain at ``q_basis`` and stay a good Ritz basis elsewhere, because the reduction
``M_r = T^T M T`` re-evaluates the full inertia coupling at every configuration.

Each mode is scaled so that its tip deflection is ``+1`` m: a modal coordinate is the tip
displacement (m) that mode contributes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..errors import ModesError
from .segments import SegmentLink, SegmentModel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm

__all__ = ["LinkModes", "ModeBasis", "clamped_modes", "shape_from_angles"]


@dataclass(frozen=True)
class LinkModes:
    """Clamped modes of one flexible link and one bending plane.

    link: link name; plane: 0 or 1; angles: (n_s, n_modes) segment bending angles per unit modal
    coordinate (rad/m); omega: (n_modes,) clamped-with-load frequencies (rad/s); modal_mass:
    (n_modes,) kg; columns: indices of these modes in the modal coordinate vector.
    """

    link: str
    plane: int
    angles: np.ndarray
    omega: np.ndarray
    modal_mass: np.ndarray
    columns: np.ndarray

    @property
    def frequencies_hz(self) -> np.ndarray:
        """The clamped-with-load frequencies (n_modes,), Hz."""
        return self.omega / (2 * np.pi)


@dataclass(frozen=True)
class ModeBasis:
    """The projection ``q_seg = T x`` (segment velocities ``v_seg = T xd``).

    T: (nv_seg, nq + n_modes); bend: (n_bend, n_modes), the bending rows of T;
    links: one :class:`LinkModes` per (flexible link, plane); q_basis: reference joint angles
    (rad) at which the clamped modes were computed.
    """

    T: np.ndarray
    bend: np.ndarray
    links: tuple[LinkModes, ...]
    q_basis: np.ndarray

    @property
    def n_modes(self) -> int:
        """Number of modal coordinates (all links and planes)."""
        return self.bend.shape[1]


def shape_from_angles(angles: np.ndarray, dx: float) -> np.ndarray:
    """Lateral deflection (m) at the stations ``x_1 .. x_n_s`` for bending angles ``angles``
    (n_s + 1, ...) rad at stations 0 .. n_s, to first order: ``w_{k+1} = w_k + dx * phi_k``
    (``phi_k`` the slope of segment k; the tip joint's angle moves no station).

    Args:
        angles: bending angles (n_s + 1, ...) at stations 0 .. n_s, rad (or rad per unit of
            a modal coordinate).
        dx: segment length, m.

    Returns:
        Lateral deflections (n_s, ...) at stations 1 .. n_s, m (per unit likewise).
    """
    return dx * np.cumsum(np.cumsum(angles[:-1], axis=0), axis=0)


def _lumped_correction(seg: SegmentModel, lk: SegmentLink, qp: np.ndarray) -> np.ndarray:
    """``J^T (Y_lumped - Y) J`` over all bending joints: what changes in the mass matrix when the
    bodies outboard of link ``lk``'s tip joint are replaced by a point mass and an inertia about
    the tip (same mass and same inertia about the tip point, no first moment), De Luca &
    Siciliano's clamped-mass load."""
    model, data = seg.model, seg.data
    pin.forwardKinematics(model, data, qp)
    pin.computeJointJacobians(model, data, qp)
    tipj = lk.tip_joint
    children = [j for j in range(1, model.njoints) if model.parents[j] == tipj]
    sub = set(children)
    for j in range(1, model.njoints):
        if model.parents[j] in sub:
            sub.add(j)
    Y = pin.Inertia.Zero()
    for j in sub:
        Y = Y + data.oMi[j].act(model.inertias[j])
    p = data.oMi[tipj].translation
    d = Y.lever - p
    I_tip = Y.inertia + Y.mass * (d @ d * np.eye(3) - np.outer(d, d))
    Yl = pin.Inertia(Y.mass, p, I_tip)
    J = pin.getJointJacobian(model, data, tipj, pin.ReferenceFrame.WORLD)
    return J.T @ (Yl.matrix() - Y.matrix()) @ J


def clamped_modes(
    arm: Arm,
    seg: SegmentModel,
    q_basis: ArrayLike | None = None,
    tip_load: str = "body",
    modes: int | None = None,
) -> ModeBasis:
    """Compute the clamped-with-load modes of every flexible link and the basis ``T``.

    ``tip_load="body"`` (default): the outboard bodies as they are (mass, first moment,
    inertia); ``"lumped"``: De Luca & Siciliano's clamped-mass load, the outboard bodies of the
    next chain joint replaced by their mass and inertia about the link tip.

    Args:
        arm: the arm.
        seg: its segment model (:func:`~mmm.dynamics.segments.build_segment_model`).
        q_basis: joint angles (n_joints,) rad at which the modes are computed (default
            ``arm.neutral()``).
        tip_load: ``"body"`` or ``"lumped"``.
        modes: modes per link and plane (default: each link's own ``modes`` annotation).

    Returns:
        The :class:`ModeBasis`: ``T`` (nv_seg, n_joints + n_modes) and the link modes, each
        scaled to a tip deflection of +1 m.

    Raises:
        ModesError: ``tip_load`` is invalid, a link has more modes than segments, or a mode
            has no tip deflection.
        InputError: ``q_basis`` is not a valid joint vector.
    """
    if tip_load not in ("body", "lumped"):
        raise ModesError(f"tip_load = {tip_load!r}; valid: ['body', 'lumped']")
    if modes is not None and (
        isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1
    ):
        raise ModesError(f"modes = {modes!r}; expected None (the URDF's) or an integer >= 1")
    q_basis = arm.neutral() if q_basis is None else arm.check_q(q_basis, "q_basis")
    qp = seg.configuration(q_basis)
    M0 = pin.crba(seg.model, seg.data, qp).copy()
    nq = arm.n_joints
    blocks = []
    col = 0
    for f, lk in zip(arm.flexible, seg.links, strict=True):
        n_s = seg.n_segments
        n_m = f.modes if modes is None else int(modes)
        if n_m > n_s:
            raise ModesError(
                f'link "{f.link}": modes={n_m} but only {n_s} segments; use n_segments >= {n_m}'
            )
        for plane in range(lk.v_idx.shape[1]):
            idx = lk.v_idx[:, plane]
            M = M0 if tip_load == "body" else M0 + _lumped_correction(seg, lk, qp)
            # joints with nothing outboard (a massless tip) stay straight: drop them
            live = np.diag(M)[idx] > 1e-12 * np.max(np.diag(M)[idx])
            Mi = M[np.ix_(idx[live], idx[live])]
            Ki = np.diag(lk.stiffness[live, plane])
            w2, vl = scipy.linalg.eigh(Ki, Mi, subset_by_index=[0, n_m - 1])
            vec = np.zeros((len(idx), n_m))
            vec[live] = vl
            Mi = M[np.ix_(idx, idx)]
            tip = shape_from_angles(vec, lk.dx)[-1]
            if np.any(np.abs(tip) < 1e-12):
                raise ModesError(f'link "{f.link}": a clamped mode has no tip deflection')
            vec = vec / tip
            mm = np.einsum("ij,ik,kj->j", vec, Mi, vec)
            blocks.append(
                LinkModes(
                    link=f.link,
                    plane=plane,
                    angles=vec,
                    omega=np.sqrt(np.maximum(w2, 0.0)),
                    modal_mass=mm,
                    columns=np.arange(col, col + n_m),
                )
            )
            col += n_m
    n_modes = col
    T = np.zeros((seg.nv, nq + n_modes))
    T[seg.joint_v, np.arange(nq)] = 1.0
    bend_rows = seg.bend_v
    row_of = {v: r for r, v in enumerate(bend_rows)}
    bend = np.zeros((len(bend_rows), n_modes))
    it = iter(blocks)
    for lk in seg.links:
        for plane in range(lk.v_idx.shape[1]):
            b = next(it)
            rows = np.array([row_of[v] for v in lk.v_idx[:, plane]], dtype=int)
            bend[np.ix_(rows, b.columns)] = b.angles
    T[bend_rows, nq:] = bend
    return ModeBasis(T=T, bend=bend, links=tuple(blocks), q_basis=q_basis)
