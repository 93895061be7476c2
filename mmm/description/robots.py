"""Robots by name: the bundled arms of ``urdf/``, the robots of example-robot-data, and named
compositions of the two.

:func:`resolve` turns a name into a URDF path (``"paper_4dof"`` -> the bundled
``paper_4dof.urdf``; ``"ur5"`` -> example-robot-data's ``ur5_robot.urdf``, with the folder its
``package://`` meshes resolve in).  An existing file always wins over a name.  :data:`COMPOSED`
names arms that are compositions (``"ur5_flexible"``: the UR5 with ``micro_3dof`` in place of
its wrist, annotated by ``ur5_flexible.toml``).  :func:`robots` lists everything with one line
each (``mmm list``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import MissingFileError
from .resources import bundled, bundled_names
from .urdf import example_robot_data_dir

__all__ = ["COMPOSED", "Composition", "Resolved", "RobotEntry", "resolve", "robots"]


@dataclass(frozen=True)
class Composition:
    """A named composition: arguments of :func:`mmm.description.compose_description`.

    macro, micro: robot names or paths; mount_frame, replace, prefix: as there; placement_rpy:
    the micro root's rotation relative to the mount (roll, pitch, yaw, rad); annotations: a
    bundled sidecar file name; model_name: the composed model's name; summary: one line.
    """

    macro: str
    micro: str
    mount_frame: str
    summary: str
    replace: bool = False
    placement_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    annotations: str | None = None
    model_name: str | None = None


#: named compositions (``mmm.load("ur5_flexible")``)
COMPOSED: dict[str, Composition] = {
    "ur5_flexible": Composition(
        macro="ur5",
        micro="micro_3dof",
        mount_frame="wrist_1_joint",
        replace=True,
        # undo wrist_1's 90 deg pitch: the micro's yaw axis continues the forearm
        placement_rpy=(0.0, -math.pi / 2, 0.0),
        annotations="ur5_flexible.toml",
        model_name="ur5_flexible+micro_3dof",
        summary="UR5 (example-robot-data), flexible upper arm and forearm, micro_3dof as wrist",
    ),
}

_SUMMARIES = {
    "paper_4dof": "planar 2 + 2 flexible macro-micro arm of Luo, Zhang & Sun (2007), the paper's",
    "deluca_2link": "planar two-link flexible arm of De Luca & Siciliano (1991) with a 2R micro",
    "spatial_6dof": "spatial 3 + 3 arm: yaw-pitch-pitch flexible macro, yaw-pitch-pitch micro",
    "micro_3dof": "rigid 3-DOF micro arm (yaw-pitch-pitch) to mount with compose",
}


@dataclass(frozen=True)
class RobotEntry:
    """One named robot: ``name``, ``kind`` (``"arm"``: bundled macro-micro arm, ``"micro"``:
    a bundled micro for compose, ``"composed"``: a named composition, ``"example-robot-data"``:
    a robot to compose with) and a one-line ``summary``."""

    name: str
    kind: str
    summary: str


@dataclass(frozen=True)
class Resolved:
    """What a name or path resolves to: ``path`` (a URDF file, ``None`` for a composition),
    ``package_dirs`` its meshes need, and ``composition`` (for :data:`COMPOSED` names)."""

    path: Path | None
    package_dirs: tuple[str, ...] = ()
    composition: Composition | None = None


def _bundled_arms() -> list[str]:
    return [n[: -len(".urdf")] for n in bundled_names() if n.endswith(".urdf")]


def _erd_robots() -> dict[str, Path]:
    """example-robot-data robot name -> URDF (``NAME_robot.urdf`` preferred over
    ``NAME.urdf``); empty when the package is not installed."""
    try:
        share = example_robot_data_dir()
    except Exception:
        return {}
    out: dict[str, Path] = {}
    files = sorted((share / "example-robot-data" / "robots").glob("*/urdf/*.urdf"))
    for f in files:
        if f.stem.endswith("_robot"):
            out[f.stem[: -len("_robot")]] = f
    for f in files:
        out.setdefault(f.stem, f)
    return out


def _summary(path: Path) -> str:
    text = path.read_text()
    m = re.search(r"<!--\s*(.*?)\n", text)
    return m.group(1).strip() if m else ""


def robots(include_example_robot_data: bool = True) -> list[RobotEntry]:
    """Every named robot, one :class:`RobotEntry` each.

    Args:
        include_example_robot_data: also list example-robot-data's robots (when installed).

    Returns:
        Bundled arms and micros, named compositions, then example-robot-data robots.
    """
    out = []
    for name in _bundled_arms():
        kind = "micro" if name.startswith("micro") else "arm"
        out.append(
            RobotEntry(name, kind, _SUMMARIES.get(name) or _summary(bundled(name + ".urdf")))
        )
    for name, comp in COMPOSED.items():
        out.append(RobotEntry(name, "composed", comp.summary))
    if include_example_robot_data:
        seen: set[Path] = set()
        for name, path in sorted(_erd_robots().items(), key=lambda kv: (len(kv[0]), kv[0])):
            if path in seen:
                continue  # "ur5_robot" is "ur5"
            seen.add(path)
            where = path.relative_to(path.parents[2])
            out.append(RobotEntry(name, "example-robot-data", f"example-robot-data {where}"))
        out[-len(seen) :] = sorted(out[-len(seen) :], key=lambda e: e.name.lower())
    return out


def resolve(source: str | Path) -> Resolved:
    """The URDF a path or robot name stands for.

    Args:
        source: an existing URDF path, a bundled arm's name (``"paper_4dof"``, with or without
            ``.urdf``), a :data:`COMPOSED` name or an example-robot-data robot (``"ur5"``).

    Returns:
        The :class:`Resolved` (``path`` is ``source`` itself when it is an existing file;
        ``path`` and ``composition`` are ``None`` when ``source`` is XML text).

    Raises:
        MissingFileError: neither an existing file nor a known name (the message lists the
            bundled names).
    """
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return Resolved(None)
    path = Path(source)
    if path.is_file() or path.is_dir() or not isinstance(source, str):
        return Resolved(path)  # (a directory: describe says so)
    name = source[: -len(".urdf")] if source.endswith(".urdf") else source
    if name in _bundled_arms():
        return Resolved(bundled(name + ".urdf"))
    if name in COMPOSED:
        return Resolved(None, composition=COMPOSED[name])
    erd = _erd_robots()
    if name in erd:
        return Resolved(erd[name], package_dirs=(str(erd[name].parents[4]),))
    if "/" in source or "\\" in source or source.endswith(".urdf"):
        raise MissingFileError(f"URDF file {source!r} does not exist")
    raise MissingFileError(
        f"{source!r} is neither a file nor a robot name; bundled: "
        f"{[*_bundled_arms(), *COMPOSED]} (mmm list --all shows every name)"
    )


def sidecar_file(annotations: str | Path) -> str | Path:
    """A sidecar path, or the bundled sidecar of that name (``"ur5_flexible"``,
    ``"paper_4dof.toml"``) when no such file exists.

    Args:
        annotations: a path or a bundled ``.toml`` file's name (with or without suffix).

    Returns:
        The path to read (``annotations`` itself when it is not a bundled name).
    """
    if Path(annotations).is_file() or not isinstance(annotations, str):
        return annotations
    name = annotations if annotations.endswith(".toml") else annotations + ".toml"
    return bundled(name) if name in bundled_names() else annotations
