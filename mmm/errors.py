"""Exceptions and warnings of mmm: everything raised on bad input derives from :class:`MmmError`.

Each error also subclasses the matching built-in (``ValueError``, ``FileNotFoundError`` ...), so
``except ValueError`` keeps working for callers that do not know mmm.
"""

from __future__ import annotations

__all__ = [
    "AnnotationError",
    "ArmMismatchError",
    "MissingFileError",
    "MmmError",
    "SingularityWarning",
    "UnreachableError",
]


class MmmError(Exception):
    """Root of every exception mmm raises on purpose."""


class AnnotationError(MmmError, ValueError):
    """A malformed or inconsistent mmm annotation (URDF ``<mmm:*>`` element or sidecar file).

    Attributes name the offending ``element`` and ``attribute`` and the ``valid`` choices, when known.
    """

    def __init__(self, message: str, *, element: str = "", attribute: str = "", valid=None):
        super().__init__(message)
        self.element = element
        self.attribute = attribute
        self.valid = valid


class UnreachableError(MmmError, ValueError):
    """A task or division point outside the reach of (a sub-arm of) the arm.

    ``point`` is the offending point, ``index`` its sample index on a path (or ``None``) and
    ``missing`` the distance in metres by which it misses the reachable set.
    """

    def __init__(self, message: str, *, point=None, index: int | None = None, missing: float = 0.0):
        super().__init__(message)
        self.point = point
        self.index = index
        self.missing = missing


class ArmMismatchError(MmmError, ValueError):
    """A plan, simulation or file made for another arm than the one given."""


class MissingFileError(MmmError, FileNotFoundError):
    """A file mmm was asked to read does not exist."""


class SingularityWarning(UserWarning):
    """A damped inverse was used because a Jacobian was (nearly) singular."""
