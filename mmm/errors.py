"""Every exception and warning of mmm, in one place.

Everything raised because of the caller's input (files, arguments, values) derives from
:class:`MmmError` and from the matching built-in (``ValueError``, ``FileNotFoundError`` ...), so
``except ValueError`` keeps working for callers that do not know mmm.  A broken internal
invariant (a bug of mmm, not of the input) raises :class:`InternalError`; the command line
reports it as a bug (exit status 1), never as a user error (exit status 2).
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "AnnotationError",
    "ArmMismatchError",
    "BrowserError",
    "CompensationWarning",
    "ComposeError",
    "InputError",
    "IntegratorWarning",
    "InternalError",
    "LimitError",
    "MissingFileError",
    "MmmError",
    "ModelError",
    "ModesError",
    "OutputError",
    "PathError",
    "PlanFileError",
    "SegmentModelError",
    "SimulationError",
    "SimulationFileError",
    "SingularityWarning",
    "UnreachableError",
    "UrdfError",
    "ValidityWarning",
    "not_positive_definite",
]


class MmmError(Exception):
    """Root of every exception mmm raises on purpose."""


class InternalError(MmmError, RuntimeError):
    """A broken invariant inside mmm: a bug to report, not a problem with the input."""


class InputError(MmmError, ValueError):
    """Bad argument value: shape, finiteness, range or type of an array or option."""


class AnnotationError(MmmError, ValueError):
    """A malformed or inconsistent mmm annotation (URDF ``<mmm:*>`` element or sidecar file).

    Attributes name the offending ``element`` and ``attribute`` and the ``valid`` choices, when
    known.

    Args:
        message: the error message.
        element: the offending element, e.g. ``"mmm:arm"`` or ``"[flexible.link1]"`` (empty
            when unknown).
        attribute: the offending attribute of that element (empty when unknown).
        valid: the valid choices (a list of names, a range as text, ...), or ``None``.
    """

    def __init__(
        self, message: str, *, element: str = "", attribute: str = "", valid: Any = None
    ) -> None:
        super().__init__(message)
        self.element = element
        self.attribute = attribute
        self.valid = valid


class UrdfError(MmmError, ValueError):
    """A URDF that cannot be used as a serial macro-micro arm."""


class ComposeError(MmmError, ValueError):
    """Two descriptions that cannot be composed (name clashes, unknown mount frame, ...)."""


class UnreachableError(MmmError, ValueError):
    """A task or division point outside the reach of (a sub-arm of) the arm.

    ``point`` is the offending point, ``index`` its sample index on a path (or ``None``) and
    ``missing`` the distance in metres by which it misses the reachable set.

    Args:
        message: the error message.
        point: the offending point, task space, m (shape (task_dim,)), or ``None``.
        index: its sample index on a path, or ``None``.
        missing: distance by which it misses the reachable set, m (>= 0).
    """

    def __init__(
        self,
        message: str,
        *,
        point: Any = None,
        index: int | None = None,
        missing: float = 0.0,
    ) -> None:
        super().__init__(message)
        self.point = point
        self.index = index
        self.missing = missing


class PathError(MmmError, ValueError):
    """A malformed path request (shapes, sample counts, durations, degenerate geometry)."""


class PlanFileError(MmmError, ValueError):
    """A plan file that cannot be written or read (unknown extension, malformed content)."""


class LimitError(MmmError, ValueError):
    """A plan that breaks a joint velocity or acceleration limit.

    Attributes: ``joint`` (its name), ``kind`` ("velocity" or "acceleration"), ``time`` (s),
    ``value`` and ``limit`` (rad/s or rad/s^2; m/s, m/s^2 for prismatic joints) of the worst
    violation, and ``minimum_duration`` (s): the shortest duration of the same time law that
    respects every limit (``None`` when unknown).
    """

    def __init__(
        self,
        message: str,
        *,
        joint: str = "",
        kind: str = "",
        time: float = 0.0,
        value: float = 0.0,
        limit: float = 0.0,
        minimum_duration: float | None = None,
    ) -> None:
        super().__init__(message)
        self.joint = joint
        self.kind = kind
        self.time = time
        self.value = value
        self.limit = limit
        self.minimum_duration = minimum_duration


class OutputError(MmmError, OSError):
    """An output that cannot be written: missing or read-only folder, unknown extension, an
    existing directory, a full disk, or a result too large for memory."""


class ArmMismatchError(MmmError, ValueError):
    """A plan, simulation, model or file made for another arm than the one given."""


class MissingFileError(MmmError, FileNotFoundError):
    """A file mmm was asked to read does not exist."""


class ModelError(MmmError, ValueError):
    """Bad input to the flexible model (state shapes, gravity, options), or a state at which
    its mass matrix is not positive definite."""


class SegmentModelError(MmmError, ValueError):
    """The arm cannot be turned into a segment model (bad segment count, odd geometry)."""


class ModesError(MmmError, ValueError):
    """Bad mode request (more modes than segments, zero-mass link)."""


class SimulationError(MmmError, ValueError):
    """Bad simulation request (strategy, duration, gains, disturbance) or a diverged run."""


class SimulationFileError(MmmError, ValueError):
    """A simulation file that cannot be read (not a simulation, truncated, old format,
    checksum mismatch)."""


class BrowserError(MmmError, RuntimeError):
    """Chromium is missing or failed to render a page."""


class CompensationWarning(UserWarning):
    """The closed loop cancels less than asked: the linearised loop would be unstable with
    more (``modes="auto"``, :func:`mmm.simulation.select_modes`)."""


class IntegratorWarning(UserWarning):
    """An integrator used outside the scope it is accurate in (``"rk4-extrapolated"``
    without a feedback loop: its angular momentum and energy drift open loop)."""


class SingularityWarning(UserWarning):
    """A damped inverse was used because a Jacobian was (nearly) singular."""


class ValidityWarning(UserWarning):
    """A simulation left the range in which its model holds (large deflection, divergence);
    its result is marked invalid (``Simulation.valid`` is False)."""


def not_positive_definite(x: Any) -> ModelError:
    """The error for a reduced mass matrix that is not positive definite at the state ``x``.

    Args:
        x: the model state (an array or a sequence of numbers), shape (n_state,).

    Returns:
        The :class:`ModelError` to raise (it is returned, not raised).
    """
    values = x.tolist() if hasattr(x, "tolist") else list(x)
    return ModelError(f"the reduced mass matrix is not positive definite at x = {values}")
