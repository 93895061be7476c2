"""Closed-loop part of ``mmm reproduce``: the four strategies on the reproduction path.

:func:`run` simulates ``none``, ``fixed``, ``tip`` and ``full`` (:func:`mmm.simulate`) on the
paper arm along the reproduction path, writes ``sim_tip_error.png`` (tip error against time, and
the micro correction of ``tip`` and ``full``) and one ``sim_<strategy>.npz`` per strategy into
``out_dir``, and returns the metrics to merge into ``summary.json``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path as _FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import paths
from ..errors import CompensationWarning, SingularityWarning
from ..files import save_figure
from ..planner import plan as make_plan
from ..simulation import simulate
from .scenario import VARIANT, paper_arm, reproduction_path

if TYPE_CHECKING:
    from ..kinematics import Arm
    from ..paths import Path
    from ..planner import Plan
    from ..simulation import Simulation

__all__ = ["STRATEGIES", "STRATEGY_COLORS", "run"]

STRATEGIES = ("none", "fixed", "tip", "full")
#: the label of mmm's own plan in the figure: the whole-path optimiser, s-curve time law
WHOLE_PATH = "full, whole-path plan"
#: one colour per strategy, the same in both panels of the figure
STRATEGY_COLORS = {
    "none": "0.35",
    "fixed": "tab:purple",
    "tip": "tab:red",
    "full": "tab:blue",
    WHOLE_PATH: "tab:green",
}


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
    fmt: str = "png",
    step: Callable[[str], object] | None = None,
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
        fmt: the figure's file format (``png``, ``pdf`` or ``svg``).
        step: called with a short description after each simulation, plan and the figure.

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
            if strategy == "tip":
                # expected for the folded baseline: its settings record what it cancelled
                warnings.simplefilter("ignore", CompensationWarning)
            sims[strategy] = simulate(arm, plan, strategy=strategy, seed=seed)
        sims[strategy].save(out / f"sim_{strategy}.npz")
        if step is not None:
            step(f"closed-loop simulation, strategy {strategy}")
    # beside the paper's plan, mmm's own: the whole-path plan of the same circle, starting and
    # ending at rest (s-curve time law)
    own_path = plan.path.retimed(plan.path.duration, time_law="s-curve")
    own = make_plan(arm, own_path, seed=seed)
    if step is not None:
        step("whole-path plan, s-curve")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        sims[WHOLE_PATH] = simulate(arm, own, strategy="full", seed=seed)
    sims[WHOLE_PATH].save(out / "sim_full_whole_path.npz")
    if step is not None:
        step("closed-loop simulation, whole-path plan")
    figure = f"sim_tip_error.{fmt}"
    _plot(arm, sims, out / figure)
    if step is not None:
        step("closed-loop figure")
    first = sims["full"]
    result = {
        "simulation": {
            "strategies": {s: sims[s].summary() for s in STRATEGIES},
            "whole_path_full": sims[WHOLE_PATH].summary(),
            "settings": {
                k: first.settings[k] for k in ("dt", "substeps", "n_segments", "kp", "kd")
            },
            "real_time_factor": float(np.mean([s.real_time_factor for s in sims.values()])),
            "figure": figure,
            "path": {"kind": plan.path.kind, "params": plan.path.params},
        }
    }
    return result


def _plot(arm: Arm, sims: dict[str, Simulation], filename: str | os.PathLike[str]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for s, sim in sims.items():
        ax1.semilogy(
            sim.t,
            np.maximum(1e3 * sim.tip_error, 1e-4),
            color=STRATEGY_COLORS.get(s),
            lw=1,
            label=f"{s}: rms {1e3 * sim.tip_error_rms:.2f} mm, max {1e3 * sim.tip_error_max:.2f} mm",
        )
    ax1.set_ylabel("tip error (mm, log scale)")
    ax1.set_title("(a) tip error |p - p_desired| (mm), per compensation strategy", fontsize=9)
    ax1.legend(fontsize=7, ncols=2, title="strategy (colour)", title_fontsize=7)
    styles = ("-", "--", ":", "-.")
    names = [arm.joint_names[arm.n_macro + j] for j in range(arm.n_micro)]
    for s in ("tip", "full"):
        c = sims[s].micro_correction
        for j in range(c.shape[1]):
            ax2.plot(sims[s].t, c[:, j], styles[j % len(styles)], color=STRATEGY_COLORS[s], lw=1,
                     label=f"{s}: {names[j] if j < len(names) else j + 1}")  # fmt: skip
    ax2.set_ylabel("micro correction (rad)")
    ax2.set_xlabel("t (s)")
    ax2.set_title("(b) micro joint correction (rad): colour = strategy, line style = micro joint",
                  fontsize=9)  # fmt: skip
    ax2.legend(fontsize=7, ncols=2)
    fig.suptitle("Closed-loop tracking on the flexible paper arm (assumed-modes model, 1 ms "
                 f"control)\n{VARIANT}", fontsize=10)  # fmt: skip
    save_figure(fig, filename, dpi=120)
