"""The :class:`Simulation` result of a closed-loop run, its metrics and its ``.npz`` file."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import MissingFileError, SimulationError

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["Simulation"]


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

    _ARRAYS = ("t", "q", "qd", "eps", "alpha", "tip", "tip_desired", "q_ref", "q_plan", "tau")

    def save(self, filename: str | os.PathLike[str]) -> None:
        """Save to a ``.npz`` file (arrays + strategy, arm hash and settings as JSON).

        Args:
            filename: the file to write; must end in ``.npz``.

        Raises:
            SimulationError: ``filename`` does not end in ``.npz``.
        """
        filename = str(filename)
        if not filename.endswith(".npz"):
            raise SimulationError(f"filename {filename!r}: Simulation.save writes .npz files")
        arrays = {k: getattr(self, k) for k in (*self._ARRAYS, "modal")}
        meta = {
            "strategy": self.strategy,
            "arm_hash": self.arm_hash,
            "settings": self.settings,
            "wall_time": self.wall_time,
            "validity": self.validity,
        }
        np.savez_compressed(filename, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, filename: str | os.PathLike[str]) -> Simulation:
        """Read a simulation written by :meth:`save`.

        Args:
            filename: the ``.npz`` file.

        Returns:
            The :class:`Simulation`.

        Raises:
            MissingFileError: ``filename`` does not exist.
        """
        filename = str(filename)
        if not os.path.isfile(filename):
            raise MissingFileError(f"simulation file {filename!r} does not exist")
        with np.load(filename, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in (*cls._ARRAYS, "modal")}
        return cls(**arrays, **meta)

    def check_arm(self, arm: Arm) -> None:
        """Check that the simulation was made for ``arm``.

        Args:
            arm: the arm.

        Raises:
            ArmMismatchError: the simulation was made for another arm.
        """
        arm.check_hash(self.arm_hash, "simulation")
