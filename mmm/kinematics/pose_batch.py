"""Batched 6-D pose kinematics (docs/pose.md): the pose split IK and compensability of many
candidates at once, in numpy on :class:`~mmm.kinematics.serial.SerialChain`'s walk.

* :func:`batch_split_ik_pose` is :func:`mmm.kinematics.pose.split_ik_pose` row by row (same
  algorithm, same choices): the macro puts the division point on ``p_M`` (closed form for a
  yaw-pitch-pitch macro, :func:`~mmm.kinematics.numeric_ik.closest_per_aspect`, else
  :func:`~mmm.kinematics.numeric_ik.solve_sub_arm` per row), then damped Gauss-Newton on the
  micro joints for the normalised 6-D error ``S e`` from the seed's micro joints; where that
  warm start does not converge, from the micro's deterministic seed set, the converged
  solution closest to the seed (eq. 33 metric) kept.
* :func:`batch_pose_compensability` is :func:`mmm.kinematics.pose.pose_compensability`
  batched.
* :func:`pose_points` / :func:`unpack_pose_points`: a pose task point as one row of 12
  numbers, ``[x, y, z, R00, R01, R02, R10, ..., R22]`` (position m, then the rotation matrix
  world-from-tip, row-major), the task point the pose evaluator takes
  (:mod:`mmm.planner.pose_evaluator`).
"""

from __future__ import annotations

import importlib.util
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, UnreachableError
from .compensability import compensability_from_jacobians
from .numeric_ik import closest_per_aspect, default_seeds, solve_sub_arm
from .pose import _scale, check_rotation
from .ypp_ik import ypp_structure

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .arm import Arm

__all__ = [
    "POSE_POINT_DIM",
    "batch_log3",
    "batch_orientation_error",
    "batch_pose_compensability",
    "batch_split_ik_pose",
    "batch_tip_pose",
    "pose_points",
    "unpack_pose_points",
]

#: numbers per pose task point: position (3, m) then the row-major rotation matrix (9)
POSE_POINT_DIM = 12
#: normalised 6-D residual below which the micro pose IK has converged (as split_ik_pose)
_CONVERGED = 1e-10
#: micro seeds tried after the warm start (as split_ik_pose)
_N_SEEDS = 32


def pose_points(positions: ArrayLike, orientations: ArrayLike) -> np.ndarray:
    """Pose task points (N, 12) from positions (N, 3) m and rotation matrices (N, 3, 3).

    Args:
        positions: tip positions (N, 3), m.
        orientations: tip orientations (N, 3, 3), world from tip frame.

    Returns:
        Rows ``[x, y, z, R.ravel()]`` (N, 12).

    Raises:
        InputError: shapes that do not match, or a matrix that is not a rotation.
    """
    P = np.asarray(positions, dtype=float)
    R = np.asarray(orientations, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or R.shape != (len(P), 3, 3):
        raise InputError(
            f"positions {P.shape} and orientations {R.shape}: expected (N, 3) and (N, 3, 3)"
        )
    for i, Ri in enumerate(R):
        check_rotation(Ri, f"orientations[{i}]")
    return np.concatenate([P, R.reshape(len(P), 9)], axis=1)


def unpack_pose_points(points: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Positions (..., 3) m and rotations (..., 3, 3) of pose task points (..., 12).

    Args:
        points: pose task points (:func:`pose_points`), shape (..., 12).

    Returns:
        ``(p, R)``.

    Raises:
        InputError: the last axis is not of length 12.
    """
    X = np.asarray(points, dtype=float)
    if X.shape[-1:] != (POSE_POINT_DIM,):
        raise InputError(
            f"pose task points have shape {X.shape}; expected (..., 12): position (m) then the "
            "row-major rotation matrix (mmm.kinematics.pose_batch.pose_points)"
        )
    return X[..., :3], X[..., 3:].reshape(*X.shape[:-1], 3, 3)


def batch_log3(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) rad of rotation matrices (..., 3, 3) (``pinocchio.log3``).

    Args:
        R: rotation matrices (..., 3, 3).

    Returns:
        ``theta * axis`` with ``theta`` in [0, pi] (near pi by ``pinocchio.log3`` per row).
    """
    v = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    c = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    th = np.arccos(c)
    s = np.sin(th)
    small = th < 1e-4
    # theta / (2 sin theta), its series near 0
    f = np.where(small, 0.5 + th * th / 12.0, 0.5 * th / np.where(small, 1.0, s))
    out = f[..., None] * v
    near_pi = th > np.pi - 1e-3
    if near_pi.any():
        flat, res = R.reshape(-1, 3, 3), out.reshape(-1, 3)
        for i in np.flatnonzero(near_pi.ravel()):
            res[i] = pin.log3(np.ascontiguousarray(flat[i]))
    return out


class _MicroChain:
    """The micro's batched forward kinematics and 6-D Jacobian from the macro's last frame."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.chain = arm.serial_chain
        self.M = self.chain.div_joint + 1
        self.tip_rotation = arm.model.frames[arm.tip_frame_id].placement.rotation.copy()
        self.pris = self.chain.prismatic[self.M :]
        #: the macro's closed-form structure (yaw-pitch-pitch), or ``None``
        self.macro = ypp_structure(arm, "macro")
        #: the micro pose IK's backend: ``"compiled"`` (the numba kernel,
        #: :mod:`mmm.kinematics.pose_kernel`; the default when numba is installed) or
        #: ``"numpy"`` (the reference, ``_micro_newton_numpy``)
        self.backend = "compiled" if importlib.util.find_spec("numba") is not None else "numpy"
        self._params: tuple[np.ndarray, ...] | None = None

    def base(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The micro's base frame (R (n, 3, 3), o (n, 3)) of joint vectors (n, n_joints)."""
        return self.chain.base(q, "micro")

    def pose(
        self, q: np.ndarray, base: tuple[np.ndarray, np.ndarray], jacobian: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Tip position (n, 3) m, rotation (n, 3, 3) and (``jacobian``) the LOCAL_WORLD_ALIGNED
        6-D Jacobian w.r.t. the micro joints (n, 6, n_micro)."""
        ch = self.chain
        org, ax, R, o = ch._walk(q, self.M, ch.n_joints, base[0], base[1])
        tip = o + R @ ch.tip_offset
        Rt = R @ self.tip_rotation
        if not jacobian:
            return tip, Rt, None
        lin = np.cross(ax, tip[:, None, :] - org)
        ang = ax
        if self.pris.any():
            lin = np.where(self.pris[:, None], ax, lin)
            ang = np.where(self.pris[:, None], 0.0, ax)
        J = np.concatenate([np.swapaxes(lin, 1, 2), np.swapaxes(ang, 1, 2)], axis=1)
        return tip, Rt, J


def _error(tip: np.ndarray, Rt: np.ndarray, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The 6-D errors ``[tip - p; log3(Rt R^T)]`` (n, 6) (:func:`mmm.kinematics.pose.pose_error`)."""
    return np.concatenate([tip - p, batch_log3(Rt @ np.swapaxes(R, -1, -2))], axis=1)


def _micro_newton(
    mc: _MicroChain,
    q: np.ndarray,
    base: tuple[np.ndarray, np.ndarray],
    p: np.ndarray,
    R: np.ndarray,
    S: np.ndarray,
    iters: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """``_micro_pose_newton`` of :mod:`mmm.kinematics.pose` on every row (its steps, damping
    and stopping rules, per row): (q (n, nq) rad, normalised residual (n,)), by
    :attr:`_MicroChain.backend`."""
    if mc.backend == "numpy":
        return _micro_newton_numpy(mc, q, base, p, R, S, iters)
    from . import pose_kernel  # numba: imported (and compiled or loaded) on first use

    if mc._params is None:
        mc._params = pose_kernel.pack(mc)
    f = np.ascontiguousarray
    q = f(q, float)
    out, res = np.empty_like(q), np.empty(len(q))
    kernel: Any = pose_kernel.micro_newton  # a numba dispatcher
    kernel(
        q, f(base[0], float).reshape(-1, 9), f(base[1], float), f(p, float), f(R, float), f(S, float),
        int(iters), int(mc.M), *mc._params, out, res,
    )  # fmt: skip
    return out, res


def _micro_newton_numpy(
    mc: _MicroChain,
    q: np.ndarray,
    base: tuple[np.ndarray, np.ndarray],
    p: np.ndarray,
    R: np.ndarray,
    S: np.ndarray,
    iters: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """The numpy reference of :func:`_micro_newton` (arrays over the active rows)."""
    arm = mc.arm
    micro = arm.micro_idx
    lo, hi = arm.lower[micro], arm.upper[micro]
    n, m = len(q), len(micro)
    qc = q.copy()
    qc[:, micro] = np.clip(qc[:, micro], lo, hi)
    tip, Rt, J = mc.pose(qc, base, True)
    e = _error(tip, Rt, p, R)
    res = np.linalg.norm(S * e, axis=1)
    mu = np.full(n, 1e-4)
    active = np.flatnonzero(res >= 1e-13)
    eye = np.eye(m)
    for _ in range(iters):
        if active.size == 0:
            break
        Ja = S[:, None] * J[active]  # type: ignore[index]
        A = np.swapaxes(Ja, 1, 2) @ Ja + mu[active, None, None] * eye
        rhs = np.einsum("kji,kj->ki", Ja, S * e[active])
        dq = np.linalg.solve(A, rhs[..., None])[..., 0]
        big = np.maximum(np.max(np.abs(dq), axis=1), 1e-300)
        dq *= np.minimum(1.0, 0.5 / big)[:, None]
        trial = qc[active].copy()
        trial[:, micro] = np.clip(trial[:, micro] - dq, lo, hi)
        ba = (base[0][active], base[1][active])
        t_tip, t_R, t_J = mc.pose(trial, ba, True)
        e_t = _error(t_tip, t_R, p[active], R[active])
        r_t = np.linalg.norm(S * e_t, axis=1)
        better = r_t < res[active]
        acc = active[better]
        qc[acc], e[acc], res[acc] = trial[better], e_t[better], r_t[better]
        J[acc] = t_J[better]  # type: ignore[index]
        mu[acc] = np.maximum(mu[acc] / 3.0, 1e-12)
        rej = active[~better]
        mu[rej] *= 4.0
        keep = np.ones(active.size, dtype=bool)
        keep[~better] = mu[rej] <= 1e6
        keep[better] = res[acc] >= 1e-13
        active = active[keep]
    return qc, res


def _macro(
    mc: _MicroChain, p_M: np.ndarray, seeds: np.ndarray, branch: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The macro solved for the division points (n, 3) in aspects ``branch`` (n,), closest to
    the seeds (n, nq): (q (n, nq) with the seeds' micro joints, ok (n,))."""
    arm = mc.arm
    q = np.array(seeds, dtype=float)
    n = len(q)
    struct = mc.macro
    if struct is not None:
        idx = arm.macro_idx
        qm, okm = closest_per_aspect(arm, struct, idx, p_M, q[:, idx])
        col = (1 - branch) // 2
        rows = np.arange(n)
        q[:, idx] = qm[rows, col]
        return q, okm[rows, col]
    ok = np.zeros(n, dtype=bool)
    for i in range(n):
        try:
            q[i] = solve_sub_arm(arm, "macro", p_M[i], q[i], int(branch[i]), q_seed=q[i])
            ok[i] = True
        except UnreachableError:
            pass
    return q, ok


def batch_split_ik_pose(
    arm: Arm,
    p: ArrayLike,
    R: ArrayLike,
    p_M: ArrayLike,
    q_seed: ArrayLike,
    macro_branch: ArrayLike,
    L: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mmm.kinematics.pose.split_ik_pose` on every row (module docstring), without
    raising on rows that fail.

    Args:
        arm: a spatial arm.
        p: tip positions (n, 3), m.
        R: tip orientations (n, 3, 3) (world from tip).
        p_M: division points (n, 3), m.
        q_seed: seeds and references (n, n_joints), rad.
        macro_branch: the macro's aspects (n,), each +1 or -1 (ignored by a redundant macro).
        L: orientation scale, m/rad (default :func:`mmm.kinematics.pose.orientation_scale`).

    Returns:
        ``(q, ok)``: joint vectors (n, n_joints) rad (``nan`` where not ``ok``) and (n,) bool:
        the macro reaches ``p_M`` and the micro the pose within the joint limits (normalised
        residual below 1e-10).
    """
    S = _scale(arm, L)
    P = np.asarray(p, dtype=float).reshape(-1, 3)
    Rs = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    PM = np.asarray(p_M, dtype=float).reshape(-1, 3)
    seeds = np.asarray(q_seed, dtype=float).reshape(-1, arm.n_joints)
    br = np.asarray(macro_branch, dtype=int).reshape(-1)
    n = len(P)
    out = np.full((n, arm.n_joints), np.nan)
    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return out, ok
    mc = _micro_chain(arm)
    q, okm = _macro(mc, PM, seeds, br)
    rows = np.flatnonzero(okm)
    if rows.size == 0:
        return out, ok
    base = mc.base(q[rows])
    sol, res = _micro_newton(mc, q[rows], base, P[rows], Rs[rows], S)
    warm = res <= _CONVERGED
    out[rows[warm]], ok[rows[warm]] = sol[warm], True
    cold = np.flatnonzero(~warm)
    if cold.size == 0:
        return out, ok
    # the warm start missed: every seed of the micro's set, the converged one closest to the seed
    micro = arm.micro_idx
    sd = default_seeds(arm, "micro")[:_N_SEEDS]
    k = len(sd)
    r = rows[cold]
    qs = np.repeat(q[r], k, axis=0)
    qs[:, micro] = np.tile(sd, (len(r), 1))
    bs = (np.repeat(base[0][cold], k, axis=0), np.repeat(base[1][cold], k, axis=0))
    sol, res = _micro_newton(mc, qs, bs, np.repeat(P[r], k, 0), np.repeat(Rs[r], k, 0), S)
    d = arm.joint_difference(sol, np.repeat(seeds[r], k, axis=0))
    dist = np.where(res <= _CONVERGED, np.sum(arm.weights * d * d, axis=1), np.inf).reshape(-1, k)
    pick = np.argmin(dist, axis=1)  # ties: the first seed, as split_ik_pose's strict "<"
    found = np.isfinite(dist[np.arange(len(r)), pick])
    sol = sol.reshape(len(r), k, -1)[np.arange(len(r)), pick]
    out[r[found]], ok[r[found]] = sol[found], True
    return out, ok


_CHAINS: dict[int, _MicroChain] = {}


def _micro_chain(arm: Arm) -> _MicroChain:
    mc = _CHAINS.get(id(arm))
    if mc is None or mc.arm is not arm:
        mc = _CHAINS[id(arm)] = _MicroChain(arm)
    return mc


def batch_tip_pose(arm: Arm, Q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Tip positions (n, 3) m and rotations (n, 3, 3) of joint vectors (n, n_joints).

    Args:
        arm: the arm.
        Q: joint vectors (n, n_joints), rad.

    Returns:
        ``(p, R)``, world frame.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    mc = _micro_chain(arm)
    tip, Rt, _ = mc.pose(Q, mc.base(Q), False)
    return tip, Rt


def batch_orientation_error(arm: Arm, Q: ArrayLike, R: ArrayLike) -> np.ndarray:
    """The tip's orientation error ``|log3(R_tip R^T)|`` (n,) rad of joint vectors (n, n_joints)
    against rotations ``R`` (n, 3, 3) (e.g. a pose path's orientations).

    Args:
        arm: the arm.
        Q: joint vectors (n, n_joints), rad.
        R: the target rotations (n, 3, 3), world from tip.

    Returns:
        The angles (n,), rad.
    """
    Rt = batch_tip_pose(arm, Q)[1]
    return np.linalg.norm(batch_log3(Rt @ np.swapaxes(np.asarray(R, float), -1, -2)), axis=1)


def batch_pose_compensability(arm: Arm, Q: ArrayLike, L: float | None = None) -> np.ndarray:
    """:func:`mmm.kinematics.pose.pose_compensability` of each row of ``Q`` (n, n_joints).

    Args:
        arm: a spatial arm.
        Q: joint vectors (n, n_joints), rad.
        L: orientation scale, m/rad (default :func:`mmm.kinematics.pose.orientation_scale`).

    Returns:
        6-D ``Ic`` (n,) (0 where the micro's 6-D Jacobian is rank deficient, ``inf`` without
        flexible links).
    """
    S = _scale(arm, L)
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    if not arm.flexible:
        return np.full(len(Q), np.inf)
    if arm.plane is not None:
        raise InputError(f"arm {arm.name!r} is planar: the 6-D pose task needs a spatial arm")
    ch = arm.serial_chain
    rots: list[np.ndarray] = []
    R0 = np.broadcast_to(np.eye(3), (len(Q), 3, 3))
    org, ax, Rl, o = ch._walk(Q, 0, ch.n_joints, R0, np.zeros((len(Q), 3)), rotations=rots)
    tip = o + Rl @ ch.tip_offset
    micro = arm.micro_idx
    pris = ch.prismatic[micro]
    am, om = ax[:, micro], org[:, micro]
    lin = np.where(pris[:, None], am, np.cross(am, tip[:, None, :] - om))
    ang = np.where(pris[:, None], 0.0, am)
    Jm = np.concatenate([np.swapaxes(lin, 1, 2), np.swapaxes(ang, 1, 2)], axis=1)
    beams = ch.beam_frames(rots, org)
    top = ch.deflection_columns(beams, tip)
    nf, k = len(beams), arm.planes_per_link
    bottom = np.zeros_like(top)
    for i, (RB, _) in enumerate(beams):
        for plane in range(k):
            bottom[..., nf * k + i * k + plane] = RB[..., :, 2] if plane == 0 else -RB[..., :, 1]
    Jd = np.concatenate([top, bottom], axis=1)
    s = S[:, None]
    return compensability_from_jacobians(s * Jm, s * Jd, arm.costs[micro], arm.deflection_scale())
