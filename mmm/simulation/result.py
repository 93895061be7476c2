"""The :class:`Simulation` result of a closed-loop run, its metrics and its ``.npz`` file."""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._version import __version__
from ..errors import MissingFileError, OutputError, SimulationError, SimulationFileError
from ..files import array_checksum, atomic_save, write_npz

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["FORMAT", "FORMAT_VERSION", "UNITS", "Simulation", "check_memory", "memory_estimate"]

FORMAT = "mmm-simulation"
FORMAT_VERSION = 2
UNITS = {
    "t": "s",
    "q": "rad (m for prismatic joints)",
    "qd": "rad/s (m/s for prismatic joints)",
    "eps": "m (tip deflection; (T, F) planar, (T, F, 2) spatial)",
    "alpha": "rad (tip slope; (T, F) planar, (T, F, 2) spatial)",
    "tip": "m",
    "tip_desired": "m",
    "q_ref": "rad (joint reference after compensation)",
    "q_plan": "rad (joint reference before compensation)",
    "tau": "N m (N for prismatic joints)",
    "modal": "modal coordinates of the assumed modes",
}


@dataclass
class Simulation:
    """Result of :func:`simulate`, sampled at every control step (T samples).

    t (T,) s; q (T, n_joints) joint angles (rad); qd (T, n_joints) rad/s; eps (T, F) m and alpha (T, F) rad
    ((T, F, 2) for spatial arms); tip, tip_desired (T, task_dim) m; q_ref (T, n_joints) the joint
    reference after compensation; q_plan (T, n_joints) before it; tau (T, n_joints) N m; modal (T, n_modes)
    m; strategy; arm_hash; settings (dict).  Metrics (m): ``tip_error_rms``, ``tip_error_max``;
    micro correction (rad) ``micro_correction_rms`` and its rate ``micro_rate_rms`` (rad/s).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    eps: np.ndarray
    alpha: np.ndarray
    tip: np.ndarray
    tip_desired: np.ndarray
    q_ref: np.ndarray
    q_plan: np.ndarray
    tau: np.ndarray
    modal: np.ndarray
    strategy: str
    arm_hash: str
    settings: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    validity: dict[str, Any] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()

    def __repr__(self) -> str:
        span = float(self.t[-1] - self.t[0]) if len(self.t) else 0.0
        return (
            f"Simulation({self.strategy!r}, {len(self.t)} samples over {span:g} s, tip error "
            f"rms {self.tip_error_rms * 1e3:.4g} mm, valid={self.valid})"
        )

    @property
    def valid(self) -> bool:
        """Whether the run stayed in the model's small-deflection range
        (:mod:`mmm.simulation.validity`); ``validity["message"]`` says why not."""
        return bool(self.validity.get("valid", True))

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - tip_desired| (T,) m."""
        return np.linalg.norm(self.tip - self.tip_desired, axis=-1)

    @property
    def tip_error_rms(self) -> float:
        """RMS of :attr:`tip_error`, m."""
        return float(np.sqrt(np.mean(self.tip_error**2)))

    @property
    def tip_error_max(self) -> float:
        """Largest :attr:`tip_error`, m."""
        return float(np.max(self.tip_error))

    @property
    def micro_correction(self) -> np.ndarray:
        """q_ref - q_plan over the micro joints (T, m) rad (zero where the plan is not
        corrected)."""
        n = self.q.shape[1] - self._n_micro
        return (self.q_ref - self.q_plan)[:, n:]

    @property
    def _n_micro(self) -> int:
        return int(self.settings.get("n_micro", 0))

    @property
    def micro_correction_rms(self) -> float:
        """RMS over time of the norm of :attr:`micro_correction`, rad."""
        c = self.micro_correction
        return float(np.sqrt(np.mean(np.sum(c**2, axis=1)))) if c.size else 0.0

    @property
    def micro_rate_rms(self) -> float:
        """RMS of the micro joints' measured velocity minus the plan's (rad/s)."""
        n = self.q.shape[1] - self._n_micro
        dt = float(self.settings.get("dt", 1.0))
        plan_rate = np.gradient(self.q_plan[:, n:], dt, axis=0)
        r = self.qd[:, n:] - plan_rate
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if r.size else 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        span = float(self.t[-1] - self.t[0])
        return span / self.wall_time if self.wall_time > 0 else float("inf")

    def summary(self) -> dict[str, Any]:
        """The metrics as a JSON-ready dict (SI units in the key names).

        Returns:
            ``strategy``, ``tip_error_rms_m``, ``tip_error_max_m`` (m),
            ``micro_correction_rms_rad`` (rad), ``micro_rate_rms_rad_s`` (rad/s) and
            ``duration_s`` (s).
        """
        return {
            "strategy": self.strategy,
            "tip_error_rms_m": self.tip_error_rms,
            "tip_error_max_m": self.tip_error_max,
            "micro_correction_rms_rad": self.micro_correction_rms,
            "micro_rate_rms_rad_s": self.micro_rate_rms,
            "duration_s": float(self.t[-1] - self.t[0]),
        }

    _ARRAYS = (
        "t",
        "q",
        "qd",
        "eps",
        "alpha",
        "tip",
        "tip_desired",
        "q_ref",
        "q_plan",
        "tau",
        "modal",
    )

    def save(self, filename: str | os.PathLike[str]) -> Path:
        """Save atomically to a ``.npz`` file (docs/files.md): the arrays plus a ``meta`` JSON
        member with the format version, joint names, units, sample count, strategy, arm
        fingerprint, settings, validity and a checksum of the arrays.

        Args:
            filename: the file to write; must end in ``.npz``.

        Returns:
            The path written.

        Raises:
            SimulationError: ``filename`` does not end in ``.npz``.
            OutputError: the file cannot be written; the previous file is unchanged.
        """
        fn = Path(filename)
        if fn.suffix.lower() != ".npz":
            raise SimulationError(f"filename {str(fn)!r}: Simulation.save writes .npz files")
        arrays = {k: np.asarray(getattr(self, k), dtype=float) for k in self._ARRAYS}
        nq = arrays["q"].shape[1] if arrays["q"].ndim == 2 else 0
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "mmm_version": __version__,
            "arm_hash": self.arm_hash,
            "joint_names": list(self.joint_names) or [f"q{k}" for k in range(nq)],
            "n_samples": len(arrays["t"]),
            "shapes": {k: list(v.shape) for k, v in arrays.items()},
            "strategy": self.strategy,
            "settings": self.settings,
            "validity": self.validity,
            "units": UNITS,
            "checksum": array_checksum(arrays, self._ARRAYS),
            "timings": {"wall_time_s": self.wall_time},
        }
        members: dict[str, Any] = {"meta": np.array(json.dumps(meta))}
        members.update(arrays)
        return atomic_save(fn, lambda fh: write_npz(fh, members, compress=True))

    @classmethod
    def load(cls, filename: str | os.PathLike[str]) -> Simulation:
        """Read and check a simulation written by :meth:`save`.

        Args:
            filename: the ``.npz`` file.

        Returns:
            The :class:`Simulation`.

        Raises:
            MissingFileError: ``filename`` does not exist.
            SimulationFileError: the file is not a valid simulation file (the message says
                what is wrong: a plan file, a truncated archive, an old format, a bad
                checksum, ...).
        """
        fn = Path(filename)
        if fn.is_dir():
            raise SimulationFileError(f"simulation file {str(fn)!r} is a directory, not a file")
        if not fn.is_file():
            raise MissingFileError(f"simulation file {str(fn)!r} does not exist")

        def fail(what: str) -> SimulationFileError:
            return SimulationFileError(f"simulation file {str(fn)!r}: {what}")

        if fn.suffix.lower() in (".json", ".csv"):
            raise fail(
                "a simulation is a .npz file written by 'mmm simulate' (is this a plan? pass "
                "plans as the PLAN argument)"
            )
        try:
            with np.load(fn, allow_pickle=False) as z:
                if "meta" not in z.files:
                    raise fail("no 'meta' member: not an mmm simulation")
                meta = json.loads(str(z["meta"]))
                raw = {k: z[k] for k in z.files if k != "meta"}
        except SimulationFileError:
            raise
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
            raise fail(f"not a readable .npz archive (truncated or damaged?): {exc}") from None
        if not isinstance(meta, dict):
            raise fail("its 'meta' member is not a JSON object")
        if meta.get("format") == "mmm-plan":
            raise fail("this is a plan file, not a simulation: pass it as the PLAN argument")
        if meta.get("format") != FORMAT or meta.get("format_version", 1) != FORMAT_VERSION:
            raise fail(
                f"format {meta.get('format')!r} version {meta.get('format_version', 1)!r}; "
                f"this mmm reads {FORMAT!r} version {FORMAT_VERSION} (simulate again)"
            )
        for key in ("arm_hash", "strategy", "settings", "checksum", "n_samples", "shapes"):
            if key not in meta:
                raise fail(f"metadata lacks {key!r}")
        for key in cls._ARRAYS:
            if key not in raw:
                raise fail(f"array {key!r} is missing")
            if list(raw[key].shape) != meta["shapes"].get(key):
                raise fail(
                    f"array {key!r} has shape {raw[key].shape}, the metadata says "
                    f"{meta['shapes'].get(key)}"
                )
        if array_checksum(raw, cls._ARRAYS) != meta["checksum"]:
            raise fail("the arrays do not match the metadata's checksum (edited or damaged)")
        return cls(
            **{k: np.asarray(raw[k], dtype=float) for k in cls._ARRAYS},
            strategy=meta["strategy"],
            arm_hash=meta["arm_hash"],
            settings=meta["settings"],
            wall_time=float(meta.get("timings", {}).get("wall_time_s", 0.0)),
            validity=meta.get("validity", {}),
            joint_names=tuple(meta.get("joint_names", ())),
        )

    def check_arm(self, arm: Arm) -> None:
        """Check that the simulation was made for ``arm``.

        Args:
            arm: the arm.

        Raises:
            ArmMismatchError: the simulation was made for another arm.
        """
        arm.check_hash(self.arm_hash, "simulation")


_FLOAT_BYTES = 8


def memory_estimate(
    steps: int, n_joints: int, n_modes: int, n_deflection: int, task_dim: int
) -> int:
    """Bytes a simulation of ``steps`` samples holds at its peak (its recordings, the
    reference trajectory and the result's arrays; an estimate, rounded up).

    Args:
        steps: control steps T.
        n_joints: joint coordinates n.
        n_modes: modal coordinates.
        n_deflection: deflection entries (``len(eps) + len(alpha)`` per sample).
        task_dim: 2 or 3.

    Returns:
        The estimate, bytes.
    """
    nx = n_joints + n_modes
    recorded = 2 * nx + n_joints + n_deflection + task_dim  # state, torque, deflection, tip
    reference = 3 * n_joints + task_dim + 1  # q, qd, qdd, tip, t
    result = 5 * n_joints + n_deflection + 2 * task_dim + n_modes + 1
    return int(steps) * _FLOAT_BYTES * (recorded + reference + result) * 2


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        pass
    try:  # pragma: no cover - not Linux
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 2**62


def check_memory(
    steps: int,
    n_joints: int,
    n_modes: int,
    n_deflection: int,
    task_dim: int,
    available: int | None = None,
) -> int:
    """Refuse, before it starts, a simulation whose arrays would not fit in memory.

    Args:
        steps, n_joints, n_modes, n_deflection, task_dim: as :func:`memory_estimate`.
        available: bytes available (default: the system's available memory); the
            simulation may use half of it.

    Returns:
        The estimate, bytes.

    Raises:
        OutputError: the estimate exceeds half the available memory.
    """
    need = memory_estimate(steps, n_joints, n_modes, n_deflection, task_dim)
    have = _available_memory() if available is None else int(available)
    if need > have // 2:
        raise OutputError(
            f"a simulation of {steps} steps needs about {need / 1e9:.3g} GB of memory, but "
            f"only {have / 1e9:.3g} GB are available (it may use half): shorten the duration "
            "or lengthen the time step dt"
        )
    return need
