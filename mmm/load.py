"""``mmm.load``: build an :class:`~mmm.arm.Arm` from an annotated URDF (and optional sidecar)."""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from .annotations import Annotations, parse_sidecar, parse_urdf_annotations
from .arm import Arm, JointInfo, _joint_kind, _perp_basis, resolve_flexible
from .errors import AnnotationError, MissingFileError, MmmError

__all__ = ["LinkInertial", "example_robot_data_dir", "load"]


class UrdfError(MmmError, ValueError):
    """A URDF that cannot be used as a serial macro-micro arm."""


@dataclass(frozen=True)
class LinkInertial:
    """A URDF ``<inertial>``: mass (kg), com (m) and 3x3 inertia (kg m^2) in the link frame."""

    mass: float
    com: np.ndarray
    rotation: np.ndarray
    inertia: np.ndarray

    def to_pin(self) -> pin.Inertia:
        rotated = self.rotation @ self.inertia @ self.rotation.T
        return pin.Inertia(self.mass, self.com, rotated)


def example_robot_data_dir() -> Path:
    """The folder that holds ``example-robot-data``'s robots (for ``package_dirs``)."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            root = Path(str(dist.locate_file(f)))
            while root.name != "example-robot-data":
                root = root.parent
            return root.parent
    raise MmmError("example-robot-data is installed but its robots/ folder was not found")


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    return np.array([float(x) for x in text.split()])


def _link_inertials(root) -> dict[str, LinkInertial | None]:
    out: dict[str, LinkInertial | None] = {}
    for link in root.findall("link"):
        iner = link.find("inertial")
        if iner is None:
            out[link.get("name")] = None
            continue
        mass_el = iner.find("mass")
        mass = float(mass_el.get("value")) if mass_el is not None else 0.0
        origin = iner.find("origin")
        com = _floats(origin.get("xyz") if origin is not None else None, 3)
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
        I = np.zeros((3, 3))
        i_el = iner.find("inertia")
        if i_el is not None:
            g = {k: float(i_el.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            I = np.array(
                [
                    [g["ixx"], g["ixy"], g["ixz"]],
                    [g["ixy"], g["iyy"], g["iyz"]],
                    [g["ixz"], g["iyz"], g["izz"]],
                ]
            )
        R = pin.rpy.rpyToMatrix(*rpy)
        out[link.get("name")] = LinkInertial(mass, com, R, I)
    return out


def _read_source(source) -> tuple[str, str | None]:
    if isinstance(source, Path) or (
        isinstance(source, str) and not source.lstrip().startswith("<")
    ):
        path = Path(source)
        if not path.is_file():
            raise MissingFileError(f"URDF file {str(path)!r} does not exist")
        return path.read_text(), str(path)
    if isinstance(source, str):
        return source, None
    raise UrdfError(f"expected a URDF path or XML string, got {type(source).__name__}")


def _chain_to(model: pin.Model, joint_id: int) -> list[int]:
    chain = []
    while joint_id > 0:
        chain.append(joint_id)
        joint_id = model.parents[joint_id]
    return chain[::-1]


def _frame_id(model: pin.Model, name: str, attribute: str) -> int:
    if not model.existFrame(name):
        valid = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise AnnotationError(
            f'<mmm:arm>: {attribute}="{name}" is not a frame of the model; body frames: {valid}',
            element="mmm:arm",
            attribute=attribute,
            valid=valid,
        )
    return model.getFrameId(name)


def load(
    source: str | Path,
    annotations: str | Path | None = None,
    package_dirs=None,
) -> Arm:
    """Load a macro-micro arm from a URDF path (or XML string) with mmm annotations.

    ``annotations``: optional TOML sidecar whose entries override the URDF's own ``<mmm:*>``
    elements (see :mod:`mmm.annotations` for the schema).  ``package_dirs``: folders where
    ``package://`` mesh paths resolve (only needed for visualisation).
    """
    xml, path = _read_source(source)
    ann = parse_urdf_annotations(xml, source=path or "<urdf string>")
    annotation_text = ""
    if annotations is not None:
        side = parse_sidecar(annotations)
        ann = ann.merged(side)
        annotation_text = Path(annotations).read_text()
    try:
        model = pin.buildModelFromXML(xml)
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        raise UrdfError(
            f"{path or '<urdf string>'}: Pinocchio could not parse the URDF: {exc}"
        ) from None
    root = etree.fromstring(xml.encode())
    inertials = _link_inertials(root)
    return _build_arm(model, ann, inertials, xml, path, package_dirs, annotation_text)


def _build_arm(model, ann: Annotations, inertials, xml, path, package_dirs, annotation_text) -> Arm:
    spec = ann.arm
    if spec.tip_frame is None or spec.division_frame is None:
        missing = "tip_frame" if spec.tip_frame is None else "division_frame"
        raise AnnotationError(
            f'<mmm:arm>: attribute {missing} is required (declare <mmm:arm division_frame="..." '
            'tip_frame="..."/> in the URDF or [arm] in the sidecar)',
            element="mmm:arm",
            attribute=missing,
        )
    tip_fid = _frame_id(model, spec.tip_frame, "tip_frame")
    div_fid = _frame_id(model, spec.division_frame, "division_frame")
    chain_ids = [
        j for j in _chain_to(model, model.frames[tip_fid].parentJoint) if model.joints[j].nv > 0
    ]
    div_joint = model.frames[div_fid].parentJoint
    if div_joint != 0 and div_joint not in chain_ids:
        raise AnnotationError(
            f'<mmm:arm>: division_frame="{spec.division_frame}" is not on the chain from the base '
            f'to tip_frame="{spec.tip_frame}" (chain joints: {[model.names[j] for j in chain_ids]})',
            element="mmm:arm",
            attribute="division_frame",
        )
    n_macro = chain_ids.index(div_joint) + 1 if div_joint != 0 else 0
    names = [model.names[j] for j in chain_ids]
    for attr, listed, derived in (
        ("macro", spec.macro, names[:n_macro]),
        ("micro", spec.micro, names[n_macro:]),
    ):
        if listed is None:
            continue
        for other, other_list in (("macro", spec.macro), ("micro", spec.micro)):
            if other != attr and other_list is not None:
                both = sorted(set(listed) & set(other_list))
                if both:
                    raise AnnotationError(
                        f"<mmm:arm>: joints {both} are listed as both macro and micro",
                        element="mmm:arm",
                        attribute=attr,
                    )
        for j in listed:
            if j not in names:
                valid = [n for n in model.names[1:]]
                where = (
                    "is not a joint of the model"
                    if j not in valid
                    else ("is not an actuated joint on the chain from the base to the tip")
                )
                raise AnnotationError(
                    f'<mmm:arm>: {attr}="{" ".join(listed)}": joint {j!r} {where}; '
                    f"{attr} joints here: {derived}",
                    element="mmm:arm",
                    attribute=attr,
                    valid=derived,
                )
        if list(listed) != list(derived):
            raise AnnotationError(
                f'<mmm:arm>: {attr}="{" ".join(listed)}" does not match the chain: between '
                f"{'the base' if attr == 'macro' else spec.division_frame!r} and "
                f"{spec.division_frame if attr == 'macro' else spec.tip_frame!r} the actuated "
                f"joints are {derived}",
                element="mmm:arm",
                attribute=attr,
                valid=derived,
            )
    if n_macro == 0 or n_macro == len(chain_ids):
        raise AnnotationError(
            f"<mmm:arm>: the partition gives {n_macro} macro and {len(chain_ids) - n_macro} micro "
            "joints; both sub-arms need at least one joint",
            element="mmm:arm",
        )
    for jname in ann.joints:
        if jname not in names:
            raise AnnotationError(
                f'<mmm:joint name="{jname}">: not an actuated joint of the chain; valid: {names}',
                element="mmm:joint",
                attribute="name",
                valid=names,
            )
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    chain: list[JointInfo] = []
    world_axes = []
    kinds = []
    for jid in chain_ids:
        jm = model.joints[jid]
        kind = _joint_kind(jm)
        if kind is None or jm.nv != 1:
            raise UrdfError(
                f"joint {model.names[jid]!r} is of type {jm.shortname()}; supported on the chain: "
                "revolute, continuous, prismatic"
            )
        Jl = pin.computeJointJacobian(model, data, q0, jid)[:, jm.idx_v]
        axis = Jl[3:] if kind != "prismatic" else Jl[:3]
        axis = axis / np.linalg.norm(axis)
        lo, hi = -np.inf, np.inf
        if kind != "continuous":
            lo = float(model.lowerPositionLimit[jm.idx_q])
            hi = float(model.upperPositionLimit[jm.idx_q])
            if not np.isfinite(lo) or lo < -1e10:
                lo = -np.inf
            if not np.isfinite(hi) or hi > 1e10:
                hi = np.inf
        js = ann.joints.get(model.names[jid])
        chain.append(
            JointInfo(
                name=model.names[jid],
                joint_id=jid,
                kind=kind,
                idx_q=jm.idx_q,
                idx_v=jm.idx_v,
                lower=lo,
                upper=hi,
                cost=js.cost if js else 1.0,
                weight=js.weight if js else 1.0,
                axis_local=axis,
            )
        )
        world_axes.append(data.oMi[jid].rotation @ axis)
        kinds.append(kind)
    rev_axes = [a for a, k in zip(world_axes, kinds, strict=True) if k != "prismatic"]
    planar_axis = None
    if rev_axes and all(np.linalg.norm(np.cross(rev_axes[0], a)) < 1e-9 for a in rev_axes):
        n = rev_axes[0]
        if all(
            abs(a @ n) < 1e-9 for a, k in zip(world_axes, kinds, strict=True) if k == "prismatic"
        ):
            planar_axis = n
    plane = normal = None
    if planar_axis is not None:
        plane = _perp_basis(planar_axis)
        normal = np.cross(plane[:, 0], plane[:, 1])
    flexible = []
    links_in_urdf = dict(inertials)
    local_axis = None
    for fspec in ann.flexible.values():
        if planar_axis is not None:
            # the plane normal expressed in the link's joint frame (for prismatic drivers)
            fid = model.getFrameId(fspec.link) if model.existFrame(fspec.link) else None
            if fid is not None:
                local_axis = data.oMi[model.frames[fid].parentJoint].rotation.T @ planar_axis
        flexible.append(resolve_flexible(model, chain, n_macro, fspec, links_in_urdf, local_axis))
    flexible.sort(key=lambda f: f.macro_index)
    if len({f.joint_id for f in flexible}) != len(flexible):
        raise AnnotationError(
            "<mmm:flexible>: two flexible links are driven by the same joint (merged by fixed "
            "joints); annotate one of them",
            element="mmm:flexible",
        )
    return Arm(
        model,
        chain=chain,
        n_macro=n_macro,
        division_frame=spec.division_frame,
        tip_frame=spec.tip_frame,
        flexible=flexible,
        plane=plane,
        normal=normal,
        urdf_xml=xml,
        urdf_path=path,
        package_dirs=tuple(str(p) for p in (package_dirs or ())),
        annotation_text=annotation_text,
    )
