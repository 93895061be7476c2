"""Composition: one macro-micro arm description from two robot descriptions (macro and micro).

The micro's Pinocchio model is appended to the macro's at a frame of the macro
(``pinocchio.appendModel``), so a user can mount a small rigid arm on a large one without writing
a combined URDF.  The result is an ordinary :class:`~mmm.Arm`; its ``urdf_xml`` is the
equivalent combined URDF (the micro's root link attached to the mount link by a fixed joint
``mmm_mount``, with the resolved annotations written as ``<mmm:*>`` elements), so that plans,
the viewer and ``mmm.load(arm.urdf_xml)`` see the same arm.  :func:`mmm.compose` wraps
:func:`compose_description` into an :class:`~mmm.Arm`.

Defaults: the division frame is the micro's root link (the micro base is the division point,
eq. 14); the tip frame is the micro's ``<mmm:arm tip_frame=...>`` or else its only leaf link.
Flexible-link and joint annotations come from both URDFs and from ``annotations`` (a TOML
sidecar path or an :class:`~mmm.description.Annotations`), which take precedence.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import ComposeError, UrdfError
from .annotations import (
    NAMESPACE,
    Annotations,
    ArmSpec,
    FlexibleSpec,
    parse_sidecar,
    parse_urdf_annotations,
)
from .describe import build_description, sidecar_file
from .model import ArmDescription
from .robots import resolve
from .urdf import UrdfTree, link_inertials, read_source, urdf_tree
from .values import check_values

__all__ = ["MOUNT_JOINT", "compose_description"]

_NS = "{" + NAMESPACE + "}"
MOUNT_JOINT = "mmm_mount"


def _origin(joint: etree._Element) -> pin.SE3:
    o = joint.find("origin")
    xyz = np.zeros(3) if o is None else np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
    rpy = np.zeros(3) if o is None else np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _se3(placement: Any) -> pin.SE3:
    if placement is None:
        return pin.SE3.Identity()
    if isinstance(placement, pin.SE3):
        return placement
    arr = np.asarray(placement, dtype=float)
    if arr.shape == (4, 4):
        return pin.SE3(arr)
    if arr.shape == (3,):
        return pin.SE3(np.eye(3), arr)
    raise ComposeError(
        f"placement has shape {arr.shape}; expected a pinocchio.SE3, a 4x4 homogeneous matrix "
        "or a translation (3,) in metres"
    )


def _rename(root: etree._Element, prefix: str) -> None:
    """Prefix every link, joint and material name of a URDF tree (and the references to them)."""
    links = {link.get("name") for link in root.findall("link")}
    joints = {j.get("name") for j in root.findall("joint")}
    mats = {m.get("name") for m in root.findall("material")}

    def ren(name: str, pool: set[str]) -> str:
        return prefix + name if name in pool else name

    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        tag = el.tag
        if tag == "link" and el.getparent() is root:
            el.set("name", ren(el.get("name"), links))
        elif tag == "joint" and el.getparent() is root:
            el.set("name", ren(el.get("name"), joints))
        elif tag in ("parent", "child") and el.get("link") is not None:
            el.set("link", ren(el.get("link"), links))
        elif tag == "mimic" and el.get("joint") is not None:
            el.set("joint", ren(el.get("joint"), joints))
        elif tag == "material" and el.get("name") is not None:
            el.set("name", ren(el.get("name"), mats))
        elif tag == "gazebo" and el.get("reference") is not None:
            el.set("reference", ren(el.get("reference"), links | joints))
        elif tag == _NS + "joint" and el.get("name") is not None:
            el.set("name", ren(el.get("name"), joints))
        elif tag == _NS + "arm":
            for key in ("division_frame", "tip_frame"):
                if el.get(key) is not None:
                    el.set(key, ren(el.get(key), links | joints))
            for key in ("macro", "micro"):
                if el.get(key) is not None:
                    el.set(key, " ".join(ren(n, joints) for n in el.get(key).split()))


def _prune(root: etree._Element, joint_name: str) -> tuple[str, pin.SE3, list[str]]:
    """Remove ``joint_name`` and everything outboard; return (parent link, origin, removed)."""
    joints = {j.get("name"): j for j in root.findall("joint")}
    if joint_name not in joints:
        raise ComposeError(
            f"replace=True: mount_frame={joint_name!r} must be a joint of the macro URDF (the "
            f"joint whose subtree the micro replaces); joints: {sorted(joints)}"
        )
    j = joints[joint_name]
    parent = j.find("parent").get("link")
    origin = _origin(j)
    removed_links = {j.find("child").get("link")}
    removed_joints = {joint_name}
    changed = True
    while changed:
        changed = False
        for name, el in joints.items():
            if name not in removed_joints and el.find("parent").get("link") in removed_links:
                removed_joints.add(name)
                removed_links.add(el.find("child").get("link"))
                changed = True
    for el in list(root):
        if not isinstance(el.tag, str):
            continue
        if (el.tag == "link" and el.get("name") in removed_links) or (
            el.tag == "joint" and el.get("name") in removed_joints
        ):
            root.remove(el)
        elif el.tag == "transmission":
            refs = {jj.get("name") for jj in el.findall("joint")}
            if refs & removed_joints:
                root.remove(el)
    return parent, origin, sorted(removed_links | removed_joints)


def _merge_materials(mroot: etree._Element, uroot: etree._Element) -> None:
    """Drop the micro's top-level materials identical to the macro's; rename differing ones."""
    macro = {m.get("name"): m for m in mroot.findall("material")}

    def text(el: etree._Element) -> str:
        return etree.tostring(el, method="c14n").decode().replace(" ", "").replace("\n", "")

    for m in uroot.findall("material"):
        name = m.get("name")
        if name not in macro:
            continue
        if text(m) == text(macro[name]):
            uroot.remove(m)
            continue
        new = f"{name}_micro"
        m.set("name", new)
        for ref in uroot.iter("material"):
            if ref.get("name") == name and len(ref) == 0:
                ref.set("name", new)


def _mount_link(root: etree._Element, mount_frame: str) -> str:
    links = [link.get("name") for link in root.findall("link")]
    if mount_frame in links:
        return mount_frame
    for j in root.findall("joint"):
        if j.get("name") == mount_frame:
            return j.find("child").get("link")
    raise ComposeError(
        f"mount_frame={mount_frame!r} is not a link or joint of the macro URDF; links: {links}"
    )


def _annotation_elements(ann: Annotations) -> list[etree._Element]:
    """``<mmm:*>`` elements equivalent to ``ann`` (arm, joints); flexible ones are per link."""
    out = []
    a = ann.arm
    attrs: dict[str, str] = {}
    for key in ("macro", "micro"):
        if getattr(a, key) is not None:
            attrs[key] = " ".join(getattr(a, key))
    for key in ("division_frame", "tip_frame", "task"):
        if getattr(a, key) is not None:
            attrs[key] = getattr(a, key)
    out.append(etree.Element(_NS + "arm", attrs))
    for js in ann.joints.values():
        attrs = {"name": js.name, "cost": repr(js.cost), "weight": repr(js.weight)}
        if js.rotor_inertia is not None:
            attrs["rotor_inertia"] = repr(js.rotor_inertia)
        out.append(etree.Element(_NS + "joint", attrs))
    return out


def _flexible_element(spec: FlexibleSpec) -> etree._Element:
    attrs: dict[str, str] = {}
    for key in ("EI", "EI_z", "length", "rho_A", "damping", "eps_max", "alpha_max"):
        val = getattr(spec, key)
        if val is not None:
            attrs[key] = repr(float(val))
    attrs["modes"] = str(spec.modes)
    return etree.Element(_NS + "flexible", attrs)


def _tip_leaves(root: etree._Element, tree: UrdfTree) -> list[str]:
    """Leaf links with the most movable joints between them and the root."""
    parents = {j.find("parent").get("link") for j in root.findall("joint")}
    leaves = [link.get("name") for link in root.findall("link") if link.get("name") not in parents]

    def movable(link: str) -> int:
        return sum(
            tree.joints[tree.parent_joint[x]][0] not in ("fixed", "floating", "planar")
            for x in tree.path_to(link)[1:]
        )

    depth = {leaf: movable(leaf) for leaf in leaves}
    best = max(depth.values(), default=0)
    return [leaf for leaf in leaves if depth[leaf] == best]


def compose_description(
    macro_urdf: str | Path,
    micro_urdf: str | Path,
    mount_frame: str,
    annotations: str | Path | Annotations | None = None,
    *,
    placement: Any = None,
    replace: bool = False,
    prefix: str = "",
    package_dirs: Sequence[str | Path] | None = None,
    name: str | None = None,
) -> ArmDescription:
    """Mount the micro arm of ``micro_urdf`` on the macro arm of ``macro_urdf``.

    The model of the result is ``pinocchio.appendModel(macro, micro, ...)``.

    Args:
        macro_urdf: the macro's URDF path, XML string or robot name (a bundled arm or an
            example-robot-data robot such as ``"ur5"``, whose mesh folder is added to
            ``package_dirs``).
        micro_urdf: the micro's URDF path, XML string or robot name (``"micro_3dof"``).
        mount_frame: a link (or joint: its child link) of the macro on which the micro's root
            link is placed, at ``placement`` relative to that link's frame.  With
            ``replace=True``: a macro joint that is removed with everything outboard of it,
            and the micro's root takes its place (its origin, times ``placement``), e.g. the
            UR5's wrist replaced by a micro arm.
        annotations: TOML sidecar (path) or :class:`~mmm.description.Annotations` overriding
            both URDFs' ``<mmm:*>`` elements.
        placement: the micro root's placement relative to the mount: ``pinocchio.SE3``, a 4x4
            homogeneous matrix or a translation, shape (3,), m; ``None``: identity.
        replace: see ``mount_frame``.
        prefix: prepended to every link/joint name of the micro (to resolve name clashes).
        package_dirs: folders for ``package://`` meshes (the URDFs' own folders are added).
        name: the composed model's name (default ``"<macro name>+<micro name>"``).

    Returns:
        The composed :class:`~mmm.description.model.ArmDescription`; its ``urdf_xml`` is the
        equivalent combined URDF (fixed joint ``mmm_mount``, annotations inlined).

    Raises:
        MissingFileError: a URDF file does not exist.
        UrdfError: a URDF is not well-formed, not a tree or not parsed by Pinocchio.
        ComposeError: unknown mount frame, link/joint name clashes, a bad ``placement`` or an
            ambiguous micro tip.
        AnnotationError: malformed or inconsistent annotations of the composed arm.
    """
    extra_dirs: list[str] = []
    sources = []
    for which, src in (("macro", macro_urdf), ("micro", micro_urdf)):
        r = resolve(src)
        if r.composition is not None:
            raise ComposeError(f"{which} {src!r} is itself a composition; give a URDF or robot")
        sources.append(r.path if r.path is not None else src)
        extra_dirs.extend(r.package_dirs)
    if extra_dirs:
        package_dirs = [*(package_dirs or ()), *extra_dirs]
    if isinstance(annotations, str | Path):
        annotations = sidecar_file(annotations)
    macro_xml, macro_path = read_source(sources[0])
    micro_xml, micro_path = read_source(sources[1])
    macro_src, micro_src = macro_path or "<macro urdf>", micro_path or "<micro urdf>"
    try:
        mroot = etree.fromstring(macro_xml.encode(), parser=etree.XMLParser(remove_comments=True))
        uroot = etree.fromstring(micro_xml.encode(), parser=etree.XMLParser(remove_comments=True))
    except etree.XMLSyntaxError as exc:
        raise UrdfError(f"not well-formed XML: {exc}") from None
    urdf_tree(mroot, macro_src)
    utree = urdf_tree(uroot, micro_src)
    check_values(mroot, macro_src)
    check_values(uroot, micro_src)
    if prefix:
        _rename(uroot, prefix)
        utree = urdf_tree(uroot, micro_src)
    _merge_materials(mroot, uroot)
    if replace:
        mount_link, origin, _ = _prune(mroot, mount_frame)
    else:
        mount_link, origin = _mount_link(mroot, mount_frame), pin.SE3.Identity()
    M = origin * _se3(placement)

    # name clashes (Pinocchio refuses conflicting frame names)
    def names(root: etree._Element) -> set[str]:
        return {el.get("name") for el in root if el.tag in ("link", "joint")}

    clash = sorted(names(mroot) & (names(uroot) | {MOUNT_JOINT}))
    if clash:
        raise ComposeError(
            f"the macro and the micro share link/joint names {clash}; pass prefix='micro_' (or "
            "another) to rename the micro's"
        )

    macro_ann = parse_urdf_annotations(etree.tostring(mroot), source=macro_src)
    micro_ann = parse_urdf_annotations(etree.tostring(uroot), source=micro_src)
    ann = Annotations(
        arm=ArmSpec(division_frame=utree.root, tip_frame=micro_ann.arm.tip_frame),
        flexible={**macro_ann.flexible, **micro_ann.flexible},
        joints={**macro_ann.joints, **micro_ann.joints},
        sources=macro_ann.sources + micro_ann.sources,
    )
    if annotations is not None:
        side = annotations if isinstance(annotations, Annotations) else parse_sidecar(annotations)
        ann = ann.merged(side)
    if ann.arm.tip_frame is None:
        leaves = _tip_leaves(uroot, utree)
        if len(leaves) != 1:
            raise ComposeError(
                f"the micro has {len(leaves)} leaf links at the end of its longest chain "
                f"{leaves}; name the tip with "
                '<mmm:arm tip_frame="..."/> in the micro URDF or [arm] tip_frame in annotations'
            )
        ann = ann.merged(Annotations(arm=ArmSpec(tip_frame=leaves[0])))

    # Pinocchio models, appended
    def build(root: etree._Element, src: str) -> pin.Model:
        try:
            return pin.buildModelFromXML(etree.tostring(root).decode())
        except Exception as exc:
            raise UrdfError(f"{src}: Pinocchio could not parse the URDF: {exc}") from None

    macro_model, micro_model = build(mroot, macro_src), build(uroot, micro_src)
    fid = macro_model.getFrameId(mount_link, pin.FrameType.BODY)
    if fid >= len(macro_model.frames):
        raise ComposeError(f"mount link {mount_link!r} has no body frame in the macro model")
    try:
        model = pin.appendModel(macro_model, micro_model, fid, M)
    except Exception as exc:  # pragma: no cover - names are checked above
        raise ComposeError(f"pinocchio.appendModel failed: {exc}") from None
    model.name = name or f"{macro_model.name}+{micro_model.name}"

    # the equivalent combined URDF, annotations inlined
    combined = copy.deepcopy(mroot)
    combined.set("name", model.name)
    for el in list(combined.iter()):
        if isinstance(el.tag, str) and el.tag.startswith(_NS):
            el.getparent().remove(el)
    for el in uroot:
        if not isinstance(el.tag, str) or el.tag.startswith(_NS):
            continue
        combined.append(copy.deepcopy(el))
    mount = etree.SubElement(combined, "joint", {"name": MOUNT_JOINT, "type": "fixed"})
    etree.SubElement(mount, "parent", {"link": mount_link})
    etree.SubElement(mount, "child", {"link": utree.root})
    rpy = pin.rpy.matrixToRpy(M.rotation)
    etree.SubElement(
        mount,
        "origin",
        {
            "xyz": " ".join(repr(float(v)) for v in M.translation),
            "rpy": " ".join(repr(float(v)) for v in rpy),
        },
    )
    for el in _annotation_elements(ann):
        combined.insert(0, el)
    for link in combined.findall("link"):
        spec = ann.flexible.get(link.get("name"))
        if spec is not None:
            link.insert(0, _flexible_element(spec))
    etree.cleanup_namespaces(combined, top_nsmap={"mmm": NAMESPACE})
    xml = etree.tostring(combined, pretty_print=True).decode()
    root = etree.fromstring(xml.encode())
    tree = urdf_tree(root, "<composed urdf>")
    inertials = link_inertials(root)
    dirs = list(package_dirs or ())
    for p in (macro_path, micro_path):
        if p:
            dirs.append(str(Path(p).resolve().parent))
    return build_description(model, ann, inertials, xml, None, dirs, "", tree)
