"""The :class:`Arm`: a Pinocchio model plus the macro/micro partition and its flexible links.

mmm's joint vector ``q`` holds one coordinate per actuated joint of the base-to-tip chain, macro
joints first (radians for revolute and continuous joints, metres for prismatic ones), whatever
Pinocchio's configuration vector looks like (a URDF ``continuous`` joint has two entries there,
cos and sin).  :meth:`Arm.to_pin` and :meth:`Arm.from_pin` convert at the boundary.

Deflection coordinates (brief, section 1): flexible link ``i`` has a *beam frame* ``B_i`` at its
tip (the origin of the next chain joint), with axes ``u`` (from the link's joint to that tip),
``n1 = a x u`` (``a``: the link joint's axis) and ``n2 = u x n1``.  Each bending plane ``k`` has a
tip displacement ``eps_k`` (m) along ``n_k`` and a tip slope ``alpha_k`` (rad), the rotation of the
tip frame relative to the undeformed link axis, positive in the sense that goes with ``+eps_k``:
about ``n2`` for plane 1, about ``-n1`` for plane 2.  Everything outboard of the tip is carried
by that small displacement and rotation.  A planar arm has one bending plane per link (the plane
of motion): ``eps`` and ``alpha`` are vectors with one entry per flexible link.  A spatial arm has
two: ``eps`` and ``alpha`` have shape ``(n_flexible, 2)``.  Torsion and axial stretch are not
modelled.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import AnnotationError, MmmError, SingularityWarning
from .linalg import checked_array, damped_pinv, wrap_angle

__all__ = ["Arm", "Compensation", "FlexibleLink", "Jacobians", "JointInfo"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class InputError(MmmError, ValueError):
    """Bad array input (shape, finiteness)."""


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint of the chain.

    kind: "revolute", "continuous" or "prismatic"; lower/upper: limits (rad or m, +-inf when
    unbounded); cost: eq. (30); weight: k of eq. (33); axis_local: unit axis in the joint frame.
    """

    name: str
    joint_id: int
    kind: str
    idx_q: int
    idx_v: int
    lower: float
    upper: float
    cost: float
    weight: float
    axis_local: np.ndarray


@dataclass(frozen=True)
class FlexibleLink:
    """A flexible macro link, resolved against the model.

    joint/joint_id: the macro joint that drives the link (its Pinocchio body);
    tip_joint_id: the next chain joint, whose origin is the link tip;
    tip_point: the tip in the joint frame (m); beam_rotation: 3x3, columns u, n1, n2 in the joint
    frame; length (m), EI (N m^2, plane 1), EI_z (N m^2, plane 2), rho_A (kg/m), modes, damping
    (ratio), eps_max (m), alpha_max (rad); beam_inertia: the URDF link's own inertial (the part
    that the distributed beam mass stands for) in the joint frame; macro_index: position of the
    driving joint in the macro.
    """

    link: str
    joint: str
    joint_id: int
    tip_joint_id: int
    macro_index: int
    tip_point: np.ndarray
    beam_rotation: np.ndarray
    length: float
    EI: float
    EI_z: float
    rho_A: float
    modes: int
    damping: float
    eps_max: float
    alpha_max: float
    beam_inertia: pin.Inertia

    @property
    def mass(self) -> float:
        """Beam mass rho_A * length, kg."""
        return self.rho_A * self.length

    @property
    def beam_frame(self) -> pin.SE3:
        """Placement of the beam frame ``B_i`` in the joint frame."""
        return pin.SE3(self.beam_rotation, self.tip_point)


@dataclass(frozen=True)
class Jacobians:
    """Task-space Jacobians at one configuration (eq. 2), from Pinocchio frame Jacobians.

    macro: d tip / d q_macro (task_dim x M); micro: d tip / d q_micro (task_dim x m);
    division: d p_M / d q_macro (task_dim x M).  Unpacks as ``J_M, J_m = arm.jacobians(q)``.
    """

    macro: np.ndarray
    micro: np.ndarray
    division: np.ndarray

    def __iter__(self):
        return iter((self.macro, self.micro))


@dataclass(frozen=True)
class Compensation:
    """Result of :meth:`Arm.compensate`.

    q: the corrected joint vector (only micro entries differ from the input);
    delta_micro: the micro correction (rad); error_before / residual: tip error of the deflected
    arm before / after the correction (m); iterations: steps taken; damped: whether a damped
    inverse was used (micro Jacobian near singular); sigma_min: smallest singular value of the
    micro Jacobian seen (m/rad).
    """

    q: np.ndarray
    delta_micro: np.ndarray
    error_before: float
    residual: float
    iterations: int
    damped: bool
    sigma_min: float


def _joint_kind(jmodel) -> str | None:
    name = jmodel.shortname()
    if name.startswith("JointModelRUB") or name == "JointModelRevoluteUnboundedUnaligned":
        return "continuous"
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return "revolute"
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return "prismatic"
    return None


def _perp_basis(normal: np.ndarray) -> np.ndarray:
    """Columns e1, e2 spanning the plane normal to ``normal``; x, y when normal is +-z."""
    n = normal / np.linalg.norm(normal)
    if n[int(np.argmax(np.abs(n)))] < 0:
        n = -n
    axes = np.eye(3)
    e1 = axes[int(np.argmin(np.abs(n)))] if abs(n[2]) < 1 - 1e-12 else axes[0]
    e1 = e1 - n * (n @ e1)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.column_stack([e1, e2])


class Arm:
    """A macro-micro arm: Pinocchio ``model``/``data`` and the mmm partition.

    Build one with :func:`mmm.load`.  Attributes: ``nq`` (joint coordinates), ``macro_idx`` and
    ``micro_idx`` (indices into q), ``task_dim`` (2 for planar arms, 3 otherwise), ``joints``
    (:class:`JointInfo` per coordinate), ``flexible`` (:class:`FlexibleLink` per flexible link,
    in macro order), ``division_frame``/``tip_frame`` (frame names), ``plane`` (3x2 basis of the
    plane of motion, ``None`` for spatial arms).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        chain: list[JointInfo],
        n_macro: int,
        division_frame: str,
        tip_frame: str,
        flexible: list[FlexibleLink],
        plane: np.ndarray | None,
        normal: np.ndarray | None,
        urdf_xml: str = "",
        urdf_path: str | None = None,
        package_dirs: tuple[str, ...] = (),
        annotation_text: str = "",
    ):
        self.model = model
        self.data = model.createData()
        self.joints = tuple(chain)
        self.nq = len(chain)
        self.macro_idx = np.arange(n_macro)
        self.micro_idx = np.arange(n_macro, self.nq)
        self.division_frame = division_frame
        self.tip_frame = tip_frame
        self.flexible = tuple(flexible)
        self.plane = plane
        self.normal = normal
        self.task_dim = 2 if plane is not None else 3
        self.planes_per_link = 1 if plane is not None else 2
        self.urdf_xml = urdf_xml
        self.urdf_path = urdf_path
        self.package_dirs = tuple(package_dirs)
        self._annotation_text = annotation_text
        self._div_fid = model.getFrameId(division_frame)
        self._tip_fid = model.getFrameId(tip_frame)
        self._idx_v = np.array([j.idx_v for j in chain], dtype=int)
        self.lower = np.array([j.lower for j in chain])
        self.upper = np.array([j.upper for j in chain])
        self.costs = np.array([j.cost for j in chain])
        self.weights = np.array([j.weight for j in chain])
        self._wrapped = np.array([j.kind == "continuous" for j in chain])
        # Deflected-kinematics model: a copy whose tip placements we displace per call.
        self._dmodel = pin.Model(model)
        self._ddata = self._dmodel.createData()
        self._tip_children = self._find_tip_children()
        self._q_neutral_pin = pin.neutral(model)

    # ------------------------------------------------------------------ naming / conversion
    @property
    def name(self) -> str:
        return self.model.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n_macro(self) -> int:
        return len(self.macro_idx)

    @property
    def n_micro(self) -> int:
        return len(self.micro_idx)

    @property
    def n_deflection(self) -> int:
        """Length of the deflection vector ``[eps; alpha]`` (2 * planes * n_flexible)."""
        return 2 * self.planes_per_link * len(self.flexible)

    @property
    def hash(self) -> str:
        """SHA-256 of the URDF text and annotations: identifies the arm in saved plans."""
        h = hashlib.sha256()
        h.update(self.urdf_xml.encode())
        h.update(b"\0")
        h.update(self._annotation_text.encode())
        return h.hexdigest()

    def __repr__(self) -> str:
        flex = ", ".join(f.link for f in self.flexible) or "none"
        return (
            f"Arm({self.name!r}: macro {list(self.joint_names[: self.n_macro])}, "
            f"micro {list(self.joint_names[self.n_macro :])}, task_dim={self.task_dim}, "
            f"flexible=[{flex}])"
        )

    def check_q(self, q, name: str = "q") -> np.ndarray:
        """``q`` as a float array of shape (nq,), or a clear :class:`MmmError`."""
        what = f": one coordinate per joint {list(self.joint_names)}"
        return checked_array(q, (self.nq,), name, what, InputError)

    def to_pin(self, q) -> np.ndarray:
        """Pinocchio configuration for mmm's ``q`` (other joints at neutral)."""
        q = self.check_q(q)
        qp = self._q_neutral_pin.copy()
        for j, val in zip(self.joints, q, strict=True):
            if j.kind == "continuous":
                qp[j.idx_q] = np.cos(val)
                qp[j.idx_q + 1] = np.sin(val)
            else:
                qp[j.idx_q] = val
        return qp

    def from_pin(self, q_pin) -> np.ndarray:
        """mmm's ``q`` (one coordinate per chain joint) from a Pinocchio configuration."""
        q_pin = np.asarray(q_pin, dtype=float)
        if q_pin.shape != (self.model.nq,):
            raise InputError(f"q_pin has shape {q_pin.shape}; expected ({self.model.nq},)")
        out = np.empty(self.nq)
        for k, j in enumerate(self.joints):
            if j.kind == "continuous":
                out[k] = np.arctan2(q_pin[j.idx_q + 1], q_pin[j.idx_q])
            else:
                out[k] = q_pin[j.idx_q]
        return out

    def neutral(self) -> np.ndarray:
        """All joint coordinates zero."""
        return np.zeros(self.nq)

    def to_task(self, p_world) -> np.ndarray:
        """Task coordinates of a world point (plane coordinates for planar arms)."""
        p_world = np.asarray(p_world, dtype=float)
        return p_world @ self.plane if self.plane is not None else p_world.copy()

    def from_task(self, p_task, offset: float = 0.0) -> np.ndarray:
        """World point of task coordinates (``offset`` m along the plane normal, planar arms)."""
        p_task = np.asarray(p_task, dtype=float)
        if self.plane is None:
            return p_task.copy()
        return self.plane @ p_task + offset * self.normal

    def check_point(self, p, name: str = "p") -> np.ndarray:
        what = f" (task space of {'a planar' if self.task_dim == 2 else 'a spatial'} arm)"
        return checked_array(p, (self.task_dim,), name, what, InputError)

    # ------------------------------------------------------------------ deflection vectors
    def deflection_vector(self, eps=None, alpha=None) -> np.ndarray:
        """Stack ``eps`` and ``alpha`` into ``delta = [eps; alpha]`` (eq. 26), validated.

        Planar arms: ``eps``, ``alpha`` of shape (n_flexible,).  Spatial arms: (n_flexible, 2),
        columns = bending planes 1 and 2.  ``None`` means zero.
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

    def _link_deflections(self, delta: np.ndarray):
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

    def _find_tip_children(self):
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

    def _deflected_forward(self, q, delta) -> None:
        """Forward kinematics of the deflected arm in ``self._ddata``."""
        dm = self._dmodel
        for f, frames, (v, w) in zip(
            self.flexible, self._tip_children, self._link_deflections(delta), strict=True
        ):
            B = f.beam_frame
            X = B * pin.SE3(pin.exp3(w), v) * B.inverse()
            dm.jointPlacements[f.tip_joint_id] = X * self.model.jointPlacements[f.tip_joint_id]
            for fid in frames:
                dm.frames[fid].placement = X * self.model.frames[fid].placement
        pin.framesForwardKinematics(dm, self._ddata, self.to_pin(q))

    # ------------------------------------------------------------------ kinematics
    def _forward(self, q) -> None:
        pin.framesForwardKinematics(self.model, self.data, self.to_pin(q))

    def tip(self, q, eps=None, alpha=None) -> np.ndarray:
        """Tip position in task space (m), of the deflected arm when ``eps``/``alpha`` given."""
        return self._frame_position(self._tip_fid, q, eps, alpha)

    def division_point(self, q, eps=None, alpha=None) -> np.ndarray:
        """Division point ``p_M`` (the macro tip, eq. 14) in task space (m)."""
        return self._frame_position(self._div_fid, q, eps, alpha)

    def _frame_position(self, fid, q, eps, alpha) -> np.ndarray:
        if eps is None and alpha is None:
            self._forward(q)
            return self.to_task(self.data.oMf[fid].translation)
        delta = self.deflection_vector(eps, alpha)
        self._deflected_forward(q, delta)
        return self.to_task(self._ddata.oMf[fid].translation)

    def frame_position(self, frame: str, q) -> np.ndarray:
        """World position (m) of any frame of the model at ``q``."""
        if not self.model.existFrame(frame):
            raise InputError(
                f'Frame "{frame}" not in model; available: {[f.name for f in self.model.frames]}'
            )
        self._forward(q)
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()

    def _task_jacobian(self, model, data, fid, q_pin) -> np.ndarray:
        J = pin.computeFrameJacobian(model, data, q_pin, fid, _LWA)[:3, self._idx_v]
        return self.plane.T @ J if self.plane is not None else J

    def jacobians(self, q) -> Jacobians:
        """Tip and division-point Jacobians (eq. 2) from Pinocchio frame Jacobians."""
        qp = self.to_pin(q)
        Jt = self._task_jacobian(self.model, self.data, self._tip_fid, qp)
        Jd = self._task_jacobian(self.model, self.data, self._div_fid, qp)
        M = self.n_macro
        return Jacobians(macro=Jt[:, :M], micro=Jt[:, M:], division=Jd[:, :M])

    def deflection_jacobian(self, q) -> np.ndarray:
        """First-order tip error per unit deflection: d tip / d [eps; alpha] at zero deflection.

        Shape (task_dim, n_deflection).  For a planar arm column ``eps_i`` is the link normal
        ``n_i`` and column ``alpha_i`` is ``a x (p - r_i)`` (``r_i`` the tip of link i), the
        brief's corrected form of eqs. (4)-(6).
        """
        self._forward(q)
        p = self.data.oMf[self._tip_fid].translation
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

    def micro_deflection_map(self, q) -> np.ndarray:
        """``J_delta`` of eq. (26), corrected: micro joint motion per unit deflection.

        ``dq_micro = -J_m^+ J_defl delta`` cancels the first-order tip error (brief, eq. 11/22).
        Shape (m, n_deflection).
        """
        _, Jm = self.jacobians(q)
        return -np.linalg.pinv(Jm) @ self.deflection_jacobian(q)

    def deflection_scale(self) -> np.ndarray:
        """``T_delta^-1`` of eq. (28) as a vector: eps_max then alpha_max per deflection entry."""
        k = self.planes_per_link
        eps = np.repeat([f.eps_max for f in self.flexible], k)
        alpha = np.repeat([f.alpha_max for f in self.flexible], k)
        return np.concatenate([eps, alpha])

    def compensability(self, q) -> float:
        """Compensability ``Ic = 1 / ||Jt Jt^T||_2`` (eq. 32), ``Jt = T_m J_delta T_delta^-1``.

        Larger is better: less (cost-weighted) micro motion per unit (normalised) deflection.
        Returns 0.0 when the micro Jacobian is rank deficient in the task space (an error along
        the singular direction cannot be compensated) and ``inf`` for an arm with no flexible
        link.  Units: 1 / (normalised micro motion)^2.
        """
        if not self.flexible:
            return float("inf")
        _, Jm = self.jacobians(q)
        s = np.linalg.svd(Jm, compute_uv=False)
        if s.size < self.task_dim or s[-1] <= 1e-10 * max(s[0], 1e-300):
            return 0.0
        Jd = -np.linalg.pinv(Jm) @ self.deflection_jacobian(q)
        Jt = (Jd / self.costs[self.micro_idx][:, None]) * self.deflection_scale()[None, :]
        smax = np.linalg.norm(Jt, 2)
        return float(1.0 / smax**2) if smax > 0 else float("inf")

    def energy(self, q, q_prev, lam: float = 2.5) -> float:
        """Energy index ``Ie = lam * sum k_i (q_i - q_prev_i)^2`` (eq. 33).

        Differences of continuous joints are wrapped into (-pi, pi]; ``k_i`` are the joint
        weights.  Units: rad^2 (times lam).
        """
        d = self.check_q(q) - self.check_q(q_prev, "q_prev")
        d = np.where(self._wrapped, wrap_angle(d), d)
        return float(lam * np.sum(self.weights * d**2))

    def joint_difference(self, q, q_prev) -> np.ndarray:
        """``q - q_prev`` with continuous joints wrapped into (-pi, pi]."""
        d = np.asarray(q, dtype=float) - np.asarray(q_prev, dtype=float)
        return np.where(self._wrapped, wrap_angle(d), d)

    # ------------------------------------------------------------------ compensation
    def compensate(
        self,
        q,
        eps=None,
        alpha=None,
        iterations: int = 1,
        tol: float = 1e-12,
        singular_threshold: float = 1e-3,
    ) -> Compensation:
        """Correct the micro joints so that the deflected arm's tip returns to ``tip(q)``.

        ``iterations=1`` is the paper's one-step correction, eq. (11) with the brief's sign:
        ``dq_m = -J_m^+ J_defl delta`` (first order; the residual is second order in the
        deflection).  ``iterations > 1`` continues with Newton steps on the exact deflected
        kinematics until the tip residual is below ``tol`` (m).  Only micro joints change.
        When the micro Jacobian's smallest singular value is below ``singular_threshold``
        (m/rad) a damped inverse is used, a :class:`SingularityWarning` is issued and the
        result's ``damped`` flag is set.
        """
        q = self.check_q(q)
        if int(iterations) != iterations or iterations < 1:
            raise InputError(f"iterations = {iterations!r}; expected an integer >= 1")
        delta = self.deflection_vector(eps, alpha)
        target = self.tip(q)
        before = float(np.linalg.norm(self.tip(q, eps, alpha) - target))
        _, Jm = self.jacobians(q)
        inv = damped_pinv(Jm, singular_threshold)
        damped, smin = inv.damped, inv.sigma_min
        dq = -inv.matrix @ (self.deflection_jacobian(q) @ delta)
        qc = q.copy()
        qc[self.micro_idx] += dq
        residual_vec = self._deflected_tip(qc, delta) - target
        steps = 1
        while steps < iterations and np.linalg.norm(residual_vec) > tol:
            Jd = self._task_jacobian(self._dmodel, self._ddata, self._tip_fid, self.to_pin(qc))[
                :, self.micro_idx
            ]
            inv = damped_pinv(Jd, singular_threshold)
            damped |= inv.damped
            smin = min(smin, inv.sigma_min)
            qc[self.micro_idx] -= inv.matrix @ residual_vec
            residual_vec = self._deflected_tip(qc, delta) - target
            steps += 1
        if damped:
            warnings.warn(
                f"micro Jacobian near singular (sigma_min = {smin:.3g} m/rad < "
                f"{singular_threshold:g}): damped inverse used, residual "
                f"{np.linalg.norm(residual_vec):.3g} m",
                SingularityWarning,
                stacklevel=2,
            )
        return Compensation(
            q=qc,
            delta_micro=qc[self.micro_idx] - q[self.micro_idx],
            error_before=before,
            residual=float(np.linalg.norm(residual_vec)),
            iterations=steps,
            damped=bool(damped),
            sigma_min=float(smin),
        )

    def _deflected_tip(self, q, delta) -> np.ndarray:
        self._deflected_forward(q, delta)
        return self.to_task(self._ddata.oMf[self._tip_fid].translation)

    # ------------------------------------------------------------------ inverse kinematics
    def ik(self, p, p_M, branch=(1, 1), q_seed=None):
        """Split inverse kinematics (eqs. 14-18): see :func:`mmm.ik.split_ik`."""
        from .ik import split_ik

        return split_ik(self, p, p_M, branch=branch, q_seed=q_seed)

    def reach(self):
        """Reach annuli of the sub-arms (eqs. 19-20): see :func:`mmm.ik.reach`."""
        from .ik import reach

        return reach(self)

    def natural_frequencies(self, q) -> np.ndarray:
        """Flexural natural frequencies (rad/s) at ``q``, joints locked: see
        :func:`mmm.dynamics.natural_frequencies`."""
        from .dynamics import natural_frequencies

        return natural_frequencies(self, q)


def resolve_flexible(model, chain, n_macro, spec, urdf_links, planar_axis) -> FlexibleLink:
    """Resolve one ``FlexibleSpec`` against the model (defaults for length and rho_A)."""
    element = f'<mmm:flexible> of link "{spec.link}"'
    macro_ids = [j.joint_id for j in chain[:n_macro]]
    all_ids = [j.joint_id for j in chain]
    fid = model.getFrameId(spec.link) if model.existFrame(spec.link) else None
    if fid is None or spec.link not in urdf_links:
        raise AnnotationError(
            f"{element}: no link named {spec.link!r} in the URDF; links: {sorted(urdf_links)}",
            element="mmm:flexible",
            attribute="link",
            valid=sorted(urdf_links),
        )
    body_joint = model.frames[fid].parentJoint
    if body_joint not in macro_ids:
        macro_links = [
            model.frames[f].name
            for f in range(len(model.frames))
            if model.frames[f].type == pin.FrameType.BODY
            and model.frames[f].parentJoint in macro_ids
        ]
        raise AnnotationError(
            f"{element}: link {spec.link!r} is not a link of the macro chain; flexible links "
            f"must be driven by a macro joint; macro links: {macro_links}",
            element="mmm:flexible",
            attribute="link",
            valid=macro_links,
        )
    k = all_ids.index(body_joint)
    if k + 1 >= len(all_ids):
        raise AnnotationError(
            f"{element}: link {spec.link!r} has no child joint on the chain, so it has no tip",
            element="mmm:flexible",
            attribute="link",
        )
    tip_id = all_ids[k + 1]
    # The tip joint must be a direct child of the link body.
    if model.parents[tip_id] != body_joint:
        raise AnnotationError(
            f"{element}: the chain joint after link {spec.link!r} ({model.names[tip_id]!r}) is not "
            "attached to it",
            element="mmm:flexible",
            attribute="link",
        )
    tip_point = model.jointPlacements[tip_id].translation.copy()
    dist = float(np.linalg.norm(tip_point))
    if dist < 1e-9:
        raise AnnotationError(
            f"{element}: link {spec.link!r} has zero length (its child joint "
            f"{model.names[tip_id]!r} sits at its origin)",
            element="mmm:flexible",
            attribute="length",
        )
    length = spec.length if spec.length is not None else dist
    if abs(length - dist) > 0.01 * dist:
        raise AnnotationError(
            f"{element}: length={length:g} m disagrees with the distance {dist:g} m from joint "
            f"{model.names[body_joint]!r} to joint {model.names[tip_id]!r}",
            element="mmm:flexible",
            attribute="length",
            valid=dist,
        )
    inertial = urdf_links[spec.link]
    mass = inertial.mass if inertial is not None else 0.0
    if spec.rho_A is None:
        if mass <= 0:
            raise AnnotationError(
                f"{element}: rho_A not given and link {spec.link!r} has no inertial mass to "
                "derive it from",
                element="mmm:flexible",
                attribute="rho_A",
            )
        rho_A = mass / length
    else:
        rho_A = spec.rho_A
        if mass > 0 and abs(rho_A * length - mass) > 0.01 * mass:
            raise AnnotationError(
                f"{element}: rho_A={rho_A:g} kg/m gives {rho_A * length:g} kg over {length:g} m "
                f"but the link's inertial mass is {mass:g} kg (they must agree within 1 %)",
                element="mmm:flexible",
                attribute="rho_A",
                valid=mass / length,
            )
    u = tip_point / dist
    a = chain[k].axis_local
    if chain[k].kind == "prismatic":
        a = planar_axis if planar_axis is not None else np.array([0.0, 0.0, 1.0])
    n1 = np.cross(a, u)
    if np.linalg.norm(n1) < 1e-9:
        raise AnnotationError(
            f"{element}: link {spec.link!r} lies along its joint axis; its bending plane is "
            "undefined",
            element="mmm:flexible",
            attribute="link",
        )
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(u, n1)
    beam_inertia = inertial.to_pin() if inertial is not None else pin.Inertia.Zero()
    return FlexibleLink(
        link=spec.link,
        joint=model.names[body_joint],
        joint_id=body_joint,
        tip_joint_id=tip_id,
        macro_index=k,
        tip_point=tip_point,
        beam_rotation=np.column_stack([u, n1, n2]),
        length=float(length),
        EI=spec.EI,
        EI_z=spec.EI_z if spec.EI_z is not None else spec.EI,
        rho_A=float(rho_A),
        modes=spec.modes,
        damping=spec.damping,
        eps_max=spec.eps_max,
        alpha_max=spec.alpha_max,
        beam_inertia=beam_inertia,
    )
