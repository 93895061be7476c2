"""``describe``: the :class:`~mmm.description.model.ArmDescription` of an annotated URDF.

The annotations (``<mmm:*>`` elements, optionally overridden by a TOML sidecar) are read by
:mod:`mmm.description.annotations`; the URDF is parsed by Pinocchio and checked as written by
:mod:`mmm.description.urdf`; this module resolves the partition (macro and micro joints,
division and tip frames) and the flexible links against the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import AnnotationError, InternalError, UrdfError
from .annotations import Annotations, ArmSpec, parse_sidecar, parse_urdf_annotations
from .division import resolve_division
from .model import ArmDescription, FlexibleLink, JointInfo, joint_kind, perp_basis, resolve_flexible
from .robots import resolve, sidecar_file
from .urdf import LinkInertial, UrdfTree, check_package_uris, link_inertials, read_source, urdf_tree
from .values import check_values

__all__ = ["build_description", "describe"]


def _chain_to(model: pin.Model, joint_id: int) -> list[int]:
    chain: list[int] = []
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


def describe(
    source: str | Path,
    annotations: str | Path | None = None,
    package_dirs: Sequence[str | Path] | None = None,
) -> ArmDescription:
    """Describe a macro-micro arm from a URDF path (or XML string) with mmm annotations.

    Args:
        source: URDF file path, the URDF's XML text, or a robot name
            (:func:`mmm.description.robots.resolve`: ``"paper_4dof"``; compositions such as
            ``"ur5_flexible"`` go through :func:`mmm.description.named.describe_named`).
        annotations: optional TOML sidecar (a path or a bundled file's name) whose entries
            override the URDF's own ``<mmm:*>`` elements (schema:
            :mod:`mmm.description.annotations`, docs/annotations.md).
        package_dirs: folders where ``package://`` mesh paths resolve (only needed for
            visualisation).

    Returns:
        The resolved :class:`~mmm.description.model.ArmDescription`.

    Raises:
        MissingFileError: a file does not exist.
        UrdfError: the URDF cannot be parsed or is not a serial macro-micro arm.
        AnnotationError: malformed or inconsistent annotations.
    """
    resolved = resolve(source)
    if resolved.composition is not None:
        raise AnnotationError(
            f"{source!r} names a composition: load it with mmm.load (or "
            "mmm.description.describe_named), not describe"
        )
    if resolved.path is not None:
        source = resolved.path
    if resolved.package_dirs:
        package_dirs = [*(package_dirs or ()), *resolved.package_dirs]
    if annotations is not None:
        annotations = sidecar_file(annotations)
    xml, path = read_source(source)
    name = path or "<urdf string>"
    ann = parse_urdf_annotations(xml, source=name)
    annotation_text = ""
    if annotations is not None:
        side = parse_sidecar(annotations)
        ann = ann.merged(side)
        annotation_text = Path(annotations).read_text()
    root = etree.fromstring(xml.encode())
    if root.tag != "robot":
        raise UrdfError(f"{name} is not a URDF: its root element is <{root.tag}>, expected <robot>")
    tree = urdf_tree(root, name)
    check_values(root, name)
    if package_dirs:
        check_package_uris(root, package_dirs, name)
    try:
        model = pin.buildModelFromXML(xml)
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        raise UrdfError(f"{name}: Pinocchio could not parse the URDF: {exc}") from None
    inertials = link_inertials(root)
    return build_description(model, ann, inertials, xml, path, package_dirs, annotation_text, tree)


def _check_tree(tree: UrdfTree, ann: Annotations, chain_names: list[str], first_micro: str) -> None:
    """Structural checks on the URDF tree: flexible links on the macro's path (base to the
    division frame, or to the link a side-branch flange hangs from) with a child joint towards
    the tip, no mimic joint on the chain."""
    spec = ann.arm
    if spec.tip_frame is None or spec.division_frame is None:
        raise InternalError("_check_tree needs resolved tip and division frames")
    tip_link = tree.link_of(spec.tip_frame)
    if tip_link is None:
        return  # frames added by other means (e.g. composition) are checked on the model
    path = tree.path_to(tip_link)
    div_link = tree.link_of(spec.division_frame)
    if div_link is None:  # a frame added at the micro's base: the first micro joint's parent
        div_link = tree.joints[first_micro][1] if first_micro in tree.joints else None
    if div_link is None:
        return
    # a flange on a side branch (fixed joints, checked on the model): its branch point
    while div_link not in path and div_link in tree.parent_joint:
        div_link = tree.joints[tree.parent_joint[div_link]][1]
    if div_link not in path:
        return
    macro_path = path[: path.index(div_link) + 1]
    for link in ann.flexible:
        element = f'<mmm:flexible> of link "{link}"'
        if link not in tree.parent_joint and link != tree.root:
            continue  # unknown link: resolve_flexible reports it
        if not tree.children(link):
            raise AnnotationError(
                f"{element}: link {link!r} has no child joint, so it has no tip to deflect; a "
                f"flexible link must be a macro link with a child joint towards the division "
                f"frame (macro path: {macro_path})",
                element="mmm:flexible",
                attribute="link",
                valid=macro_path,
            )
        if link not in macro_path:
            raise AnnotationError(
                f"{element}: link {link!r} is not a link of the macro chain (the path from "
                f"the base to the division frame {spec.division_frame!r}: {macro_path}); "
                "flexible links must be macro links with a child joint towards the tip",
                element="mmm:flexible",
                attribute="link",
                valid=macro_path,
            )
    for joint, master in tree.mimic.items():
        if joint in chain_names:
            raise UrdfError(
                f"joint {joint!r} mimics {master!r} (URDF <mimic>) and lies on the chain from the "
                "base to the tip; mmm supports mimic joints only off that chain (e.g. gripper "
                "fingers, held at their neutral value)"
            )


def _check_not_deficient(names: list[str], n_macro: int, task_dim: int, spec: ArmSpec) -> None:
    """Each sub-arm needs at least as many joints as its task has dimensions: ``task_dim`` for
    the macro (the division point's position) and for the micro of a position task, 6 for the
    micro of a pose task (docs/pose.md).  The paper's sub-arms (section 2) have exactly as many
    (non-redundant); one with more is *redundant* and accepted: its self-motion is resolved by
    the rule of docs/redundancy.md (:mod:`mmm.kinematics.redundant_ik`).  One with fewer cannot
    place its end on a task point and is refused."""
    kind = "planar" if task_dim == 2 else "spatial"
    if spec.task == "pose" and task_dim == 2:
        raise AnnotationError(
            '<mmm:arm>: task="pose" needs a spatial arm (a 6-D tip pose); this arm is planar: '
            'use task="position" (the default)',
            element="mmm:arm",
            attribute="task",
            valid=["position"],
        )
    for which, joints in (("macro", names[:n_macro]), ("micro", names[n_macro:])):
        need = 6 if (which == "micro" and spec.task == "pose") else task_dim
        if len(joints) >= need:
            continue
        if need == 6:
            raise AnnotationError(
                f'<mmm:arm>: task="pose": the micro has {len(joints)} joints {joints} but the '
                "tip pose has 6 dimensions (position and orientation); a pose micro needs at "
                'least 6 joints: use task="position" or a longer micro',
                element="mmm:arm",
                attribute="task",
            )
        raise AnnotationError(
            f"<mmm:arm>: the {which} has {len(joints)} joints {joints} but the task space of this "
            f"{kind} arm has {task_dim} dimensions; a sub-arm needs at least {task_dim} joints "
            f"(as many for the paper's non-redundant sub-arms, more for a redundant one); this "
            f"{which} is deficient: move division_frame={spec.division_frame!r} or tip_frame="
            f"{spec.tip_frame!r} so that each sub-arm has at least {task_dim}",
            element="mmm:arm",
            attribute=which,
        )


def build_description(
    model: pin.Model,
    ann: Annotations,
    inertials: dict[str, LinkInertial | None],
    xml: str,
    path: str | None,
    package_dirs: Sequence[str | Path] | None,
    annotation_text: str,
    tree: UrdfTree | None = None,
) -> ArmDescription:
    """Resolve ``ann`` against the Pinocchio ``model`` (partition, joints, flexible links).

    Args:
        model: the Pinocchio model of the URDF.
        ann: the annotations (URDF and sidecar merged).
        inertials: link name -> URDF inertial (:func:`~mmm.description.urdf.link_inertials`).
        xml: the URDF text (stored in the description).
        path: the URDF file, or ``None`` for a string.
        package_dirs: mesh folders (stored in the description).
        annotation_text: the sidecar's text (empty without a sidecar).
        tree: the URDF link tree as written, for structural checks (``None`` skips them, e.g.
            for frames added by composition).

    Returns:
        The :class:`~mmm.description.model.ArmDescription`.

    Raises:
        AnnotationError: missing or unknown frames, a partition that does not match the
            chain, a deficient sub-arm (fewer joints than task dimensions), or malformed
            flexible links.
        UrdfError: an unsupported joint type or a mimic joint on the chain.
    """
    spec = ann.arm
    if spec.tip_frame is None:
        raise AnnotationError(
            '<mmm:arm>: attribute tip_frame is required (declare <mmm:arm tip_frame="..."/> in '
            "the URDF or [arm] in the sidecar)",
            element="mmm:arm",
            attribute="tip_frame",
        )
    tip_frame: str = spec.tip_frame
    tip_fid = _frame_id(model, tip_frame, "tip_frame")
    chain_ids = [
        j for j in _chain_to(model, model.frames[tip_fid].parentJoint) if model.joints[j].nv > 0
    ]
    division, div_fid = resolve_division(model, spec, chain_ids)
    spec = replace(spec, division_frame=division)
    ann = replace(ann, arm=spec)
    div_joint = model.frames[div_fid].parentJoint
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
    if tree is not None:
        _check_tree(tree, ann, names, names[n_macro])
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    chain: list[JointInfo] = []
    world_axes: list[np.ndarray] = []
    kinds: list[str] = []
    for jid in chain_ids:
        jm = model.joints[jid]
        kind = joint_kind(jm)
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
        # Pinocchio: inf without <limit velocity>, 0 for velocity="0" (URDF for "unlimited")
        vmax = float(model.velocityLimit[jm.idx_v])
        if not np.isfinite(vmax) or vmax <= 0 or vmax > 1e10:
            vmax = np.inf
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
                velocity_limit=vmax,
                rotor_inertia=js.rotor_inertia if js else None,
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
        plane = perp_basis(planar_axis)
        normal = np.cross(plane[:, 0], plane[:, 1])
    _check_not_deficient(names, n_macro, 2 if planar_axis is not None else 3, spec)
    flexible: list[FlexibleLink] = []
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
    return ArmDescription(
        model=model,
        chain=tuple(chain),
        n_macro=n_macro,
        division_frame=division,
        tip_frame=tip_frame,
        flexible=tuple(flexible),
        plane=plane,
        normal=normal,
        urdf_xml=xml,
        urdf_path=path,
        package_dirs=tuple(str(p) for p in (package_dirs or ())),
        annotation_text=annotation_text,
        task=spec.task or "position",
    )
