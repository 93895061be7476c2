"""Quasi-static deflection of a planned rigid motion: cantilever closed forms on RNEA loads.

For a plan without a simulation, :func:`quasi_static_deflection` estimates the deflection the
links would have if they followed the planned rigid motion quasi-statically: each flexible link is
a clamped cantilever loaded by the d'Alembert (inertial + gravity) forces of everything outboard of
it (a tip force and moment from Pinocchio's RNEA) and of its own distributed mass ``rho_A``.
Vibration is not modelled (that is what :func:`mmm.simulate` is for).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .measure import DeflectionTrack

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..description import FlexibleLink
    from ..kinematics import Arm

__all__ = ["quasi_static_deflection"]

# Gauss-Legendre nodes on [0, 1]: exact for the (degree <= 4) distributed-load integrals below.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def _derivatives(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if len(t) < 3:
        zero = np.zeros_like(q)
        return zero, zero
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    return v, a


def _lumped(model: pin.Model, flex: FlexibleLink) -> tuple[np.ndarray | None, float]:
    """Spatial inertia (6x6, joint frame) of what Pinocchio merged into the link body besides
    the beam (bodies on fixed joints), and the beam coordinate ``s`` (m) of its centre of mass;
    ``(None, 0)`` when there is nothing."""
    extra = model.inertias[flex.joint_id].matrix() - flex.beam_inertia.matrix()
    mass = extra[0, 0]
    if mass <= 1e-12 * max(model.inertias[flex.joint_id].mass, 1e-300):
        return None, 0.0
    # the 6x6 inertia's top-right block is m [c]x^T: recover the centre of mass c
    C = extra[:3, 3:] / mass
    c = np.array([C[1, 2], C[2, 0], C[0, 1]])
    s = float(np.clip(flex.beam_rotation[:, 0] @ c, 0.0, flex.length))
    return extra, s


def quasi_static_deflection(arm: Arm, t: ArrayLike, q: ArrayLike) -> DeflectionTrack:
    """Quasi-static tip deflections along a joint trajectory ``q`` (T, nq) rad at times ``t`` (s).

    Velocities and accelerations are finite differences of ``q``.  For each flexible link the
    outboard load is ``-f`` with ``f`` the spatial force Pinocchio's RNEA transmits through the
    link's tip joint (gravity included); the beam's own load is ``-rho_A`` times the classical
    acceleration of its points; bodies merged into the link body (hubs on fixed joints) load it
    at their centre of mass.  Cantilever closed forms turn the loads into tip deflections:
    tip force ``P``: ``eps = P L^3 / 3EI``, ``alpha = P L^2 / 2EI``; tip moment ``M``:
    ``M L^2 / 2EI``, ``M L / EI``; a point load at ``s``: ``P s^2 (3L - s) / 6EI``,
    ``P s^2 / 2EI`` (integrated over the distributed load); a point moment at ``s``:
    ``M s (2L - s) / 2EI``, ``M s / EI``.  Sign conventions of ``eps`` and ``alpha``:
    docs/design.md, "Deflection coordinates".

    Args:
        arm: the arm.
        t: sample times (T,), s, increasing.
        q: joint angles (T, nq), rad.

    Returns:
        A :class:`~mmm.dynamics.measure.DeflectionTrack` (source ``"quasi-static"``): ``eps``
        (m) and ``alpha`` (rad), each (T, F) for planar arms and (T, F, 2) for spatial ones.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    T, nf, k = len(t), len(arm.flexible), arm.planes_per_link
    shape_out = (T, nf) if k == 1 else (T, nf, 2)
    eps = np.zeros((T, nf, 2))
    alpha = np.zeros((T, nf, 2))
    if nf == 0 or T == 0:
        return DeflectionTrack(eps.reshape(shape_out), alpha.reshape(shape_out), "quasi-static")
    vq, aq = _derivatives(t, q)
    model = arm.model
    data = model.createData()
    idx_v = np.array([j.idx_v for j in arm.joints], dtype=int)
    lumped = [_lumped(model, f) for f in arm.flexible]
    for n in range(T):
        v = np.zeros(model.nv)
        a = np.zeros(model.nv)
        v[idx_v] = vq[n]
        a[idx_v] = aq[n]
        pin.rnea(model, data, arm.to_pin(q[n]), v, a)
        for i, f in enumerate(arm.flexible):
            B = f.beam_frame
            tip_in_B = B.inverse() * data.liMi[f.tip_joint_id]  # incl. the joint motion
            load = -tip_in_B.act(data.f[f.tip_joint_id])  # applied to the beam, at its tip
            # own distributed load: -rho_A * classical acceleration (minus gravity)
            L = f.length
            s = _GL_X * L
            r = s[:, None] * f.beam_rotation[:, 0]
            sv, sa = data.v[f.joint_id], data.a_gf[f.joint_id]  # a_gf: gravity included
            w = sv.angular
            acc = sa.linear + np.cross(sa.angular, r) + np.cross(w, sv.linear + np.cross(w, r))
            dist = -f.rho_A * acc  # N/m, joint frame, at the quadrature nodes
            # bodies merged into the link (hubs on fixed joints): a load at their centre of mass
            lump, s_c = lumped[i]
            if lump is not None:
                fl = pin.Force(lump @ sa.vector) + sv.cross(pin.Force(lump @ sv.vector))
                at = pin.SE3(f.beam_rotation, s_c * f.beam_rotation[:, 0])
                lump_load = -at.actInv(fl)  # applied to the beam at s_c, beam axes
            for plane, EI in ((0, f.EI), (1, f.EI_z)):
                if plane >= k:
                    break
                n_axis = f.beam_rotation[:, 1 + plane]
                P = load.linear[1 + plane]
                M = load.angular[2] if plane == 0 else -load.angular[1]
                qs = dist @ n_axis
                e_d = L * np.sum(_GL_W * qs * s**2 * (3 * L - s) / 6.0)
                a_d = L * np.sum(_GL_W * qs * s**2 / 2.0)
                e_tot = P * L**3 / 3 + M * L**2 / 2 + e_d
                a_tot = P * L**2 / 2 + M * L + a_d
                if lump is not None:
                    Pl = lump_load.linear[1 + plane]
                    Ml = lump_load.angular[2] if plane == 0 else -lump_load.angular[1]
                    e_tot += Pl * s_c**2 * (3 * L - s_c) / 6 + Ml * s_c * (2 * L - s_c) / 2
                    a_tot += Pl * s_c**2 / 2 + Ml * s_c
                eps[n, i, plane] = e_tot / EI
                alpha[n, i, plane] = a_tot / EI
    return DeflectionTrack(
        eps[..., :k].reshape(shape_out), alpha[..., :k].reshape(shape_out), "quasi-static"
    )
