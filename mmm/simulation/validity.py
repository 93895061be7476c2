"""The validity monitor: is a simulated motion still in the range where the model holds?

The assumed-modes model is built for small deflections: its mode shapes are the small-deflection
shapes of the links, the compensation (paper eq. 11) is first order in the deflection, and the
deflection coordinates ``eps``, ``alpha`` describe the tip as a small displacement and rotation
(docs/design.md, "Deflection coordinates").  A motion too fast for the arm bends the links far
beyond that range, and the numbers of such a run mean nothing.  The monitor stops it (or marks it
invalid) with a message that says what happened, when, and what to change.

Thresholds (defaults, per flexible link and bending plane):

* tip deflection ``|eps| <= 10 %`` of the link length, and
* tip slope ``|alpha| <= 0.2 rad``.

Why these (measured on the paper arm, tests/simulation/test_validity.py): the segment model is
geometrically exact for large rotations, and its truncation to two assumed modes per link stays
consistent well beyond small deflections: a run of the 2-mode, 8-segment model and of a 4-mode,
20-segment model agree to about 1 % of the peak deflection whether the links bend by 2 % or
17 % of their length.  What the linear model cannot represent is the material and the
geometry of a strongly bent strip: at 10 % deflection the aluminium strips' bending strain is
about 1e-3 (a quarter of their yield strain), and the slope 0.15-0.2 rad, where the
small-rotation mode shapes (computed straight) start to misplace the tip's axial position by
``1 - cos alpha`` ~ 2 %.  Below these limits the numbers mean what they say; the paper's
first-order compensation is less accurate long before (its residual is about 3 % of the
error per 1 % of deflection: 15 % at 5 %, 29 % at 10 %), which is the compensation's own
limit, reported by the tip error, not a reason to distrust the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import SimulationError

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["MODES", "Validity", "ValidityLimits", "check_validity"]

#: what the simulator does when the monitor fires
MODES = ("error", "warn", "off")


@dataclass(frozen=True)
class ValidityLimits:
    """Where the model stops holding.

    Attributes:
        deflection_ratio: largest ``|eps| / L`` (tip deflection over link length).
        slope: largest ``|alpha|``, rad.
    """

    deflection_ratio: float = 0.10
    slope: float = 0.2


@dataclass(frozen=True)
class Validity:
    """The verdict of the monitor on one run.

    Attributes:
        valid: whether the run stayed in range (and finite).
        message: one line: the verdict, or what left the range, when and what to change.
        peak_deflection_ratio: largest ``|eps| / L`` per flexible link.
        peak_slope: largest ``|alpha|`` per flexible link, rad.
        limits: the :class:`ValidityLimits` used.
    """

    valid: bool
    message: str
    peak_deflection_ratio: np.ndarray
    peak_slope: np.ndarray
    limits: ValidityLimits = field(default_factory=ValidityLimits)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (lists instead of arrays)."""
        return {
            "valid": bool(self.valid),
            "message": self.message,
            "peak_deflection_ratio": np.asarray(self.peak_deflection_ratio).tolist(),
            "peak_slope_rad": np.asarray(self.peak_slope).tolist(),
            "limit_deflection_ratio": self.limits.deflection_ratio,
            "limit_slope_rad": self.limits.slope,
        }


def _advice(duration: float | None) -> str:
    longer = f" (this one is {duration:.3g} s)" if duration else ""
    return (
        f"plan a longer duration{longer} (mmm.plan(..., duration=...) or mmm plan --duration) "
        "or lower the controller gains"
    )


def check_validity(
    arm: Arm,
    t: np.ndarray,
    deflections: np.ndarray,
    limits: ValidityLimits | None = None,
    duration: float | None = None,
    advice: Callable[[], str] | None = None,
) -> Validity:
    """Check recorded deflections against the limits.

    Args:
        arm: the arm (its flexible links' lengths).
        t: times (T,), s.
        deflections: ``[eps; alpha]`` per step (T, n_deflection) (m, rad).
        limits: the thresholds (default :class:`ValidityLimits`).
        duration: the plan's duration, s (for the advice in the message).
        advice: called for what to change when the run is invalid (the simulator's:
            :func:`mmm.simulation.advice.motion_advice`); default: plan a longer duration.

    Returns:
        The :class:`Validity` verdict.
    """
    lim = limits or ValidityLimits()
    nf, k = len(arm.flexible), arm.planes_per_link
    d = np.asarray(deflections, dtype=float).reshape(len(t), -1)
    if not nf:
        return Validity(True, "valid: the arm has no flexible link", np.zeros(0), np.zeros(0), lim)
    if not np.all(np.isfinite(d)):
        bad = int(np.argmax(~np.all(np.isfinite(d), axis=1)))
        return Validity(
            False,
            f"the state diverged (non-finite deflection) at t = {t[bad]:.4g} s; reduce dt or "
            "the gains, or raise substeps",
            np.full(nf, np.inf),
            np.full(nf, np.inf),
            lim,
        )
    lengths = np.array([f.length for f in arm.flexible])
    eps = np.abs(d[:, : nf * k]).reshape(len(t), nf, k).max(axis=2) / lengths
    alpha = np.abs(d[:, nf * k :]).reshape(len(t), nf, k).max(axis=2)
    peak_e, peak_a = eps.max(axis=0), alpha.max(axis=0)
    over_e = np.flatnonzero(peak_e > lim.deflection_ratio)
    over_a = np.flatnonzero(peak_a > lim.slope)
    if over_e.size == 0 and over_a.size == 0:
        worst = int(np.argmax(peak_e))
        return Validity(
            True,
            f"valid: largest tip deflection {100 * peak_e[worst]:.2g} % of "
            f"{arm.flexible[worst].link}'s length (limit {100 * lim.deflection_ratio:g} %), "
            f"largest slope {peak_a.max():.3g} rad (limit {lim.slope:g} rad)",
            peak_e,
            peak_a,
            lim,
        )
    # the first moment either limit is crossed
    first_e = np.argmax(eps > lim.deflection_ratio, axis=0)
    first_a = np.argmax(alpha > lim.slope, axis=0)
    cands = [(int(first_e[i]), "deflection", i) for i in over_e]
    cands += [(int(first_a[i]), "slope", i) for i in over_a]
    k0, kind, i = min(cands)
    f = arm.flexible[i]
    if kind == "deflection":
        what = (
            f"{f.link}'s tip deflection reached {1e3 * eps[k0, i] * f.length:.3g} mm "
            f"({100 * eps[k0, i]:.3g} % of its {f.length:g} m length; the small-deflection "
            f"range of the model ends at {100 * lim.deflection_ratio:g} %)"
        )
    else:
        what = (
            f"{f.link}'s tip slope reached {alpha[k0, i]:.3g} rad (the small-deflection range "
            f"of the model ends at {lim.slope:g} rad)"
        )
    return Validity(
        False,
        f"{what} at t = {t[k0]:.3g} s (peak {1e3 * peak_e[i] * f.length:.3g} mm, "
        f"{peak_a[i]:.3g} rad): {advice() if advice is not None else _advice(duration)}",
        peak_e,
        peak_a,
        lim,
    )


def raise_if_invalid(validity: Validity) -> None:
    """Raise :class:`~mmm.errors.SimulationError` with the verdict's message when invalid."""
    if not validity.valid:
        raise SimulationError(validity.message)
