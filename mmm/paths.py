"""Task-space paths: sampled tip positions with a time stamp per sample.

A :class:`Path` holds ``points`` (N, task_dim) in metres and ``t`` (N,) in seconds.  Build one
with :func:`circle` (centre + start point, the paper's way, section 3), :func:`line` or
:func:`waypoints`; :func:`check_reachable` refuses a path with a sample outside the arm's
workspace (:class:`~mmm.errors.UnreachableError` naming the first such sample).  This module is
at the bottom of the layers: it knows an arm only through ``arm.workspace()``.

**Time laws** (:data:`TIME_LAWS`).  The samples of :func:`circle`, :func:`line` and resampled
:func:`waypoints` are at uniform times ``t_k = k T / (N - 1)``; the *path parameter* ``u``, the
fraction of the geometric path covered (of the angle for a circle, of the arc length for lines
and polylines), follows the time law (:func:`path_fraction`):

* ``"minimum-jerk"``: ``u = 10 tau^3 - 15 tau^4 + 6 tau^5`` with ``tau = t / T``, the
  minimum-jerk point-to-point profile: zero velocity and acceleration at both ends, so the path
  starts and ends at rest (peak speed 1.875 times the mean, at ``tau = 1/2``);
* ``"s-curve"`` (default): a jerk-limited S-curve: the speed rises along a raised cosine over the first
  quarter of the duration, cruises, and falls the same way over the last quarter (acceleration
  continuous and zero at both ends, jerk bounded); peak speed 4/3 of the mean, so the
  centripetal acceleration on a circle peaks at 16/9 of the uniform-speed value instead of the
  minimum-jerk law's 3.5 (measured on eight random 4 s circles of the paper arm: median tip
  error of the compensated closed loop 1.2 mm against 3.5 mm with minimum-jerk,
  docs/planning.md);
* ``"constant"``: ``u = tau``, uniform speed (mmm's behaviour before time laws).

Both laws other than ``"constant"`` start and end at rest (:data:`AT_REST`).

:meth:`Path.retimed` re-samples the same geometry over another duration or time law.

**Orientations** (pose tasks, docs/pose.md).  A 3-D path may carry one tip orientation per
sample, ``orientations`` (N, 3, 3): rotation matrices, world from tip frame.
:meth:`Path.with_orientations` sets them from one matrix (3, 3) for every sample, matrices
(N, 3, 3), or unit quaternions (4,) / (N, 4) in scipy's scalar-last order ``(x, y, z, w)``
(``scipy.spatial.transform.Rotation.as_quat()``); :meth:`Path.orientation_quaternions`
gives them back in that order.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .errors import PathError, UnreachableError
from .linalg import is_real

__all__ = [
    "AT_REST",
    "TIME_LAWS",
    "Path",
    "check_reachable",
    "circle",
    "line",
    "path_fraction",
    "path_fraction_inverse",
    "random_circles",
    "waypoints",
]

#: The time laws of :func:`circle`, :func:`line` and :func:`waypoints` (module docstring).
TIME_LAWS = ("minimum-jerk", "s-curve", "constant")
#: the time laws whose motion starts and ends at rest
AT_REST = ("minimum-jerk", "s-curve")
#: fraction of the duration the ``"s-curve"`` law spends on each ramp
S_CURVE_RAMP = 0.25


class _Reachable(Protocol):
    """What :func:`check_reachable` uses of a workspace (:class:`mmm.kinematics.Workspace`)."""

    @property
    def base(self) -> np.ndarray: ...

    @property
    def r_min(self) -> float: ...

    @property
    def r_max(self) -> float: ...

    def missing(self, points: ArrayLike) -> np.ndarray: ...


class _ArmLike(Protocol):
    """What :func:`check_reachable` uses of an arm (:class:`mmm.Arm`; this module may not
    import it, it is in a higher layer)."""

    @property
    def name(self) -> str: ...

    @property
    def task_dim(self) -> int: ...

    def workspace(self) -> _Reachable: ...


@dataclass(frozen=True)
class Path:
    """A sampled tip path: ``points`` (N, d) m, ``t`` (N,) s, ``kind`` and its ``params``.

    Attributes:
        points: tip positions, shape (N, d) with d = 2 (planar) or 3 (spatial), m.
        t: one time per point, strictly increasing, shape (N,), s.
        kind: how it was made: ``"circle"``, ``"line"`` or ``"waypoints"``.
        params: the arguments it was made from (JSON-ready), e.g. ``center``, ``radius`` and
            ``time_law`` (absent from paths made before time laws: those are ``"constant"``).
        orientations: optional tip orientations of a 3-D path (pose task), rotation matrices
            (N, 3, 3), world from tip frame; ``None`` for a position path.

    Raises:
        PathError: ``points`` or ``t`` have the wrong shape, are not finite, or ``t`` is not
            strictly increasing; ``orientations`` are not N rotation matrices of a 3-D path.
    """

    points: np.ndarray
    t: np.ndarray
    kind: str = "waypoints"
    params: dict[str, Any] = field(default_factory=dict)
    orientations: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        t = np.asarray(self.t, dtype=float)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 1:
            raise PathError(f"points has shape {pts.shape}; expected (N, 2) or (N, 3), N >= 1")
        if t.shape != (len(pts),):
            raise PathError(f"t has shape {t.shape}; expected ({len(pts)},), one time per point")
        if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(t))):
            raise PathError("points and t must be finite (no NaN or inf)")
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            raise PathError("t must be strictly increasing")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "t", t)
        if self.orientations is not None:
            object.__setattr__(self, "orientations", _rotations(self.orientations, pts))

    def with_orientations(self, orientations: ArrayLike) -> Path:
        """This path with a tip orientation per sample (a pose path).

        Args:
            orientations: one rotation matrix (3, 3) for every sample, matrices (N, 3, 3), or
                unit quaternions (4,) or (N, 4) in scipy's scalar-last order ``(x, y, z, w)``.

        Returns:
            A new :class:`Path` with ``orientations`` (N, 3, 3).

        Raises:
            PathError: another shape, not rotations, or a 2-D path.
        """
        from scipy.spatial.transform import Rotation

        o = np.asarray(orientations, dtype=float)
        n = len(self)
        if o.shape in ((4,), (n, 4)):
            norm = np.linalg.norm(o, axis=-1)
            if not np.all(np.isfinite(o)) or np.any(np.abs(norm - 1.0) > 1e-6):
                raise PathError(
                    f"orientation quaternions have norms {np.atleast_1d(norm).tolist()}; "
                    "expected unit quaternions (x, y, z, w), scalar last"
                )
            o = Rotation.from_quat(np.broadcast_to(o, (n, 4))).as_matrix()
        elif o.shape == (3, 3):
            o = np.broadcast_to(o, (n, 3, 3)).copy()
        return replace(self, orientations=o)

    def orientation_quaternions(self) -> np.ndarray:
        """The orientations as unit quaternions (N, 4), scalar last ``(x, y, z, w)`` (scipy).

        Returns:
            Shape (N, 4).

        Raises:
            PathError: the path has no orientations.
        """
        from scipy.spatial.transform import Rotation

        if self.orientations is None:
            raise PathError("this path has no orientations; set them with with_orientations()")
        return np.asarray(Rotation.from_matrix(self.orientations).as_quat())

    def __len__(self) -> int:
        """Number of samples N."""
        return len(self.points)

    def __repr__(self) -> str:
        law = self.params.get("time_law", "constant")
        return (
            f"Path({self.kind!r}, {len(self)} samples over {self.duration:g} s, "
            f"{self.dim}-D, time law {law!r})"
        )

    @property
    def dim(self) -> int:
        """Task-space dimension (2 planar, 3 spatial)."""
        return self.points.shape[1]

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def time_law(self) -> str | None:
        """The time law the path was made with (``params["time_law"]``), ``None`` if unknown."""
        law = self.params.get("time_law")
        return law if isinstance(law, str) else None

    def retimed(self, duration: float, time_law: str | None = None) -> Path:
        """The same geometry, re-sampled with the same number of samples over ``duration``.

        Circles, lines and waypoint paths are re-evaluated from their ``params``, so their
        points sit at the same path parameters as a path made directly with ``duration`` and
        ``time_law``; with the same time law the points are unchanged and only ``t`` scales.
        A path of any other kind (or without the params to rebuild it) is interpolated
        piecewise-linearly in its own points by arc length, at uniform times.

        Args:
            duration: the new time from the first to the last sample, s (> 0).
            time_law: one of :data:`TIME_LAWS`; ``None`` keeps the path's own
                (``params["time_law"]``, ``"constant"`` when it has none).

        Returns:
            The new :class:`Path` (``params["duration"]`` and ``params["time_law"]`` updated).

        Raises:
            PathError: bad ``duration`` or ``time_law``, or a single-sample path.
        """
        law = _check_law(time_law if time_law is not None else (self.time_law or "constant"))
        if len(self) < 2:
            raise PathError("a single-sample path has no duration to change")
        if self.orientations is not None:
            if law != (self.time_law or "constant"):
                raise PathError(
                    f"a path with orientations is retimed only with its own time law "
                    f"{self.time_law or 'constant'!r} (its orientations are per sample), not {law!r}"
                )
            plain = replace(self, orientations=None).retimed(duration, law)
            return replace(plain, orientations=self.orientations)
        _times(len(self), duration)  # validates duration
        p = self.params
        try:
            if self.kind == "circle" and {"center", "start", "turns"} <= set(p):
                return circle(
                    p["center"],
                    p["start"],
                    samples=len(self),
                    duration=duration,
                    turns=p["turns"],
                    normal=p.get("normal"),
                    time_law=law,
                )
            if self.kind == "line" and {"start", "end"} <= set(p):
                return line(p["start"], p["end"], len(self), duration, time_law=law)
            if self.kind == "waypoints" and "waypoints" in p:
                wp = np.asarray(p["waypoints"], dtype=float)
                samples = p.get("samples", None if wp.shape == self.points.shape else len(self))
                if samples is None or samples == len(self):
                    return waypoints(wp, samples, duration, time_law=law)
        except (PathError, TypeError, ValueError):
            pass  # params that do not rebuild the path: fall back to its points
        return _polyline(self.points, len(self), duration, law, self.kind, dict(p))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (lists instead of arrays).

        Returns:
            ``{"points": (N, d) list (m), "t": (N,) list (s), "kind": str, "params": dict}``.
        """
        out = {
            "points": self.points.tolist(),
            "t": self.t.tolist(),
            "kind": self.kind,
            "params": self.params,
        }
        if self.orientations is not None:
            out["orientations"] = self.orientations.tolist()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Path:
        """Inverse of :meth:`to_dict`.

        Args:
            d: a dict with ``points`` (N, d) m, ``t`` (N,) s, ``params`` and optionally
                ``kind`` (default ``"waypoints"``).

        Returns:
            The :class:`Path`.

        Raises:
            KeyError: ``points``, ``t`` or ``params`` is missing.
            PathError: the points or times are malformed.
        """
        o = d.get("orientations")
        return cls(
            np.array(d["points"]),
            np.array(d["t"]),
            d.get("kind", "waypoints"),
            d["params"],
            None if o is None else np.array(o, dtype=float),
        )


def _rotations(orientations: ArrayLike, points: np.ndarray) -> np.ndarray:
    """Validated orientations (N, 3, 3) of a 3-D path's N points."""
    o = np.asarray(orientations, dtype=float)
    n = len(points)
    if points.shape[1] != 3:
        raise PathError(f"orientations need a 3-D path; this one is {points.shape[1]}-D")
    if o.shape != (n, 3, 3):
        raise PathError(
            f"orientations has shape {o.shape}; expected ({n}, 3, 3), one rotation matrix per "
            "sample (Path.with_orientations also takes quaternions (x, y, z, w))"
        )
    if not np.all(np.isfinite(o)):
        raise PathError("orientations must be finite (no NaN or inf)")
    off = np.max(np.abs(np.swapaxes(o, -1, -2) @ o - np.eye(3)), axis=(-2, -1))
    bad = np.flatnonzero((off > 1e-9) | (np.linalg.det(o) < 0))
    if bad.size:
        raise PathError(
            f"orientations[{int(bad[0])}] = {o[bad[0]].tolist()} is not a rotation matrix "
            "(orthonormal, det +1)"
        )
    return o


def _check_law(time_law: object) -> str:
    if not isinstance(time_law, str) or time_law not in TIME_LAWS:
        raise PathError(f"time_law = {time_law!r}; valid: {', '.join(map(repr, TIME_LAWS))}")
    return time_law


def path_fraction(tau: ArrayLike, time_law: str) -> np.ndarray:
    """Fraction ``u`` of the path covered at normalised time ``tau = t / T`` under a time law.

    Args:
        tau: normalised times in [0, 1] (any shape; values outside are clipped).
        time_law: one of :data:`TIME_LAWS`.

    Returns:
        ``u`` in [0, 1], same shape as ``tau``: ``10 tau^3 - 15 tau^4 + 6 tau^5``
        (``"minimum-jerk"``), the raised-cosine S-curve (``"s-curve"``) or ``tau``
        (``"constant"``); increasing, 0 at 0 and 1 at 1.

    Raises:
        PathError: unknown ``time_law``.
    """
    law = _check_law(time_law)
    x = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if law == "constant":
        return x
    if law == "s-curve":
        b = S_CURVE_RAMP
        v = 1.0 / (1.0 - b)  # cruise speed (path fraction per unit tau)
        ramp = lambda r: 0.5 * v * (r - b / np.pi * np.sin(np.pi * r / b))  # noqa: E731
        return np.where(
            x < b, ramp(x), np.where(x > 1.0 - b, 1.0 - ramp(1.0 - x), 0.5 * v * b + v * (x - b))
        )
    return x**3 * (10.0 + x * (-15.0 + 6.0 * x))


def path_fraction_inverse(u: ArrayLike, time_law: str) -> np.ndarray:
    """Normalised time ``tau`` at which the path fraction ``u`` is reached (inverse of
    :func:`path_fraction`).

    The laws are inverted numerically: bisection (its slope vanishes at both
    ends, where Newton's method is unreliable) to 1e-16, so the result is monotone in ``u``
    and within one rounding step of the exact inverse.

    Args:
        u: path fractions in [0, 1] (any shape; values outside are clipped).
        time_law: one of :data:`TIME_LAWS`.

    Returns:
        ``tau`` in [0, 1], same shape as ``u``, non-decreasing in ``u``.

    Raises:
        PathError: unknown ``time_law``.
    """
    law = _check_law(time_law)
    target = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    if law == "constant":
        return target
    lo, hi = np.zeros_like(target), np.ones_like(target)
    for _ in range(60):  # 2^-60 < 1e-18: below double rounding on [0, 1]
        mid = 0.5 * (lo + hi)
        below = path_fraction(mid, law) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.where(target >= 1.0, 1.0, np.where(target <= 0.0, 0.0, 0.5 * (lo + hi)))


def _arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (N,) of a polyline (N, d), m, starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def _along(points: np.ndarray, s: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Points of the polyline ``points`` (arc lengths ``s``) at arc lengths ``at``."""
    return np.column_stack([np.interp(at, s, points[:, k]) for k in range(points.shape[1])])


def _polyline(
    points: np.ndarray,
    samples: int,
    duration: float,
    law: str,
    kind: str,
    params: dict[str, Any],
) -> Path:
    """``samples`` points along the polyline ``points`` at uniform times, the arc length
    following ``law`` (:meth:`Path.retimed` of a path of unknown kind)."""
    t = _times(samples, duration)
    s = _arc_length(points)
    if s[-1] <= 0:
        out = np.repeat(points[:1], samples, axis=0)
    else:
        out = _along(points, s, path_fraction(t / t[-1], law) * s[-1])
    params.update({"duration": float(duration), "time_law": law})
    return Path(out, t, kind, params)


def _times(samples: int, duration: float) -> np.ndarray:
    if int(samples) != samples or samples < 2:
        raise PathError(f"samples = {samples!r}; expected an integer >= 2")
    if not (is_real(duration) and np.isfinite(duration) and duration > 0):
        raise PathError(f"duration = {duration!r} s; expected a positive number")
    return np.linspace(0.0, float(duration), int(samples))


def _vec(v: ArrayLike, name: str) -> np.ndarray:
    raw = np.asarray(v)
    if raw.dtype.kind not in "iuf":
        raise PathError(f"{name} = {raw.tolist()!r}; expected 2 or 3 real coordinates (m)")
    arr = raw.astype(float)
    if arr.shape not in ((2,), (3,)) or not np.all(np.isfinite(arr)):
        raise PathError(
            f"{name} = {np.asarray(v).tolist()}; expected 2 or 3 finite coordinates (m)"
        )
    return arr


def circle(
    center: ArrayLike,
    start: ArrayLike,
    samples: int = 120,
    duration: float = 4.0,
    turns: float = 1.0,
    normal: ArrayLike | None = None,
    time_law: str = "s-curve",
) -> Path:
    """Circle through ``start`` about ``center`` (m), ``turns`` revolutions in ``duration`` s.

    Planar: counter-clockwise for ``turns > 0``.  Spatial: right-handed about ``normal``
    (default +z), which must be perpendicular to ``start - center``.  The last sample returns
    to the start when ``turns`` is an integer.  The samples are uniform in time; the angle
    swept follows ``time_law`` (module docstring): by default the tip starts and ends at rest.

    Args:
        center: the circle's centre, shape (2,) or (3,), m.
        start: the first sample, same shape as ``center``, m.
        samples: number of samples (>= 2), uniform in time.
        duration: time from the first to the last sample, s.
        turns: revolutions (non-zero; negative: clockwise / left-handed).
        normal: spatial circles only: the axis, shape (3,) (any length; default +z).
        time_law: one of :data:`TIME_LAWS`: the angle is ``2 pi turns u(t / T)``.

    Returns:
        A :class:`Path` of kind ``"circle"`` with ``samples`` points.

    Raises:
        PathError: malformed or inconsistent arguments (zero radius, ``normal`` for a planar
            circle or not perpendicular to ``start - center``, bad ``samples``/``duration``,
            unknown ``time_law``).
    """
    law = _check_law(time_law)
    c, s = _vec(center, "center"), _vec(start, "start")
    if c.shape != s.shape:
        raise PathError(f"center has {c.size} coordinates but start has {s.size}")
    r_vec = s - c
    radius = float(np.linalg.norm(r_vec))
    if radius < 1e-12:
        raise PathError(f"start {s.tolist()} coincides with center {c.tolist()}: zero radius")
    if not (is_real(turns) and np.isfinite(turns) and turns != 0):
        raise PathError(f"turns = {turns!r}; expected a non-zero number of revolutions")
    t = _times(samples, duration)
    phi = 2 * np.pi * turns * path_fraction(t / t[-1], law)
    if c.size == 2:
        if normal is not None:
            raise PathError("normal is only meaningful for a spatial (3-D) circle")
        e1 = r_vec
        e2 = np.array([-r_vec[1], r_vec[0]])
        nrm = None
    else:
        n = np.array([0.0, 0.0, 1.0]) if normal is None else _vec(normal, "normal")
        n = n / np.linalg.norm(n)
        if abs(n @ r_vec) > 1e-9 * radius:
            raise PathError(
                f"normal {n.tolist()} is not perpendicular to start - center {r_vec.tolist()}"
            )
        e1, e2, nrm = r_vec, np.cross(n, r_vec), n.tolist()
    pts = c + np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    params = {
        "center": c.tolist(),
        "start": s.tolist(),
        "radius": radius,
        "turns": float(turns),
        "normal": nrm,
        "duration": float(duration),
        "time_law": law,
    }
    return Path(pts, t, "circle", params)


def line(
    start: ArrayLike,
    end: ArrayLike,
    samples: int = 50,
    duration: float = 2.0,
    time_law: str = "s-curve",
) -> Path:
    """Straight line from ``start`` to ``end`` (m) over ``duration`` s.

    The samples are uniform in time; the distance covered follows ``time_law`` (module
    docstring): by default the tip starts and ends at rest, ``"constant"`` is uniform speed.

    Args:
        start: first point, shape (2,) or (3,), m.
        end: last point, same shape, m.
        samples: number of samples (>= 2), uniform in time.
        duration: time from the first to the last sample, s.
        time_law: one of :data:`TIME_LAWS`: the point is ``start + u(t / T) (end - start)``.

    Returns:
        A :class:`Path` of kind ``"line"`` with ``samples`` points.

    Raises:
        PathError: malformed or inconsistent arguments, unknown ``time_law``.
    """
    law = _check_law(time_law)
    a, b = _vec(start, "start"), _vec(end, "end")
    if a.shape != b.shape:
        raise PathError(f"start has {a.size} coordinates but end has {b.size}")
    t = _times(samples, duration)
    s = path_fraction(t / t[-1], law)
    pts = a + s[:, None] * (b - a)
    params = {"start": a.tolist(), "end": b.tolist(), "duration": float(duration), "time_law": law}
    return Path(pts, t, "line", params)


def waypoints(
    points: ArrayLike,
    samples: int | None = None,
    duration: float = 2.0,
    time_law: str = "s-curve",
) -> Path:
    """Polyline through ``points`` (K, d) m over ``duration`` s.

    ``samples=None`` keeps the K points as they are and chooses their times: with
    ``"constant"`` uniform in time (not in arc length); with another time law so that the arc
    length follows the law, ``t_k = T tau(s_k / s_K)`` with ``tau`` the law's inverse
    (:func:`path_fraction_inverse`), so the polyline's own points start and end at rest.
    Otherwise ``samples`` points are placed at uniform times with the arc length following the
    law (``"constant"``: uniform arc length, constant speed).

    Args:
        points: the waypoints, shape (K, 2) or (K, 3), K >= 2, m.
        samples: number of resampled points (>= 2), or ``None`` to keep the K points.
        duration: time from the first to the last sample, s.
        time_law: one of :data:`TIME_LAWS`.

    Returns:
        A :class:`Path` of kind ``"waypoints"``.

    Raises:
        PathError: malformed points, unknown ``time_law``, a resampled path of zero length, or
            (kept points, a law other than ``"constant"``) two consecutive equal points or a
            segment too short to get its own time.
    """
    law = _check_law(time_law)
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 2:
        raise PathError(f"points has shape {pts.shape}; expected (K, 2) or (K, 3), K >= 2")
    if not np.all(np.isfinite(pts)):
        raise PathError("points must be finite (no NaN or inf)")
    params = {
        "waypoints": pts.tolist(),
        "duration": float(duration),
        "time_law": law,
        "samples": None if samples is None else int(samples),
    }
    s = _arc_length(pts)
    if samples is None:
        t = _times(len(pts), duration)
        if law != "constant":
            if s[-1] <= 0:
                raise PathError("waypoints are all the same point: zero-length path")
            t = float(duration) * path_fraction_inverse(s / s[-1], law)
            t[0], t[-1] = 0.0, float(duration)
            same = np.flatnonzero(np.diff(t) <= 0)
            if same.size:
                k = int(same[0])
                raise PathError(
                    f"waypoints {k} and {k + 1} are {s[k + 1] - s[k]:.3g} m apart: too close to "
                    f"get distinct times under time_law {law!r}; remove repeated points or use "
                    "time_law='constant'"
                )
        return Path(pts, t, "waypoints", params)
    t = _times(samples, duration)
    if s[-1] <= 0:
        raise PathError("waypoints are all the same point: zero-length path")
    out = _along(pts, s, path_fraction(t / t[-1], law) * s[-1])
    return Path(out, t, "waypoints", params)


def check_reachable(arm: _ArmLike, path: Path) -> None:
    """Raise :class:`UnreachableError` for the first sample of ``path`` out of ``arm``'s reach.

    Args:
        arm: an :class:`mmm.Arm` (its :meth:`~mmm.Arm.workspace` and ``task_dim`` are used).
        path: the path to check.

    Raises:
        PathError: ``path`` is not a :class:`Path` or has the wrong dimension.
        UnreachableError: naming the first sample out of reach and by how much.
    """
    if not isinstance(path, Path):
        raise PathError(f"expected an mmm.paths.Path, got {type(path).__name__}")
    if path.dim != arm.task_dim:
        raise PathError(
            f"path points are {path.dim}-D but the arm's task space is {arm.task_dim}-D "
            f"({'planar' if arm.task_dim == 2 else 'spatial'} arm {arm.name!r})"
        )
    ws = arm.workspace()
    miss = ws.missing(path.points)
    bad = np.flatnonzero(miss > 1e-12)
    if bad.size:
        i = int(bad[0])
        p = path.points[i]
        r = float(np.linalg.norm(p - ws.base))
        raise UnreachableError(
            f"path sample {i} (of {len(path)}) at {p.tolist()} m is out of reach of arm "
            f"{arm.name!r}: distance {r:.6g} m from the base {ws.base.tolist()}, reachable "
            f"[{ws.r_min:.6g}, {ws.r_max:.6g}] m; missing {float(miss[i]):.6g} m "
            f"({bad.size} of {len(path)} samples unreachable)",
            point=p,
            index=i,
            missing=float(miss[i]),
        )


def random_circles(
    arm: _ArmLike,
    count: int,
    rng: np.random.Generator | int,
    radius: tuple[float, float] = (0.1, 0.25),
    samples: int = 120,
    duration: float = 4.0,
    margin: float = 0.02,
    time_law: str = "s-curve",
) -> list[Path]:
    """A seeded family of reachable circles (one turn each) for studies and tests.

    Each circle's radius is uniform in ``radius`` (m); its centre is uniform (by area) in the
    part of the workspace annulus (shell) where the whole circle stays at least ``margin`` (m)
    inside the reachable set; its start is at a uniform angle.  Spatial arms get a uniformly
    random plane (normal).

    Args:
        arm: an :class:`mmm.Arm` (its :meth:`~mmm.Arm.workspace` and ``task_dim`` are used).
        count: how many circles.
        rng: a :class:`numpy.random.Generator` or a seed.
        radius: (min, max) circle radius, m.
        samples: samples per circle.
        duration: seconds per circle.
        margin: clearance from the workspace boundary, m.
        time_law: the circles' time law (:data:`TIME_LAWS`).

    Returns:
        ``count`` circles (:func:`circle`), each reachable by distance
        (:func:`check_reachable` passes); joint limits can still exclude points of a circle
        (then :func:`mmm.plan` raises :class:`~mmm.errors.UnreachableError` naming the sample).

    Raises:
        PathError: the workspace has no room for a circle of that radius.
    """
    _check_law(time_law)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    r_lo, r_hi = (float(radius[0]), float(radius[1]))
    if not (0 < r_lo <= r_hi):
        raise PathError(f"radius = {radius!r}; expected (min, max) with 0 < min <= max (m)")
    ws = arm.workspace()
    out = []
    for _ in range(int(count)):
        r = float(gen.uniform(r_lo, r_hi))
        d_lo = ws.r_min + r + margin
        d_hi = ws.r_max - r - margin
        if d_hi <= max(d_lo, 0.0):
            raise PathError(
                f"no circle of radius {r:.3g} m fits the workspace [{ws.r_min:.4g}, "
                f"{ws.r_max:.4g}] m of arm {getattr(arm, 'name', '?')!r} with margin {margin} m"
            )
        d_lo = max(d_lo, 0.0)
        base = np.asarray(ws.base, dtype=float)
        if arm.task_dim == 2:
            d = float(np.sqrt(gen.uniform(d_lo**2, d_hi**2)))
            phi = gen.uniform(-np.pi, np.pi)
            centre = base + d * np.array([np.cos(phi), np.sin(phi)])
            a = gen.uniform(-np.pi, np.pi)
            start = centre + r * np.array([np.cos(a), np.sin(a)])
            out.append(circle(centre, start, samples=samples, duration=duration, time_law=time_law))
        else:
            d = float(np.cbrt(gen.uniform(d_lo**3, d_hi**3)))
            u = gen.normal(size=3)
            centre = base + d * u / np.linalg.norm(u)
            n = gen.normal(size=3)
            n /= np.linalg.norm(n)
            e = np.cross(n, gen.normal(size=3))
            e /= np.linalg.norm(e)
            out.append(
                circle(
                    centre,
                    centre + r * e,
                    samples=samples,
                    duration=duration,
                    normal=n,
                    time_law=time_law,
                )
            )
    return out
