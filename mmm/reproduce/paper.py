"""``mmm reproduce``: analogues of the paper's Figs. 1-5 and the numbers behind them.

:func:`run` plans the reproduction path on the paper arm for the three weightings of section 3
((a1, a2) = (1, 1), (1, 0), (0, 1)), builds the two baselines of Fig. 5 and runs the kinematic
sinusoidal-disturbance test, then writes PNG figures (matplotlib, Agg) and ``summary.json``.

The paper's own circle (start (1.1, 0), centre (1.1, 0.5)) reaches 1.708 m from the base of an
arm whose reach is 1.32 m, so it cannot be planned; the reproduction uses a reachable variant
(:data:`REPRODUCTION_CIRCLE`: centre (0.6, 0.3) m, start (0.6, 0.05) m, radius 0.25 m), which
stays inside the macro's own reach so that the "division point on the tip" baseline exists at
every sample.  Every caption says so, and ``summary.json`` records the refusal message of the
literal path.
"""

from __future__ import annotations

import json
import logging
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import paths
from ..errors import InputError, SingularityWarning, UnreachableError
from ..files import atomic_write_text, save_figure
from ..linalg import wrap_angle
from ..planner import plan as make_plan
from ..planner import plan_baseline
from . import closed_loop
from .scenario import (
    CASE_TITLES,
    CASES,
    DISTURBANCE_AMPLITUDE,
    DISTURBANCE_FREQUENCY,
    PAPER_CIRCLE,
    VARIANT,
    paper_arm,
    reproduction_path,
)

if TYPE_CHECKING:
    from ..kinematics import Arm
    from ..paths import Path
    from ..planner import Plan

__all__ = [
    "EXACT_ITERATIONS",
    "FIG5_RATE",
    "FIGURE_FORMATS",
    "disturbance_test",
    "run",
    "settle_generations",
]

EXACT_ITERATIONS = 20  # Newton steps of the exact compensation shown beside the paper's one step
FIG5_RATE = 200.0  # Hz: Fig. 5's sinusoid evaluated at 100 points per period of 2 Hz
FIGURE_FORMATS = ("png", "pdf", "svg")
_log = logging.getLogger("mmm.reproduce")
_VARIANT = VARIANT


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def disturbance_test(
    arm: Arm,
    plan: Plan,
    amplitude: float = DISTURBANCE_AMPLITUDE,
    frequency: float = DISTURBANCE_FREQUENCY,
    iterations: int = 1,
    rate: float | None = None,
) -> dict[str, np.ndarray]:
    """Fig. 5's kinematic test: ``delta(t) = amplitude sin(2 pi f t)`` on every deflection
    coordinate, compensated by the micro for plans whose micro takes part ("full", "tip"):
    ``iterations=1`` is the paper's one-step correction (eq. 11 with the sign of
    docs/design.md), more iterations the exact correction on the deflected kinematics
    (:meth:`mmm.Arm.compensate`).  A "fixed" plan's micro stays put.

    Args:
        arm: the arm.
        plan: a plan made for ``arm`` (N samples).
        amplitude: amplitude of the deflection, m on ``eps`` and rad on ``alpha``.
        frequency: frequency of the deflection, Hz.
        iterations: Newton steps of the compensation (1: the paper's one step).
        rate: evaluate at this rate (Hz) between the plan's first and last sample, the joint
            angles interpolated linearly in time between samples (``None``: at the plan's
            samples).  The sinusoid needs it: 120 samples over 4 s resolve 2 Hz with 15
            points per period only.

    Returns:
        A dict of arrays (T = N, or the number of times at ``rate``): ``t`` (T,) s,
        ``error_before`` / ``error_after`` (T,) m, ``micro_before`` / ``micro_after`` (T, m)
        rad (``micro_after - micro_before`` wrapped to (-pi, pi]), ``damped`` (T,) bool.

    Raises:
        InputError: ``rate`` not a finite number > 0.
    """
    nf, k = len(arm.flexible), arm.planes_per_link
    shape = (nf,) if k == 1 else (nf, k)
    if rate is None:
        t = np.asarray(plan.t, dtype=float)
        qs = np.asarray(plan.q, dtype=float)
    else:
        if not (np.isfinite(rate) and rate > 0):
            raise InputError(f"rate = {rate!r} Hz; expected a finite number > 0")
        t0, t1 = float(plan.t[0]), float(plan.t[-1])
        t = t0 + np.arange(int(np.floor((t1 - t0) * rate + 1e-9)) + 1) / rate
        qs = np.column_stack([np.interp(t, plan.t, plan.q[:, j]) for j in range(arm.n_joints)])
    s = amplitude * np.sin(2 * np.pi * frequency * t)
    before = np.empty(len(t))
    after = np.empty(len(t))
    m_before = qs[:, arm.micro_idx]
    m_after = m_before.copy()
    damped = np.zeros(len(t), dtype=bool)
    for i, q in enumerate(qs):
        eps = np.full(shape, s[i])
        alpha = np.full(shape, s[i])
        p = arm.tip(q)
        before[i] = np.linalg.norm(arm.tip(q, eps, alpha) - p)
        if plan.strategy == "fixed":
            after[i] = before[i]
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SingularityWarning)
            c = arm.compensate(q, eps, alpha, iterations=iterations, warn=False)
        after[i] = c.residual
        # the adjustment taken the short way round, in (-pi, pi] (an equivalent pose)
        m_after[i] = m_before[i] + wrap_angle(c.q[arm.micro_idx] - m_before[i])
        damped[i] = c.damped
    return {
        "t": t,
        "error_before": before,
        "error_after": after,
        "micro_before": m_before,
        "micro_after": m_after,
        "damped": damped,
    }


def _total(arm: Arm, plan: Plan) -> float:
    """The path's total objective ``sum_k G_k`` (case a weights, ``G_0 = -Ic_0``)."""
    ic = np.asarray(plan.compensability, dtype=float)
    ie = np.asarray(plan.energy, dtype=float)
    return float(-ic[0] + np.sum(ie[1:] - ic[1:]))


def _rms(x: Any) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


MACRO_COLOR = "0.45"  # grey: the macro (flexible) links, in every figure
MICRO_COLOR = "tab:orange"  # orange: the micro (rigid) links


def _draw_arm(ax, arm, q, **kw):
    pts = arm.planar_chain.points(q)
    j = np.vstack([pts.joints, pts.tip[None]])
    M = arm.n_macro
    ax.plot(j[: M + 1, 0], j[: M + 1, 1], "-", color=MACRO_COLOR, lw=2.2, **kw)
    ax.plot(j[M:, 0], j[M:, 1], "-", color=MICRO_COLOR, lw=1.4, **kw)
    ax.plot(j[:-1, 0], j[:-1, 1], "o", color="k", ms=2.0, **kw)


def _arm_legend() -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color=MACRO_COLOR, lw=2.2, label="macro links (flexible)"),
        Line2D([], [], color=MICRO_COLOR, lw=1.4, label="micro links (rigid)"),
        Line2D([], [], color="k", marker="o", ms=2.0, ls="none", label="joints"),
        Line2D([], [], color="k", marker="s", ms=6, ls="none", label="base"),
    ]


def _joint_color(arm: Arm, j: int) -> str:
    """Greys for macro joints, oranges and browns for micro ones (as the links are drawn)."""
    if j < arm.n_macro:
        return ("0.1", "0.5", "0.7")[j % 3]
    return ("tab:orange", "saddlebrown", "goldenrod")[(j - arm.n_macro) % 3]


def _joint_label(arm: Arm, j: int) -> str:
    return f"{arm.joint_names[j]} ({'macro' if j < arm.n_macro else 'micro'})"


def _fig1(arm: Arm, plans: dict[str, Plan], path: Path, fn: FsPath, n_snap: int) -> None:
    fig = _figure(13, 5.0)
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    idx = np.linspace(0, len(path) - 1, n_snap).round().astype(int)
    for ax, (c, plan) in zip(axes, plans.items(), strict=True):
        ax.plot(path.points[:, 0], path.points[:, 1], "b-", lw=1, label="task path (tip)")
        ax.plot(plan.division_points[:, 0], plan.division_points[:, 1], "g--", lw=1,
                label="division point (macro tip)")  # fmt: skip
        for i in idx:
            _draw_arm(ax, arm, plan.q[i], alpha=0.35 + 0.65 * i / max(len(path) - 1, 1))
        ax.plot(0, 0, "ks", ms=6)
        ax.set_aspect("equal")
        ax.set_title(CASE_TITLES[c], fontsize=9)
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    handles, _ = axes[0].get_legend_handles_labels()
    fig.legend(handles=handles + _arm_legend(), loc="outside lower center", ncols=6, fontsize=8,
               title=f"{n_snap} snapshots, fainter = earlier", title_fontsize=8)  # fmt: skip
    fig.suptitle(f"Fig. 1 analogue: planned arm configurations\n{_VARIANT}", fontsize=10)
    save_figure(fig, fn, dpi=110)


def _fig2(arm: Arm, plans: dict[str, Plan], fn: FsPath) -> None:
    fig = _figure(13, 4.6)
    axes = fig.subplots(1, 3, sharey=True)
    for ax, (c, plan) in zip(axes, plans.items(), strict=True):
        for j in range(arm.n_joints):
            ax.plot(plan.t, plan.q[:, j], "-" if j < arm.n_macro else "--",
                    color=_joint_color(arm, j), label=_joint_label(arm, j))  # fmt: skip
        ax.set_title(CASE_TITLES[c], fontsize=9)
        ax.set_xlabel("t (s)")
    axes[0].set_ylabel("joint angle (rad, unwrapped)")
    handles, _ = axes[0].get_legend_handles_labels()
    fig.legend(handles=handles, loc="outside lower center", ncols=arm.n_joints, fontsize=8,
               title="solid grey: macro joints, dashed orange: micro joints", title_fontsize=8)  # fmt: skip
    fig.suptitle(f"Fig. 2 analogue: planned joint angles\n{_VARIANT}", fontsize=10)
    save_figure(fig, fn, dpi=110)


def _fig3(plans: dict[str, Plan], fn: FsPath) -> None:
    fig = _figure(7.5, 4.6)
    ax = fig.subplots()
    for (c, plan), ls in zip(plans.items(), ("-", "--", ":"), strict=False):
        ax.plot(plan.t, plan.compensability, ls, label=CASE_TITLES[c])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("compensability Ic (eq. 32, dimensionless)")
    ax.legend(fontsize=8, title="weighting of the planner", title_fontsize=8)
    fig.suptitle(f"Fig. 3 analogue: compensability along the path\n{_VARIANT}", fontsize=9)
    save_figure(fig, fn, dpi=110)


def settle_generations(fitness_history: Any) -> np.ndarray:
    """Per sample, the first generation (1-based) whose best fitness equals the final best.

    Args:
        fitness_history: best fitness per sample and generation, (N, G).

    Returns:
        The generations (N,) int, in 1..G.
    """
    hist = np.asarray(fitness_history, dtype=float)
    return np.array([int(np.argmax(h <= h[-1] + 1e-15)) + 1 for h in hist], dtype=int)


def _fig4(plan: Plan, samples: list[int], fn: FsPath) -> None:
    fig = _figure(12, 4.6)
    ax, hx = fig.subplots(1, 2, width_ratios=[1.3, 1])
    gens = np.arange(1, plan.fitness_history.shape[1] + 1)
    for i, color in zip(samples, ("tab:blue", "tab:red", "tab:green"), strict=False):
        note = " (first sample: a1=1, a2=0)" if i == 0 else ""
        ax.plot(gens, plan.fitness_history[i], "-", color=color, label=f"sample {i}{note}: best")
        ax.plot(gens, plan.mean_fitness_history[i], ":", color=color,
                label=f"sample {i}: population mean")  # fmt: skip
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness G = a2 Ie - a1 Ic (minimised)")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.legend(fontsize=7, title="solid: best, dotted: mean", title_fontsize=7)
    ax.set_title("(a) fitness per generation, two samples", fontsize=9)
    settle = settle_generations(plan.fitness_history)
    n_gen = plan.fitness_history.shape[1]
    hx.hist(settle, bins=np.arange(0.5, n_gen + 1.5, max(1, n_gen // 25)), color="tab:blue")
    med = float(np.median(settle))
    hx.axvline(med, color="k", ls="--", lw=1, label=f"median {med:.0f}")
    hx.axvline(100, color="tab:red", ls=":", lw=1, label="100 generations (paper)")
    hx.set_xlabel("generation at which the final best is first reached")
    hx.set_ylabel("samples")
    hx.set_title(f"(b) settle generation, all {len(settle)} samples of case a", fontsize=9)
    hx.legend(fontsize=7)
    fig.suptitle(f"Fig. 4 analogue: GA convergence, case a (a1=1, a2=1), {n_gen} generations\n"
                 f"{_VARIANT}", fontsize=9)  # fmt: skip
    save_figure(fig, fn, dpi=110)


def _fig5(
    arm: Arm,
    tests: dict[str, dict[str, np.ndarray]],
    exact: dict[str, dict[str, np.ndarray]],
    fn: FsPath,
) -> None:
    titles = {
        "fixed": "(a) fixed micro (no compensation)",
        "tip": "(b) division point on the tip",
        "full": "(c) full scheme (case a)",
    }
    fig = _figure(13, 7.2)
    axes = fig.subplots(2, 3, sharex=True)
    colors = ("tab:orange", "saddlebrown")  # the micro joints, as in Fig. 2
    for col, (s, d) in enumerate(tests.items()):
        ax = axes[0, col]
        if s == "fixed":
            ax.plot(d["t"], 1e3 * d["error_before"], "r-", lw=1,
                    label="deflected tip error (the fixed micro corrects nothing)")  # fmt: skip
        else:
            ax.plot(d["t"], 1e3 * d["error_before"], "r-", lw=1, label="deflected, uncompensated")
            ax.plot(d["t"], 1e3 * d["error_after"], "b-", lw=1, label="after one-step correction")
            ax.plot(d["t"], 1e3 * exact[s]["error_after"], "g:", lw=1.4,
                    label="after exact correction (~0)")  # fmt: skip
        ax.set_title(f"{titles[s]}: tip error (mm)", fontsize=9)
        ax.set_ylabel("tip error (mm)")
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[1, col]
        for j in range(arm.n_micro):
            name = arm.joint_names[arm.n_macro + j]
            color = colors[j % len(colors)]
            ax.plot(d["t"], d["micro_before"][:, j], "--", color=color, lw=1,
                    label=f"{name} planned")  # fmt: skip
            if s != "fixed":
                ax.plot(d["t"], d["micro_after"][:, j], "-", color=color, lw=1,
                        label=f"{name} one-step")  # fmt: skip
                ax.plot(d["t"], exact[s]["micro_after"][:, j], ":", color=color, lw=1.4,
                        label=f"{name} exact")  # fmt: skip
        ax.set_title(f"{titles[s]}: micro joint angles (rad)", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("micro joint angle (rad)")
        ax.legend(fontsize=6.5, ncols=2 if s != "fixed" else 1, loc="best", framealpha=0.85)
    rate = 1.0 / float(np.median(np.diff(next(iter(tests.values()))["t"])))
    fig.suptitle(
        f"Fig. 5 analogue: deflection {DISTURBANCE_AMPLITUDE:g} sin(2 pi {DISTURBANCE_FREQUENCY:g} "
        f"t) on every eps (m) and alpha (rad), evaluated at {rate:.0f} Hz\n{_VARIANT}",
        fontsize=10,
    )
    save_figure(fig, fn, dpi=110)


def _case_numbers(plan: Plan) -> dict[str, Any]:
    dq = np.abs(np.diff(plan.q, axis=0))
    dt = np.diff(plan.t)
    return {
        "mean_Ic": float(np.mean(plan.compensability)),
        "min_Ic": float(np.min(plan.compensability)),
        "max_Ic": float(np.max(plan.compensability)),
        "total_joint_motion_rad": float(dq.sum()),
        "joint_motion_per_joint_rad": dq.sum(axis=0).tolist(),
        "max_joint_speed_rad_s": float((dq / dt[:, None]).max()),
        "sum_Ie": float(np.sum(plan.energy)),
        "planning_time_s": float(plan.timings.get("planning_time_s", 0.0)),
        "evaluations": int(plan.settings.get("evaluations", 0)),
    }


def _disturbance_numbers(d: dict[str, np.ndarray]) -> dict[str, Any]:
    adj = d["micro_after"] - d["micro_before"]
    rate = np.abs(wrap_angle(np.diff(adj, axis=0))) / np.diff(d["t"])[:, None]
    return {
        "tip_error_before_rms_m": _rms(d["error_before"]),
        "tip_error_before_max_m": float(np.max(d["error_before"])),
        "tip_error_after_rms_m": _rms(d["error_after"]),
        "tip_error_after_max_m": float(np.max(d["error_after"])),
        "micro_adjustment_max_rad": float(np.max(np.abs(adj))),
        "micro_adjustment_rms_rad": _rms(adj),
        "micro_adjustment_rate_max_rad_s": float(rate.max()) if rate.size else 0.0,
        "damped_samples": int(np.sum(d["damped"])),
    }


def _claims(
    cases: dict[str, dict[str, Any]],
    dist: dict[str, dict[str, Any]],
    exact: dict[str, dict[str, Any]],
    plans: dict[str, Plan],
) -> list[dict[str, Any]]:
    a, b, c = cases["a"], cases["b"], cases["c"]
    below = int(np.sum(plans["b"].compensability < plans["a"].compensability - 1e-12))
    hist = plans["a"].fitness_history
    reached = settle_generations(hist)
    full, tip, fixed = dist["full"], dist["tip"], dist["fixed"]
    xfull, xtip = exact["full"], exact["tip"]
    motion = {k: v["total_joint_motion_rad"] for k, v in cases.items()}
    return [
        {
            "claim": "compensability is largest for a1=1, a2=0 (Figs. 2-3)",
            "holds": b["mean_Ic"] >= max(a["mean_Ic"], c["mean_Ic"]),
            "evidence": f"mean Ic: a {a['mean_Ic']:.4g}, b {b['mean_Ic']:.4g}, "
            f"c {c['mean_Ic']:.4g}",
        },
        {
            "claim": "compensability increases with the weight a1: case a above case c",
            "holds": a["mean_Ic"] > c["mean_Ic"],
            "evidence": f"mean Ic: a (a1=1) {a['mean_Ic']:.4g}, c (a1=0) {c['mean_Ic']:.4g}",
        },
        {
            "claim": "at some positions case b's Ic is below case a's (initial states, Fig. 3)",
            "holds": below > 0,
            "evidence": f"{below} of {len(plans['a'])} samples",
        },
        {
            "claim": "joint angles change faster when energy is ignored (a2=0, Fig. 2)",
            "holds": motion["b"] > max(motion["a"], motion["c"]),
            "evidence": "total |dq|: " + ", ".join(f"{k} {v:.3g} rad" for k, v in motion.items()),
        },
        {
            "claim": "the GA's best fitness settles within the generations run (Fig. 4)",
            "holds": bool(np.median(reached) < hist.shape[1]),
            "evidence": f"median generation at which the final best is first reached: "
            f"{np.median(reached):.0f} of {hist.shape[1]}",
        },
        {
            "claim": "a fixed micro leaves the deflection's tip error uncompensated (Fig. 5a)",
            "holds": fixed["tip_error_after_rms_m"] > 3 * full["tip_error_after_rms_m"],
            "evidence": f"tip error RMS: fixed {1e3 * fixed['tip_error_after_rms_m']:.3g} mm, "
            f"full scheme (one step) {1e3 * full['tip_error_after_rms_m']:.3g} mm",
        },
        {
            "claim": "division on the tip: the (singular) micro compensates worse (Fig. 5b)",
            "holds": tip["tip_error_after_rms_m"] > 2 * full["tip_error_after_rms_m"],
            "evidence": f"one-step residual RMS: tip {1e3 * tip['tip_error_after_rms_m']:.3g} "
            f"mm, full {1e3 * full['tip_error_after_rms_m']:.3g} mm",
        },
        {
            "claim": "division on the tip gives more rapid micro motion (Fig. 5b)",
            "holds": xtip["micro_adjustment_rate_max_rad_s"]
            > xfull["micro_adjustment_rate_max_rad_s"],
            "evidence": f"exact compensation, max micro rate: tip "
            f"{xtip['micro_adjustment_rate_max_rad_s']:.3g} rad/s, full "
            f"{xfull['micro_adjustment_rate_max_rad_s']:.3g} rad/s; max adjustment: tip "
            f"{xtip['micro_adjustment_max_rad']:.3g} rad, full "
            f"{xfull['micro_adjustment_max_rad']:.3g} rad",
        },
        {
            "claim": "the full scheme compensates with smaller micro adjustments (Fig. 5c)",
            "holds": xfull["micro_adjustment_max_rad"] < xtip["micro_adjustment_max_rad"]
            and xfull["tip_error_after_rms_m"] < 1e-9,
            "evidence": f"exact compensation: residual {xfull['tip_error_after_rms_m']:.2g} m "
            f"with at most {xfull['micro_adjustment_max_rad']:.3g} rad of micro motion",
        },
    ]


def run(
    out_dir: str | os.PathLike[str],
    quick: bool = False,
    seed: int = 0,
    simulate: bool | None = None,
    fmt: str = "png",
    progress: Callable[[int, int, str], object] | None = None,
) -> dict[str, Any]:
    """Write the Fig. 1-5 analogues and ``summary.json`` into ``out_dir``; returns the summary.

    Args:
        out_dir: the output folder (created).
        quick: 30 samples, 30 generations, 6 bits (a few seconds; for tests).
        seed: random seed of the planning.
        simulate: also run the closed-loop simulation part (:mod:`mmm.reproduce.closed_loop`)
            and merge its numbers; default: on unless ``quick``.
        fmt: figure file format, one of :data:`FIGURE_FORMATS`.
        progress: called as ``progress(done, total, step)`` after each step (``step``: what
            was done), e.g. a progress bar.

    Returns:
        The summary written to ``summary.json`` (paths, planner settings, per-case numbers,
        the Fig. 5 test in m and rad, the paper's claims checked, wall time in s).

    Raises:
        InputError: ``fmt`` not one of :data:`FIGURE_FORMATS`, ``progress`` not callable.
    """
    if fmt not in FIGURE_FORMATS:
        raise InputError(f"figure format {fmt!r}; expected one of {', '.join(FIGURE_FORMATS)}")
    if progress is not None and not callable(progress):
        raise InputError(f"progress = {progress!r}; expected None or a callable(done, total, step)")
    if simulate is None:
        simulate = not quick
    t0 = time.perf_counter()
    total = 9 + (len(closed_loop.STRATEGIES) + 3 if simulate else 0)
    done = 0

    def step(what: str) -> None:
        nonlocal done
        done += 1
        _log.info("reproduce: %s (%.1f s)", what, time.perf_counter() - t0)
        if progress is not None:
            progress(done, total, what)

    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arm = paper_arm()
    samples = 30 if quick else 120
    options: dict[str, Any] = {"generations": 30, "population": 48, "bits": 6} if quick else {}
    literal = paths.circle(center=PAPER_CIRCLE["center"], start=PAPER_CIRCLE["start"], samples=120)
    try:
        paths.check_reachable(arm, literal)
        refusal = None
    except UnreachableError as e:
        refusal = {"message": str(e), "index": e.index, "missing_m": e.missing}
    path = reproduction_path(samples=samples, duration=4.0)
    # the paper's method for the paper's figures: its GA on the grid, per sample, the path
    # sampled uniformly in time, no joint limits
    paper: dict[str, Any] = {"optimizer": "ga", "refine": False, "check_limits": False}
    plans = {}
    for c, (a1, a2) in CASES.items():
        plans[c] = make_plan(arm, path, a1=a1, a2=a2, lam=2.5, seed=seed, **paper, **options)
        step(f"GA plan, case {c} (a1={a1:g}, a2={a2:g})")
    # beside it, mmm's whole-path plan of the same path (case a), whose total objective the
    # summary compares with the GA's greedy chain
    whole = make_plan(arm, path, a1=1.0, a2=1.0, lam=2.5, seed=seed, check_limits=False)
    step("whole-path plan, case a")
    baselines = {s: plan_baseline(arm, path, s, seed=seed) for s in ("fixed", "tip")}
    step("baselines fixed and tip")
    subjects = {"fixed": baselines["fixed"], "tip": baselines["tip"], "full": plans["a"]}
    rate = 60.0 if quick else FIG5_RATE
    tests = {s: disturbance_test(arm, p, rate=rate) for s, p in subjects.items()}
    step("Fig. 5 test, one-step correction")
    exact = {s: disturbance_test(arm, p, iterations=EXACT_ITERATIONS, rate=rate)
             for s, p in subjects.items()}  # fmt: skip
    step("Fig. 5 test, exact correction")
    figures = {
        "fig1": f"fig1_configurations.{fmt}",
        "fig2": f"fig2_joint_angles.{fmt}",
        "fig3": f"fig3_compensability.{fmt}",
        "fig4": f"fig4_ga_fitness.{fmt}",
        "fig5": f"fig5_disturbance.{fmt}",
    }
    fit_samples = [0, len(path) // 2]
    _fig1(arm, plans, path, out / figures["fig1"], 9 if quick else 13)
    _fig2(arm, plans, out / figures["fig2"])
    _fig3(plans, out / figures["fig3"])
    _fig4(plans["a"], fit_samples, out / figures["fig4"])
    _fig5(arm, tests, exact, out / figures["fig5"])
    step("figures 1-5")
    cases = {
        c: {"a1": CASES[c][0], "a2": CASES[c][1], **_case_numbers(p)} for c, p in plans.items()
    }
    dist = {s: _disturbance_numbers(d) for s, d in tests.items()}
    dist_exact = {s: _disturbance_numbers(d) for s, d in exact.items()}
    summary = {
        "quick": quick,
        "seed": seed,
        "arm": {"name": arm.name, "hash": arm.hash},
        "path": {"kind": "circle", "params": path.params, "samples": len(path)},
        "paper_path_refused": refusal,
        "planner_settings": {k: v for k, v in plans["a"].settings.items() if k != "a1"},
        "figures": figures,
        "fig1_fig2_fig3_cases": cases,
        "fig3_compensability": {c: p.compensability.tolist() for c, p in plans.items()},
        "fig4_fitness": {
            str(i): {
                "best": plans["a"].fitness_history[i].tolist(),
                "mean": plans["a"].mean_fitness_history[i].tolist(),
            }
            for i in fit_samples
        },
        "fig5_disturbance": {
            "amplitude": DISTURBANCE_AMPLITUDE,
            "frequency_hz": DISTURBANCE_FREQUENCY,
            "rate_hz": rate,
            "compensation": "one-step, eq. (11) with the sign of docs/design.md; damped inverse near "
            "micro singularities (the folded micro of 'tip')",
            "strategies": dist,
            "exact_compensation": {"iterations": EXACT_ITERATIONS, "strategies": dist_exact},
        },
    }
    summary["claims"] = _claims(cases, dist, dist_exact, plans)
    summary["whole_path"] = {
        "optimizer": "path",
        "total_objective": _total(arm, whole),
        "ga_chain_total_objective": _total(arm, plans["a"]),
        "mean_Ic": float(np.mean(whole.compensability)),
        "peak_acceleration_rad_s2": float(np.max(whole.peak_acceleration)),
        "ga_peak_acceleration_rad_s2": float(np.max(plans["a"].peak_acceleration)),
    }
    summary["fig4_settle_generation"] = settle_generations(plans["a"].fitness_history).tolist()
    if simulate:
        summary.update(
            closed_loop.run(out, summary, arm=arm, plan=plans["a"], seed=seed, fmt=fmt, step=step)
        )
    summary["wall_time_s"] = time.perf_counter() - t0
    atomic_write_text(out / "summary.json", json.dumps(_jsonable(summary), indent=1))
    step("summary.json")
    return summary


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return x
