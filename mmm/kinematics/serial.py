"""Batched rigid kinematics of any serial chain, and the interface shared with planar chains.

:class:`SerialChain` walks an :class:`~mmm.Arm`'s base-to-tip chain joint by joint with
Rodrigues' formula, for joint vectors of shape ``(..., n_joints)`` (a whole GA population at
once).  It is exact rigid kinematics of the Pinocchio model (the tests compare it with
``pinocchio.framesForwardKinematics`` and frame Jacobians).  :class:`BatchKinematics` is the
interface it shares with :class:`~mmm.kinematics.planar.PlanarChain`; get an arm's chain from
:attr:`mmm.Arm.serial_chain` or :attr:`mmm.Arm.batch` (cached).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InternalError
from .compensability import compensability_from_jacobians

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["BatchKinematics", "ChainPoints", "SerialChain"]


class BatchKinematics(Protocol):
    """Batched kinematics of an arm: every method takes joint vectors ``q`` (..., n_joints)
    (rad, or m for prismatic joints) and broadcasts over the leading axes."""

    @property
    def n_joints(self) -> int:
        """Number of joint coordinates."""
        ...

    def tip(self, q: ArrayLike) -> np.ndarray:
        """Tip positions (..., task_dim), m.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            Tip positions in task coordinates, shape (..., task_dim), m.
        """
        ...

    def division_point(self, q: ArrayLike) -> np.ndarray:
        """Division points (..., task_dim), m.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            Division points ``p_M`` (eq. 14) in task coordinates, shape (..., task_dim), m.
        """
        ...

    def tip_jacobian(self, q: ArrayLike) -> np.ndarray:
        """d tip / d q, (..., task_dim, n_joints).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            The tip Jacobians (eq. 2), shape (..., task_dim, n_joints), m/rad (or m/m).
        """
        ...

    def deflection_jacobian(self, q: ArrayLike) -> np.ndarray:
        """d tip / d [eps; alpha] at zero deflection, (..., task_dim, n_deflection).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            The first-order tip error per unit deflection (:meth:`mmm.Arm.deflection_jacobian`,
            conventions of docs/design.md, "Deflection coordinates"), shape
            (..., task_dim, n_deflection), m/m and m/rad.
        """
        ...

    def compensability(self, q: ArrayLike) -> np.ndarray:
        """``Ic`` of eq. (32), (...).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            ``Ic``, shape (...), 1 / (normalised micro motion)^2; 0 where the micro Jacobian
            is singular.
        """
        ...


def _mv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R @ v`` for stacked 3x3 ``R`` (..., 3, 3) and one 3-vector ``v`` (elementwise: about
    3x faster than numpy's stacked matmul)."""
    return R[..., 0] * v[0] + R[..., 1] * v[1] + R[..., 2] * v[2]


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class ChainPoints:
    """Batched forward kinematics: joint origins (..., K, 3) m, joint axes in the world (..., K, 3),
    division point and tip (..., 3) m, world positions (not task coordinates)."""

    origins: np.ndarray
    axes: np.ndarray
    division: np.ndarray
    tip: np.ndarray


class SerialChain:
    """Batched rigid kinematics of an :class:`~mmm.Arm`'s base-to-tip chain (any arm).

    ``oMi_k = oMi_(k-1) * X_k * exp(axis_k q_k)`` with ``X_k`` Pinocchio's joint placement (fixed
    joints are already merged into it) and Rodrigues' formula for the joint motion.

    Args:
        arm: the arm whose chain to walk.

    Raises:
        InternalError: the chain, division frame or tip frame is not where :class:`mmm.Arm`
            guarantees it (a bug of mmm).
    """

    def __init__(self, arm: Arm) -> None:
        model = arm.model
        ids = [j.joint_id for j in arm.joints]
        for k, jid in enumerate(ids):
            parent = model.parents[jid]
            if parent != (ids[k - 1] if k else 0):
                raise InternalError(
                    f"joint {model.names[jid]!r}: its parent {model.names[parent]!r} is not the "
                    "previous joint of the chain"
                )
        self.arm = arm
        self.n_joints = len(ids)
        self.n_macro = arm.n_macro
        self.prismatic = np.array([j.kind == "prismatic" for j in arm.joints])
        self.axis = np.array([j.axis_local for j in arm.joints])
        R0 = np.array([model.jointPlacements[j].rotation for j in ids])
        self.p0 = np.array([model.jointPlacements[j].translation for j in ids])
        K = np.array([_skew(a) for a in self.axis])
        self.R0 = R0
        self.R0K = R0 @ K
        self.R0K2 = R0 @ K @ K
        self.R0axis = np.einsum("kij,kj->ki", R0, self.axis)
        div = model.frames[arm.division_frame_id]
        tip = model.frames[arm.tip_frame_id]
        self.div_joint = ids.index(div.parentJoint)
        if self.div_joint != arm.n_macro - 1:
            raise InternalError("the division frame is not on the last macro joint's body")
        self.div_offset = div.placement.translation.copy()
        self.tip_offset = tip.placement.translation.copy()
        if ids.index(tip.parentJoint) != self.n_joints - 1:
            raise InternalError("the tip frame is not on the last joint of the chain")
        self.plane = arm.plane
        self.task_dim = arm.task_dim

    def _rotate(self, R: np.ndarray, k: int, qk: np.ndarray) -> np.ndarray:
        """``R @ X_k.rotation @ exp(axis_k q_k)`` for stacked ``R`` (..., 3, 3) and angles
        ``q_k`` (...) rad, Rodrigues' formula as three products of the rows of ``R`` with a
        constant 3x3 (one matrix product each, not one per row)."""
        shape = np.broadcast_shapes(R.shape, (*qk.shape, 3, 3))
        rows = np.broadcast_to(R, shape).reshape(-1, 3)
        out = (rows @ self.R0[k]).reshape(shape)
        s = np.sin(qk)[..., None, None]
        c = 1.0 - np.cos(qk)[..., None, None]
        out += s * (rows @ self.R0K[k]).reshape(shape)
        out += c * (rows @ self.R0K2[k]).reshape(shape)
        return out

    def _walk(
        self,
        q: np.ndarray,
        k0: int,
        k1: int,
        R: np.ndarray,
        o: np.ndarray,
        rotations: list[np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Joints ``k0..k1-1`` from the frame (R, o) of joint ``k0 - 1``: their world origins and
        axes (..., k1 - k0, 3) and the frame of joint ``k1 - 1`` (``rotations``: a list that
        collects each joint's world rotation)."""
        origins, axes = [], []
        for k in range(k0, k1):
            o = o + _mv(R, self.p0[k])
            if self.prismatic[k]:
                R = R @ self.R0[k]
                a = _mv(R, self.axis[k])
                o = o + a * q[..., k, None]
            else:
                a = _mv(R, self.R0axis[k])
                R = self._rotate(R, k, q[..., k])
            origins.append(o)
            axes.append(a)
            if rotations is not None:
                rotations.append(R)
        return np.stack(origins, axis=-2), np.stack(axes, axis=-2), R, o

    def points(self, q: ArrayLike) -> ChainPoints:
        """World joint origins, axes, division point and tip for ``q`` of shape (..., nq).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            The :class:`ChainPoints` (world coordinates, m).
        """
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        R0 = np.broadcast_to(np.eye(3), (*batch, 3, 3))
        o0 = np.zeros((*batch, 3))
        M = self.div_joint + 1
        om, am, R, o = self._walk(q, 0, M, R0, o0)
        div = o + R @ self.div_offset
        ou, au, R, o = self._walk(q, M, self.n_joints, R, o)
        tip = o + R @ self.tip_offset
        origins = np.concatenate([om, ou], axis=-2)
        axes = np.concatenate([am, au], axis=-2)
        return ChainPoints(origins=origins, axes=axes, division=div, tip=tip)

    def base(self, q: ArrayLike, which: str) -> tuple[np.ndarray, np.ndarray]:
        """Frame (R, o) from which sub-arm ``which`` starts (identity for the macro).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.
            which: ``"macro"`` or ``"micro"`` (any other value is taken as the macro).

        Returns:
            ``(R, o)``: rotation (..., 3, 3) and origin (..., 3), m, in the world: identity and
            zero for the macro, the last macro joint's frame for the micro.
        """
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        R = np.broadcast_to(np.eye(3), (*batch, 3, 3))
        o = np.zeros((*batch, 3))
        if which == "micro":
            _, _, R, o = self._walk(q, 0, self.div_joint + 1, R, o)
        return R, o

    def end_and_jacobian(
        self, q: np.ndarray, which: str, base: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Task position of the sub-arm's end and its Jacobian w.r.t. the sub-arm's joints,
        (..., d) and (..., d, n), from the sub-arm's base frame (see :meth:`base`).

        Args:
            q: joint vectors, float array of shape (..., n_joints), rad or m (only the
                sub-arm's entries are read).
            which: ``"macro"`` (end: the division point) or ``"micro"`` (end: the tip).
            base: the sub-arm's base frame ``(R, o)`` from :meth:`base`, shapes (..., 3, 3)
                and (..., 3).

        Returns:
            ``(end, J)``: the end in task coordinates, shape (..., task_dim), m, and its
            Jacobian w.r.t. the sub-arm's joints, shape (..., task_dim, n_sub), m/rad.
        """
        R, o = base
        if which == "macro":
            org, ax, R, o = self._walk(q, 0, self.div_joint + 1, R, o)
            end = o + R @ self.div_offset
            pris = self.prismatic[: self.div_joint + 1]
        else:
            org, ax, R, o = self._walk(q, self.div_joint + 1, self.n_joints, R, o)
            end = o + R @ self.tip_offset
            pris = self.prismatic[self.div_joint + 1 :]
        cols = np.cross(ax, end[..., None, :] - org)
        if pris.any():
            cols = np.where(pris[:, None], ax, cols)
        J = np.swapaxes(cols, -1, -2)
        if self.plane is not None:
            return end @ self.plane, np.swapaxes(self.plane, 0, 1) @ J
        return end, J

    def to_task(self, x: np.ndarray) -> np.ndarray:
        """Task coordinates of world points (plane coordinates for planar arms).

        Args:
            x: world points, shape (..., 3), m.

        Returns:
            Shape (..., task_dim), m (``x`` itself for spatial arms).
        """
        return x @ self.plane if self.plane is not None else x

    def sub_jacobian(self, pts: ChainPoints, which: str) -> np.ndarray:
        """Task Jacobian of the sub-arm's end (division point for ``"macro"``, tip for
        ``"micro"``) w.r.t. its own joints, shape (..., task_dim, n_sub).

        Args:
            pts: forward kinematics from :meth:`points`.
            which: ``"macro"`` or ``"micro"`` (any other value is taken as the micro).

        Returns:
            The Jacobian, shape (..., task_dim, n_sub), m/rad (or m/m for prismatic joints).
        """
        idx = self.arm.macro_idx if which == "macro" else self.arm.micro_idx
        end = pts.division if which == "macro" else pts.tip
        a = pts.axes[..., idx, :]
        rel = end[..., None, :] - pts.origins[..., idx, :]
        cols = np.where(self.prismatic[idx][:, None], a, np.cross(a, rel))
        J = np.swapaxes(cols, -1, -2)
        return np.swapaxes(self.plane, 0, 1) @ J if self.plane is not None else J

    def sub_end(self, pts: ChainPoints, which: str) -> np.ndarray:
        """The sub-arm's end in task coordinates: division point (``"macro"``) or tip.

        Args:
            pts: forward kinematics from :meth:`points`.
            which: ``"macro"`` or ``"micro"`` (any other value is taken as the micro).

        Returns:
            Shape (..., task_dim), m.
        """
        return self.to_task(pts.division if which == "macro" else pts.tip)

    def tip(self, q: ArrayLike) -> np.ndarray:
        """Tip positions in task coordinates (..., task_dim), m.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            Shape (..., task_dim), m.
        """
        return self.to_task(self.points(q).tip)

    def division_point(self, q: ArrayLike) -> np.ndarray:
        """Division points in task coordinates (..., task_dim), m.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            Division points ``p_M`` (eq. 14), shape (..., task_dim), m.
        """
        return self.to_task(self.points(q).division)

    def tip_jacobian(self, q: ArrayLike, pts: ChainPoints | None = None) -> np.ndarray:
        """d tip / d q in task coordinates, shape (..., task_dim, n_joints).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.
            pts: :meth:`points` of ``q`` when already computed (then ``q`` is not read).

        Returns:
            The tip Jacobians (eq. 2), shape (..., task_dim, n_joints), m/rad (or m/m).
        """
        pts = pts or self.points(q)
        cols = np.cross(pts.axes, pts.tip[..., None, :] - pts.origins)
        if self.prismatic.any():
            cols = np.where(self.prismatic[:, None], pts.axes, cols)
        J = np.swapaxes(cols, -1, -2)
        return np.swapaxes(self.plane, 0, 1) @ J if self.plane is not None else J

    def deflection_jacobian(self, q: ArrayLike) -> np.ndarray:
        """d tip / d [eps; alpha] at zero deflection in task coordinates, shape
        (..., task_dim, n_deflection): :meth:`mmm.Arm.deflection_jacobian`, batched.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            Shape (..., task_dim, n_deflection): eps columns (m/m) then alpha columns (m/rad),
            conventions of docs/design.md, "Deflection coordinates".
        """
        return self._tip_and_deflection_jacobians(q)[1]

    def beam_frames(
        self, rotations: list[np.ndarray], origins: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """World frames of the flexible links' beams, one ``(R_B, o_B)`` per flexible link.

        Args:
            rotations: world rotations (..., 3, 3) of the chain's joints, base first (at least
                through the last flexible link's joint; :meth:`_walk` collects them).
            origins: world joint origins (..., K, 3), m, the same joints.

        Returns:
            Per flexible link (the arm's order): the beam rotation (..., 3, 3) (columns u, n1,
            n2) and the beam's tip point (..., 3), m.
        """
        out = []
        for f in self.arm.flexible:
            kk = f.macro_index
            R = rotations[kk]
            out.append((R @ f.beam_rotation, origins[..., kk, :] + R @ f.tip_point))
        return out

    def deflection_columns(
        self, beams: list[tuple[np.ndarray, np.ndarray]], tip: np.ndarray
    ) -> np.ndarray:
        """World tip error per unit deflection, (..., 3, n_deflection): eps columns (m/m) then
        alpha columns (m/rad), conventions of docs/design.md, "Deflection coordinates".

        Args:
            beams: :meth:`beam_frames` (broadcastable against ``tip``).
            tip: world tip positions (..., 3), m.

        Returns:
            The columns, shape (..., 3, 2 * n_flexible * planes_per_link).
        """
        nf, k = len(beams), self.arm.planes_per_link
        cols = np.empty((*tip.shape[:-1], 3, 2 * nf * k))
        for i, (RB, oB) in enumerate(beams):
            r = tip - oB
            for plane in range(k):
                c = i * k + plane
                cols[..., c] = RB[..., :, 1 + plane]
                axis = RB[..., :, 2] if plane == 0 else -RB[..., :, 1]
                cols[..., nf * k + c] = np.cross(axis, r)
        return cols

    def _tip_and_deflection_jacobians(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`tip_jacobian`, :meth:`deflection_jacobian`) from one walk of the chain."""
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        rots: list[np.ndarray] = []
        R = np.broadcast_to(np.eye(3), (*batch, 3, 3))
        o = np.zeros((*batch, 3))
        org, axes, R, o = self._walk(q, 0, self.n_joints, R, o, rotations=rots)
        tip = o + R @ self.tip_offset
        tcols = np.cross(axes, tip[..., None, :] - org)
        if self.prismatic.any():
            tcols = np.where(self.prismatic[:, None], axes, tcols)
        Jtip = np.swapaxes(tcols, -1, -2)
        cols = self.deflection_columns(self.beam_frames(rots, org), tip)
        if self.plane is not None:
            Pt = np.swapaxes(self.plane, 0, 1)
            return Pt @ Jtip, Pt @ cols
        return Jtip, cols

    def compensability(self, q: ArrayLike) -> np.ndarray:
        """Batched :meth:`mmm.Arm.compensability` (eq. 32) for ``q`` (..., n_joints); 0 where
        the micro Jacobian is singular, ``inf`` for an arm without flexible links.

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.

        Returns:
            ``Ic``, shape (...), 1 / (normalised micro motion)^2.
        """
        arm = self.arm
        q = np.asarray(q, dtype=float)
        if not arm.flexible:
            return np.full(q.shape[:-1], np.inf)
        Jtip, Jdef = self._tip_and_deflection_jacobians(q)
        return compensability_from_jacobians(
            Jtip[..., arm.micro_idx], Jdef, arm.costs[arm.micro_idx], arm.deflection_scale()
        )
