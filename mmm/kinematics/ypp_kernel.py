"""Compiled (numba) kernel of :class:`mmm.kinematics.ypp_split.ClosedFormSplit`.

The same computation as the numpy reference of :mod:`mmm.kinematics.ypp_split`, candidate by
candidate in one compiled loop (no temporary arrays): the closed-form solutions of
:func:`~mmm.kinematics.ypp_ik.ypp_solutions`, the closest-to-seed choice of
:func:`~mmm.kinematics.numeric_ik.closest_per_aspect`, the chain walk of
:class:`~mmm.kinematics.serial.SerialChain`, the deflection columns and ``Ic`` of
:func:`~mmm.kinematics.compensability.compensability_from_jacobians`.  Tests compare the two
on random candidates of both bundled yaw-pitch-pitch arms (1e-12).  Compiled on first use and
cached on disk (numba's ``cache=True``).

Parameters are passed as flat arrays (:func:`pack`), one row per sub-arm:

* ``geo`` (2, 16): ``a`` (3), ``b`` (3), ``c`` (3), ``p0`` (3), ``h``, ``s1``, ``s2``, ``s3``;
* ``link`` (2, 4) complex: ``L2``, ``L3`` and their squared moduli;
* ``lim`` (2, 3, 5): lower, upper limit, limited (0/1), continuous (0/1), weight per joint;
* ``aspect`` (2, 4): the aspect of each of the four solutions;
* the chain: ``p0`` (n, 3), ``R0``, ``R0K``, ``R0K2`` (n, 3, 3), ``R0axis`` (n, 3), the tip
  offset (3); the flexible links: joint index (nf,), beam rotation (nf, 3, 3), tip point
  (nf, 3); micro costs (3) and deflection scale (n_deflection).
"""

from __future__ import annotations

import cmath
import math
from typing import Any

import numba
import numpy as np

from ..errors import InternalError
from .compensability import _DOUBLE_TOP
from .compensability import RANK_TOLERANCE as _RANK_TOLERANCE
from .ypp_ik import RESIDUAL_TOL as _RESIDUAL_TOL

__all__ = ["pack", "solve"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SHIFTS = (0.0, _TWO_PI, -_TWO_PI, 2 * _TWO_PI, -2 * _TWO_PI)


def pack(split: Any) -> tuple[np.ndarray, ...]:
    """The kernel's parameter arrays of a :class:`~mmm.kinematics.ypp_split.ClosedFormSplit`.

    Args:
        split: the closed form (its arm, chain and structures).

    Returns:
        The arrays of the module docstring, in the order :func:`solve` takes them.
    """
    arm, ch = split.arm, split.chain
    if ch.n_joints != 6 or split.n_macro != 3:
        raise InternalError("the compiled kernel takes a 3 + 3 joint chain")
    geo = np.zeros((2, 16))
    link = np.zeros((2, 4), dtype=complex)
    lim = np.zeros((2, 3, 5))
    aspect = np.zeros((2, 4), dtype=np.int64)
    for w, (s, idx) in enumerate(zip(split.structures, split.idx, strict=True)):
        geo[w] = [*s.a, *s.b, *s.c, *s.p0, s.h, s.s1, s.s2, s.s3]
        link[w] = [s.L2, s.L3, abs(s.L2) ** 2, abs(s.L3) ** 2]
        aspect[w] = s.aspect
        for j, k in enumerate(idx):
            lo, hi = arm.lower[k], arm.upper[k]
            limited = float(np.isfinite(lo) or np.isfinite(hi))
            cont = float(arm.joints[k].kind == "continuous")
            lim[w, j] = [lo, hi, limited, cont, arm.weights[k]]
    flex = arm.flexible
    return (
        geo,
        link,
        lim,
        aspect,
        ch.p0.astype(float),
        ch.R0.astype(float),
        ch.R0K.astype(float),
        ch.R0K2.astype(float),
        ch.R0axis.astype(float),
        np.asarray(ch.tip_offset, dtype=float),
        np.array([f.macro_index for f in flex], dtype=np.int64),
        np.array([f.beam_rotation for f in flex], dtype=float).reshape(len(flex), 3, 3),
        np.array([f.tip_point for f in flex], dtype=float).reshape(len(flex), 3),
        np.asarray(split.costs, dtype=float),
        np.asarray(split.scale, dtype=float),
    )


@numba.njit(cache=True)
def _wrap(a: float) -> float:
    if -_PI < a <= _PI:  # most angles: no division
        return a
    w = (a + _PI) % _TWO_PI - _PI  # the sign of the divisor, as np.mod
    return _PI if w == -_PI else w


@numba.njit(cache=True)
def _solutions(geo, link, t0, t1, t2, qs, found):
    """The four solutions of ypp_solutions for one target (parent frame) into qs (4, 3)."""
    a0, a1, a2 = geo[0], geo[1], geo[2]
    b0, b1, b2 = geo[3], geo[4], geo[5]
    c0, c1, c2 = geo[6], geo[7], geo[8]
    t0, t1, t2 = t0 - geo[9], t1 - geo[10], t2 - geo[11]
    h, s1, s2, s3 = geo[12], geo[13], geo[14], geo[15]
    L2, L3 = link[0], link[1]
    A2, B2 = link[2].real, link[3].real
    z = t0 * a0 + t1 * a1 + t2 * a2
    r = complex(t0 * c0 + t1 * c1 + t2 * c2, t0 * b0 + t1 * b1 + t2 * b2)
    x2 = r.real * r.real + r.imag * r.imag - h * h
    ok_sh = x2 >= -1e-12
    x = math.sqrt(max(x2, 0.0))
    phase_r = cmath.phase(r)
    # phase(e / L) = phase(e conj(L)): |L|^2 > 0 does not turn it
    cL2, cL3 = L2.conjugate(), L3.conjugate()
    for i in range(2):
        xs = x if i == 0 else -x
        q1 = phase_r - math.atan2(h, xs)
        w = complex(xs, z)
        d2 = xs * xs + z * z
        ok_el = d2 > 1e-24
        u = 0.5 + (A2 - B2) / (2 * d2) if ok_el else 0.0
        hh = A2 / d2 - u * u if ok_el else -1.0
        ok_el = ok_el and hh >= -1e-12
        hq = math.sqrt(max(hh, 0.0))
        for j in range(2):
            k = 2 * i + j
            se = 1.0 if j == 0 else -1.0
            e = w * complex(u, se * hq)
            th2 = -cmath.phase(e * cL2)
            th23 = -cmath.phase((w - e) * cL3)
            qs[k, 0] = _wrap(s1 * q1)
            qs[k, 1] = _wrap(s2 * th2)
            qs[k, 2] = _wrap(s3 * (th23 - th2))
            found[k] = ok_sh and ok_el and math.isfinite(qs[k, 0] + qs[k, 1] + qs[k, 2])


@numba.njit(cache=True)
def _closest(geo, link, lim, aspect, t0, t1, t2, ref, out, ok, qs, found, dist):
    """closest_per_aspect for one target: out (2, 3) rad, ok (2,) for aspects +1, -1 (qs
    (4, 3), found (4,), dist (4,): scratch)."""
    _solutions(geo, link, t0, t1, t2, qs, found)
    for k in range(4):
        good = found[k]
        d = 0.0
        for j in range(3):
            rj = ref[j]
            base = rj + _wrap(qs[k, j] - rj)
            if lim[j, 2] > 0.0:
                lo, hi = lim[j, 0], lim[j, 1]
                fit = False
                for shift in _SHIFTS:
                    cand = base + shift
                    if cand >= lo - 1e-12 and cand <= hi + 1e-12:
                        base = min(max(cand, lo), hi)
                        fit = True
                        break
                if not fit:
                    good = False
                    base = qs[k, j]
            qs[k, j] = base
            dj = base - rj
            if lim[j, 3] > 0.0:
                dj = _wrap(dj)
            d += lim[j, 4] * dj * dj
        dist[k] = d if good else np.inf
    for c in range(2):
        sign = 1 if c == 0 else -1
        best, kb = np.inf, 0
        for k in range(4):
            if aspect[k] == sign and dist[k] < best:
                best, kb = dist[k], k
        ok[c] = best < np.inf
        for j in range(3):
            out[c, j] = qs[kb, j]


@numba.njit(cache=True)
def _walk(q, k0, k1, R, o, p0, R0, R0K, R0K2, R0axis, rots, orgs, axes, T):
    """Joints k0..k1-1 from the frame (R, o) (updated in place): world rotations, origins and
    axes into rots (n, 3, 3), orgs (n, 3), axes (n, 3) at the joint's index (T (3, 3):
    scratch)."""
    for k in range(k0, k1):
        for i in range(3):
            o[i] += R[i, 0] * p0[k, 0] + R[i, 1] * p0[k, 1] + R[i, 2] * p0[k, 2]
        for i in range(3):
            axes[k, i] = R[i, 0] * R0axis[k, 0] + R[i, 1] * R0axis[k, 1] + R[i, 2] * R0axis[k, 2]
        s, c = math.sin(q[k]), 1.0 - math.cos(q[k])
        for i in range(3):
            for j in range(3):
                T[i, j] = R0[k, i, j] + s * R0K[k, i, j] + c * R0K2[k, i, j]
        for i in range(3):
            r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
            for j in range(3):
                R[i, j] = r0 * T[0, j] + r1 * T[1, j] + r2 * T[2, j]
        for i in range(3):
            orgs[k, i] = o[i]
            for j in range(3):
                rots[k, i, j] = R[i, j]


@numba.njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _largest_eigenvalue(A):
    """compensability.largest_eigenvalue_sym3 of one matrix."""
    m = (A[0, 0] + A[1, 1] + A[2, 2]) / 3.0
    b00, b11, b22 = A[0, 0] - m, A[1, 1] - m, A[2, 2] - m
    a01, a02, a12 = A[0, 1], A[0, 2], A[1, 2]
    off = a01 * a01 + a02 * a02 + a12 * a12
    s = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
    det += a02 * (a01 * a12 - b11 * a02)
    r = det / (2.0 * s**3) if s > 0 else 1.0
    r = min(max(r, -1.0), 1.0)
    if r < _DOUBLE_TOP - 1.0:
        return np.linalg.eigvalsh(A)[-1]
    return m + 2.0 * s * math.cos(math.acos(r) / 3.0)


@numba.njit(cache=True)
def _ic(Jm, Jdef, costs, scale, C, Jt, A):
    """compensability_from_jacobians of one 3x3 micro Jacobian and its deflection columns
    (C (3, 3), Jt (3, n_deflection), A (3, 3): scratch)."""
    for j in range(3):
        r, s = (j + 1) % 3, (j + 2) % 3
        x = _cross(Jm[r, 0], Jm[r, 1], Jm[r, 2], Jm[s, 0], Jm[s, 1], Jm[s, 2])
        for i in range(3):
            C[i, j] = x[i]
    det = Jm[0, 0] * C[0, 0] + Jm[0, 1] * C[1, 0] + Jm[0, 2] * C[2, 0]
    fro = 0.0
    for i in range(3):
        for j in range(3):
            fro += Jm[i, j] * Jm[i, j]
    fro = math.sqrt(fro)
    ok = abs(det) > _RANK_TOLERANCE * fro**3
    if not ok and fro > 0:
        sv = np.linalg.svd(Jm)[1]
        ok = sv[-1] > _RANK_TOLERANCE * max(sv[0], 1e-300)
    if not ok:
        return 0.0
    nd = Jdef.shape[1]
    for i in range(3):
        for j in range(nd):
            v = C[i, 0] * Jdef[0, j] + C[i, 1] * Jdef[1, j] + C[i, 2] * Jdef[2, j]
            Jt[i, j] = v / det / costs[i] * scale[j]
    for i in range(3):
        for j in range(i, 3):
            v = 0.0
            for m in range(nd):
                v += Jt[i, m] * Jt[j, m]
            A[i, j] = v
            A[j, i] = v
    lam = _largest_eigenvalue(A)
    return 1.0 / lam if lam > 0 else np.inf


@numba.njit(cache=True)
def solve(
    P, PM, SEED, want, geo, link, lim, aspect, p0, R0, R0K, R0K2, R0axis, tip_offset,
    flex_joint, beam_R, beam_tip, costs, scale, q_out, ic_out, ok_out,
):  # fmt: skip
    """Every wanted branch code (macro aspect index * 2 + micro aspect index) of each row:
    P, PM (n, 3) m, SEED (n, 6) rad, want (n, 4) bool; q_out (n, 4, 6), ic_out (n, 4),
    ok_out (n, 4) (``nan`` q and ``Ic`` where not ok)."""
    n = P.shape[0]
    nj = SEED.shape[1]
    nf = flex_joint.shape[0]
    nd = scale.shape[0]
    k = nd // (2 * nf)
    rots = np.empty((nj, 3, 3))
    orgs = np.empty((nj, 3))
    axes = np.empty((nj, 3))
    qm = np.empty((2, 3))
    qu = np.empty((2, 3))
    okm = np.empty(2, dtype=np.bool_)
    oku = np.empty(2, dtype=np.bool_)
    q = np.empty(nj)
    R = np.empty((3, 3))
    o = np.empty(3)
    Rm = np.empty((3, 3))
    om = np.empty(3)
    Jm = np.empty((3, 3))
    Jdef = np.empty((3, nd))
    RB = np.empty((nf, 3, 3))
    oB = np.empty((nf, 3))
    tip = np.empty(3)
    qs = np.empty((4, 3))
    found = np.empty(4, dtype=np.bool_)
    dist = np.empty(4)
    T = np.empty((3, 3))
    C = np.empty((3, 3))
    Jt = np.empty((3, nd))
    A = np.empty((3, 3))
    for i in range(n):
        for c in range(4):
            ok_out[i, c] = False
            ic_out[i, c] = np.nan
            for j in range(nj):
                q_out[i, c, j] = np.nan
        if not (want[i, 0] or want[i, 1] or want[i, 2] or want[i, 3]):
            continue
        _closest(geo[0], link[0], lim[0], aspect[0], PM[i, 0], PM[i, 1], PM[i, 2], SEED[i, :3],
                 qm, okm, qs, found, dist)  # fmt: skip
        for cm in range(2):
            if not (okm[cm] and (want[i, 2 * cm] or want[i, 2 * cm + 1])):
                continue
            for j in range(nj):
                q[j] = SEED[i, j]
            for j in range(3):
                q[j] = qm[cm, j]
            for a in range(3):
                om[a] = 0.0
                for b in range(3):
                    Rm[a, b] = 1.0 if a == b else 0.0
            _walk(q, 0, 3, Rm, om, p0, R0, R0K, R0K2, R0axis, rots, orgs, axes, T)
            for f in range(nf):
                kk = flex_joint[f]
                for a in range(3):
                    oB[f, a] = orgs[kk, a]
                    for b in range(3):
                        RB[f, a, b] = (
                            rots[kk, a, 0] * beam_R[f, 0, b]
                            + rots[kk, a, 1] * beam_R[f, 1, b]
                            + rots[kk, a, 2] * beam_R[f, 2, b]
                        )
                    oB[f, a] += (
                        rots[kk, a, 0] * beam_tip[f, 0]
                        + rots[kk, a, 1] * beam_tip[f, 1]
                        + rots[kk, a, 2] * beam_tip[f, 2]
                    )
            d0, d1, d2 = P[i, 0] - om[0], P[i, 1] - om[1], P[i, 2] - om[2]
            l0 = Rm[0, 0] * d0 + Rm[1, 0] * d1 + Rm[2, 0] * d2
            l1 = Rm[0, 1] * d0 + Rm[1, 1] * d1 + Rm[2, 1] * d2
            l2 = Rm[0, 2] * d0 + Rm[1, 2] * d1 + Rm[2, 2] * d2
            _closest(geo[1], link[1], lim[1], aspect[1], l0, l1, l2, SEED[i, 3:], qu, oku,
                     qs, found, dist)  # fmt: skip
            for cu in range(2):
                code = 2 * cm + cu
                if not (oku[cu] and want[i, code]):
                    continue
                for j in range(3):
                    q[3 + j] = qu[cu, j]
                for a in range(3):
                    o[a] = om[a]
                    for b in range(3):
                        R[a, b] = Rm[a, b]
                _walk(q, 3, nj, R, o, p0, R0, R0K, R0K2, R0axis, rots, orgs, axes, T)
                for a in range(3):
                    tip[a] = o[a] + R[a, 0] * tip_offset[0] + R[a, 1] * tip_offset[1]
                    tip[a] += R[a, 2] * tip_offset[2]
                e0, e1, e2 = tip[0] - P[i, 0], tip[1] - P[i, 1], tip[2] - P[i, 2]
                if not math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) < _RESIDUAL_TOL:
                    continue
                for j in range(3):
                    x = _cross(axes[3 + j, 0], axes[3 + j, 1], axes[3 + j, 2],
                               tip[0] - orgs[3 + j, 0], tip[1] - orgs[3 + j, 1],
                               tip[2] - orgs[3 + j, 2])  # fmt: skip
                    for a in range(3):
                        Jm[a, j] = x[a]
                for f in range(nf):
                    for pl in range(k):
                        col = f * k + pl
                        for a in range(3):
                            Jdef[a, col] = RB[f, a, 1 + pl]
                        sg = 1.0 if pl == 0 else -1.0
                        bx = 2 if pl == 0 else 1
                        x = _cross(sg * RB[f, 0, bx], sg * RB[f, 1, bx], sg * RB[f, 2, bx],
                                   tip[0] - oB[f, 0], tip[1] - oB[f, 1], tip[2] - oB[f, 2])  # fmt: skip
                        for a in range(3):
                            Jdef[a, nf * k + col] = x[a]
                ok_out[i, code] = True
                ic_out[i, code] = _ic(Jm, Jdef, costs, scale, C, Jt, A)
                for j in range(nj):
                    q_out[i, code, j] = q[j]
