"""Batched planar kinematics of a planar arm, extracted once from its Pinocchio model.

For a planar arm every revolute axis is parallel to the plane normal, so the position of joint
``k+1`` is ``r_k + R(theta_k) (r0_{k+1} - r0_k)`` with ``theta_k = sum_{j<=k} s_j q_j`` (``r0``
the joint positions at ``q = 0``, ``s_j = +-1`` the sense of joint j's axis).  Every function
here takes joint vectors of shape ``(..., nq)`` and broadcasts over the leading axes, which is
what makes a genetic algorithm's population cheap to evaluate (about 1 us per candidate instead
of about 100 us through per-candidate Pinocchio calls plus ``np.linalg.pinv``).  The tests check
every quantity against the Pinocchio-backed methods of :class:`~mmm.Arm`.

:class:`PlanarChain` and :class:`~mmm.kinematics.serial.SerialChain` share one small interface
(:class:`~mmm.kinematics.serial.BatchKinematics`): ``tip``, ``division_point``,
``tip_jacobian``, ``deflection_jacobian`` and ``compensability`` of joint vectors ``(..., n)``.
Get an arm's chain from :attr:`mmm.Arm.planar_chain` (cached).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InputError, InternalError
from .compensability import compensability_from_jacobians

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["PlanarChain", "PlanarPoints", "rot2"]


def rot2(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate 2-D vectors ``v`` (..., 2) by angles ``theta`` (...) (rad).

    Args:
        theta: angles, shape (...), rad (broadcast against ``v[..., 0]``).
        v: vectors, shape (..., 2).

    Returns:
        The rotated vectors, shape (..., 2) (broadcast shape), units of ``v``.
    """
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def _perp(v: np.ndarray) -> np.ndarray:
    """``z x v`` for 2-D vectors."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass(frozen=True)
class PlanarPoints:
    """Planar FK result: joints (..., K, 2), division (..., 2), tip (..., 2), theta (..., K)."""

    joints: np.ndarray
    division: np.ndarray
    tip: np.ndarray
    theta: np.ndarray


@dataclass(frozen=True)
class PlanarChain:
    """Zero-configuration geometry of a planar arm in its plane coordinates (m, rad)."""

    r0: np.ndarray  # (K, 2) joint origins at q = 0
    div0: np.ndarray  # (2,) division point at q = 0
    tip0: np.ndarray  # (2,) tip at q = 0
    signs: np.ndarray  # (K,) +-1: sense of each revolute axis w.r.t. the plane normal
    prismatic: np.ndarray  # (K,) bool
    d0: np.ndarray  # (K, 2) prismatic directions at q = 0 (zero for revolute)
    n_macro: int
    flex_joint: np.ndarray  # (F,) chain index of each flexible link's driving joint
    flex_n0: np.ndarray  # (F, 2) link normal n1 at q = 0
    flex_sigma: np.ndarray  # (F,) sense of the beam frame's n2 w.r.t. the plane normal
    eps_weight: np.ndarray  # (F,) eps_max
    alpha_weight: np.ndarray  # (F,) alpha_max
    costs: np.ndarray  # (m,) micro joint costs

    @classmethod
    def from_arm(cls, arm: Arm) -> PlanarChain:
        """The chain of a planar ``arm`` (its geometry at ``q = 0``).

        Args:
            arm: a planar arm.

        Returns:
            Its :class:`PlanarChain`.

        Raises:
            InputError: ``arm`` is spatial.
        """
        if arm.plane is None:
            raise InputError(f"PlanarChain needs a planar arm; {arm.name!r} is spatial")
        if arm.normal is None:
            raise InternalError(f"planar arm {arm.name!r} has a plane but no plane normal")
        model, data = arm.model, arm.model.createData()
        pin.framesForwardKinematics(model, data, arm.to_pin(arm.neutral()))
        E, n = arm.plane, arm.normal
        r0: list[np.ndarray] = []
        signs: list[float] = []
        d0: list[np.ndarray] = []
        pris: list[bool] = []
        for j in arm.joints:
            oMi = data.oMi[j.joint_id]
            r0.append(oMi.translation @ E)
            axis_w = oMi.rotation @ j.axis_local
            if j.kind == "prismatic":
                pris.append(True)
                signs.append(0.0)
                d0.append(axis_w @ E)
            else:
                pris.append(False)
                signs.append(float(np.sign(axis_w @ n)))
                d0.append(np.zeros(2))
        index = {j.joint_id: k for k, j in enumerate(arm.joints)}
        flex_joint: list[int] = []
        flex_n0: list[np.ndarray] = []
        flex_sigma: list[float] = []
        for f in arm.flexible:
            R = data.oMi[f.joint_id].rotation @ f.beam_rotation
            flex_joint.append(index[f.joint_id])
            flex_n0.append(R[:, 1] @ E)
            flex_sigma.append(float(np.sign(R[:, 2] @ n)))
        return cls(
            r0=np.array(r0),
            div0=data.oMf[arm.division_frame_id].translation @ E,
            tip0=data.oMf[arm.tip_frame_id].translation @ E,
            signs=np.array(signs),
            prismatic=np.array(pris, dtype=bool),
            d0=np.array(d0),
            n_macro=arm.n_macro,
            flex_joint=np.array(flex_joint, dtype=int),
            flex_n0=np.array(flex_n0).reshape(-1, 2),
            flex_sigma=np.array(flex_sigma),
            eps_weight=np.array([f.eps_max for f in arm.flexible]),
            alpha_weight=np.array([f.alpha_max for f in arm.flexible]),
            costs=arm.costs[arm.micro_idx].copy(),
        )

    @property
    def n_joints(self) -> int:
        """Number of joint coordinates."""
        return len(self.r0)

    def _offset(self, k: int, target0: np.ndarray, q: np.ndarray) -> np.ndarray:
        off = target0 - self.r0[k]
        if self.prismatic[k]:
            off = off + q[..., k, None] * self.d0[k]
        return off

    def points(self, q: ArrayLike) -> PlanarPoints:
        """Joint origins, division point and tip for joint vectors ``q`` (..., K).

        Args:
            q: joint vectors, shape (..., K), rad or m.

        Returns:
            The :class:`PlanarPoints` in plane coordinates, m (absolute link angles ``theta``,
            rad).
        """
        q = np.asarray(q, dtype=float)
        K = self.n_joints
        theta = np.cumsum(np.where(self.prismatic, 0.0, self.signs * q), axis=-1)
        joints = np.empty((*q.shape[:-1], K, 2))
        joints[..., 0, :] = self.r0[0]
        for k in range(K - 1):
            joints[..., k + 1, :] = joints[..., k, :] + rot2(
                theta[..., k], self._offset(k, self.r0[k + 1], q)
            )
        M = self.n_macro
        div = joints[..., M - 1, :] + rot2(theta[..., M - 1], self._offset(M - 1, self.div0, q))
        tip = joints[..., K - 1, :] + rot2(theta[..., K - 1], self._offset(K - 1, self.tip0, q))
        return PlanarPoints(joints=joints, division=div, tip=tip, theta=theta)

    def tip_jacobian(self, q: ArrayLike, pts: PlanarPoints | None = None) -> np.ndarray:
        """d tip / d q, shape (..., 2, K).

        Args:
            q: joint vectors, shape (..., K), rad or m.
            pts: :meth:`points` of ``q`` when already computed (then ``q`` is not read).

        Returns:
            The tip Jacobians (eq. 2), shape (..., 2, K), m/rad (or m/m).
        """
        pts = pts or self.points(q)
        rel = pts.tip[..., None, :] - pts.joints  # (..., K, 2)
        cols = self.signs[:, None] * _perp(rel)
        if self.prismatic.any():
            dirs = rot2(pts.theta, np.broadcast_to(self.d0, rel.shape))
            cols = np.where(self.prismatic[:, None], dirs, cols)
        return np.swapaxes(cols, -1, -2)

    def deflection_jacobian(self, q: ArrayLike, pts: PlanarPoints | None = None) -> np.ndarray:
        """d tip / d [eps; alpha] at zero deflection, shape (..., 2, 2F).

        Args:
            q: joint vectors, shape (..., K), rad or m.
            pts: :meth:`points` of ``q`` when already computed (then ``q`` is not read).

        Returns:
            Shape (..., 2, 2F): eps columns (the link normals, m/m) then alpha columns
            (m/rad), as :meth:`mmm.Arm.deflection_jacobian` (docs/design.md, "Deflection
            coordinates").
        """
        pts = pts or self.points(q)
        k = self.flex_joint
        th = pts.theta[..., k]  # (..., F)
        n = rot2(th, np.broadcast_to(self.flex_n0, (*th.shape, 2)))
        r_tip = pts.joints[..., k + 1, :]
        a = self.flex_sigma[:, None] * _perp(pts.tip[..., None, :] - r_tip)
        return np.swapaxes(np.concatenate([n, a], axis=-2), -1, -2)

    def tip(self, q: ArrayLike) -> np.ndarray:
        """Tip positions (..., 2) m.

        Args:
            q: joint vectors, shape (..., K), rad or m.

        Returns:
            Shape (..., 2), m.
        """
        return self.points(q).tip

    def division_point(self, q: ArrayLike) -> np.ndarray:
        """Division points (..., 2) m.

        Args:
            q: joint vectors, shape (..., K), rad or m.

        Returns:
            Division points ``p_M`` (eq. 14), shape (..., 2), m.
        """
        return self.points(q).division

    def compensability(self, q: ArrayLike, pts: PlanarPoints | None = None) -> np.ndarray:
        """``Ic`` of eq. (32) for a batch of configurations, shape (...); 0 where the micro
        Jacobian is singular (:func:`~mmm.kinematics.compensability.compensability_from_jacobians`).

        Args:
            q: joint vectors, shape (..., K), rad or m.
            pts: :meth:`points` of ``q`` when already computed.

        Returns:
            ``Ic``, shape (...), 1 / (normalised micro motion)^2.
        """
        q = np.asarray(q, dtype=float)
        pts = pts or self.points(q)
        Jm = self.tip_jacobian(q, pts)[..., self.n_macro :]
        Jd = self.deflection_jacobian(q, pts)
        w = np.concatenate([self.eps_weight, self.alpha_weight])
        return compensability_from_jacobians(Jm, Jd, self.costs, w)
