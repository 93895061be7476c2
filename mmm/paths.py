"""Task-space paths: sampled tip positions with a time stamp per sample.

A :class:`Path` holds ``points`` (N, task_dim) in metres and ``t`` (N,) in seconds, uniform over
``duration``.  Build one with :func:`circle` (centre + start point, the paper's way, section 3),
:func:`line` or :func:`waypoints`; :func:`check_reachable` refuses a path with a sample outside
the arm's workspace (:class:`~mmm.errors.UnreachableError` naming the first such sample).  This
module is at the bottom of the layers: it knows an arm only through ``arm.workspace()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .errors import PathError, UnreachableError

__all__ = ["Path", "check_reachable", "circle", "line", "random_circles", "waypoints"]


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
        params: the arguments it was made from (JSON-ready), e.g. ``center`` and ``radius``.

    Raises:
        PathError: ``points`` or ``t`` have the wrong shape, are not finite, or ``t`` is not
            strictly increasing.
    """

    points: np.ndarray
    t: np.ndarray
    kind: str = "waypoints"
    params: dict[str, Any] = field(default_factory=dict)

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

    def __len__(self) -> int:
        """Number of samples N."""
        return len(self.points)

    @property
    def dim(self) -> int:
        """Task-space dimension (2 planar, 3 spatial)."""
        return self.points.shape[1]

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (lists instead of arrays).

        Returns:
            ``{"points": (N, d) list (m), "t": (N,) list (s), "kind": str, "params": dict}``.
        """
        return {
            "points": self.points.tolist(),
            "t": self.t.tolist(),
            "kind": self.kind,
            "params": self.params,
        }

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
        return cls(np.array(d["points"]), np.array(d["t"]), d.get("kind", "waypoints"), d["params"])


def _times(samples: int, duration: float) -> np.ndarray:
    if int(samples) != samples or samples < 2:
        raise PathError(f"samples = {samples!r}; expected an integer >= 2")
    if not (np.isfinite(duration) and duration > 0):
        raise PathError(f"duration = {duration!r} s; expected a positive number")
    return np.linspace(0.0, float(duration), int(samples))


def _vec(v: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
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
) -> Path:
    """Circle through ``start`` about ``center`` (m), ``turns`` revolutions in ``duration`` s.

    Planar: counter-clockwise for ``turns > 0``.  Spatial: right-handed about ``normal``
    (default +z), which must be perpendicular to ``start - center``.  The last sample returns
    to the start when ``turns`` is an integer.

    Args:
        center: the circle's centre, shape (2,) or (3,), m.
        start: the first sample, same shape as ``center``, m.
        samples: number of samples (>= 2), uniform in time.
        duration: time from the first to the last sample, s.
        turns: revolutions (non-zero; negative: clockwise / left-handed).
        normal: spatial circles only: the axis, shape (3,) (any length; default +z).

    Returns:
        A :class:`Path` of kind ``"circle"`` with ``samples`` points.

    Raises:
        PathError: malformed or inconsistent arguments (zero radius, ``normal`` for a planar
            circle or not perpendicular to ``start - center``, bad ``samples``/``duration``).
    """
    c, s = _vec(center, "center"), _vec(start, "start")
    if c.shape != s.shape:
        raise PathError(f"center has {c.size} coordinates but start has {s.size}")
    r_vec = s - c
    radius = float(np.linalg.norm(r_vec))
    if radius < 1e-12:
        raise PathError(f"start {s.tolist()} coincides with center {c.tolist()}: zero radius")
    if not (np.isfinite(turns) and turns != 0):
        raise PathError(f"turns = {turns!r}; expected a non-zero number of revolutions")
    t = _times(samples, duration)
    phi = 2 * np.pi * turns * t / t[-1]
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
    }
    return Path(pts, t, "circle", params)


def line(start: ArrayLike, end: ArrayLike, samples: int = 50, duration: float = 2.0) -> Path:
    """Straight line from ``start`` to ``end`` (m) at constant speed over ``duration`` s.

    Args:
        start: first point, shape (2,) or (3,), m.
        end: last point, same shape, m.
        samples: number of samples (>= 2), uniform in time.
        duration: time from the first to the last sample, s.

    Returns:
        A :class:`Path` of kind ``"line"`` with ``samples`` points.

    Raises:
        PathError: malformed or inconsistent arguments.
    """
    a, b = _vec(start, "start"), _vec(end, "end")
    if a.shape != b.shape:
        raise PathError(f"start has {a.size} coordinates but end has {b.size}")
    t = _times(samples, duration)
    s = t / t[-1]
    pts = a + s[:, None] * (b - a)
    params = {"start": a.tolist(), "end": b.tolist(), "duration": float(duration)}
    return Path(pts, t, "line", params)


def waypoints(points: ArrayLike, samples: int | None = None, duration: float = 2.0) -> Path:
    """Polyline through ``points`` (K, d) m; ``samples=None`` keeps the points as they are,
    otherwise they are resampled at constant speed (uniform arc length).

    Args:
        points: the waypoints, shape (K, 2) or (K, 3), K >= 2, m.
        samples: number of resampled points (>= 2), or ``None`` to keep the K points (then
            uniform in time, not in arc length).
        duration: time from the first to the last sample, s.

    Returns:
        A :class:`Path` of kind ``"waypoints"``.

    Raises:
        PathError: malformed points, or a resampled path of zero length.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 2:
        raise PathError(f"points has shape {pts.shape}; expected (K, 2) or (K, 3), K >= 2")
    if not np.all(np.isfinite(pts)):
        raise PathError("points must be finite (no NaN or inf)")
    params = {"waypoints": pts.tolist(), "duration": float(duration)}
    if samples is None:
        return Path(pts, _times(len(pts), duration), "waypoints", params)
    t = _times(samples, duration)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        raise PathError("waypoints are all the same point: zero-length path")
    u = t / t[-1] * s[-1]
    out = np.column_stack([np.interp(u, s, pts[:, k]) for k in range(pts.shape[1])])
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

    Returns:
        ``count`` circles (:func:`circle`), each reachable (:func:`check_reachable` passes).

    Raises:
        PathError: the workspace has no room for a circle of that radius.
    """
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
            out.append(circle(centre, start, samples=samples, duration=duration))
        else:
            d = float(np.cbrt(gen.uniform(d_lo**3, d_hi**3)))
            u = gen.normal(size=3)
            centre = base + d * u / np.linalg.norm(u)
            n = gen.normal(size=3)
            n /= np.linalg.norm(n)
            e = np.cross(n, gen.normal(size=3))
            e /= np.linalg.norm(e)
            out.append(circle(centre, centre + r * e, samples=samples, duration=duration, normal=n))
    return out
