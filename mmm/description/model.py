"""The resolved description of a macro-micro arm: its joints, flexible links and partition.

:class:`ArmDescription` is what :func:`mmm.description.describe` builds from an annotated URDF
(and optional sidecar): the Pinocchio model, the actuated base-to-tip chain (:class:`JointInfo`,
one per joint coordinate, macro first), the flexible macro links resolved against the model
(:class:`FlexibleLink`), and the plane of motion for planar arms.  The kinematics layer
(:class:`mmm.Arm`) is built on it.  Deflection conventions (beam frames ``u, n1, n2``): see
docs/design.md, section "Deflection coordinates".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import AnnotationError

if TYPE_CHECKING:
    from .annotations import FlexibleSpec
    from .urdf import LinkInertial

__all__ = [
    "ArmDescription",
    "FlexibleLink",
    "JointInfo",
    "joint_kind",
    "perp_basis",
    "resolve_flexible",
]


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint of the chain.

    kind: "revolute", "continuous" or "prismatic"; lower/upper: limits (rad or m, +-inf when
    unbounded); cost: eq. (30); weight: k of eq. (33); axis_local: unit axis in the joint frame;
    velocity_limit: the URDF's ``<limit velocity=...>`` (rad/s, m/s for prismatic joints;
    ``inf`` when the URDF gives none or 0); rotor_inertia: ``<mmm:joint rotor_inertia=...>``,
    the motor's reflected rotor inertia (kg m^2, kg on prismatic joints; ``None``: not given).
    """

    name: str
    joint_id: int
    kind: str
    idx_q: int
    idx_v: int
    lower: float
    upper: float
    cost: float
    weight: float
    axis_local: np.ndarray
    velocity_limit: float = float("inf")
    rotor_inertia: float | None = None


@dataclass(frozen=True)
class FlexibleLink:
    """A flexible macro link, resolved against the model.

    joint/joint_id: the macro joint that drives the link (its Pinocchio body);
    tip_joint_id: the next chain joint, whose origin is the link tip;
    tip_point: the tip in the joint frame (m); beam_rotation: 3x3, columns u, n1, n2 in the joint
    frame; length (m), EI (N m^2, plane 1), EI_z (N m^2, plane 2), rho_A (kg/m), modes, damping
    (ratio), eps_max (m), alpha_max (rad); beam_inertia: the URDF link's own inertial (the part
    that the distributed beam mass stands for) in the joint frame; macro_index: position of the
    driving joint in the macro.
    """

    link: str
    joint: str
    joint_id: int
    tip_joint_id: int
    macro_index: int
    tip_point: np.ndarray
    beam_rotation: np.ndarray
    length: float
    EI: float
    EI_z: float
    rho_A: float
    modes: int
    damping: float
    eps_max: float
    alpha_max: float
    beam_inertia: pin.Inertia

    @property
    def mass(self) -> float:
        """Beam mass rho_A * length, kg."""
        return self.rho_A * self.length

    @property
    def beam_frame(self) -> pin.SE3:
        """Placement of the beam frame ``B_i`` in the joint frame (origin at the tip, m; axes
        ``u, n1, n2``: docs/design.md, "Deflection coordinates")."""
        return pin.SE3(self.beam_rotation, self.tip_point)


def joint_kind(jmodel: pin.JointModel) -> str | None:
    """The mmm kind of a Pinocchio joint model.

    Args:
        jmodel: a Pinocchio joint model (``model.joints[i]``).

    Returns:
        ``"revolute"``, ``"continuous"`` (unbounded revolute) or ``"prismatic"``; ``None`` for
        any other joint type (spherical, free flyer, planar, ...).
    """
    name = jmodel.shortname()
    if name.startswith("JointModelRUB") or name == "JointModelRevoluteUnboundedUnaligned":
        return "continuous"
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return "revolute"
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return "prismatic"
    return None


def perp_basis(normal: np.ndarray) -> np.ndarray:
    """Columns e1, e2 spanning the plane normal to ``normal``; x, y when normal is +-z.

    Args:
        normal: the plane's normal, shape (3,) (any non-zero length; its sign does not matter).

    Returns:
        Orthonormal basis of the plane, shape (3, 2): ``e1``, ``e2`` with ``e1 x e2`` along
        the normal flipped so that its largest component is positive.
    """
    n = normal / np.linalg.norm(normal)
    if n[int(np.argmax(np.abs(n)))] < 0:
        n = -n
    axes = np.eye(3)
    e1 = axes[int(np.argmin(np.abs(n)))] if abs(n[2]) < 1 - 1e-12 else axes[0]
    e1 = e1 - n * (n @ e1)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.column_stack([e1, e2])


@dataclass(frozen=True)
class ArmDescription:
    """Everything :class:`mmm.Arm` is built from.

    model: the Pinocchio model (as parsed, fixed joints merged); chain: one :class:`JointInfo`
    per actuated chain joint, base to tip; n_macro: how many of them are macro joints;
    division_frame / tip_frame: frame names; flexible: one :class:`FlexibleLink` per flexible
    link, in macro order; plane: 3x2 basis of the plane of motion (``None`` for spatial arms);
    normal: its unit normal; urdf_xml: the URDF text (annotations inlined for composed arms);
    urdf_path: the file it came from (``None`` for strings); package_dirs: mesh folders;
    annotation_text: the sidecar's text (empty without a sidecar); task: ``"position"`` or
    ``"pose"`` (``<mmm:arm task>``, docs/pose.md).
    """

    model: pin.Model
    chain: tuple[JointInfo, ...]
    n_macro: int
    division_frame: str
    tip_frame: str
    flexible: tuple[FlexibleLink, ...]
    plane: np.ndarray | None
    normal: np.ndarray | None
    urdf_xml: str = ""
    urdf_path: str | None = None
    package_dirs: tuple[str, ...] = ()
    annotation_text: str = ""
    task: str = "position"


def resolve_flexible(
    model: pin.Model,
    chain: Sequence[JointInfo],
    n_macro: int,
    spec: FlexibleSpec,
    urdf_links: Mapping[str, LinkInertial | None],
    planar_axis: np.ndarray | None,
) -> FlexibleLink:
    """Resolve one ``FlexibleSpec`` against the model (defaults for length and rho_A).

    The beam frame's axes ``u, n1, n2`` follow docs/design.md, "Deflection coordinates".

    Args:
        model: the Pinocchio model.
        chain: the actuated base-to-tip chain, macro first.
        n_macro: number of macro joints in ``chain``.
        spec: the link's annotation as written.
        urdf_links: link name -> URDF inertial (``None`` without ``<inertial>``), every link.
        planar_axis: for a planar arm the plane normal in the link's joint frame, shape (3,)
            (the bending axis of a link driven by a prismatic joint); ``None`` otherwise (then
            +z is used for prismatic drivers).

    Returns:
        The :class:`FlexibleLink`: length (m) defaults to the distance to the next chain joint,
        rho_A (kg/m) to the URDF link mass / length, EI_z (N m^2) to EI.

    Raises:
        AnnotationError: unknown link, not a macro link, no child joint on the chain, zero
            length, length or rho_A inconsistent with the URDF (1 %), or a link along its
            joint axis.
    """
    element = f'<mmm:flexible> of link "{spec.link}"'
    macro_ids = [j.joint_id for j in chain[:n_macro]]
    all_ids = [j.joint_id for j in chain]
    fid = model.getFrameId(spec.link) if model.existFrame(spec.link) else None
    if fid is None or spec.link not in urdf_links:
        raise AnnotationError(
            f"{element}: no link named {spec.link!r} in the URDF; links: {sorted(urdf_links)}",
            element="mmm:flexible",
            attribute="link",
            valid=sorted(urdf_links),
        )
    body_joint = model.frames[fid].parentJoint
    if body_joint not in macro_ids:
        macro_links = [
            model.frames[f].name
            for f in range(len(model.frames))
            if model.frames[f].type == pin.FrameType.BODY
            and model.frames[f].parentJoint in macro_ids
        ]
        raise AnnotationError(
            f"{element}: link {spec.link!r} is not a link of the macro chain; flexible links "
            f"must be driven by a macro joint; macro links: {macro_links}",
            element="mmm:flexible",
            attribute="link",
            valid=macro_links,
        )
    k = all_ids.index(body_joint)
    if k + 1 >= len(all_ids):
        raise AnnotationError(
            f"{element}: link {spec.link!r} has no child joint on the chain, so it has no tip",
            element="mmm:flexible",
            attribute="link",
        )
    tip_id = all_ids[k + 1]
    # The tip joint must be a direct child of the link body.
    if model.parents[tip_id] != body_joint:
        raise AnnotationError(
            f"{element}: the chain joint after link {spec.link!r} ({model.names[tip_id]!r}) is not "
            "attached to it",
            element="mmm:flexible",
            attribute="link",
        )
    tip_point = model.jointPlacements[tip_id].translation.copy()
    dist = float(np.linalg.norm(tip_point))
    if dist < 1e-9:
        raise AnnotationError(
            f"{element}: link {spec.link!r} has zero length (its child joint "
            f"{model.names[tip_id]!r} sits at its origin)",
            element="mmm:flexible",
            attribute="length",
        )
    length = spec.length if spec.length is not None else dist
    if abs(length - dist) > 0.01 * dist:
        raise AnnotationError(
            f"{element}: length={length:g} m disagrees with the distance {dist:g} m from joint "
            f"{model.names[body_joint]!r} to joint {model.names[tip_id]!r}",
            element="mmm:flexible",
            attribute="length",
            valid=dist,
        )
    inertial = urdf_links[spec.link]
    mass = inertial.mass if inertial is not None else 0.0
    if spec.rho_A is None:
        if mass <= 0:
            raise AnnotationError(
                f"{element}: rho_A not given and link {spec.link!r} has no inertial mass to "
                "derive it from",
                element="mmm:flexible",
                attribute="rho_A",
            )
        rho_A = mass / length
    else:
        rho_A = spec.rho_A
        if mass > 0 and abs(rho_A * length - mass) > 0.01 * mass:
            raise AnnotationError(
                f"{element}: rho_A={rho_A:g} kg/m gives {rho_A * length:g} kg over {length:g} m "
                f"but the link's inertial mass is {mass:g} kg (they must agree within 1 %)",
                element="mmm:flexible",
                attribute="rho_A",
                valid=mass / length,
            )
    u = tip_point / dist
    a = chain[k].axis_local
    if chain[k].kind == "prismatic":
        a = planar_axis if planar_axis is not None else np.array([0.0, 0.0, 1.0])
    n1 = np.cross(a, u)
    if np.linalg.norm(n1) < 1e-9:
        raise AnnotationError(
            f"{element}: link {spec.link!r} lies along its joint axis; its bending plane is "
            "undefined",
            element="mmm:flexible",
            attribute="link",
        )
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(u, n1)
    beam_inertia = inertial.to_pin() if inertial is not None else pin.Inertia.Zero()
    return FlexibleLink(
        link=spec.link,
        joint=model.names[body_joint],
        joint_id=body_joint,
        tip_joint_id=tip_id,
        macro_index=k,
        tip_point=tip_point,
        beam_rotation=np.column_stack([u, n1, n2]),
        length=float(length),
        EI=spec.EI,
        EI_z=spec.EI_z if spec.EI_z is not None else spec.EI,
        rho_A=float(rho_A),
        modes=spec.modes,
        damping=spec.damping,
        eps_max=spec.eps_max,
        alpha_max=spec.alpha_max,
        beam_inertia=beam_inertia,
    )
