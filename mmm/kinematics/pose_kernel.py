"""Compiled (numba) kernel of the batched micro pose IK of :mod:`mmm.kinematics.pose_batch`.

The same computation as the numpy reference ``pose_batch._micro_newton_numpy``, candidate by
candidate in one compiled loop (no temporary arrays): the initial clip to the joint limits,
the damped Gauss-Newton (Levenberg-Marquardt) steps on the normalised 6-D error ``S e``
(``(Ja^T Ja + mu I) dq = Ja^T S e``, the largest joint step scaled to 0.5 rad, clipped to the
limits, accepted when the residual falls: ``mu / 3`` (floor 1e-12), else ``mu * 4``; stop at
``mu > 1e6``, a residual below 1e-13 or ``iters`` steps), the micro chain's walk of
:class:`~mmm.kinematics.serial.SerialChain` with its LOCAL_WORLD_ALIGNED 6-D Jacobian (revolute
and prismatic joints) and :func:`~mmm.kinematics.pose_batch.batch_log3` (``pinocchio.log3``
near pi).  Tests compare the two (tests/kinematics/test_pose_kernel.py).  Compiled on first use
and cached on disk (numba's ``cache=True``).

Parameters are passed as flat arrays (:func:`pack`), the micro joints ``k = 0..m-1`` (chain
joints ``M + k``): ``p0`` (m, 3) m, ``R0``, ``R0K``, ``R0K2`` (m, 9: row-major 3x3),
``R0axis``, ``axis`` (m, 3), ``prismatic`` (m,) 0/1, the tip offset (3,) m and rotation (1, 9),
the lower and upper limits (m,) rad or m.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from ..errors import InternalError

__all__ = ["log3", "micro_newton", "pack"]

_PI = math.pi
_EPS = float(np.finfo(float).eps)
#: pinocchio's TaylorSeriesExpansion precision<2>: eps^(1/3)
_PREC2 = _EPS ** (1.0 / 3.0)


def pack(mc: Any) -> tuple[np.ndarray, ...]:
    """The kernel's parameter arrays of a ``pose_batch._MicroChain``.

    Args:
        mc: the micro chain (its arm and serial chain).

    Returns:
        The arrays of the module docstring, in the order :func:`micro_newton` takes them.

    Raises:
        InternalError: the micro joints are not the chain's last joints (a bug of mmm).
    """
    arm, ch, M = mc.arm, mc.chain, mc.M
    micro = np.asarray(arm.micro_idx)
    if not np.array_equal(micro, np.arange(M, ch.n_joints)):
        raise InternalError("the micro joints are not the last joints of the chain")
    s = slice(M, ch.n_joints)
    f = np.ascontiguousarray
    return (
        f(ch.p0[s], float),
        f(ch.R0[s].reshape(-1, 9), float),
        f(ch.R0K[s].reshape(-1, 9), float),
        f(ch.R0K2[s].reshape(-1, 9), float),
        f(ch.R0axis[s], float),
        f(ch.axis[s], float),
        f(ch.prismatic[s], np.int64),
        f(ch.tip_offset, float),
        f(mc.tip_rotation.reshape(1, 9), float),
        f(arm.lower[micro], float),
        f(arm.upper[micro], float),
    )


@numba.njit(cache=True, inline="always")
def _log3_pin(E, out):
    """``pinocchio.log3`` (spatial/log.hxx, renormalised matrix) of E (3, 3) into out (3,)."""
    # renormalize_rotation_matrix: columns 0, 1 normalised, 2 = 0 x 1, 0 = 1 x 2
    n0 = math.sqrt(E[0, 0] * E[0, 0] + E[1, 0] * E[1, 0] + E[2, 0] * E[2, 0])
    n1 = math.sqrt(E[0, 1] * E[0, 1] + E[1, 1] * E[1, 1] + E[2, 1] * E[2, 1])
    Rn = np.empty((3, 3))
    for i in range(3):
        Rn[i, 0] = E[i, 0] / n0
        Rn[i, 1] = E[i, 1] / n1
    Rn[0, 2] = Rn[1, 0] * Rn[2, 1] - Rn[2, 0] * Rn[1, 1]
    Rn[1, 2] = Rn[2, 0] * Rn[0, 1] - Rn[0, 0] * Rn[2, 1]
    Rn[2, 2] = Rn[0, 0] * Rn[1, 1] - Rn[1, 0] * Rn[0, 1]
    Rn[0, 0] = Rn[1, 1] * Rn[2, 2] - Rn[2, 1] * Rn[1, 2]
    Rn[1, 0] = Rn[2, 1] * Rn[0, 2] - Rn[0, 1] * Rn[2, 2]
    Rn[2, 0] = Rn[0, 1] * Rn[1, 2] - Rn[1, 1] * Rn[0, 2]
    tr = Rn[0, 0] + Rn[1, 1] + Rn[2, 2]
    cos_value = (tr - 1.0) / 2.0
    prec = _PREC2
    if cos_value >= -1.0 + prec:
        acos_expansion = math.sqrt(2.0 * (1.0 - cos_value) + _EPS * _EPS)
        if tr <= 3.0 - prec:
            theta = math.acos(cos_value) if tr >= -1.0 + prec else _PI - acos_expansion
        else:
            theta = acos_expansion
        a0 = 0.5 * (Rn[2, 1] - Rn[1, 2])
        a1 = 0.5 * (Rn[0, 2] - Rn[2, 0])
        a2 = 0.5 * (Rn[1, 0] - Rn[0, 1])
        if theta >= prec:
            t = theta / math.sin(theta)
        else:
            n2 = a0 * a0 + a1 * a1 + a2 * a2
            t = 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
        out[0], out[1], out[2] = t * a0, t * a1, t * a2
        return
    # the singular case (theta near pi): compute_theta_axis on the largest 2 R_ii - tr + 1
    v0 = 2.0 * Rn[0, 0] - tr + 1.0
    v1 = 2.0 * Rn[1, 1] - tr + 1.0
    v2 = 2.0 * Rn[2, 2] - tr + 1.0
    if v0 >= v1:
        i0 = 0 if v0 >= v2 else 2
    else:
        i0 = 1 if v1 >= v2 else 2
    val = v0 if i0 == 0 else (v1 if i0 == 1 else v2)
    i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
    sgn = 1.0 if Rn[i2, i1] >= Rn[i1, i2] else -1.0
    s = math.sqrt(val + _EPS + _EPS * _EPS) * sgn
    ax = np.empty(3)
    ax[i0] = s / 2.0
    ax[i1] = 1.0 / (2.0 * s) * (Rn[i1, i0] + Rn[i0, i1])
    ax[i2] = 1.0 / (2.0 * s) * (Rn[i2, i0] + Rn[i0, i2])
    w = 1.0 / (2.0 * s) * (Rn[i2, i1] - Rn[i1, i2])
    nrm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
    angle = 2.0 * math.atan2(nrm, w)
    for k in range(3):
        out[k] = angle * (ax[k] / nrm)


@numba.njit(cache=True, inline="always")
def _log3(E, out):
    """``batch_log3`` of one rotation matrix E (3, 3) into out (3,), rad."""
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    c = min(max(c, -1.0), 1.0)
    th = math.acos(c)
    if th > _PI - 1e-3:
        _log3_pin(E, out)
        return
    f = 0.5 + th * th / 12.0 if th < 1e-4 else 0.5 * th / math.sin(th)
    out[0] = f * (E[2, 1] - E[1, 2])
    out[1] = f * (E[0, 2] - E[2, 0])
    out[2] = f * (E[1, 0] - E[0, 1])


@numba.njit(cache=True)
def log3(R, out):
    """:func:`~mmm.kinematics.pose_batch.batch_log3` of rotations R (n, 3, 3) into out (n, 3)."""
    for i in range(R.shape[0]):
        _log3(R[i], out[i])


@numba.njit(cache=True, inline="always")
def _mul(a, b):
    """``a @ b`` of 3x3 matrices as row-major 9-tuples."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
        a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
        a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
        a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


@numba.njit(cache=True, inline="always")
def _mv(a, x, y, z):
    """``a @ (x, y, z)`` of a row-major 9-tuple, a 3-tuple."""
    return (
        a[0] * x + a[1] * y + a[2] * z,
        a[3] * x + a[4] * y + a[5] * z,
        a[6] * x + a[7] * y + a[8] * z,
    )


@numba.njit(cache=True, inline="always")
def _tuple9(X, k):
    """Row k of X (n, 9) as a 9-tuple."""
    return (X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4], X[k, 5], X[k, 6], X[k, 7], X[k, 8])


@numba.njit(cache=True, inline="always")
def _pose(q, M, bR, bo, r, p0, R0, R0K, R0K2, R0axis, axis, pris, tip_off, tip_rot, w):
    """Walk the micro joints of q (n_joints,) from (bR[r] (9,), bo[r] (3,)): the tip position
    w.tip (3,) m, rotation w.Rt (9,) and the 6-D Jacobian w.J (6, m)."""
    org, ax, tip, Rt, J = w
    m = p0.shape[0]
    R = _tuple9(bR, r)
    o0, o1, o2 = bo[r, 0], bo[r, 1], bo[r, 2]
    for k in range(m):
        d = _mv(R, p0[k, 0], p0[k, 1], p0[k, 2])
        o0, o1, o2 = o0 + d[0], o1 + d[1], o2 + d[2]
        qk = q[M + k]
        if pris[k]:
            R = _mul(R, _tuple9(R0, k))
            a = _mv(R, axis[k, 0], axis[k, 1], axis[k, 2])
            o0, o1, o2 = o0 + a[0] * qk, o1 + a[1] * qk, o2 + a[2] * qk
        else:
            a = _mv(R, R0axis[k, 0], R0axis[k, 1], R0axis[k, 2])
            # R X_k exp(axis q_k) = R (R0 + sin q R0K + (1 - cos q) R0K2) (Rodrigues)
            s = math.sin(qk)
            c = 1.0 - math.cos(qk)
            X, Y, Z = _tuple9(R0, k), _tuple9(R0K, k), _tuple9(R0K2, k)
            T = (
                X[0] + s * Y[0] + c * Z[0], X[1] + s * Y[1] + c * Z[1], X[2] + s * Y[2] + c * Z[2],
                X[3] + s * Y[3] + c * Z[3], X[4] + s * Y[4] + c * Z[4], X[5] + s * Y[5] + c * Z[5],
                X[6] + s * Y[6] + c * Z[6], X[7] + s * Y[7] + c * Z[7], X[8] + s * Y[8] + c * Z[8],
            )  # fmt: skip
            R = _mul(R, T)
        org[k, 0], org[k, 1], org[k, 2] = o0, o1, o2
        ax[k, 0], ax[k, 1], ax[k, 2] = a[0], a[1], a[2]
    d = _mv(R, tip_off[0], tip_off[1], tip_off[2])
    t0, t1, t2 = o0 + d[0], o1 + d[1], o2 + d[2]
    tip[0], tip[1], tip[2] = t0, t1, t2
    Rr = _mul(R, _tuple9(tip_rot, 0))
    for i in range(9):
        Rt[i] = Rr[i]
    for k in range(m):
        a0, a1, a2 = ax[k, 0], ax[k, 1], ax[k, 2]
        if pris[k]:
            J[0, k], J[1, k], J[2, k] = a0, a1, a2
            J[3, k], J[4, k], J[5, k] = 0.0, 0.0, 0.0
        else:
            r0, r1, r2 = t0 - org[k, 0], t1 - org[k, 1], t2 - org[k, 2]
            J[0, k] = a1 * r2 - a2 * r1
            J[1, k] = a2 * r0 - a0 * r2
            J[2, k] = a0 * r1 - a1 * r0
            J[3, k], J[4, k], J[5, k] = a0, a1, a2


@numba.njit(cache=True, inline="always")
def _residual(tip, Rt, p, Rd, S, e, E, lg):
    """The 6-D error e (6,) ``[tip - p; log3(Rt Rd^T)]`` and the norm of ``S e``."""
    for i in range(3):
        e[i] = tip[i] - p[i]
        for j in range(3):
            E[i, j] = Rt[3 * i] * Rd[j, 0] + Rt[3 * i + 1] * Rd[j, 1] + Rt[3 * i + 2] * Rd[j, 2]
    _log3(E, lg)
    e[3], e[4], e[5] = lg[0], lg[1], lg[2]
    acc = 0.0
    for i in range(6):
        x = S[i] * e[i]
        acc += x * x
    return math.sqrt(acc)


@numba.njit(cache=True, inline="always")
def _solve(A, b, x):
    """x = A^-1 b, LU with partial pivoting (A and b overwritten)."""
    m = A.shape[0]
    for c in range(m):
        piv = c
        big = abs(A[c, c])
        for r in range(c + 1, m):
            if abs(A[r, c]) > big:
                big, piv = abs(A[r, c]), r
        if piv != c:
            for j in range(m):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            b[c], b[piv] = b[piv], b[c]
        d = A[c, c]
        for r in range(c + 1, m):
            f = A[r, c] / d
            if f != 0.0:
                for j in range(c + 1, m):
                    A[r, j] -= f * A[c, j]
                b[r] -= f * b[c]
    for c in range(m - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, m):
            acc -= A[c, j] * x[j]
        x[c] = acc / A[c, c]


@numba.njit(cache=True)
def micro_newton(
    q,
    bR,
    bo,
    p,
    Rd,
    S,
    iters,
    M,
    p0,
    R0,
    R0K,
    R0K2,
    R0axis,
    axis,
    pris,
    tip_off,
    tip_rot,
    lo,
    hi,
    q_out,
    res_out,
):
    """The damped Newton of the module docstring on every row: q (n, n_joints) rad from the
    micro's base frames (bR (n, 9) row-major rotations, bo (n, 3) m) to the poses (p (n, 3) m,
    Rd (n, 3, 3)), scale S (6,) (1 and m/rad), at most ``iters`` steps, the micro from chain
    joint ``M``, into q_out (n, n_joints) rad and the normalised residuals res_out (n,) m."""
    n, nq = q.shape
    m = p0.shape[0]
    org, ax = np.empty((m, 3)), np.empty((m, 3))
    w = (org, ax, np.empty(3), np.empty(9), np.empty((6, m)))
    wt = (org, ax, np.empty(3), np.empty(9), np.empty((6, m)))
    J, Jt = w[4], wt[4]
    e, et, E, lg = np.empty(6), np.empty(6), np.empty((3, 3)), np.empty(3)
    Ja, A, rhs, dq = np.empty((6, m)), np.empty((m, m)), np.empty(m), np.empty(m)
    trial = np.empty(nq)
    for r in range(n):
        qc = q_out[r]
        for j in range(nq):
            qc[j] = q[r, j]
        for k in range(m):
            qc[M + k] = min(max(qc[M + k], lo[k]), hi[k])
        _pose(qc, M, bR, bo, r, p0, R0, R0K, R0K2, R0axis, axis, pris, tip_off, tip_rot, w)
        res = _residual(w[2], w[3], p[r], Rd[r], S, e, E, lg)
        mu = 1e-4
        if res >= 1e-13:
            for _ in range(iters):
                for i in range(6):
                    for k in range(m):
                        Ja[i, k] = S[i] * J[i, k]
                for a in range(m):
                    for b in range(a + 1):
                        acc = 0.0
                        for i in range(6):
                            acc += Ja[i, a] * Ja[i, b]
                        A[a, b] = acc
                        A[b, a] = acc
                    A[a, a] += mu
                    acc = 0.0
                    for i in range(6):
                        acc += Ja[i, a] * (S[i] * e[i])
                    rhs[a] = acc
                _solve(A, rhs, dq)
                big = 0.0
                for k in range(m):
                    big = max(big, abs(dq[k]))
                scale = min(1.0, 0.5 / max(big, 1e-300))
                for j in range(nq):
                    trial[j] = qc[j]
                for k in range(m):
                    trial[M + k] = min(max(qc[M + k] - dq[k] * scale, lo[k]), hi[k])
                _pose(
                    trial,
                    M,
                    bR,
                    bo,
                    r,
                    p0,
                    R0,
                    R0K,
                    R0K2,
                    R0axis,
                    axis,
                    pris,
                    tip_off,
                    tip_rot,
                    wt,
                )
                r_t = _residual(wt[2], wt[3], p[r], Rd[r], S, et, E, lg)
                if r_t < res:
                    res = r_t
                    for j in range(nq):
                        qc[j] = trial[j]
                    for i in range(6):
                        e[i] = et[i]
                        for k in range(m):
                            J[i, k] = Jt[i, k]
                    mu = max(mu / 3.0, 1e-12)
                    if res < 1e-13:
                        break
                else:
                    mu *= 4.0
                    if mu > 1e6:
                        break
        res_out[r] = res
