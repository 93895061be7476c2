"""Reach of the sub-arms (paper eqs. 19-20) and of the whole arm.

The macro places the division point within an annulus (spherical shell) about its base, the
micro places the tip within an annulus about the division point.  For a planar 2R sub-arm the
annulus is exact (``|a - b| <= r <= a + b``); for any other sub-arm the radii are bounds from
the link lengths.  The tip's workspace is the Minkowski sum of the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .arm import Arm
    from .two_link import TwoLink

__all__ = [
    "Reach",
    "ReachGeometry",
    "Workspace",
    "distance_range",
    "reach",
    "reach_geometry",
    "workspace",
]


@dataclass(frozen=True)
class Reach:
    """Reach annuli (m) of the sub-arms.

    Attributes:
        macro_min: inner radius of the macro's reach (base -> division point, eq. 19), m.
        macro_max: outer radius, m.
        micro_min: inner radius of the micro's reach (first micro joint -> tip, eq. 20), m.
        micro_max: outer radius, m.
        closed_form: (macro, micro): whether each is a planar 2R arm without elbow limits, whose
            annulus is in closed form; otherwise the radii come from :func:`distance_range`.
    """

    macro_min: float
    macro_max: float
    micro_min: float
    micro_max: float
    closed_form: tuple[bool, bool]


def _ranges(arm: Arm, idx: np.ndarray) -> np.ndarray:
    """Joint ranges (n, 2): the limits, ``[-pi, pi]`` for continuous (or unbounded) joints."""
    out = []
    for k in idx:
        j = arm.joints[int(k)]
        lo, hi = j.lower, j.upper
        if j.kind != "prismatic":
            lo = max(lo, -np.pi) if np.isfinite(lo) else -np.pi
            hi = min(hi, lo + 2 * np.pi) if np.isfinite(hi) else np.pi
        out.append((lo, hi))
    return np.array(out, dtype=float)


def distance_range(arm: Arm, which: str, samples: int = 4096) -> tuple[float, float]:
    """Smallest and largest distance (m) from a sub-arm's base to its end over its joint ranges.

    The base is the sub-arm's first joint origin; the end is the division point (macro) or the
    tip (micro).  The distance does not depend on the joints before the sub-arm (a rigid
    motion) nor on a revolute first joint (its origin lies on its axis), so only the others
    are searched: a grid of about ``samples`` points over their ranges (limits; ``[-pi, pi]``
    for continuous joints), then a zoom around the three best grid points of each extreme (11 points a
    side, 5 times finer each round, 12 rounds; for more than 3 free joints 5 points a side, 2.5
    times finer, 24 rounds).  Prismatic joints and joint limits are taken into account.

    Args:
        arm: the arm.
        which: ``"macro"`` or ``"micro"``.
        samples: grid size of the search.

    Returns:
        ``(r_min, r_max)``, m; ``r_max`` is ``inf`` for an unbounded prismatic joint.
    """
    idx = np.asarray(arm.macro_idx if which == "macro" else arm.micro_idx)
    ranges = _ranges(arm, idx)
    if not np.all(np.isfinite(ranges)):
        return 0.0, float("inf")
    free = [i for i in range(len(idx)) if i > 0 or arm.joints[int(idx[0])].kind == "prismatic"]
    chain = arm.serial_chain
    q0 = np.zeros(arm.n_joints)
    for i, k in enumerate(idx):  # a point inside each range (0 when allowed)
        q0[k] = float(np.clip(0.0, ranges[i, 0], ranges[i, 1]))

    def dist(qs: np.ndarray) -> np.ndarray:
        q = np.broadcast_to(q0, (*qs.shape[:-1], arm.n_joints)).copy()
        q[..., idx[free]] = qs
        pts = chain.points(q)
        end = pts.division if which == "macro" else pts.tip
        return np.asarray(np.linalg.norm(end - pts.origins[..., int(idx[0]), :], axis=-1))

    if not free:
        r0 = float(dist(np.zeros(0)))
        return r0, r0
    lo, hi = ranges[free, 0], ranges[free, 1]
    n = max(3, round(samples ** (1.0 / len(free))))
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(free))
    r = dist(grid)
    found = [float(r.min()), float(r.max())]
    cell = (hi - lo) / (n - 1)
    # up to 3 free joints: 11 points a side, 5x finer each round, 12 rounds; more (a redundant
    # sub-arm): 5 points a side, 2.5x finer, 24 rounds (11^5 points a round would be slow)
    side, finer, rounds = (11, 5.0, 12) if len(free) <= 3 else (5, 2.5, 24)
    offsets = np.stack(
        np.meshgrid(*[np.linspace(-1.0, 1.0, side)] * len(free), indexing="ij"), axis=-1
    ).reshape(-1, len(free))
    for sign, best in ((1.0, np.argsort(r)[:3]), (-1.0, np.argsort(-r)[:3])):
        for g in best:  # zoom in on the extremum
            c, h = grid[g], cell.copy()
            for _ in range(rounds):
                pts = np.clip(c + offsets * h, lo, hi)
                d = sign * dist(pts)
                c = pts[int(np.argmin(d))]
                h = h / finer
            value = float(dist(c))
            found = [min(found[0], value), max(found[1], value)]
    return found[0], found[1]


def reach(arm: Arm) -> Reach:
    """Reach annuli of the macro and micro (eqs. 19-20); cached as :meth:`mmm.Arm.reach`.

    Args:
        arm: the arm.

    Returns:
        The :class:`Reach`: in closed form for planar 2R sub-arms without narrowing elbow
        limits, else computed from the kinematics over the joint ranges
        (:func:`distance_range`; prismatic joints and limits included), m.
    """
    macro, micro = arm.two_link

    def exact(link: TwoLink | None) -> bool:
        if link is None:
            return False
        elbow = arm.joints[link.joints[1]]
        return elbow.kind == "continuous" or elbow.upper - elbow.lower >= 2 * np.pi

    if macro is not None and exact(macro):
        mmin, mmax = macro.r_min, macro.r_max
    else:
        mmin, mmax = distance_range(arm, "macro")
    if micro is not None and exact(micro):
        umin, umax = micro.r_min, micro.r_max
    else:
        umin, umax = distance_range(arm, "micro")
    return Reach(mmin, mmax, umin, umax, (exact(macro), exact(micro)))


@dataclass(frozen=True)
class ReachGeometry:
    """Macro base and sub-arm reach radii, as the planner's division regions use them.

    Attributes:
        base: the macro's first joint in task coordinates, m.
        macro_min, macro_max, micro_min, micro_max: the radii of :class:`Reach`, m.
        branch_bits: (macro, micro): 1 for a non-redundant sub-arm (two IK branches: the elbow
            sign of a planar 2R arm, the aspect of a numeric one), else 0.
    """

    base: np.ndarray
    macro_min: float
    macro_max: float
    micro_min: float
    micro_max: float
    branch_bits: tuple[int, int]


def reach_geometry(arm: Arm) -> ReachGeometry:
    """The :class:`ReachGeometry` of ``arm``; cached as :attr:`mmm.Arm.reach_geometry`.

    Args:
        arm: the arm.

    Returns:
        Its :class:`ReachGeometry` (base in task coordinates, m; radii of :func:`reach`, m).
    """
    r = arm.reach()
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(arm.neutral()))
    base = arm.to_task(data.oMi[arm.joints[int(arm.macro_idx[0])].joint_id].translation)
    return ReachGeometry(
        base=np.asarray(base, dtype=float),
        macro_min=float(r.macro_min),
        macro_max=float(r.macro_max),
        micro_min=float(r.micro_min),
        micro_max=float(r.micro_max),
        branch_bits=(int(arm.n_macro == arm.task_dim), int(arm.n_micro == arm.task_dim)),
    )


@dataclass(frozen=True)
class Workspace:
    """Reachable set of the tip in task space: an annulus (shell) about the macro ``base`` (m),
    the Minkowski sum of the macro (eq. 19) and micro (eq. 20) reach annuli."""

    base: np.ndarray
    r_min: float
    r_max: float

    def missing(self, points: ArrayLike) -> np.ndarray:
        """Distance (m) by which each point (..., task_dim) misses the workspace (0 inside).

        Args:
            points: task-space points, shape (..., task_dim), m.

        Returns:
            The distances, shape (...), m (>= 0).
        """
        r = np.linalg.norm(np.asarray(points, dtype=float) - self.base, axis=-1)
        return np.maximum(np.maximum(r - self.r_max, self.r_min - r), 0.0)


def workspace(arm: Arm) -> Workspace:
    """The tip workspace of ``arm`` from its sub-arm reach; :meth:`mmm.Arm.workspace`.

    Args:
        arm: the arm.

    Returns:
        The :class:`Workspace`: ``r_max = macro_max + micro_max``, ``r_min = max(0,
        macro_min - micro_max, micro_min - macro_max)``, m.
    """
    g = arm.reach_geometry
    r_max = g.macro_max + g.micro_max
    r_min = max(0.0, g.macro_min - g.micro_max, g.micro_min - g.macro_max)
    return Workspace(base=g.base, r_min=r_min, r_max=r_max)
