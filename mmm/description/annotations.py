"""The mmm annotation schema: which joints are macro and micro, which links are flexible.

Annotations live in a URDF under the URN namespace ``urn:mmm:1`` (Pinocchio ignores them) or in
a TOML sidecar file with the same fields, for a URDF the user cannot edit.  Units: metres,
N m^2, kg/m, radians; ``damping`` is a modal damping ratio (dimensionless).

URDF form::

    <robot name="arm" xmlns:mmm="urn:mmm:1">
      <mmm:arm macro="joint1 joint2" micro="joint3 joint4"
               division_frame="macro_tip" tip_frame="tip"/>
      <link name="link1">
        <mmm:flexible EI="1.17" rho_A="0.135" modes="2" damping="0.02"/>
      </link>
      <mmm:joint name="joint3" cost="1.0" weight="1.0" rotor_inertia="0.001"/>
    </robot>

TOML form (``mmm.load(urdf, annotations="arm.toml")``)::

    [arm]
    macro = ["joint1", "joint2"]          # or one string "joint1 joint2"
    micro = ["joint3", "joint4"]
    division_frame = "macro_tip"
    tip_frame = "tip"

    [flexible.link1]
    EI = 1.17
    rho_A = 0.135

    [joint.joint3]
    cost = 1.0

Sidecar entries override URDF entries of the same name (the ``[arm]`` table replaces the
``<mmm:arm>`` element attribute by attribute).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from lxml import etree

from ..errors import AnnotationError, MissingFileError

__all__ = [
    "NAMESPACE",
    "Annotations",
    "ArmSpec",
    "FlexibleSpec",
    "JointSpec",
    "parse_sidecar",
    "parse_urdf_annotations",
]

NAMESPACE = "urn:mmm:1"


@dataclass(frozen=True)
class FlexibleSpec:
    """``<mmm:flexible>`` of one link, as written (``None`` = use the default).

    length: m (default: distance from the link's joint to the next joint of the chain);
    EI: bending stiffness, N m^2; rho_A: mass per unit length, kg/m (default: URDF inertial mass /
    length); modes: number of assumed modes; damping: modal damping ratio; eps_max (m) and
    alpha_max (rad): normalisation weights of eq. (28); EI_z: stiffness of the second bending
    plane for spatial links (default EI).
    """

    link: str
    EI: float
    length: float | None = None
    rho_A: float | None = None
    modes: int = 2
    damping: float = 0.0
    eps_max: float = 1.0
    alpha_max: float = 1.0
    EI_z: float | None = None


@dataclass(frozen=True)
class JointSpec:
    """``<mmm:joint>``: ``cost`` feeds T_m of eq. (30), ``weight`` is k of eq. (33),
    ``rotor_inertia`` the joint motor's reflected rotor inertia ``J_r N^2`` in kg m^2 (``None``:
    :func:`mmm.simulation.default_rotor_inertia`'s rule)."""

    name: str
    cost: float = 1.0
    weight: float = 1.0
    rotor_inertia: float | None = None


@dataclass(frozen=True)
class ArmSpec:
    """``<mmm:arm>``: the macro/micro partition. Joint lists may be ``None`` (derived from frames).

    ``task``: ``"position"`` (the tip position, the paper's task; ``None`` means it) or
    ``"pose"`` (the tip position and orientation, 6-D; docs/pose.md).
    """

    division_frame: str | None = None
    tip_frame: str | None = None
    macro: tuple[str, ...] | None = None
    micro: tuple[str, ...] | None = None
    task: str | None = None


@dataclass(frozen=True)
class Annotations:
    """All annotations of one arm; ``sources`` says where they were read from."""

    arm: ArmSpec = field(default_factory=ArmSpec)
    flexible: dict[str, FlexibleSpec] = field(default_factory=dict)
    joints: dict[str, JointSpec] = field(default_factory=dict)
    sources: tuple[str, ...] = ()

    def merged(self, other: Annotations) -> Annotations:
        """These annotations with ``other``'s entries taking precedence.

        ``<mmm:arm>`` attributes are replaced one by one (those ``other`` leaves ``None`` are
        kept); flexible-link and joint entries are replaced by name.

        Args:
            other: the annotations that win (e.g. a sidecar's).

        Returns:
            The merged :class:`Annotations` (``sources``: these then ``other``'s).
        """
        arm = replace(
            self.arm,
            **{
                f.name: getattr(other.arm, f.name)
                for f in fields(ArmSpec)
                if getattr(other.arm, f.name) is not None
            },
        )
        return Annotations(
            arm=arm,
            flexible={**self.flexible, **other.flexible},
            joints={**self.joints, **other.joints},
            sources=self.sources + other.sources,
        )


_FLEX_FLOATS = {
    "length": "positive",
    "EI": "positive",
    "EI_z": "positive",
    "rho_A": "positive",
    "damping": "nonneg",
    "eps_max": "positive",
    "alpha_max": "positive",
}
_JOINT_FLOATS = {"cost": "positive", "weight": "nonneg", "rotor_inertia": "nonneg"}
_ARM_KEYS = ("macro", "micro", "division_frame", "tip_frame", "task")
#: the tip tasks of ``<mmm:arm task=...>``
TASKS = ("position", "pose")


def _number(element: str, attribute: str, raw: Any, kind: str) -> float:
    # numbers mean numbers: a real int/float (TOML) or a plain decimal string (URDF); no
    # booleans, no "4_725" digit separators, no complex
    ok = isinstance(raw, int | float) and not isinstance(raw, bool)
    if isinstance(raw, str):
        ok = "_" not in raw and raw.strip() != ""
    try:
        value = float(raw) if ok else math.nan
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise AnnotationError(
            f"{element}: attribute {attribute}={raw!r} is not a number",
            element=element,
            attribute=attribute,
        ) from None
    if not math.isfinite(value):
        raise AnnotationError(
            f"{element}: attribute {attribute}={raw!r} must be finite",
            element=element,
            attribute=attribute,
        )
    if kind == "positive" and value <= 0:
        raise AnnotationError(
            f"{element}: attribute {attribute}={value:g} must be > 0",
            element=element,
            attribute=attribute,
        )
    if kind == "nonneg" and value < 0:
        raise AnnotationError(
            f"{element}: attribute {attribute}={value:g} must be >= 0",
            element=element,
            attribute=attribute,
        )
    return value


def _check_keys(element: str, keys: Iterable[str], valid: Collection[str]) -> None:
    for key in keys:
        if key not in valid:
            raise AnnotationError(
                f"{element}: unknown attribute {key!r}; valid: {sorted(valid)}",
                element=element,
                attribute=key,
                valid=sorted(valid),
            )


def _flexible(link: str, attrs: Mapping[str, Any], element: str) -> FlexibleSpec:
    valid = {*_FLEX_FLOATS, "modes"}
    _check_keys(element, attrs, valid)
    if "EI" not in attrs:
        raise AnnotationError(
            f"{element}: attribute 'EI' (bending stiffness, N m^2) is required",
            element=element,
            attribute="EI",
        )
    kw: dict[str, Any] = {
        k: _number(element, k, v, _FLEX_FLOATS[k]) for k, v in attrs.items() if k != "modes"
    }
    if "modes" in attrs:
        raw = attrs["modes"]
        try:
            modes = None if isinstance(raw, bool | float) or "_" in str(raw) else int(str(raw))
        except ValueError:
            modes = None
        if modes is None or modes < 1 or str(modes) != str(raw).strip():
            raise AnnotationError(
                f"{element}: attribute modes={raw!r} must be an integer >= 1",
                element=element,
                attribute="modes",
                valid="integer >= 1",
            )
        kw["modes"] = modes
    if "damping" in kw and kw["damping"] >= 1.0:
        raise AnnotationError(
            f"{element}: attribute damping={kw['damping']:g} is a damping ratio and must be in [0, 1)",
            element=element,
            attribute="damping",
            valid="[0, 1)",
        )
    return FlexibleSpec(link=link, **kw)


def _joint(name: str, attrs: Mapping[str, Any], element: str) -> JointSpec:
    _check_keys(element, attrs, set(_JOINT_FLOATS))
    kw = {k: _number(element, k, v, _JOINT_FLOATS[k]) for k, v in attrs.items()}
    return JointSpec(name=name, **kw)


def _names(element: str, attribute: str, raw: object) -> tuple[str, ...]:
    if isinstance(raw, str):
        names = tuple(raw.split())
    elif isinstance(raw, list | tuple) and all(isinstance(n, str) for n in raw):
        names = tuple(raw)
    else:
        raise AnnotationError(
            f"{element}: attribute {attribute}={raw!r} must be joint names "
            "(a space-separated string or a list of strings)",
            element=element,
            attribute=attribute,
        )
    if len(set(names)) != len(names):
        raise AnnotationError(
            f"{element}: attribute {attribute}={' '.join(names)!r} names a joint twice",
            element=element,
            attribute=attribute,
        )
    return names


def _arm(attrs: Mapping[str, Any], element: str) -> ArmSpec:
    _check_keys(element, attrs, set(_ARM_KEYS))
    kw: dict[str, Any] = {}
    for key in ("macro", "micro"):
        if key in attrs:
            kw[key] = _names(element, key, attrs[key])
    for key in ("division_frame", "tip_frame"):
        if key in attrs:
            if not isinstance(attrs[key], str) or not attrs[key]:
                raise AnnotationError(
                    f"{element}: attribute {key}={attrs[key]!r} must be a frame name",
                    element=element,
                    attribute=key,
                )
            kw[key] = attrs[key]
    if "task" in attrs:
        if attrs["task"] not in TASKS:
            raise AnnotationError(
                f"{element}: attribute task={attrs['task']!r} is not a task; valid: {list(TASKS)}",
                element=element,
                attribute="task",
                valid=list(TASKS),
            )
        kw["task"] = attrs["task"]
    return ArmSpec(**kw)


def _check_namespaces(root: etree._Element, source: str) -> None:
    """Refuse an ``mmm`` prefix bound to another URN and unknown ``urn:mmm:*`` versions (the
    annotations would otherwise be silently ignored)."""
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        for prefix, uri in el.nsmap.items():
            if uri == NAMESPACE:
                continue
            if prefix == "mmm" or uri.lower().startswith(("urn:mmm", "urn:mm:", "urn:mmn")):
                raise AnnotationError(
                    f'{source}: xmlns:{prefix}="{uri}" is not the mmm annotation namespace; '
                    f'valid: xmlns:mmm="{NAMESPACE}"',
                    element=f"xmlns:{prefix}",
                    valid=[NAMESPACE],
                )


def parse_urdf_annotations(urdf_xml: str | bytes, source: str = "<urdf>") -> Annotations:
    """Read the ``urn:mmm:1`` elements of a URDF document.

    Args:
        urdf_xml: the URDF text (or its bytes).
        source: where it came from (file name), for messages and ``Annotations.sources``.

    Returns:
        The :class:`Annotations` as written (defaults not yet resolved against a model).

    Raises:
        AnnotationError: not well-formed XML, an unknown or misplaced ``<mmm:*>`` element, or
            a malformed attribute (unknown name, non-numeric, out of range).
    """
    data = urdf_xml.encode() if isinstance(urdf_xml, str) else urdf_xml
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(remove_comments=True))
    except etree.XMLSyntaxError as exc:
        hint = ""
        if "Namespace prefix mmm" in str(exc):
            hint = f' (declare it on <robot>: xmlns:mmm="{NAMESPACE}")'
        raise AnnotationError(f"{source}: not well-formed XML: {exc}{hint}") from None
    _check_namespaces(root, source)
    ns = "{" + NAMESPACE + "}"
    arm = ArmSpec()
    seen_arm = False
    flexible: dict[str, FlexibleSpec] = {}
    joints: dict[str, JointSpec] = {}
    valid_tags = ("arm", "flexible", "joint")
    for el in root.iter():
        if not isinstance(el.tag, str) or not el.tag.startswith(ns):
            continue
        tag = el.tag[len(ns) :]
        parent = el.getparent()
        ptag = parent.tag if parent is not None else ""
        attrs = dict(el.attrib)
        if tag == "arm":
            if parent is not root:
                raise AnnotationError(
                    f"{source}: <mmm:arm> must be a child of <robot>, found inside <{ptag}>",
                    element="mmm:arm",
                )
            if seen_arm:
                raise AnnotationError(
                    f"{source}: two <mmm:arm> elements; a URDF has one (merge their attributes)",
                    element="mmm:arm",
                )
            seen_arm = True
            arm = _arm(attrs, "<mmm:arm>")
        elif tag == "flexible":
            if ptag != "link":
                raise AnnotationError(
                    f"{source}: <mmm:flexible> must be inside a <link>, found inside <{ptag}>",
                    element="mmm:flexible",
                )
            link = parent.get("name")
            if link in flexible:
                raise AnnotationError(
                    f'{source}: two <mmm:flexible> elements in link "{link}"; a link has one',
                    element="mmm:flexible",
                    attribute="link",
                )
            flexible[link] = _flexible(link, attrs, f'<mmm:flexible> of link "{link}"')
        elif tag == "joint":
            name = attrs.pop("name", None)
            if name is None and ptag == "joint":
                name = parent.get("name")
            if not name:
                raise AnnotationError(
                    f"{source}: <mmm:joint> needs a name attribute (or must sit inside a <joint>)",
                    element="mmm:joint",
                    attribute="name",
                )
            if name in joints:
                raise AnnotationError(
                    f'{source}: two <mmm:joint> elements for joint "{name}"; a joint has one',
                    element="mmm:joint",
                    attribute="name",
                )
            joints[name] = _joint(name, attrs, f'<mmm:joint name="{name}">')
        else:
            raise AnnotationError(
                f"{source}: unknown element <mmm:{tag}>; valid: {list(valid_tags)}",
                element=f"mmm:{tag}",
                valid=list(valid_tags),
            )
    return Annotations(arm=arm, flexible=flexible, joints=joints, sources=(source,))


def parse_sidecar(path: str | Path) -> Annotations:
    """Read a TOML sidecar file with tables ``[arm]``, ``[flexible.LINK]``, ``[joint.NAME]``.

    Args:
        path: the ``.toml`` file (same fields and units as the URDF form, see the module
            docstring and docs/annotations.md).

    Returns:
        The :class:`Annotations` of the file.

    Raises:
        MissingFileError: the file does not exist.
        AnnotationError: not a ``.toml`` file, invalid TOML, an unknown table or a malformed
            entry.
    """
    path = Path(path)
    if path.is_dir():
        raise AnnotationError(f"annotation file {str(path)!r} is a directory, not a file")
    if not path.is_file():
        raise MissingFileError(f"annotation file {str(path)!r} does not exist")
    if path.suffix.lower() != ".toml":
        raise AnnotationError(
            f"annotation file {str(path)!r}: unsupported format {path.suffix!r}; valid: ['.toml']"
        )
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise AnnotationError(
            f"annotation file {str(path)!r} is not UTF-8 text (a binary file?)"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise AnnotationError(f"{path}: not valid TOML: {_one_line(exc)}") from None
    valid_tables = ("arm", "flexible", "joint")
    for key in doc:
        if key not in valid_tables:
            raise AnnotationError(
                f"{path}: unknown table [{key}]; valid: {list(valid_tables)}",
                element=f"[{key}]",
                valid=list(valid_tables),
            )
    for key in valid_tables:
        if key in doc and not isinstance(doc[key], dict):
            raise AnnotationError(
                f"{path}: [{key}] must be a table, got {type(doc[key]).__name__} {doc[key]!r}",
                element=f"[{key}]",
            )
    for key in ("flexible", "joint"):
        for name, entry in doc.get(key, {}).items():
            if not isinstance(entry, dict):
                raise AnnotationError(
                    f"{path}: [{key}.{name}] must be a table of attributes (e.g. "
                    f"[{key}.{name}] then 'EI = 4.7'), got {entry!r}",
                    element=f"[{key}.{name}]",
                )
            for attr, value in entry.items():
                if isinstance(value, str | bool) and attr != "link":
                    raise AnnotationError(
                        f"{path} [{key}.{name}]: attribute {attr}={value!r} is not a number "
                        "(write it without quotes, e.g. EI = 4.725)",
                        element=f"[{key}.{name}]",
                        attribute=attr,
                    )
    arm = _arm(doc.get("arm", {}), f"{path} [arm]")
    flexible = {
        link: _flexible(link, dict(attrs), f"{path} [flexible.{link}]")
        for link, attrs in doc.get("flexible", {}).items()
    }
    joints = {
        name: _joint(name, dict(attrs), f"{path} [joint.{name}]")
        for name, attrs in doc.get("joint", {}).items()
    }
    return Annotations(arm=arm, flexible=flexible, joints=joints, sources=(str(path),))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
