"""The :class:`Plan`: a planned joint trajectory along a :class:`~mmm.paths.Path`, and its files.

A plan stores per sample the joint vector ``q`` (rad, unwrapped so that it is continuous), the
division point, the IK branches, ``Ic`` and ``Ie``, and the optimiser's fitness history.
``plan.save(name)`` picks the format from the extension: ``.json`` (everything, text),
``.npz`` (arrays + JSON metadata) or ``.csv`` (one row per sample, metadata in a ``#`` header);
:meth:`Plan.load` reads all three back.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from .._version import __version__
from ..errors import MissingFileError, PlanFileError
from ..paths import AT_REST, Path
from .timing import MotionProfile, motion_profile

if TYPE_CHECKING:
    from os import PathLike

    from ..kinematics import Arm

__all__ = ["Plan"]

_FORMATS = (".json", ".npz", ".csv")
_ARRAYS = (
    "q",
    "division_points",
    "branches",
    "compensability",
    "energy",
    "fitness_history",
    "mean_fitness_history",
)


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
    def _meta(self) -> dict:
        return {
            "format": "mmm-plan",
            "arm_hash": self.arm_hash,
            "strategy": self.strategy,
            "settings": self.settings,
            "mmm_version": self.mmm_version,
            "path": {"kind": self.path.kind, "params": self.path.params},
        }

    def save(self, filename: str | PathLike[str]) -> FsPath:
        """Write the plan; the format follows the extension (.json, .npz, .csv).

        Args:
            filename: where to write.

        Returns:
            The path written.

        Raises:
            PlanFileError: the extension is none of .json, .npz, .csv.
        """
        fn = FsPath(filename)
        ext = fn.suffix.lower()
        if ext == ".json":
            d = self._meta()
            d["path"] = self.path.to_dict()
            d.update({k: np.asarray(getattr(self, k)).tolist() for k in _ARRAYS})
            fn.write_text(json.dumps(d))
        elif ext == ".npz":
            # Any values: numpy's stub would take a str-keyed dict of arrays for allow_pickle
            arrays: dict[str, Any] = {k: np.asarray(getattr(self, k)) for k in _ARRAYS}
            np.savez(
                fn,
                meta=np.array(json.dumps(self._meta())),
                points=self.path.points,
                t=self.path.t,
                **arrays,
            )
        elif ext == ".csv":
            fn.write_text(self._csv())
        else:
            raise PlanFileError(f"cannot save a plan as {fn.name!r}; valid extensions: {_FORMATS}")
        return fn

    def _csv(self) -> str:
        buf = io.StringIO()
        buf.write("# " + json.dumps(self._meta()) + "\n")
        n, d = self.path.points.shape
        nq = self.q.shape[1]
        G = self.fitness_history.shape[1]
        header = ["t"] + [f"p{k}" for k in range(d)] + [f"q{k}" for k in range(nq)]
        header += [f"pM{k}" for k in range(d)] + ["branch_macro", "branch_micro", "Ic", "Ie"]
        header += [f"best{g}" for g in range(G)] + [f"mean{g}" for g in range(G)]
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for i in range(n):
            row = [self.t[i], *self.path.points[i], *self.q[i], *self.division_points[i]]
            row += [int(self.branches[i, 0]), int(self.branches[i, 1])]
            row += [self.compensability[i], self.energy[i]]
            row += [*self.fitness_history[i], *self.mean_fitness_history[i]]
            w.writerow([repr(float(x)) if isinstance(x, float | np.floating) else x for x in row])
        return buf.getvalue()

    @classmethod
    def load(cls, filename: str | PathLike[str]) -> Plan:
        """Read a plan written by :meth:`save` (.json, .npz or .csv).

        Args:
            filename: the plan file.

        Returns:
            The plan.

        Raises:
            MissingFileError: the file does not exist.
            PlanFileError: the extension is none of .json, .npz, .csv, or the file is not a
                valid plan.
        """
        fn = FsPath(filename)
        ext = fn.suffix.lower()
        if not fn.exists():
            raise MissingFileError(f"plan file {str(fn)!r} does not exist")
        try:
            if ext == ".json":
                d = json.loads(fn.read_text())
                path = Path.from_dict(d["path"])
                arrays = {k: np.array(d[k], dtype=float) for k in _ARRAYS}
                meta = d
            elif ext == ".npz":
                with np.load(fn, allow_pickle=False) as z:
                    meta = json.loads(str(z["meta"]))
                    path = Path(z["points"], z["t"], meta["path"]["kind"], meta["path"]["params"])
                    arrays = {k: np.array(z[k]) for k in _ARRAYS}
            elif ext == ".csv":
                meta, path, arrays = cls._read_csv(fn.read_text())
            else:
                raise PlanFileError(
                    f"cannot load a plan from {fn.name!r}; valid extensions: {_FORMATS}"
                )
        except (KeyError, ValueError, json.JSONDecodeError) as exc:
            if isinstance(exc, PlanFileError):
                raise
            raise PlanFileError(f"{str(fn)!r} is not a valid mmm plan file: {exc}") from exc
        G = arrays["fitness_history"].reshape(len(path), -1)
        return cls(
            arm_hash=meta["arm_hash"],
            path=path,
            q=arrays["q"].reshape(len(path), -1),
            division_points=arrays["division_points"].reshape(len(path), -1),
            branches=arrays["branches"].astype(int).reshape(len(path), 2),
            compensability=arrays["compensability"].reshape(-1),
            energy=arrays["energy"].reshape(-1),
            fitness_history=G,
            mean_fitness_history=arrays["mean_fitness_history"].reshape(G.shape),
            strategy=meta["strategy"],
            settings=meta["settings"],
            mmm_version=meta["mmm_version"],
        )

    @staticmethod
    def _read_csv(text: str) -> tuple[dict, Path, dict[str, np.ndarray]]:
        lines = text.splitlines()
        if not lines or not lines[0].startswith("# "):
            raise PlanFileError("CSV plan lacks its '# {...}' metadata header line")
        meta = json.loads(lines[0][2:])
        rows = list(csv.reader(lines[1:]))
        header, body = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])

        def cols(prefix: str) -> np.ndarray:
            idx = [
                i
                for i, h in enumerate(header)
                if h.startswith(prefix) and h[len(prefix) :].isdigit()
            ]
            return body[:, idx]

        path = Path(
            cols("p"), body[:, header.index("t")], meta["path"]["kind"], meta["path"]["params"]
        )
        arrays = {
            "q": cols("q"),
            "division_points": cols("pM"),
            "branches": body[:, [header.index("branch_macro"), header.index("branch_micro")]],
            "compensability": body[:, header.index("Ic")],
            "energy": body[:, header.index("Ie")],
            "fitness_history": cols("best"),
            "mean_fitness_history": cols("mean"),
        }
        return meta, path, arrays
