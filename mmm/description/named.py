"""Descriptions of named robots, compositions included (:func:`describe_named`).

:func:`mmm.description.describe` resolves file names (bundled arms, example-robot-data robots);
a named composition (:data:`mmm.description.robots.COMPOSED`) needs
:func:`~mmm.description.compose_description`, which builds on ``describe``: this module joins
the two, and :func:`mmm.load` uses it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from .annotations import parse_sidecar
from .compose import compose_description
from .describe import describe
from .model import ArmDescription
from .resources import bundled
from .robots import Composition, resolve, sidecar_file

__all__ = ["compose_named", "describe_named"]


def describe_named(
    source: str | Path,
    annotations: str | Path | None = None,
    package_dirs: Sequence[str | Path] | None = None,
) -> ArmDescription:
    """:func:`~mmm.description.describe`, or :func:`compose_named` for a composition's name.

    Args:
        source: a URDF path, XML text or robot name (``"paper_4dof"``, ``"ur5_flexible"``).
        annotations: a sidecar (path or bundled name).
        package_dirs: mesh folders.

    Returns:
        The :class:`~mmm.description.model.ArmDescription`.
    """
    resolved = resolve(source)
    if resolved.composition is not None:
        return compose_named(resolved.composition, annotations, package_dirs)
    return describe(source, annotations=annotations, package_dirs=package_dirs)


def compose_named(
    comp: Composition,
    annotations: str | Path | None = None,
    package_dirs: Sequence[str | Path] | None = None,
) -> ArmDescription:
    """The description of a named composition (:data:`mmm.description.robots.COMPOSED`).

    Args:
        comp: the composition.
        annotations: a sidecar that overrides the composition's own (path or bundled name).
        package_dirs: extra mesh folders.

    Returns:
        The composed :class:`~mmm.description.model.ArmDescription`.
    """
    ann = parse_sidecar(bundled(comp.annotations)) if comp.annotations else None
    if annotations is not None:
        side = parse_sidecar(sidecar_file(annotations))
        ann = side if ann is None else ann.merged(side)
    return compose_description(
        comp.macro,
        comp.micro,
        comp.mount_frame,
        ann,
        placement=pin.SE3(pin.rpy.rpyToMatrix(*comp.placement_rpy), np.zeros(3)),
        replace=comp.replace,
        package_dirs=package_dirs,
        name=comp.model_name,
    )
