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

import numpy as np

from ..errors import InputError

__all__ = ["DEFAULT_MIN_COMPENSABILITY", "CompensabilityFloor", "check_min_compensability"]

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


def _keys(points: np.ndarray) -> np.ndarray:
    """One byte-string key per row of ``points`` (n, d): equal exactly when the rows are."""
    rows = np.ascontiguousarray(points, dtype=float)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()


class CompensabilityFloor:
    """The floor ``Ic_min`` of each path sample, looked up by its task point.

    Args:
        fraction: ``min_compensability``, in (0, 1).
        points: the path's task points (N, d), m.
    """

    def __init__(self, fraction: float, points: np.ndarray) -> None:
        self.fraction = float(fraction)
        self.values = np.zeros(len(points))
        # an exact key per task point (its bytes): rows passed later are copies of these points
        keys = _keys(points)
        self._order = np.argsort(keys, kind="stable")
        self._keys = keys[self._order]
        # runs of equal keys (a closed path visits its start twice): their first positions,
        # and the run of each sorted position
        first = np.ones(len(keys), dtype=bool)
        first[1:] = self._keys[1:] != self._keys[:-1]
        self._starts = np.flatnonzero(first)
        self._run = np.cumsum(first) - 1

    def set(self, k: int, best: float) -> float:
        """Record sample ``k``'s floor from the best ``Ic`` among its candidates.

        Args:
            k: the sample index.
            best: that best ``Ic`` (non-finite or negative: no floor).

        Returns:
            The floor, ``fraction * best`` (0 without a finite best).
        """
        value = self.fraction * best if math.isfinite(best) and best > 0 else 0.0
        self.values[k] = value
        return value

    def of(self, P: np.ndarray) -> np.ndarray:
        """The floors of task points (n, d) or (d,) that are path samples (0 for others; a
        point visited twice gets the lower of its two floors).

        Args:
            P: task points, m.

        Returns:
            The floors, shape (n,) (or (1,)).
        """
        keys = _keys(np.atleast_2d(P))
        i = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
        hit = self._keys[i] == keys
        out = np.zeros(len(keys))
        if hit.any():
            low = np.minimum.reduceat(self.values[self._order], self._starts)
            out[hit] = low[self._run[i[hit]]]
        return out

    def admits(self, P: np.ndarray, ic: np.ndarray) -> np.ndarray:
        """Whether candidates at task points ``P`` with compensability ``ic`` meet the floor.

        Args:
            P: task points (n, d) or (d,), m.
            ic: ``Ic`` of the candidates (n,) (``nan`` counts as failing).

        Returns:
            (n,) bool.
        """
        return np.asarray(ic) >= self.of(P)
