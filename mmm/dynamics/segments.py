"""The segment model: each flexible link as a chain of rigid segments joined by bending springs.

Flexible link ``i`` (length ``L``, ``n_s`` segments of length ``dx = L / n_s``) is replaced by
``n_s`` rigid segments.  Bending joints sit at the stations ``x_k = k dx`` (k = 0 .. n_s)
along the beam axis ``u``: one revolute joint about ``n2`` per station for a planar arm (bending
plane 1, positive angle moves the tip along ``+n1``), and a second one about ``-n1`` for a
spatial arm (plane 2, positive towards ``+n2``), the conventions of :mod:`mmm.kinematics.arm`.  Spring
stiffnesses are ``2 EI / dx`` at the root and tip stations and ``EI / dx`` in between: the spring
at station k stands for the curvature of the beam over the ``dx`` around it, and at either end
only half of that is on the beam (docs/design.md, "Flexible dynamics": with the root spring
doubled the clamped-free frequencies are -0.11 % / -0.40 % off at n_s = 20 instead of -4.8 % /
-4.6 %).  The tip spring
is our addition: without it the bodies at the tip turn with the chord of the last segment, whose
slope lags the beam's tip slope by about ``w'' dx / 2``, and a tip inertia converges only as
``1 / n_s`` (De Luca's link-1 second mode: +1.1 % at n_s = 80; with it, see docs/dynamics.md).
With no mass outboard the tip joint carries no inertia and stays straight in every mode.

Masses: the link's own URDF inertial is dropped and each segment carries ``rho_A dx`` kg as a
slender rod (plus its share of the URDF's cross-section inertia); every other body merged on the
link by fixed joints (hubs, payloads) and every child joint stays where it is, on the segment
whose span contains it (the tip bodies ride on the last segment).  With every bending angle zero
the segment model is kinematically the rigid arm, and its inertia equals the URDF's when the
link's URDF inertial is a uniform rod along ``u``.  Not modelled: torsion, axial stretch, shear
and the foreshortening term of large deflections beyond what the rigid segments give.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import SegmentModelError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..description import FlexibleLink
    from ..kinematics import Arm

__all__ = ["SegmentLink", "SegmentModel", "build_segment_model", "rotor_inertias"]


@dataclass(frozen=True)
class SegmentLink:
    """The segment chain of one flexible link.

    v_idx: (n_s + 1, planes) velocity indices of the bending joints in the segment model, row k =
    station k (``x = k dx``; row n_s is the tip); stiffness: (n_s + 1, planes) spring constants
    (N m/rad); joint_ids: same shape, Pinocchio joint ids; tip_joint: the last bending joint,
    whose frame is the deflected beam frame ``B_i`` (the link tip); dx: segment length (m).
    """

    v_idx: np.ndarray
    stiffness: np.ndarray
    joint_ids: np.ndarray
    tip_joint: int
    dx: float


@dataclass(frozen=True)
class SegmentModel:
    """A Pinocchio model of the arm with flexible links split into segments.

    model/data: the Pinocchio model; joint_v: (nq,) velocity index of each chain joint of the arm
    (mmm order); joint_q: (nq,) configuration index; continuous: (nq,) bool (cos/sin pairs);
    links: one :class:`SegmentLink` per flexible link; tip_frame/division_frame: frame ids;
    n_segments: segments per flexible link; joint_map: arm model joint id -> segment model
    joint id.
    """

    model: pin.Model
    data: pin.Data
    joint_v: np.ndarray
    joint_q: np.ndarray
    continuous: np.ndarray
    links: tuple[SegmentLink, ...]
    tip_frame: int
    division_frame: int
    n_segments: int
    joint_map: dict

    def model_joint(self, arm_joint_id: int) -> int:
        """Segment-model joint id of the arm model's joint ``arm_joint_id``.

        Args:
            arm_joint_id: a Pinocchio joint id of :attr:`mmm.Arm.model`.

        Returns:
            The id of the same joint in :attr:`model`.
        """
        return self.joint_map[arm_joint_id]

    @property
    def nv(self) -> int:
        """Velocity dimension of the segment model."""
        return self.model.nv

    def configuration(self, q: np.ndarray, bend: ArrayLike | None = None) -> np.ndarray:
        """Pinocchio configuration for joint angles ``q`` (rad) and bending angles ``bend``
        (rad, one per bending joint in velocity order of the bending joints; ``None`` = 0).

        Args:
            q: joint angles (n_joints,), rad (unchecked).
            bend: bending angles (n_bend,), rad, in the order of :attr:`bend_v` (``None``: 0).

        Returns:
            The segment model's configuration (nq_seg,).
        """
        qp = pin.neutral(self.model)
        c = self.continuous
        qi = self.joint_q
        qp[qi[~c]] = q[~c]
        qp[qi[c]] = np.cos(q[c])
        qp[qi[c] + 1] = np.sin(q[c])
        if bend is not None:
            qp[self.bend_q] = bend
        return qp

    @property
    def bend_v(self) -> np.ndarray:
        """Velocity indices of all bending joints (link by link, station by station)."""
        return np.concatenate([np.zeros(0, int)] + [lk.v_idx.reshape(-1) for lk in self.links])

    @property
    def bend_q(self) -> np.ndarray:
        """Configuration indices of all bending joints (same order as :attr:`bend_v`)."""
        ids = np.concatenate([np.zeros(0, int)] + [lk.joint_ids.reshape(-1) for lk in self.links])
        return np.array([self.model.idx_qs[int(j)] for j in ids], dtype=int)


def _bounded(jm: pin.JointModel) -> pin.JointModel | None:
    """The revolute joint (one angle) with the axis of an unbounded (cos, sin) joint, or None.

    Every joint of the segment model then has ``nq == nv``, so its configuration is the linear
    map ``T x`` of the reduced state, with no cos/sin in the hot path."""
    name = jm.shortname()
    if name in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}[name[-1]]()
    axis = getattr(jm, "axis", None)
    if name == "JointModelRevoluteUnboundedUnaligned" and axis is not None:
        return pin.JointModelRevoluteUnaligned(np.asarray(axis, dtype=float))
    return None


def _rod(mass: float, dx: float, cross: np.ndarray) -> pin.Inertia:
    """Slender rod of ``mass`` kg along local x from 0 to ``dx`` m, plus cross-section inertia."""
    I = cross.copy()
    I[1, 1] += mass * dx**2 / 12.0
    I[2, 2] += mass * dx**2 / 12.0
    return pin.Inertia(mass, np.array([dx / 2.0, 0.0, 0.0]), I)


def _station(x: float, dx: float, n_s: int) -> int:
    """Segment index whose span [k dx, (k+1) dx] contains the abscissa ``x`` (m)."""
    return int(np.clip(np.floor(x / dx + 1e-9), 0, n_s - 1))


def rotor_inertias(arm: Arm, rotor_inertia: ArrayLike | None) -> np.ndarray:
    """Per chain joint, the reflected rotor inertia ``J_r N^2`` (kg m^2) of a geared motor:
    Pinocchio's ``armature``, a kinetic energy ``J q_dot^2 / 2`` on the *relative* joint rate
    (the rotor spins N times faster than the joint).  ``None`` = none.

    Args:
        arm: the arm.
        rotor_inertia: one value for all joints or one per chain joint (n_joints,), kg m^2,
            finite and >= 0; ``None``: none.

    Returns:
        Rotor inertias (n_joints,), kg m^2.

    Raises:
        SegmentModelError: a value is negative or not finite, or the shape does not broadcast
            to (n_joints,).
    """
    if rotor_inertia is None:
        return np.zeros(arm.n_joints)
    J = np.broadcast_to(np.asarray(rotor_inertia, dtype=float), (arm.n_joints,)).copy()
    if not np.all(np.isfinite(J)) or np.any(J < 0):
        raise SegmentModelError(
            f"rotor_inertia = {np.asarray(rotor_inertia).tolist()}; expected finite values >= 0 "
            f"kg m^2, one per joint {list(arm.joint_names)} (or one for all)"
        )
    return J


def build_segment_model(
    arm: Arm, n_segments: int = 10, rotor_inertia: ArrayLike | None = None
) -> SegmentModel:
    """Build the :class:`SegmentModel` of ``arm`` with ``n_segments`` segments per flexible link
    (and optional motor rotor inertias, :func:`rotor_inertias`).

    Spring stiffnesses and masses as in the module docstring (conventions: docs/design.md,
    "Flexible dynamics").

    Args:
        arm: the arm.
        n_segments: rigid segments per flexible link, an integer >= 1.
        rotor_inertia: motor rotor inertias, kg m^2 (:func:`rotor_inertias`; ``None``: none).

    Returns:
        The :class:`SegmentModel`.

    Raises:
        SegmentModelError: ``n_segments`` or ``rotor_inertia`` is invalid, or the inertias
            merged on a flexible link do not add up.
    """
    if int(n_segments) != n_segments or n_segments < 1:
        raise SegmentModelError(f"n_segments = {n_segments!r}; expected an integer >= 1")
    n_s = int(n_segments)
    src = arm.model
    planes = arm.planes_per_link
    flex = {f.joint_id: f for f in arm.flexible}
    model = pin.Model()
    model.name = src.name + "_segments"
    model.gravity = pin.Motion(src.gravity)
    new_id = {0: 0}  # original joint id -> new joint id
    # per flexible joint: list of (new joint id, SE3 of the segment frame in the link joint frame)
    seg_frames: dict[int, list[tuple[int, pin.SE3]]] = {}
    seg_links: dict[int, SegmentLink] = {}

    def place(p: int, placement: pin.SE3) -> tuple[int, pin.SE3]:
        """New parent joint and placement for something attached to original joint ``p``."""
        if p not in flex:
            return new_id[p], placement
        f = flex[p]
        dx = f.length / n_s
        x = float(f.beam_rotation[:, 0] @ placement.translation)
        if x < 1e-9 * f.length:
            return new_id[p], placement
        k = n_s if x > (1 - 1e-9) * f.length else _station(x, dx, n_s)
        jid, S = seg_frames[p][k]
        return jid, S.inverse() * placement

    for j in range(1, src.njoints):
        p = src.parents[j]
        parent, placement = place(p, src.jointPlacements[j])
        jm = src.joints[j]
        lo = src.lowerPositionLimit[jm.idx_q : jm.idx_q + jm.nq]
        hi = src.upperPositionLimit[jm.idx_q : jm.idx_q + jm.nq]
        bounded = _bounded(jm)
        if bounded is not None:  # continuous joint as an angle: q_seg linear in the state
            jm, lo, hi = bounded, np.array([-1e10]), np.array([1e10])
        jid = model.addJoint(
            parent,
            jm,
            placement,
            src.names[j],
            src.effortLimit[jm.idx_v : jm.idx_v + jm.nv] if bounded is None else np.array([1e10]),
            src.velocityLimit[jm.idx_v : jm.idx_v + jm.nv] if bounded is None else np.array([1e10]),
            lo,
            hi,
        )
        model.addJointFrame(jid)
        new_id[j] = jid
        if j in flex:
            f = flex[j]
            seg_frames[j], seg_links[j] = _add_link_chain(model, jid, f, n_s, planes)
    # inertias: every body merged on a joint, re-attached where it sits
    for j in range(1, src.njoints):
        pieces = _body_pieces(src, j, flex.get(j))
        for Y in pieces:
            if j in flex:
                parent, placement = place(j, pin.SE3(np.eye(3), Y.lever))
                Yc = pin.SE3(np.eye(3), -Y.lever).act(Y)  # about its own centre of mass
                model.appendBodyToJoint(parent, Yc, placement)
            else:
                model.appendBodyToJoint(new_id[j], Y, pin.SE3.Identity())
    for jt, Jr in zip(arm.joints, rotor_inertias(arm, rotor_inertia), strict=True):
        model.armature[model.idx_vs[new_id[jt.joint_id]]] += Jr
    # frames (joint frames first so that names resolve the same way)
    for fr in src.frames:
        if fr.type == pin.FrameType.JOINT or fr.name == "universe":
            continue
        parent, placement = place(fr.parentJoint, fr.placement)
        parent_frame = model.getFrameId(model.names[parent], pin.FrameType.JOINT) if parent else 0
        model.addFrame(
            pin.Frame(fr.name, parent, parent_frame, placement, fr.type, pin.Inertia.Zero()),
            False,
        )
    data = model.createData()
    chain_new = [new_id[jt.joint_id] for jt in arm.joints]
    joint_v = np.array([model.idx_vs[j] for j in chain_new], dtype=int)
    joint_q = np.array([model.idx_qs[j] for j in chain_new], dtype=int)
    # continuous joints are plain revolute joints here (one angle), see _bounded
    continuous = np.zeros(len(arm.joints), dtype=bool)
    return SegmentModel(
        model=model,
        data=data,
        joint_v=joint_v,
        joint_q=joint_q,
        continuous=continuous,
        links=tuple(seg_links[f.joint_id] for f in arm.flexible),
        tip_frame=model.getFrameId(arm.tip_frame),
        division_frame=model.getFrameId(arm.division_frame),
        n_segments=n_s,
        joint_map=dict(new_id),
    )


def _add_link_chain(
    model: pin.Model, jid: int, f: FlexibleLink, n_s: int, planes: int
) -> tuple[list[tuple[int, pin.SE3]], SegmentLink]:
    """Add the bending joints and segment bodies of flexible link ``f`` under joint ``jid``.

    Stations 0 .. n_s: station k at ``x = k dx``; segment k (a rigid rod) spans stations k and
    k + 1; station n_s is the tip joint, which carries only the bodies at the tip.
    """
    dx = f.length / n_s
    R = f.beam_rotation
    # cross-section inertia per unit length: URDF rotational inertia about the COM in beam axes,
    # minus the slender-rod part, distributed along the link
    Ic = R.T @ f.beam_inertia.inertia @ R
    m_urdf = f.beam_inertia.mass
    cross = np.zeros((3, 3))
    if m_urdf > 0:
        rod = m_urdf * f.length**2 / 12.0
        cross = Ic.copy()
        cross[1, 1] = max(cross[1, 1] - rod, 0.0)
        cross[2, 2] = max(cross[2, 2] - rod, 0.0)
        cross *= (f.rho_A * f.length / m_urdf) / n_s
    stiff_planes = (f.EI, f.EI_z)[:planes]
    frames, v_idx, stiffness, joint_ids = [], [], [], []
    parent = jid
    for k in range(n_s + 1):
        placement = pin.SE3(R, np.zeros(3)) if k == 0 else pin.SE3(np.eye(3), np.array([dx, 0, 0]))
        ids, vs, ks = [], [], []
        for plane in range(planes):
            jm = pin.JointModelRZ() if plane == 0 else pin.JointModelRevoluteUnaligned(0, -1, 0)
            sid = model.addJoint(
                parent,
                jm,
                placement if plane == 0 else pin.SE3.Identity(),
                f"{f.link}_bend{plane + 1}_{k}",
            )
            model.addJointFrame(sid)
            ids.append(sid)
            vs.append(model.idx_vs[sid])
            ks.append((2.0 if k in (0, n_s) else 1.0) * stiff_planes[plane] / dx)
            parent = sid
        if k < n_s:
            model.appendBodyToJoint(parent, _rod(f.rho_A * dx, dx, cross), pin.SE3.Identity())
        frames.append((parent, pin.SE3(R, R[:, 0] * (k * dx))))
        joint_ids.append(ids)
        v_idx.append(vs)
        stiffness.append(ks)
    link = SegmentLink(
        v_idx=np.array(v_idx, dtype=int),
        stiffness=np.array(stiffness),
        joint_ids=np.array(joint_ids, dtype=int),
        tip_joint=parent,
        dx=dx,
    )
    return frames, link


def _body_pieces(src: pin.Model, j: int, f: FlexibleLink | None) -> list:
    """The inertias merged on joint ``j``: the whole body for rigid links; for a flexible link the
    bodies merged on it by fixed joints, one per fixed joint (its own URDF inertial dropped)."""
    total = src.inertias[j]
    if f is None:
        return [total]
    pieces = []
    acc = pin.Inertia.Zero()
    for fr in src.frames:
        if fr.parentJoint == j and fr.type == pin.FrameType.FIXED_JOINT and fr.inertia.mass > 0:
            Y = fr.placement.act(fr.inertia)
            pieces.append(Y)
            acc = acc + Y
    rest = total - f.beam_inertia - acc
    if rest.mass > 1e-12 * max(total.mass, 1.0):
        pieces.append(rest)
    elif rest.mass < -1e-9 * max(total.mass, 1.0):
        raise SegmentModelError(
            f"link {f.link!r}: the inertias merged on joint {f.joint!r} do not add up "
            f"(remainder mass {rest.mass:g} kg)"
        )
    return pieces
