"""Reading URDF text: the file or string, link inertials, the link tree, package:// meshes.

These are the checks made on the URDF *as written* (fixed joints included), before and beside
Pinocchio's parse: one root, one parent per link, known parent and child links, meshes that
resolve.  :func:`example_robot_data_dir` finds the robots of the ``example-robot-data`` package.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import MissingFileError, MmmError, UrdfError

__all__ = [
    "LinkInertial",
    "UrdfTree",
    "check_package_uris",
    "example_robot_data_dir",
    "link_inertials",
    "read_source",
    "urdf_tree",
]


@dataclass(frozen=True)
class LinkInertial:
    """A URDF ``<inertial>``: mass (kg), com (m) and 3x3 inertia (kg m^2) in the link frame."""

    mass: float
    com: np.ndarray
    rotation: np.ndarray
    inertia: np.ndarray

    def to_pin(self) -> pin.Inertia:
        """The inertial as a ``pinocchio.Inertia`` about ``com``, axes of the link frame.

        Returns:
            ``pinocchio.Inertia(mass, com, R I R^T)``: kg, m, kg m^2.
        """
        rotated = self.rotation @ self.inertia @ self.rotation.T
        return pin.Inertia(self.mass, self.com, rotated)


def example_robot_data_dir() -> Path:
    """The folder that holds ``example-robot-data``'s robots (for ``package_dirs``).

    Returns:
        The folder that contains the ``example-robot-data`` package folder.

    Raises:
        importlib.metadata.PackageNotFoundError: ``example-robot-data`` is not installed.
        MmmError: it is installed but its ``robots/`` folder was not found.
    """
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            root = Path(str(dist.locate_file(f)))
            while root.name != "example-robot-data":
                root = root.parent
            return root.parent
    raise MmmError("example-robot-data is installed but its robots/ folder was not found")


def _number(text: str, where: str) -> float:
    """A finite decimal number of a URDF attribute (``where`` names it in the message)."""
    try:
        if "_" in text:
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise UrdfError(f"{where}={text!r} is not a number") from None
    if not np.isfinite(value):
        raise UrdfError(f"{where}={text!r} must be finite")
    return value


def _floats(text: str | None, n: int, where: str, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    parts = text.split()
    if len(parts) != n:
        raise UrdfError(f"{where}={text!r} must hold {n} numbers")
    return np.array([_number(x, where) for x in parts])


def link_inertials(root: etree._Element) -> dict[str, LinkInertial | None]:
    """The ``<inertial>`` of every top-level ``<link>`` of a URDF.

    Args:
        root: the parsed ``<robot>`` element.

    Returns:
        Link name -> its :class:`LinkInertial` (missing ``<mass>``: 0 kg, missing
        ``<inertia>``: zero), or ``None`` for a link without ``<inertial>``.
    """
    out: dict[str, LinkInertial | None] = {}
    for link in root.findall("link"):
        iner = link.find("inertial")
        if iner is None:
            out[link.get("name")] = None
            continue
        where = f"link {link.get('name')!r}: <inertial>"
        mass_el = iner.find("mass")
        mass = 0.0
        if mass_el is not None:
            mass = _number(mass_el.get("value", "0"), f"{where} <mass value")
            if mass < 0:
                raise UrdfError(f"{where} <mass value={mass:g}> must be >= 0 (kg)")
        origin = iner.find("origin")
        com = _floats(origin.get("xyz") if origin is not None else None, 3, f"{where} <origin xyz")
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"{where} <origin rpy")
        I = np.zeros((3, 3))
        i_el = iner.find("inertia")
        if i_el is not None:
            g = {
                k: _number(i_el.get(k, "0"), f"{where} <inertia {k}")
                for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            }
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


def read_source(source: str | Path) -> tuple[str, str | None]:
    """The URDF text of a path or an XML string (a string starting with ``<`` is XML).

    Args:
        source: a URDF file path, or the URDF's XML text.

    Returns:
        ``(xml, path)``: the text and the file it was read from (``None`` for a string).

    Raises:
        MissingFileError: the file does not exist.
        UrdfError: ``source`` is neither a path nor a string.
    """
    if isinstance(source, Path) or (
        isinstance(source, str) and not source.lstrip().startswith("<")
    ):
        path = Path(source)
        if path.is_dir():
            raise UrdfError(f"URDF file {str(path)!r} is a directory, not a file")
        if not path.is_file():
            raise MissingFileError(f"URDF file {str(path)!r} does not exist")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise UrdfError(
                f"URDF file {str(path)!r} is not UTF-8 text (byte {exc.start}: a binary or "
                "Latin-1 file?); save it as UTF-8"
            ) from None
        if "\0" in text:
            raise UrdfError(f"URDF file {str(path)!r} holds NUL bytes: a binary file?")
        return text, str(path)
    if isinstance(source, str):
        return source, None
    raise UrdfError(f"expected a URDF path or XML string, got {type(source).__name__}")


@dataclass(frozen=True)
class UrdfTree:
    """The link tree of a URDF as written (fixed joints included), for structural checks.

    parent_joint: child link -> joint name; joints: joint name -> (type, parent link, child link);
    mimic: joint name -> mimicked joint name.
    """

    root: str
    parent_joint: dict[str, str]
    joints: dict[str, tuple[str, str, str]]
    mimic: dict[str, str]

    def link_of(self, frame: str) -> str | None:
        """The URDF link whose frame a Pinocchio frame named ``frame`` is (joint -> child link).

        Args:
            frame: a link or joint name.

        Returns:
            The link name, or ``None`` when ``frame`` is neither a link nor a joint of the tree.
        """
        if frame in self.joints:
            return self.joints[frame][2]
        if frame == self.root or frame in self.parent_joint:
            return frame
        return None

    def path_to(self, link: str) -> list[str]:
        """Links from the root to ``link`` (inclusive).

        Args:
            link: a link of the tree.

        Returns:
            The link names, root first, ``link`` last.
        """
        out = [link]
        while out[-1] in self.parent_joint:
            out.append(self.joints[self.parent_joint[out[-1]]][1])
        return out[::-1]

    def children(self, link: str) -> list[str]:
        """The joints whose parent link is ``link``.

        Args:
            link: a link of the tree.

        Returns:
            Their names (joint names, not child links), in URDF order.
        """
        return [j for j, (_, parent, _) in self.joints.items() if parent == link]


def urdf_tree(root: etree._Element, source: str) -> UrdfTree:
    """Check the URDF is one tree (one root, one parent per link) and return it.

    Args:
        root: the parsed ``<robot>`` element.
        source: where the URDF came from, for messages.

    Returns:
        The :class:`UrdfTree`.

    Raises:
        UrdfError: a joint without parent or child, an unknown link, a link with two parents
            (a closed loop) or not exactly one root link.
    """
    links = [link.get("name") for link in root.findall("link")]
    joints: dict[str, tuple[str, str, str]] = {}
    parent_joint: dict[str, str] = {}
    mimic: dict[str, str] = {}
    for j in root.findall("joint"):
        name = j.get("name")
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            raise UrdfError(
                f"{source}: joint {name!r} needs a <parent link=...> and a <child link=...>"
            )
        parent, child = p.get("link"), c.get("link")
        for role, link in (("parent", parent), ("child", child)):
            if link not in links:
                raise UrdfError(
                    f"{source}: joint {name!r}: {role} link {link!r} is not a link of the URDF; "
                    f"links: {links}"
                )
        if child in parent_joint:
            raise UrdfError(
                f"{source}: link {child!r} is the child of two joints ({parent_joint[child]!r} "
                f"and {name!r}): closed kinematic loops are not supported, a URDF must be a tree"
            )
        joints[name] = (j.get("type", ""), parent, child)
        parent_joint[child] = name
        m = j.find("mimic")
        if m is not None:
            mimic[name] = m.get("joint")
    roots = [link for link in links if link not in parent_joint]
    if len(roots) != 1:
        raise UrdfError(
            f"{source}: the URDF has {len(roots)} root links {roots}; a serial arm needs exactly "
            "one (attach the others with fixed joints)"
        )
    return UrdfTree(root=roots[0], parent_joint=parent_joint, joints=joints, mimic=mimic)


def check_package_uris(
    root: etree._Element, package_dirs: Sequence[str | Path], source: str
) -> None:
    """Every ``package://`` mesh must resolve in one of ``package_dirs`` (when given).

    Args:
        root: the parsed ``<robot>`` element.
        package_dirs: folders that contain the package folders.
        source: where the URDF came from, for messages.

    Raises:
        UrdfError: some ``package://`` mesh is in none of ``package_dirs``.
    """
    missing = []
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        if not uri.startswith("package://"):
            continue
        rel = uri[len("package://") :]
        if not any((Path(d) / rel).is_file() for d in package_dirs):
            missing.append(uri)
    if missing:
        raise UrdfError(
            f"{source}: {len(missing)} package:// mesh(es) not found in package_dirs "
            f"{[str(d) for d in package_dirs]}, e.g. {missing[0]!r} (a package_dirs entry must be "
            "the folder that contains the package folder)"
        )
