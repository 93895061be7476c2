"""``load`` and ``compose``: an :class:`~mmm.Arm` from robot descriptions (short adapters over
:func:`mmm.description.describe` and :func:`mmm.description.compose_description`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..description import Annotations, compose_description
from ..description.named import describe_named
from .arm import Arm

__all__ = ["compose", "load"]


def load(
    source: str | Path,
    annotations: str | Path | None = None,
    package_dirs: Sequence[str | Path] | None = None,
) -> Arm:
    """Load a macro-micro arm from a URDF path (or XML string, or robot name) with mmm
    annotations.

    Args:
        source: URDF file path, the URDF's XML text, or a robot name (``mmm list``: a bundled
            arm such as ``"paper_4dof"`` or a named composition such as ``"ur5_flexible"``;
            an existing file wins over a name).
        annotations: optional TOML sidecar (a path, or a bundled sidecar's name) whose entries
            override the URDF's own ``<mmm:*>`` elements (docs/annotations.md).
        package_dirs: folders where ``package://`` mesh paths resolve (only needed for
            visualisation).

    Returns:
        The :class:`~mmm.Arm`.

    Raises:
        MissingFileError: a file does not exist.
        UrdfError: the URDF cannot be parsed or is not a serial macro-micro arm.
        AnnotationError: malformed or inconsistent annotations.
    """
    return Arm(describe_named(source, annotations=annotations, package_dirs=package_dirs))


def compose(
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
) -> Arm:
    """Mount the micro arm of ``micro_urdf`` on the macro arm of ``macro_urdf``.

    Args:
        macro_urdf, micro_urdf: URDF paths, XML strings or robot names (a bundled arm, or an
            example-robot-data robot such as ``"ur5"``, whose mesh folder is then added to
            ``package_dirs``).
        mount_frame: a link (or joint: its child link) of the macro on which the micro's root
            link is placed; with ``replace=True`` a macro joint that is removed with everything
            outboard of it, the micro's root taking its place.
        annotations: TOML sidecar (path) or :class:`~mmm.description.Annotations` overriding
            both URDFs' ``<mmm:*>`` elements.
        placement: the micro root's placement relative to the mount (``pinocchio.SE3``, 4x4
            matrix or a translation in m); default identity.
        replace: see ``mount_frame``.
        prefix: prepended to every link/joint name of the micro (to resolve name clashes).
        package_dirs: folders for ``package://`` meshes.
        name: the composed model's name (default ``"macro+micro"``).

    Returns:
        The composed :class:`~mmm.Arm` (its ``urdf_xml`` is the equivalent combined URDF).

    Raises:
        ComposeError: the two descriptions cannot be composed (name clashes, unknown mount).
    """
    return Arm(
        compose_description(
            macro_urdf,
            micro_urdf,
            mount_frame,
            annotations,
            placement=placement,
            replace=replace,
            prefix=prefix,
            package_dirs=package_dirs,
            name=name,
        )
    )
