"""Numeric checks on a URDF as written: every inertial, origin, axis and limit value.

urdfdom (inside Pinocchio) reports a malformed number on stderr and then drops the element (a
``<mass value="nan"/>`` becomes a massless link) or uses a default (a revolute joint without
``<limit>`` is locked at ``[0, 0]``).  :func:`check_values` refuses all of these before the
parse, with a one-line :class:`~mmm.UrdfError` naming the link or joint and the attribute.

Choices (docs/annotations.md, "Checked at load"): a ``revolute`` or ``prismatic`` joint without
``<limit>`` or without ``lower``/``upper`` is refused (write ``type="continuous"`` for an
unbounded revolute joint, or give the limits); masses and inertia diagonal entries must be
``>= 0``; an axis must have a non-zero length; ``lower <= upper``.
"""

from __future__ import annotations

import math

from lxml import etree

from ..errors import UrdfError

__all__ = ["check_values"]


def _numbers(where: str, attribute: str, raw: str, n: int) -> list[float]:
    parts = raw.split()
    if len(parts) != n:
        raise UrdfError(f'{where}: {attribute}="{raw}" must be {n} numbers')
    out = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise UrdfError(f'{where}: {attribute}="{raw}" is not numeric ({part!r})') from None
        if not math.isfinite(value):
            raise UrdfError(f'{where}: {attribute}="{raw}" must be finite')
        out.append(value)
    return out


def _origin(where: str, el: etree._Element | None) -> None:
    if el is None:
        return
    for attribute in ("xyz", "rpy"):
        raw = el.get(attribute)
        if raw is not None:
            _numbers(f"{where} <origin>", attribute, raw, 3)


def _inertial(source: str, link: etree._Element) -> None:
    name = link.get("name")
    iner = link.find("inertial")
    if iner is None:
        return
    where = f'{source}: link "{name}" <inertial>'
    _origin(where, iner.find("origin"))
    mass = iner.find("mass")
    if mass is not None:
        raw = mass.get("value")
        if raw is None:
            raise UrdfError(f"{where} <mass>: attribute value (kg) is required")
        (m,) = _numbers(f"{where} <mass>", "value", raw, 1)
        if m < 0:
            raise UrdfError(f'{where} <mass>: value="{raw}" must be >= 0 kg')
    inertia = iner.find("inertia")
    if inertia is not None:
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            raw = inertia.get(key)
            if raw is None:
                continue
            (v,) = _numbers(f"{where} <inertia>", key, raw, 1)
            if key in ("ixx", "iyy", "izz") and v < 0:
                raise UrdfError(f'{where} <inertia>: {key}="{raw}" must be >= 0 kg m^2')


def _joint(source: str, joint: etree._Element) -> None:
    name = joint.get("name")
    kind = joint.get("type", "")
    where = f'{source}: joint "{name}"'
    _origin(where, joint.find("origin"))
    axis = joint.find("axis")
    if axis is not None and axis.get("xyz") is not None:
        raw = axis.get("xyz")
        xyz = _numbers(f"{where} <axis>", "xyz", raw, 3)
        if kind != "fixed" and math.hypot(*xyz) < 1e-12:
            raise UrdfError(f'{where} <axis>: xyz="{raw}" has zero length; give a direction')
    limit = joint.find("limit")
    values: dict[str, float] = {}
    if limit is not None:
        for key in ("lower", "upper", "velocity", "effort"):
            raw = limit.get(key)
            if raw is not None:
                (values[key],) = _numbers(f"{where} <limit>", key, raw, 1)
        for key in ("velocity", "effort"):
            if values.get(key, 0.0) < 0:
                raise UrdfError(f'{where} <limit>: {key}="{limit.get(key)}" must be >= 0')
    if kind in ("revolute", "prismatic"):
        unit = "rad" if kind == "revolute" else "m"
        hint = ' or make it type="continuous"' if kind == "revolute" else ""
        if limit is None or "lower" not in values or "upper" not in values:
            raise UrdfError(
                f'{where}: a {kind} joint needs <limit lower="..." upper="..."/> ({unit}); '
                f"without it urdfdom locks it at [0, 0]: give the limits{hint}"
            )
        if values["lower"] > values["upper"]:
            raise UrdfError(
                f'{where} <limit>: lower="{limit.get("lower")}" > upper="{limit.get("upper")}"; '
                "need lower <= upper"
            )


def check_values(root: etree._Element, source: str) -> None:
    """Every number of the URDF's links and joints must parse and be valid.

    Args:
        root: the parsed ``<robot>`` element.
        source: where the URDF came from, for messages.

    Raises:
        UrdfError: a non-numeric or non-finite mass, inertia, origin, axis or limit; a negative
            mass or principal inertia; a zero axis; ``lower > upper``; a revolute or prismatic
            joint without ``lower``/``upper`` limits.
    """
    for link in root.findall("link"):
        _inertial(source, link)
    for joint in root.findall("joint"):
        _joint(source, joint)
