"""The :class:`Plan`: a planned joint trajectory along a :class:`~mmm.paths.Path`, and its files.

A plan stores per sample the joint vector ``q`` (rad, unwrapped so that it is continuous), the
division point, the IK branches, ``Ic`` and ``Ie``, and the optimiser's fitness history.
``plan.save(name)`` picks the format from the extension: ``.json`` (everything, text),
``.npz`` (arrays + JSON metadata) or ``.csv`` (one row per sample, metadata in a
``<name>.meta.json`` sidecar); :meth:`Plan.load` reads all three back and checks them
(:mod:`mmm.planner.plan_file`, docs/files.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path as FsPath
from typing import TYPE_CHECKING

import numpy as np

from .._version import __version__
from ..errors import ArmMismatchError, MmmError, PlanFileError
from ..paths import AT_REST, Path
from .plan_file import read_plan, write_plan
from .timing import MotionProfile, motion_profile

if TYPE_CHECKING:
    from os import PathLike

    from ..kinematics import Arm

__all__ = ["Plan"]


def _version() -> str:
    return __version__


@dataclass
class Plan:
    """A planned trajectory.

    arm_hash: :attr:`Arm.hash` of the arm planned for; path: the task path; q (N, nq) rad,
    continuous across samples; division_points (N, task_dim) m; branches (N, 2) IK branches
    (macro, micro; +-1); compensability (N,) Ic of eq. (32); energy (N,) Ie of eq. (33)
    against the previous sample (0 for the first); fitness_history / mean_fitness_history
    (N, G) best / mean objective per optimiser generation (G = 0 for baselines); strategy:
    "full" | "fixed" | "tip"; settings: the planner's options; mmm_version.

    Attributes:
        arm_hash: :attr:`mmm.Arm.hash` of the arm planned for.
        path: the task path (N samples).
        q: joint angles (N, nq), rad, continuous across samples.
        division_points: division points (N, task_dim), m.
        branches: IK branches (N, 2) (macro, micro), each +1 or -1.
        compensability: ``Ic`` of eq. (32) (N,).
        energy: ``Ie`` of eq. (33) (N,), rad^2, against the previous sample (0 for the first).
        fitness_history: best objective per optimiser generation (N, G) (G = 0 for baselines).
        mean_fitness_history: mean objective per generation (N, G).
        strategy: ``"full"``, ``"fixed"`` or ``"tip"``.
        settings: the planner's options.
        mmm_version: version of mmm that made the plan.
        joint_names: the arm's joint names, macro first (the columns of ``q``).
        timings: wall-clock times of the planning (``planning_time_s``, s); not written to
            files unless asked for (:meth:`save`), so that files are deterministic.

    The joint motion between the samples is the cubic spline of
    :func:`mmm.planner.timing.joint_spline` (at rest at both ends when the path's time law is
    ``"minimum-jerk"``): :attr:`profile`, :attr:`velocities`, :attr:`peak_velocity`,
    :attr:`peak_acceleration`.
    """

    arm_hash: str
    path: Path
    q: np.ndarray
    division_points: np.ndarray
    branches: np.ndarray
    compensability: np.ndarray
    energy: np.ndarray
    fitness_history: np.ndarray
    mean_fitness_history: np.ndarray
    strategy: str = "full"
    settings: dict = field(default_factory=dict)
    mmm_version: str = field(default_factory=_version)
    joint_names: tuple[str, ...] = ()
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def t(self) -> np.ndarray:
        """Sample times (s), the path's."""
        return self.path.t

    def __len__(self) -> int:
        """Number of samples N."""
        return len(self.q)

    @property
    def micro_q(self) -> np.ndarray:
        """Micro joint angles (N, m) rad (the last ``n_micro`` columns of ``q``)."""
        return self.q[:, self.settings.get("n_macro", self.q.shape[1] // 2) :]

    @property
    def at_rest(self) -> bool:
        """The motion starts and ends at rest: the path's time law is one of
        :data:`mmm.paths.AT_REST`."""
        return self.path.params.get("time_law") in AT_REST

    @cached_property
    def profile(self) -> MotionProfile:
        """Joint velocities and accelerations of the plan and their peaks between the samples
        (:func:`mmm.planner.timing.motion_profile`, computed once: do not modify ``q`` or
        ``path`` afterwards).

        Raises:
            InputError: the plan has fewer than 2 samples.
        """
        return motion_profile(self.path.t, self.q, self.at_rest)

    @property
    def velocities(self) -> np.ndarray:
        """Joint velocities at the samples (N, nq), rad/s (m/s for prismatic joints)."""
        return self.profile.qd

    @property
    def peak_velocity(self) -> np.ndarray:
        """Max |joint velocity| over the motion (nq,), rad/s (m/s), between samples included."""
        return self.profile.peak_velocity

    @property
    def peak_acceleration(self) -> np.ndarray:
        """Max |joint acceleration| over the motion (nq,), rad/s^2 (m/s^2)."""
        return self.profile.peak_acceleration

    def check_arm(self, arm: Arm) -> None:
        """Raise :class:`~mmm.errors.ArmMismatchError` unless the plan was made for ``arm``.

        Args:
            arm: the arm to check against.

        Raises:
            ArmMismatchError: ``arm``'s hash differs from :attr:`arm_hash`.
        """
        arm.check_hash(self.arm_hash, "plan")

    def __repr__(self) -> str:
        return (
            f"Plan({self.strategy!r}, {len(self)} samples over {self.path.duration:g} s, "
            f"path {self.path.kind!r}, mean Ic {float(np.mean(self.compensability)):.4g})"
        )

    # ------------------------------------------------------------------ files
    def save(self, filename: str | PathLike[str], timings: bool = False) -> FsPath:
        """Write the plan atomically; the format follows the extension (docs/files.md).

        ``.json`` (everything, text), ``.npz`` (arrays + a ``meta`` JSON member) or ``.csv``
        (one row per sample, header ``t,<joint>...,<joint>_vel...,p_x,...``; the metadata in
        the sidecar ``<name>.meta.json``).  The same plan gives the same bytes.

        Args:
            filename: where to write.
            timings: also write :attr:`timings` (wall-clock times: the bytes then differ
                between runs).

        Returns:
            The path written.

        Raises:
            PlanFileError: the extension is none of .json, .npz, .csv.
            OutputError: the file cannot be written (missing folder, full disk, ...); the
                previous file, if any, is unchanged.
        """
        return write_plan(self, filename, timings=timings)

    @classmethod
    def load(cls, filename: str | PathLike[str], arm: Arm | None = None) -> Plan:
        """Read and check a plan written by :meth:`save` (.json, .npz or .csv + sidecar).

        The metadata (format version, sample count, joint names, task dimension) and the
        arrays' checksum are checked; with ``arm``, :meth:`verify` is called too.

        Args:
            filename: the plan file.
            arm: the arm to verify the plan against (``None``: no arm check).

        Returns:
            The plan.

        Raises:
            MissingFileError: the file (or a CSV plan's sidecar) does not exist.
            PlanFileError: the file is not a valid plan (the message says what is wrong).
            ArmMismatchError: with ``arm``: the plan does not fit that arm.
        """
        d = read_plan(filename)
        meta, a = d["meta"], d["arrays"]
        try:
            path = Path(a["points"], a["t"], meta["path"]["kind"], meta["path"]["params"])
            if "orientations" in a:  # a pose path
                path = path.with_orientations(a["orientations"])
        except MmmError as exc:
            raise PlanFileError(f"plan file {str(filename)!r}: bad path: {exc}") from None
        plan = cls(
            arm_hash=meta["arm_hash"],
            path=path,
            q=a["q"],
            division_points=a["division_points"],
            branches=a["branches"].astype(int),
            compensability=a["compensability"],
            energy=a["energy"],
            fitness_history=a["fitness_history"],
            mean_fitness_history=a["mean_fitness_history"],
            strategy=meta["strategy"],
            settings=meta["settings"],
            mmm_version=meta["mmm_version"],
            joint_names=tuple(meta["joint_names"]),
            timings=dict(meta.get("timings", {})),
        )
        if arm is not None:
            plan.verify(arm, source=str(filename))
        return plan

    def verify(self, arm: Arm, tol: float = 1e-6, source: str = "", force: bool = False) -> None:
        """Check that the plan fits ``arm``: fingerprint, joint names, task dimension, and
        every sample's tip (forward kinematics of ``q``) within ``tol`` of the path.

        Args:
            arm: the arm.
            tol: largest accepted tip distance from the path, m.
            source: the plan's file name (for the messages).
            force: only warn (``UserWarning``) about a different fingerprint or a tip off the
                path; the joints and task dimension must still match.

        Raises:
            ArmMismatchError: the plan does not fit ``arm``.
        """
        what = f"plan {source!r}" if source else "plan"
        generic = tuple(f"q{k}" for k in range(self.q.shape[1]))  # a plan made without names
        names = tuple(self.joint_names) or generic
        if self.q.shape[1] != arm.n_joints or names not in (generic, tuple(arm.joint_names)):
            raise ArmMismatchError(
                f"the {what} has joints {list(names)}, but arm {arm.name!r} has "
                f"{list(arm.joint_names)}"
            )
        if self.path.dim != arm.task_dim:
            raise ArmMismatchError(
                f"the {what} has {self.path.dim}-D points, but arm {arm.name!r} has a "
                f"{arm.task_dim}-D task space"
            )
        problems = []
        if self.arm_hash != arm.hash:
            problems.append(
                f"the {what} was made for another arm (hash {self.arm_hash[:12]}...) than "
                f"arm {arm.name!r} (hash {arm.hash[:12]}...; the fingerprint of its parsed model)"
            )
        err = np.linalg.norm(arm.batch.tip(self.q) - self.path.points, axis=1)
        if err.max() > tol:
            i = int(np.argmax(err))
            problems.append(
                f"the {what}'s joint angles put the tip {err[i]:.3g} m off its path at sample "
                f"{i} (tolerance {tol:g} m)"
            )
        if not problems:
            return
        if force:
            warnings.warn("; ".join(problems) + " (used anyway: --force)", stacklevel=2)
            return
        raise ArmMismatchError(
            "; ".join(problems) + "; plan the path again for this arm (or pass --force)"
        )
