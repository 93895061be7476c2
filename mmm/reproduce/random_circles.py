"""The robustness study of the followable-plans work: the strategies on random reachable circles.

:func:`run` draws a seeded family of reachable circles of the paper arm
(:func:`mmm.paths.random_circles`: radius 0.1-0.25 m, 120 samples over 4 s, s-curve time law),
plans each with the default whole-path optimiser (:func:`mmm.plan`, ``seed``) and simulates it
in closed loop with ``none``, ``fixed``, ``tip``, ``full`` and ``full`` with the dynamic
feed-forward (:func:`mmm.simulate`, validity monitor on ``"warn"`` so that every run is
reported, never dropped).  ``python examples/random_circles.py`` prints the table that README
shows; ``tests/simulation/test_random_circles.py`` checks README's numbers against a run.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import paths
from ..errors import CompensationWarning, SingularityWarning, ValidityWarning
from ..planner import plan as make_plan
from ..simulation import SimulationOptions, simulate
from .scenario import paper_arm

if TYPE_CHECKING:
    from ..kinematics import Arm

__all__ = ["COLUMNS", "CircleRow", "RandomCircleStudy", "run"]

#: the table's columns: (label, strategy, feed-forward)
COLUMNS = (
    ("none", "none", False),
    ("fixed", "fixed", False),
    ("tip", "tip", False),
    ("full", "full", False),
    ("full+ff", "full", True),
)


@dataclass(frozen=True)
class CircleRow:
    """One circle of the study.

    Attributes:
        center: the circle's centre (m).
        radius: its radius (m).
        rms_m: tip error RMS per column label (m).
        max_m: tip error max per column label (m).
        valid: the validity verdict per column label.
        peak_deflection_m: the largest |eps| of ``full`` (m).
    """

    center: tuple[float, ...]
    radius: float
    rms_m: dict[str, float]
    max_m: dict[str, float]
    valid: dict[str, bool]
    peak_deflection_m: float


@dataclass(frozen=True)
class RandomCircleStudy:
    """The study's result: one :class:`CircleRow` per circle, in the family's order.

    Attributes:
        rows: the circles.
        family_seed: the seed of :func:`mmm.paths.random_circles`.
        plan_seed: the seed of :func:`mmm.plan` and of the simulations.
        settings: the study's settings (samples, duration s, time law, radius m).
    """

    rows: list[CircleRow]
    family_seed: int
    plan_seed: int
    settings: dict[str, Any] = field(default_factory=dict)

    def column(self, label: str, stat: str = "rms") -> np.ndarray:
        """One column over the circles (m): ``stat`` is ``"rms"`` or ``"max"``."""
        key = "rms_m" if stat == "rms" else "max_m"
        return np.array([getattr(r, key)[label] for r in self.rows])

    def ratio(self, num: str = "none", den: str = "full") -> np.ndarray:
        """Per circle, RMS of ``num`` over RMS of ``den``."""
        return self.column(num) / self.column(den)

    def markdown(self) -> str:
        """The table README shows (tip error RMS per strategy, mm; worst and median rows)."""
        labels = [c[0] for c in COLUMNS]
        head = "| circle (centre, radius) | " + " | ".join(f"`{x}`" for x in labels)
        lines = [head + " | `none` / `full` |", "|---" * (len(labels) + 2) + "|"]
        for i, r in enumerate(self.rows):
            cells = []
            for x in labels:
                s = f"{1e3 * r.rms_m[x]:.3g}"
                cells.append(s if r.valid[x] else s + " (invalid)")
            c = ", ".join(f"{v:.3f}" for v in r.center)
            ratio = r.rms_m["none"] / r.rms_m["full"]
            lines.append(
                f"| {i}: ({c}) m, {r.radius:.3f} m | " + " | ".join(cells) + f" | {ratio:.0f}x |"
            )
        ratios = self.ratio()
        for name, fn, ratio_cell in (
            ("median", np.median, f"{np.median(ratios):.0f}x"),
            ("worst", np.max, f"{np.min(ratios):.0f}x (least)"),
        ):
            cells = [f"{1e3 * fn(self.column(x)):.3g}" for x in labels]
            lines.append(f"| **{name}** | " + " | ".join(cells) + f" | {ratio_cell} |")
        return "\n".join(lines)

    def summary(self) -> dict[str, Any]:
        """JSON-ready: per column the RMS of every circle (m), its median and worst (m)."""
        return {
            "family_seed": self.family_seed,
            "plan_seed": self.plan_seed,
            "settings": self.settings,
            "circles": [
                {
                    "center_m": list(r.center),
                    "radius_m": r.radius,
                    "rms_m": r.rms_m,
                    "max_m": r.max_m,
                    "valid": r.valid,
                    "peak_deflection_m": r.peak_deflection_m,
                }
                for r in self.rows
            ],
            "median_rms_m": {c[0]: float(np.median(self.column(c[0]))) for c in COLUMNS},
            "worst_rms_m": {c[0]: float(np.max(self.column(c[0]))) for c in COLUMNS},
        }


def run(
    count: int = 8,
    family_seed: int = 0,
    plan_seed: int = 0,
    arm: Arm | None = None,
    samples: int = 120,
    duration: float = 4.0,
    paper_law: bool = False,
    progress: Callable[[int, int, str], object] | None = None,
) -> RandomCircleStudy:
    """Plan and simulate every strategy on ``count`` random reachable circles.

    Args:
        count: number of circles.
        family_seed: seed of :func:`mmm.paths.random_circles`.
        plan_seed: seed of :func:`mmm.plan` and :func:`mmm.simulate`.
        arm: the arm (default: the paper arm).
        samples: samples per circle.
        duration: seconds per circle.
        paper_law: simulate with the paper's compensation law
            (:meth:`~mmm.simulation.SimulationOptions.paper`: one-step eq. 11 on every mode,
            2 Hz micro gains) instead of the default endpoint law.
        progress: called as ``progress(done, total, note)`` after each circle (e.g. an
            :class:`mmm.Progress`).

    Returns:
        a :class:`RandomCircleStudy`.
    """
    arm = arm or paper_arm()
    circles = paths.random_circles(arm, count, family_seed, samples=samples, duration=duration)
    rows = []
    for i, path in enumerate(circles):
        plan = make_plan(arm, path, seed=plan_seed)
        rms, mx, valid = {}, {}, {}
        peak = 0.0
        for label, strategy, ff in COLUMNS:
            if paper_law:
                opts = SimulationOptions.paper(arm, feedforward=ff, validity="warn")
            else:
                opts = SimulationOptions(feedforward=ff, validity="warn")
            with warnings.catch_warnings():
                for w in (SingularityWarning, CompensationWarning, ValidityWarning):
                    warnings.simplefilter("ignore", w)
                sim = simulate(arm, plan, strategy=strategy, options=opts, seed=plan_seed)
            rms[label] = sim.tip_error_rms
            mx[label] = sim.tip_error_max
            valid[label] = sim.valid
            if label == "full":
                peak = float(np.max(np.abs(sim.eps)))
        p = path.params
        rows.append(
            CircleRow(
                center=tuple(float(v) for v in p["center"]),
                radius=float(np.linalg.norm(np.subtract(p["start"], p["center"]))),
                rms_m=rms,
                max_m=mx,
                valid=valid,
                peak_deflection_m=peak,
            )
        )
        if progress is not None:
            progress(i + 1, len(circles), f"circle {i + 1}: full {1e3 * rms['full']:.3g} mm RMS")
    settings = {"samples": samples, "duration_s": duration, "time_law": "s-curve",
                "radius_m": [0.1, 0.25], "law": "paper" if paper_law else "endpoint"}  # fmt: skip
    return RandomCircleStudy(rows, family_seed, plan_seed, settings)
