"""The compensability floor of the whole-path optimiser: no sample close to a micro singularity.

``G = a2 Ie - a1 Ic`` trades compensability against energy with fixed weights, but ``Ic``
(eq. 32) has the scale of the arm: it grows with the square of the micro's reach (``J_m`` is in
m/rad) while ``Ie`` (eq. 33) is in rad^2.  With the paper's ``a1 = a2 = 1`` the energy term can
then win everywhere on an arm with a short micro, and the plan drifts to a nearly stretched
(singular) micro whose corrections blow up in the closed loop (measured on the De Luca arm:
``Ic`` down to 0.5 % of the best of its region, and the ``full`` simulation of a 20 s circle
left the model's range).

The floor is scale-free: every sample's ``Ic`` must be at least ``min_compensability`` times
the best ``Ic`` among the candidates the discrete stage evaluated at that sample (the whole
lattice of the division region for closed-form planar arms; the GA's final population for the
others), a hard constraint of the discrete stage and of every refinement step.  The default,
:data:`DEFAULT_MIN_COMPENSABILITY`, does not bind on the paper arm's circles (their plans keep
at least 24 % of the best ``Ic``), so the paper's scenario plans the same; 0 turns it off.
"""

from __future__ import annotations

import math

from ..errors import InputError

__all__ = ["DEFAULT_MIN_COMPENSABILITY", "check_min_compensability", "sample_floor"]

#: default fraction of a sample's best ``Ic`` that its planned configuration must keep
DEFAULT_MIN_COMPENSABILITY = 0.2


def check_min_compensability(value: object) -> float:
    """``value`` as a fraction in [0, 1), or an :class:`~mmm.errors.InputError`.

    Args:
        value: the ``min_compensability`` option.

    Returns:
        It as a float.
    """
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(value, bool) or not math.isfinite(x) or not 0.0 <= x < 1.0:
        raise InputError(
            f"min_compensability = {value!r}; expected a fraction in [0, 1) of each sample's "
            f"best compensability (default {DEFAULT_MIN_COMPENSABILITY}; 0: no floor)"
        )
    return x


def sample_floor(fraction: float, best: float) -> float:
    """A sample's floor: ``fraction`` times the best ``Ic`` among its candidates (0 when that
    best is not a finite positive number: no floor).

    Args:
        fraction: ``min_compensability``, in (0, 1).
        best: the best ``Ic`` the discrete stage evaluated at the sample.

    Returns:
        The floor ``Ic_min``.
    """
    return fraction * best if math.isfinite(best) and best > 0 else 0.0
