"""The :class:`Arm`: a Pinocchio model plus the macro/micro partition and its flexible links.

mmm's joint vector ``q`` holds one coordinate per actuated joint of the base-to-tip chain, macro
joints first (radians for revolute and continuous joints, metres for prismatic ones), whatever
Pinocchio's configuration vector looks like (a URDF ``continuous`` joint has two entries there,
cos and sin).  :meth:`Arm.to_pin` and :meth:`Arm.from_pin` convert at the boundary.

Deflection coordinates (docs/design.md, "Deflection coordinates"): flexible link ``i`` has a
*beam frame* ``B_i`` at its tip (the origin of the next chain joint), with axes ``u`` (from the
link's joint to that tip), ``n1 = a x u`` (``a``: the link joint's axis) and ``n2 = u x n1``.
Each bending plane ``k`` has a tip displacement ``eps_k`` (m) along ``n_k`` and a tip slope
``alpha_k`` (rad), the rotation of the tip frame relative to the undeformed link axis, positive
in the sense that goes with ``+eps_k``: about ``n2`` for plane 1, about ``-n1`` for plane 2.
Everything outboard of the tip is carried by that small displacement and rotation.  A planar
arm has one bending plane per link (the plane of motion): ``eps`` and ``alpha`` are vectors with
one entry per flexible link.  A spatial arm has two: ``eps`` and ``alpha`` have shape
``(n_flexible, 2)``.  Torsion and axial stretch are not modelled.

This Pinocchio-backed class is the reference implementation of every kinematic quantity; the
batched chains (:attr:`Arm.planar_chain`, :attr:`Arm.serial_chain`) are tested against it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..description.model import ArmDescription, FlexibleLink, JointInfo
from ..errors import ArmMismatchError, InputError, InternalError, SingularityWarning
from ..linalg import checked_array, damped_newton, damped_pinv, wrap_angle
from .compensability import compensability_from_jacobians
from .configuration import configuration_map
from .fingerprint import fingerprint
from .planar import PlanarChain
from .reach import Reach, ReachGeometry, Workspace, reach, reach_geometry, workspace
from .serial import BatchKinematics, SerialChain
from .split_ik import IKSolution, split_ik
from .two_link import TwoLink, two_link_models

__all__ = ["Arm", "Compensation", "Jacobians", "NewtonMicro"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Jacobians:
    """Task-space Jacobians at one configuration (eq. 2), from Pinocchio frame Jacobians.

    Attributes:
        tip_macro: d tip / d q_macro, shape (task_dim, n_macro), m/rad.
        tip_micro: d tip / d q_micro, shape (task_dim, n_micro), m/rad.
        division_macro: d p_M / d q_macro, shape (task_dim, n_macro), m/rad.
    """

    tip_macro: np.ndarray
    tip_micro: np.ndarray
    division_macro: np.ndarray


@dataclass(frozen=True)
class Compensation:
    """Result of :meth:`Arm.compensate`.

    Attributes:
        q: the corrected joint vector (only micro entries differ from the input), rad.
        delta_micro: the micro correction, rad.
        error_before: tip error of the deflected arm before the correction, m.
        residual: tip error after it, m.
        iterations: steps taken.
        damped: whether a damped inverse was used (micro Jacobian near singular).
        sigma_min: smallest singular value of the micro Jacobian seen, m/rad.
    """

    q: np.ndarray
    delta_micro: np.ndarray
    error_before: float
    residual: float
    iterations: int
    damped: bool
    sigma_min: float


@dataclass(frozen=True)
class NewtonMicro:
    """Result of :meth:`Arm.newton_micro`.

    Attributes:
        q: the joint vector after the steps (only micro entries changed), rad.
        residual: the deflected tip's distance to the target, m.
        steps: Newton steps taken.
        damped: whether a damped inverse was used.
        sigma_min: smallest micro singular value seen, m/rad (``inf`` without a step).
    """

    q: np.ndarray
    residual: float
    steps: int
    damped: bool
    sigma_min: float


class Arm:
    """A macro-micro arm: Pinocchio ``model``/``data`` and the mmm partition.

    Build one with :func:`mmm.load` or :func:`mmm.compose`.

    Attributes:
        model, data: the Pinocchio model of the arm and its data.
        description: the :class:`~mmm.description.ArmDescription` it was built from.
        n_joints: number of joint coordinates of mmm's ``q`` (``model.nq`` may be larger).
        macro_idx, micro_idx: indices of the macro / micro joints in ``q``.
        joints: one :class:`~mmm.description.JointInfo` per coordinate.
        flexible: one :class:`~mmm.description.FlexibleLink` per flexible link, macro order.
        division_frame, tip_frame: frame names; division_frame_id, tip_frame_id: their ids.
        task_dim: 2 for planar arms, 3 otherwise; plane: 3x2 basis of the plane of motion
            (``None`` for spatial arms); normal: its unit normal.
        lower, upper: joint limits (rad or m, +-inf when unbounded); costs: eq. (30) joint
            costs; weights: eq. (33) joint weights.

    Args:
        description: the resolved description (:func:`mmm.description.describe`).
    """

    def __init__(self, description: ArmDescription) -> None:
        d = description
        model = d.model
        self.description = d
        self.model = model
        self.data = model.createData()
        self.joints: tuple[JointInfo, ...] = tuple(d.chain)
        self.n_joints = len(d.chain)
        self.macro_idx = np.arange(d.n_macro)
        self.micro_idx = np.arange(d.n_macro, self.n_joints)
        self.division_frame = d.division_frame
        self.tip_frame = d.tip_frame
        self.flexible: tuple[FlexibleLink, ...] = tuple(d.flexible)
        self.plane = d.plane
        self.normal = d.normal
        self.task_dim = 2 if d.plane is not None else 3
        #: ``"position"`` or ``"pose"`` (``<mmm:arm task>``; the 6-D pose task: docs/pose.md,
        #: :mod:`mmm.kinematics.pose`)
        self.task = d.task
        self.planes_per_link = 1 if d.plane is not None else 2
        self.urdf_xml = d.urdf_xml
        self.urdf_path = d.urdf_path
        self.package_dirs = tuple(d.package_dirs)
        self.division_frame_id = int(model.getFrameId(d.division_frame))
        self.tip_frame_id = int(model.getFrameId(d.tip_frame))
        self._idx_v = np.array([j.idx_v for j in d.chain], dtype=int)
        self.lower = np.array([j.lower for j in d.chain])
        self.upper = np.array([j.upper for j in d.chain])
        self.costs = np.array([j.cost for j in d.chain])
        self.weights = np.array([j.weight for j in d.chain])
        #: declared motor rotor inertias (``<mmm:joint rotor_inertia=...>``), kg m^2 per chain
        #: joint, ``nan`` where the description gives none
        self.declared_rotor_inertia = np.array(
            [np.nan if j.rotor_inertia is None else j.rotor_inertia for j in d.chain]
        )
        self._wrapped = np.array([j.kind == "continuous" for j in d.chain])
        # Deflected-kinematics model: a copy whose tip placements are displaced per call.
        self._dmodel = pin.Model(model)
        self._ddata = self._dmodel.createData()
        self._tip_children = self._find_tip_children()
        self._q_neutral_pin = pin.neutral(model)

    # ------------------------------------------------------------------ cached geometry
    @cached_property
    def planar_chain(self) -> PlanarChain | None:
        """Batched closed-form kinematics of a planar arm (``None`` for spatial arms)."""
        return PlanarChain.from_arm(self) if self.plane is not None else None

    @cached_property
    def serial_chain(self) -> SerialChain:
        """Batched kinematics of the chain, for any arm."""
        return SerialChain(self)

    @property
    def batch(self) -> BatchKinematics:
        """The batched kinematics to use: :attr:`planar_chain` for planar arms, else
        :attr:`serial_chain`."""
        return self.planar_chain if self.planar_chain is not None else self.serial_chain

    @cached_property
    def two_link(self) -> tuple[TwoLink | None, TwoLink | None]:
        """Closed-form models of (macro, micro), each ``None`` where not a planar 2R arm."""
        return two_link_models(self)

    @cached_property
    def reach_geometry(self) -> ReachGeometry:
        """Macro base and reach radii as the planner uses them (:func:`reach_geometry`)."""
        return reach_geometry(self)

    def reach(self) -> Reach:
        """Reach annuli of the sub-arms (eqs. 19-20), see :func:`mmm.kinematics.reach`.

        Returns:
            The :class:`~mmm.kinematics.Reach` (radii in m), computed once.
        """
        return self._reach

    @cached_property
    def _reach(self) -> Reach:
        return reach(self)

    def workspace(self) -> Workspace:
        """The tip's reachable set (the sub-arms' reach combined).

        Returns:
            The :class:`~mmm.kinematics.Workspace`: an annulus (shell) about the macro base, m.
        """
        return workspace(self)

    # ------------------------------------------------------------------ naming / conversion
    @property
    def name(self) -> str:
        """The model's name (the URDF's ``<robot name>``)."""
        return self.model.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the chain joints, macro first."""
        return tuple(j.name for j in self.joints)

    @property
    def n_macro(self) -> int:
        """Number of macro joints."""
        return len(self.macro_idx)

    @property
    def n_micro(self) -> int:
        """Number of micro joints."""
        return len(self.micro_idx)

    @property
    def n_deflection(self) -> int:
        """Length of the deflection vector ``[eps; alpha]`` (2 * planes * n_flexible)."""
        return 2 * self.planes_per_link * len(self.flexible)

    @cached_property
    def hash(self) -> str:
        """Canonical fingerprint of the arm (SHA-256 hex over the parsed model: joint placements,
        axes, limits, inertias, frames and annotations; :mod:`mmm.kinematics.fingerprint`):
        identifies the arm in saved plans and simulations."""
        return fingerprint(self.description)

    def check_hash(self, arm_hash: str | None, what: str = "plan") -> None:
        """Raise :class:`~mmm.errors.ArmMismatchError` unless ``arm_hash`` is this arm's.

        Args:
            arm_hash: the :attr:`hash` recorded in a plan, simulation or model.
            what: what it was recorded in (for the message).

        Raises:
            ArmMismatchError: ``arm_hash`` is not this arm's :attr:`hash`.
        """
        if arm_hash != self.hash:
            raise ArmMismatchError(
                f"the {what} was made for another arm (hash {str(arm_hash)[:12]}...) than arm "
                f"{self.name!r} (hash {self.hash[:12]}...); make the {what} again for this arm"
            )

    def __repr__(self) -> str:
        flex = ", ".join(f.link for f in self.flexible) or "none"
        return (
            f"Arm({self.name!r}: macro {list(self.joint_names[: self.n_macro])}, "
            f"micro {list(self.joint_names[self.n_macro :])}, task_dim={self.task_dim}, "
            f"flexible=[{flex}])"
        )

    def check_q(self, q: ArrayLike, name: str = "q") -> np.ndarray:
        """``q`` as a float array of shape (n_joints,), or a clear :class:`InputError`.

        Args:
            q: joint vector, one coordinate per chain joint (rad, m for prismatic joints).
            name: the argument's name, for the message.

        Returns:
            ``q`` as a float array of shape (n_joints,).

        Raises:
            InputError: another shape, or NaN or inf entries.
        """
        what = f": one coordinate per joint {list(self.joint_names)}"
        return checked_array(q, (self.n_joints,), name, what, InputError)

    def to_pin(self, q: ArrayLike) -> np.ndarray:
        """Pinocchio configuration for mmm's ``q`` (other joints at neutral).

        Args:
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            Pinocchio's configuration vector, shape (model.nq,) (cos, sin for continuous
            joints).

        Raises:
            InputError: ``q`` is malformed (:meth:`check_q`).
        """
        q = self.check_q(q)
        qp = self._q_neutral_pin.copy()
        for j, val in zip(self.joints, q, strict=True):
            if j.kind == "continuous":
                qp[j.idx_q] = np.cos(val)
                qp[j.idx_q + 1] = np.sin(val)
            else:
                qp[j.idx_q] = val
        return qp

    def from_pin(self, q_pin: ArrayLike) -> np.ndarray:
        """mmm's ``q`` (one coordinate per chain joint) from a Pinocchio configuration.

        Args:
            q_pin: Pinocchio configuration vector, shape (model.nq,).

        Returns:
            ``q``, shape (n_joints,), rad or m (continuous joints: ``atan2(sin, cos)``).

        Raises:
            InputError: ``q_pin`` has another shape.
        """
        q_pin = np.asarray(q_pin, dtype=float)
        if q_pin.shape != (self.model.nq,):
            raise InputError(f"q_pin has shape {q_pin.shape}; expected ({self.model.nq},)")
        out = np.empty(self.n_joints)
        for k, j in enumerate(self.joints):
            if j.kind == "continuous":
                out[k] = np.arctan2(q_pin[j.idx_q + 1], q_pin[j.idx_q])
            else:
                out[k] = q_pin[j.idx_q]
        return out

    def neutral(self) -> np.ndarray:
        """All joint coordinates zero.

        Returns:
            Zeros, shape (n_joints,).
        """
        return np.zeros(self.n_joints)

    def to_task(self, p_world: ArrayLike) -> np.ndarray:
        """Task coordinates of a world point (plane coordinates for planar arms).

        Args:
            p_world: world points, shape (..., 3), m.

        Returns:
            Task coordinates, shape (..., task_dim), m (a copy for spatial arms).
        """
        p_world = np.asarray(p_world, dtype=float)
        return p_world @ self.plane if self.plane is not None else p_world.copy()

    def from_task(self, p_task: ArrayLike, offset: float = 0.0) -> np.ndarray:
        """World point of task coordinates (``offset`` m along the plane normal, planar arms).

        Args:
            p_task: a task-space point, shape (task_dim,), m.
            offset: planar arms: distance along the plane normal, m (ignored for spatial
                arms).

        Returns:
            The world point, shape (3,), m (a copy for spatial arms).
        """
        p_task = np.asarray(p_task, dtype=float)
        if self.plane is None:
            return p_task.copy()
        if self.normal is None:
            raise InternalError(f"planar arm {self.name!r} has a plane but no plane normal")
        return self.plane @ p_task + offset * self.normal

    def check_point(self, p: ArrayLike, name: str = "p") -> np.ndarray:
        """``p`` as a task-space point (task_dim,), or a clear :class:`InputError`.

        Args:
            p: a task-space point, m.
            name: the argument's name, for the message.

        Returns:
            ``p`` as a float array of shape (task_dim,).

        Raises:
            InputError: another shape, or NaN or inf entries.
        """
        what = f" (task space of {'a planar' if self.task_dim == 2 else 'a spatial'} arm)"
        return checked_array(p, (self.task_dim,), name, what, InputError)

    # ------------------------------------------------------------------ deflection vectors
    def stack_deflection(
        self, eps: ArrayLike | None = None, alpha: ArrayLike | None = None
    ) -> np.ndarray:
        """Stack ``eps`` and ``alpha`` into ``delta = [eps; alpha]`` (eq. 26), validated.

        Conventions of the deflection coordinates: docs/design.md, "Deflection coordinates"
        (and the module docstring).

        Args:
            eps: tip displacements, m: shape (n_flexible,) for planar arms, (n_flexible, 2)
                for spatial ones (columns: bending planes 1 and 2; a flat (2 n_flexible,) is
                accepted too); ``None`` means zero.
            alpha: tip slopes, rad, same shape.

        Returns:
            ``delta``, shape (n_deflection,): all ``eps`` entries, then all ``alpha`` entries
            (link by link, plane 1 before plane 2).

        Raises:
            InputError: a wrong shape, or NaN or inf entries.
        """
        nf, k = len(self.flexible), self.planes_per_link
        shape = (nf,) if k == 1 else (nf, k)
        parts = []
        for name, val in (("eps", eps), ("alpha", alpha)):
            if val is None:
                parts.append(np.zeros(nf * k))
                continue
            arr = np.asarray(val, dtype=float)
            if arr.shape != shape and not (k > 1 and arr.shape == (nf * k,)):
                links = [f.link for f in self.flexible]
                raise InputError(
                    f"{name} has shape {arr.shape}; expected {shape}: "
                    f"{'one value' if k == 1 else 'one row of 2 bending planes'} per flexible "
                    f"link {links}"
                )
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{name} = {arr.tolist()} contains NaN or inf")
            parts.append(arr.reshape(-1))
        return np.concatenate(parts)

    def split_deflection(self, delta: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`stack_deflection`: ``(eps, alpha)`` of ``delta``.

        Args:
            delta: ``[eps; alpha]``, n_deflection entries (any shape, read flat).

        Returns:
            ``(eps, alpha)`` (m, rad), each of shape (n_flexible,) for planar arms and
            (n_flexible, 2) for spatial ones.
        """
        nf, k = len(self.flexible), self.planes_per_link
        delta = np.asarray(delta, dtype=float).reshape(-1)
        shape = (nf,) if k == 1 else (nf, k)
        return delta[: nf * k].reshape(shape), delta[nf * k :].reshape(shape)

    def _link_deflections(self, delta: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per flexible link: (translation, rotation vector) in its beam frame."""
        nf, k = len(self.flexible), self.planes_per_link
        eps = delta[: nf * k].reshape(nf, k)
        alpha = delta[nf * k :].reshape(nf, k)
        out = []
        for i in range(nf):
            v = np.zeros(3)
            w = np.zeros(3)
            v[1] = eps[i, 0]
            w[2] = alpha[i, 0]
            if k == 2:
                v[2] = eps[i, 1]
                w[1] = -alpha[i, 1]
            out.append((v, w))
        return out

    def _find_tip_children(self) -> list[list[int]]:
        """For each flexible link: frame ids (on the link body) located at its tip."""
        result = []
        for f in self.flexible:
            frames = []
            for fid, fr in enumerate(self.model.frames):
                if fr.parentJoint == f.joint_id and fr.type != pin.FrameType.JOINT:
                    if np.linalg.norm(fr.placement.translation - f.tip_point) < 1e-9:
                        frames.append(fid)
            result.append(frames)
        return result

    def _deflected_forward(self, q: ArrayLike, delta: np.ndarray) -> None:
        """Forward kinematics of the deflected arm in ``self._ddata``."""
        self._set_deflection(delta)
        pin.framesForwardKinematics(self._dmodel, self._ddata, self.to_pin(q))

    def _set_deflection(self, delta: np.ndarray) -> None:
        """Displace the tip placements of ``self._dmodel`` by the deflection ``delta``."""
        dm = self._dmodel
        for f, frames, (v, w) in zip(
            self.flexible, self._tip_children, self._link_deflections(delta), strict=True
        ):
            B = f.beam_frame
            X = B * pin.SE3(pin.exp3(w), v) * B.inverse()
            dm.jointPlacements[f.tip_joint_id] = X * self.model.jointPlacements[f.tip_joint_id]
            for fid in frames:
                dm.frames[fid].placement = X * self.model.frames[fid].placement

    def deflected_joint_placements(
        self, q: ArrayLike, eps: ArrayLike | None = None, alpha: ArrayLike | None = None
    ) -> list[pin.SE3]:
        """World placements of every joint of the model (``model.njoints`` entries, universe
        first) for the arm deflected by ``eps`` (m) / ``alpha`` (rad) at ``q``.

        Args:
            q: joint vector, shape (n_joints,), rad or m.
            eps: tip displacements, m (shapes of :meth:`stack_deflection`); ``None``: zero.
            alpha: tip slopes, rad; ``None``: zero.

        Returns:
            ``model.njoints`` ``pinocchio.SE3`` placements (copies), translations in m.

        Raises:
            InputError: malformed ``q``, ``eps`` or ``alpha``.
        """
        self._deflected_forward(q, self.stack_deflection(eps, alpha))
        return [pin.SE3(M) for M in self._ddata.oMi]

    # ------------------------------------------------------------------ kinematics
    def _forward(self, q: ArrayLike) -> None:
        pin.framesForwardKinematics(self.model, self.data, self.to_pin(q))

    def tip(
        self, q: ArrayLike, eps: ArrayLike | None = None, alpha: ArrayLike | None = None
    ) -> np.ndarray:
        """Tip position in task space (m), of the deflected arm when ``eps``/``alpha`` given.

        Args:
            q: joint vector, shape (n_joints,), rad or m.
            eps: tip displacements, m (shapes of :meth:`stack_deflection`); ``None``: zero.
            alpha: tip slopes, rad; ``None``: zero.

        Returns:
            The tip, shape (task_dim,), m.

        Raises:
            InputError: malformed ``q``, ``eps`` or ``alpha``.
        """
        return self._frame_position(self.tip_frame_id, q, eps, alpha)

    def division_point(
        self, q: ArrayLike, eps: ArrayLike | None = None, alpha: ArrayLike | None = None
    ) -> np.ndarray:
        """Division point ``p_M`` (the macro tip, eq. 14) in task space (m).

        Args:
            q: joint vector, shape (n_joints,), rad or m.
            eps: tip displacements, m (shapes of :meth:`stack_deflection`); ``None``: zero.
            alpha: tip slopes, rad; ``None``: zero.

        Returns:
            ``p_M``, shape (task_dim,), m (of the deflected arm when ``eps``/``alpha`` given).

        Raises:
            InputError: malformed ``q``, ``eps`` or ``alpha``.
        """
        return self._frame_position(self.division_frame_id, q, eps, alpha)

    def _frame_position(
        self, fid: int, q: ArrayLike, eps: ArrayLike | None, alpha: ArrayLike | None
    ) -> np.ndarray:
        if eps is None and alpha is None:
            self._forward(q)
            return self.to_task(self.data.oMf[fid].translation)
        delta = self.stack_deflection(eps, alpha)
        self._deflected_forward(q, delta)
        return self.to_task(self._ddata.oMf[fid].translation)

    def frame_position(self, frame: str, q: ArrayLike) -> np.ndarray:
        """World position (m) of any frame of the model at ``q``.

        Args:
            frame: a frame name of the Pinocchio model.
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            The frame's origin in the world, shape (3,), m.

        Raises:
            InputError: no frame of that name, or malformed ``q``.
        """
        if not self.model.existFrame(frame):
            raise InputError(
                f'Frame "{frame}" not in model; available: {[f.name for f in self.model.frames]}'
            )
        self._forward(q)
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()

    def _task_jacobian(
        self, model: pin.Model, data: pin.Data, fid: int, q_pin: np.ndarray
    ) -> np.ndarray:
        J = pin.computeFrameJacobian(model, data, q_pin, fid, _LWA)[:3, self._idx_v]
        return self.plane.T @ J if self.plane is not None else J

    def jacobians(self, q: ArrayLike) -> Jacobians:
        """Tip and division-point Jacobians (eq. 2) from Pinocchio frame Jacobians.

        Args:
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            The :class:`Jacobians` at ``q`` (task coordinates, m/rad).

        Raises:
            InputError: malformed ``q``.
        """
        qp = self.to_pin(q)
        Jt = self._task_jacobian(self.model, self.data, self.tip_frame_id, qp)
        Jd = self._task_jacobian(self.model, self.data, self.division_frame_id, qp)
        M = self.n_macro
        return Jacobians(tip_macro=Jt[:, :M], tip_micro=Jt[:, M:], division_macro=Jd[:, :M])

    def deflection_jacobian(self, q: ArrayLike) -> np.ndarray:
        """First-order tip error per unit deflection: d tip / d [eps; alpha] at zero deflection.

        Shape (task_dim, n_deflection).  For a planar arm column ``eps_i`` is the link normal
        ``n_i`` and column ``alpha_i`` is ``a x (p - r_i)`` (``r_i`` the tip of link i), the
        corrected form of eqs. (4)-(6) (docs/design.md, erratum of eq. 4 in "Where the paper is
        wrong or loose"; "Compensation").

        Args:
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            ``J_defl``, shape (task_dim, n_deflection): eps columns (m/m) then alpha columns
            (m/rad), in the order of :meth:`stack_deflection`.

        Raises:
            InputError: malformed ``q``.
        """
        self._forward(q)
        p = self.data.oMf[self.tip_frame_id].translation
        nf, k = len(self.flexible), self.planes_per_link
        J = np.zeros((3, 2 * nf * k))
        for i, f in enumerate(self.flexible):
            oB = self.data.oMi[f.joint_id] * f.beam_frame
            R, o = oB.rotation, oB.translation
            r = p - o
            for plane in range(k):
                col = i * k + plane
                J[:, col] = R[:, 1 + plane]
                axis = R[:, 2] if plane == 0 else -R[:, 1]
                J[:, nf * k + col] = np.cross(axis, r)
        return self.plane.T @ J if self.plane is not None else J

    def micro_deflection_map(self, q: ArrayLike) -> np.ndarray:
        """``J_delta`` of eq. (26), corrected: micro joint motion per unit deflection.

        ``dq_micro = -J_m^+ J_defl delta`` cancels the first-order tip error (eqs. 11 and 22
        with the sign of docs/design.md, "Compensation").  Shape (n_micro, n_deflection).

        Args:
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            ``J_delta = -J_m^+ J_defl``, shape (n_micro, n_deflection): rad/m (eps columns)
            and rad/rad (alpha columns).

        Raises:
            InputError: malformed ``q``.
        """
        Jm = self.jacobians(q).tip_micro
        return -np.linalg.pinv(Jm) @ self.deflection_jacobian(q)

    def deflection_scale(self) -> np.ndarray:
        """``T_delta^-1`` of eq. (28) as a vector: eps_max then alpha_max per deflection entry.

        Returns:
            Shape (n_deflection,): ``eps_max`` (m) then ``alpha_max`` (rad) of each link, once
            per bending plane, in the order of :meth:`stack_deflection`.
        """
        k = self.planes_per_link
        eps = np.repeat([f.eps_max for f in self.flexible], k)
        alpha = np.repeat([f.alpha_max for f in self.flexible], k)
        return np.concatenate([eps, alpha])

    def compensability(self, q: ArrayLike) -> float:
        """Compensability ``Ic = 1 / ||Jt Jt^T||_2`` (eq. 32), ``Jt = T_m J_delta T_delta^-1``.

        Larger is better: less (cost-weighted) micro motion per unit (normalised) deflection.
        Returns 0.0 when the micro Jacobian is rank deficient in the task space (an error along
        the singular direction cannot be compensated) and ``inf`` for an arm with no flexible
        link.  Units: 1 / (normalised micro motion)^2.  The one implementation is
        :func:`~mmm.kinematics.compensability.compensability_from_jacobians`.

        Args:
            q: joint vector, shape (n_joints,), rad or m.

        Returns:
            ``Ic`` at ``q``, 1 / (normalised micro motion)^2 (0.0 or ``inf`` as above).

        Raises:
            InputError: malformed ``q``.
        """
        if not self.flexible:
            return float("inf")
        Jm = self.jacobians(q).tip_micro
        ic = compensability_from_jacobians(
            Jm[None], self.deflection_jacobian(q)[None], self.costs[self.micro_idx],
            self.deflection_scale(),
        )  # fmt: skip
        return float(ic[0])

    def energy(self, q: ArrayLike, q_prev: ArrayLike, lam: float = 2.5) -> float:
        """Energy index ``Ie = lam * sum k_i (q_i - q_prev_i)^2`` (eq. 33).

        Differences of continuous joints are wrapped into (-pi, pi]; ``k_i`` are the joint
        weights.  Units: rad^2 (times lam).

        Args:
            q: joint vector, shape (n_joints,), rad or m.
            q_prev: the previous joint vector, shape (n_joints,).
            lam: the factor ``lambda`` of eq. (33).

        Returns:
            ``Ie``, rad^2 (m^2 for prismatic joints), times ``lam``.

        Raises:
            InputError: malformed ``q`` or ``q_prev``.
        """
        d = self.check_q(q) - self.check_q(q_prev, "q_prev")
        d = np.where(self._wrapped, wrap_angle(d), d)
        return float(lam * np.sum(self.weights * d**2))

    def joint_difference(self, q: ArrayLike, q_prev: ArrayLike) -> np.ndarray:
        """``q - q_prev`` with continuous joints wrapped into (-pi, pi] (broadcasts).

        Args:
            q: joint vectors, shape (..., n_joints), rad or m.
            q_prev: joint vectors, broadcastable against ``q``.

        Returns:
            The differences, broadcast shape (..., n_joints), rad or m.
        """
        d = np.asarray(q, dtype=float) - np.asarray(q_prev, dtype=float)
        return np.where(self._wrapped, wrap_angle(d), d)

    # ------------------------------------------------------------------ compensation
    def compensate(
        self,
        q: ArrayLike,
        eps: ArrayLike | None = None,
        alpha: ArrayLike | None = None,
        iterations: int = 1,
        tol: float = 1e-12,
        singular_threshold: float = 1e-3,
        micro_start: ArrayLike | None = None,
        warn: bool = True,
        target: ArrayLike | None = None,
    ) -> Compensation:
        """Correct the micro joints so that the deflected arm's tip returns to ``tip(q)``.

        Args:
            q: the planned joint vector (n_joints,), rad.
            eps, alpha: the measured deflection (see :meth:`stack_deflection`), m and rad.
            iterations: 1 is the paper's one-step correction, eq. (11) with the sign of
                docs/design.md, "Compensation": ``dq_m = -J_m^+ J_defl delta`` (first order;
                the residual is second order in the deflection).  More continue with Newton
                steps (halved while they do not reduce the residual) on the exact deflected
                kinematics until the tip residual is below ``tol``.
            tol: residual at which the iteration stops, m.
            singular_threshold: smallest singular value of the micro Jacobian (m/rad) below
                which a damped inverse is used (the result's ``damped`` flag is then set).
            micro_start: optional starting micro angles (n_micro,) rad for the iteration
                instead of the one-step correction (a warm start, e.g. the previous frame's).
            warn: issue a :class:`~mmm.errors.SingularityWarning` when damped.
            target: the task point the deflected tip must reach, (task_dim,) m (default
                ``tip(q)``).  With ``q`` the macro joints' *measured* angles and ``target``
                the plan's tip, the micro cancels the macro's tracking error too (the
                one-step correction is then from ``micro_start`` or ``q``'s micro angles and
                Newton steps do the rest).

        Returns:
            A :class:`Compensation`; only micro entries of ``q`` change.

        Raises:
            InputError: malformed ``q``, ``eps``, ``alpha`` or ``micro_start``, ``iterations``
                not an integer >= 1, or ``singular_threshold`` not positive.
        """
        q = self.check_q(q)
        if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
            raise InputError(f"iterations = {iterations!r}; expected an integer >= 1")
        if not (np.isfinite(singular_threshold) and singular_threshold > 0):
            raise InputError(
                f"singular_threshold = {singular_threshold!r}; expected a positive number (m/rad)"
            )
        delta = self.stack_deflection(eps, alpha)
        if target is None:
            target = self.tip(q)
        else:
            target = checked_array(
                target, (self.task_dim,), "target", " (task point, m)", InputError
            )
        before = float(np.linalg.norm(self.tip(q, eps, alpha) - target))
        qc = q.copy()
        if micro_start is None:
            inv = damped_pinv(self.jacobians(q).tip_micro, singular_threshold)
            damped, smin = inv.damped, inv.sigma_min
            offset = self.deflection_jacobian(q) @ delta + (self.tip(q) - target)
            qc[self.micro_idx] += -inv.matrix @ offset
        else:
            start = checked_array(
                micro_start, (self.n_micro,), "micro_start", " (micro angles, rad)", InputError
            )
            qc[self.micro_idx] = start
            damped, smin = False, np.inf
        newton = self.newton_micro(qc, delta, target, iterations - 1, tol, singular_threshold)
        qc, res, steps = newton.q, newton.residual, 1 + newton.steps
        damped |= newton.damped
        smin = min(smin, newton.sigma_min)
        if damped and warn:
            warnings.warn(
                f"micro Jacobian near singular (sigma_min = {smin:.3g} m/rad < "
                f"{singular_threshold:g}): damped inverse used, residual {res:.3g} m",
                SingularityWarning,
                stacklevel=2,
            )
        return Compensation(
            q=qc,
            delta_micro=qc[self.micro_idx] - q[self.micro_idx],
            error_before=before,
            residual=res,
            iterations=steps,
            damped=bool(damped),
            sigma_min=float(smin),
        )

    def newton_micro(
        self,
        q: np.ndarray,
        delta: np.ndarray,
        target: np.ndarray,
        steps: int,
        tol: float = 1e-12,
        singular_threshold: float = 1e-3,
    ) -> NewtonMicro:
        """Newton steps on the micro joints that bring the deflected tip to ``target``.

        The unchecked inner loop of :meth:`compensate` (also run every few control periods
        by the closed loop's exact compensation, so it is lean: the deflection is applied to
        the model once, and each step is one Pinocchio frame Jacobian, which also gives the
        tip, and one forward pass for the trial).  Each step solves the deflected arm's micro
        Jacobian (damped below ``singular_threshold``), halving the step while it does not
        reduce the residual; it stops after ``steps`` steps, below ``tol`` or without descent.

        Args:
            q: the starting joint vector (n_joints,), rad (macro joints kept).
            delta: the deflection ``[eps; alpha]`` (n_deflection,), m and rad.
            target: the task point (task_dim,), m.
            steps: the most Newton steps (>= 0).
            tol: tip residual at which to stop, m.
            singular_threshold: smallest micro singular value (m/rad) before damping.

        Returns:
            The :class:`NewtonMicro` result.
        """
        dm, dd, fid = self._dmodel, self._ddata, self.tip_frame_id
        to_pin, plane, micro, idx_v = self._fast_to_pin, self.plane, self.micro_idx, self._idx_v
        self._set_deflection(delta)

        def tip(qv: np.ndarray) -> np.ndarray:
            pin.forwardKinematics(dm, dd, to_pin(qv))
            p = pin.updateFramePlacement(dm, dd, fid).translation
            return plane.T @ p if plane is not None else p.copy()

        def jacobian(qv: np.ndarray) -> np.ndarray:
            J = pin.computeFrameJacobian(dm, dd, to_pin(qv), fid, _LWA)[:3, idx_v]
            return (plane.T @ J if plane is not None else J)[:, micro]

        out = damped_newton(
            lambda qv: tip(qv) - target, jacobian, q, micro, steps, tol, singular_threshold
        )
        return NewtonMicro(
            q=out.x, residual=out.residual, steps=out.steps, damped=out.damped,
            sigma_min=out.sigma_min,
        )  # fmt: skip

    @cached_property
    def _fast_to_pin(self) -> Callable[[np.ndarray], np.ndarray]:
        """Unchecked :meth:`to_pin` in few numpy calls
        (:func:`~mmm.kinematics.configuration.configuration_map`)."""
        return configuration_map(self.joints, self.model)

    def _deflected_tip(self, q: ArrayLike, delta: np.ndarray) -> np.ndarray:
        self._deflected_forward(q, delta)
        return self.to_task(self._ddata.oMf[self.tip_frame_id].translation)

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        p: ArrayLike,
        p_M: ArrayLike,
        branch: Sequence[int] = (1, 1),
        q_seed: ArrayLike | None = None,
    ) -> IKSolution:
        """Split inverse kinematics (eqs. 14-18): see :func:`mmm.split_ik`.

        Args:
            p: the task point (tip), shape (task_dim,), m.
            p_M: the division point, shape (task_dim,), m.
            branch: ``(macro, micro)``, each +1 or -1 (elbow of a closed-form planar 2R
                sub-arm, aspect of a numeric one).
            q_seed: start and reference of the numeric solves, shape (n_joints,); default
                zeros.

        Returns:
            The :class:`~mmm.kinematics.IKSolution`.

        Raises:
            InputError: malformed arguments.
            UnreachableError: ``p_M`` or ``p`` out of reach, or no solution in the branch
                within the joint limits.
        """
        return split_ik(self, p, p_M, branch=branch, q_seed=q_seed)
