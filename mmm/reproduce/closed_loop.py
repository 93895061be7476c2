"""Closed-loop part of ``mmm reproduce``: the four strategies on the reproduction path.

:func:`run` simulates ``none``, ``fixed``, ``tip`` and ``full`` (:func:`mmm.simulate`) on the
paper arm along the reproduction path, writes ``sim_tip_error.png`` (tip error against time, and
the micro correction of ``tip`` and ``full``) and one ``sim_<strategy>.npz`` per strategy into
``out_dir``, and returns the metrics to merge into ``summary.json``.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path as _FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import paths
from ..errors import SingularityWarning
from ..files import save_figure
from ..planner import plan as make_plan
from ..simulation import simulate
from .scenario import paper_arm, reproduction_path

if TYPE_CHECKING:
    from ..kinematics import Arm
    from ..paths import Path
    from ..planner import Plan
    from ..simulation import Simulation

__all__ = ["STRATEGIES", "run"]

STRATEGIES = ("none", "fixed", "tip", "full")
#: the label of mmm's own plan in the figure: the whole-path optimiser, s-curve time law
WHOLE_PATH = "full, whole-path plan"


def _path_from_summary(summary: dict[str, Any]) -> Path:
    spec = summary.get("path") if isinstance(summary, dict) else None
    if isinstance(spec, dict) and spec.get("kind") == "circle":
        p = spec.get("params", spec)
        try:
            return paths.circle(
                center=p["center"],
                start=p["start"],
                samples=int(spec.get("samples", p.get("samples", 120))),
                duration=float(p.get("duration", 4.0)),
                turns=float(p.get("turns", 1.0)),
                time_law=str(p.get("time_law", "constant")),
            )
        except (KeyError, TypeError, ValueError):
            pass
    return reproduction_path()


def run(
    out_dir: str | os.PathLike[str],
    summary: dict[str, Any] | None = None,
    arm: Arm | None = None,
    plan: Plan | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Simulate the four strategies; returns ``{"simulation": {...}}`` for ``summary.json``.

    Args:
        out_dir: the output folder (created) for ``sim_tip_error.png`` and the
            ``sim_<strategy>.npz`` files.
        summary: the reproduction's summary so far (its ``"path"`` entry, if a circle, gives
            the path; ``"quick": True`` shortens nothing here: a run takes about a minute).
        arm: reuse the caller's arm (default: the paper arm).
        plan: reuse the caller's plan (default: ``mmm.plan(arm, path, seed=seed)``).
        seed: random seed of the planning and of the ``"fixed"`` baseline.

    Returns:
        ``{"simulation": {...}}``: per strategy the metrics of
        :meth:`~mmm.simulation.Simulation.summary` (m, rad, rad/s, s), the settings (``dt``
        s, ``substeps``, ``n_segments``, ``kp`` 1/s^2, ``kd`` 1/s), the mean real-time factor,
        the figure's file name and the path.
    """
    summary = summary or {}
    out = _FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if arm is None:
        arm = paper_arm()
    if plan is None:
        plan = make_plan(
            arm, _path_from_summary(summary), seed=seed, optimizer="ga", refine=False,
            check_limits=False,
        )  # fmt: skip
    sims = {}
    for strategy in STRATEGIES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SingularityWarning)
            sims[strategy] = simulate(arm, plan, strategy=strategy, seed=seed)
        sims[strategy].save(out / f"sim_{strategy}.npz")
    # beside the paper's plan, mmm's own: the whole-path plan of the same circle, starting and
    # ending at rest (s-curve time law)
    own_path = plan.path.retimed(plan.path.duration, time_law="s-curve")
    own = make_plan(arm, own_path, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        sims[WHOLE_PATH] = simulate(arm, own, strategy="full", seed=seed)
    sims[WHOLE_PATH].save(out / "sim_full_whole_path.npz")
    _plot(sims, out / "sim_tip_error.png")
    first = sims["full"]
    result = {
        "simulation": {
            "strategies": {s: sims[s].summary() for s in STRATEGIES},
            "whole_path_full": sims[WHOLE_PATH].summary(),
            "settings": {
                k: first.settings[k] for k in ("dt", "substeps", "n_segments", "kp", "kd")
            },
            "real_time_factor": float(np.mean([s.real_time_factor for s in sims.values()])),
            "figure": "sim_tip_error.png",
            "path": {"kind": plan.path.kind, "params": plan.path.params},
        }
    }
    return result


def _plot(sims: dict[str, Simulation], filename: str | os.PathLike[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for s, sim in sims.items():
        ax1.semilogy(
            sim.t,
            np.maximum(1e3 * sim.tip_error, 1e-4),
            label=f"{s}: rms {1e3 * sim.tip_error_rms:.2f} mm, max {1e3 * sim.tip_error_max:.2f} mm",
        )
    ax1.set_ylabel("tip error (mm)")
    ax1.set_title("Closed-loop tracking on the flexible paper arm (assumed-modes model)")
    ax1.legend(fontsize=8)
    for s in ("tip", "full"):
        c = sims[s].micro_correction
        for j in range(c.shape[1]):
            ax2.plot(sims[s].t, c[:, j], label=f"{s}: micro joint {j + 1}")
    ax2.set_ylabel("micro correction (rad)")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, filename, dpi=120)
    plt.close(fig)
