"""A whole UR5 (6 joints, redundant for the 3-D division point) as the flexible macro.

The UR5 of example-robot-data keeps every joint; ``urdf/micro_3dof.urdf`` is mounted at its
flange (``tool0``) with :func:`mmm.compose` (no ``replace``), and ``urdf/ur5_macro.toml``
annotates the upper arm and the forearm as thin-walled aluminium tubes (outer diameter 40 mm,
wall 1.5 mm, EI = 2360 N m^2; the UR5's link masses).  The macro's three spare joints are
resolved by the rule of docs/redundancy.md (closest to the previous sample's configuration in
the eq. (33) metric, joint limits as an active set; on the cold first sample the planner
searches the self-motion for the largest compensability).  The script plans a 3-D circle (GA),
simulates it on the flexible model with the paper's compensation and without, and writes a
static meshcat page, a figure and ``summary.json`` into ``--out`` (default ``ur5_macro_out/``).

    python examples/ur5_macro.py --out ur5_macro_out [--quick] [--screenshot]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import mmm
from mmm.files import atomic_write_text, save_figure
from mmm.planner.general_evaluator import GeneralEvaluator
from mmm.planner.region import division_region
from mmm.simulation import default_gains

HERE = Path(__file__).resolve().parent
URDF_DIR = HERE.parent / "urdf"

#: joint angles (rad) of a comfortable pose of the whole UR5 + micro: the circle's centre
Q_CENTRE = np.array([0.3, -1.2, 1.6, -1.0, -1.5, 0.0, 0.2, 0.5, -1.0])
#: GA options of the example (the first sample's population, then every sample's)
GA = {"population": 12, "generations": 8, "bits": 3, "first_population": 48}


def ur5_macro_arm() -> mmm.Arm:
    """The whole UR5 (flexible upper arm and forearm) with micro_3dof at its flange."""
    return mmm.compose("ur5", "micro_3dof", "tool0", URDF_DIR / "ur5_macro.toml")


def circle_path(arm: mmm.Arm, samples: int) -> mmm.Path:
    """A 3-D circle of radius 0.1 m about the tip at Q_CENTRE, tilted out of the vertical, 2 s."""
    centre = arm.tip(Q_CENTRE)
    normal = np.array([np.cos(0.5), np.sin(0.5), 0.6])
    normal /= np.linalg.norm(normal)
    radial = np.cross(normal, [0.0, 0.0, 1.0])
    radial /= np.linalg.norm(radial)
    return mmm.paths.circle(
        center=centre, start=centre + 0.1 * radial, samples=samples, duration=2.0, normal=normal
    )


def self_motion_gain(arm: mmm.Arm, p: np.ndarray, bits: int) -> dict:
    """Best first-sample ``Ic`` over the whole coarse division grid of ``p``: with the
    self-motion search (docs/redundancy.md) and with the self-motion closest to the neutral
    configuration only."""
    ev = GeneralEvaluator(arm)
    region = division_region(arm, p, bits=bits)
    g = region.all_genomes()
    pts, brs = region.division_points(g), region.branches_of(g)
    searched = float(np.nanmax(ev.evaluate_points(p, pts, brs, None, 1.0, 0.0, 2.5).compensability))
    ev.self_motion_seeds = ev.self_motion_seeds[:1]
    neutral = float(np.nanmax(ev.evaluate_points(p, pts, brs, None, 1.0, 0.0, 2.5).compensability))
    return {"grid_genomes": len(g), "best_ic_searched": searched, "best_ic_neutral": neutral}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="ur5_macro_out", help="output folder")
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--screenshot", action="store_true", help="also render the page to PNG")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arm = ur5_macro_arm()
    print(arm)
    samples = 12 if args.quick else 40
    path = circle_path(arm, samples)

    c0 = time.process_time()
    plan = mmm.plan(arm, path, a1=1.0, a2=1.0, lam=2.5, seed=0, optimizer="ga", **GA)
    plan_cpu = time.process_time() - c0
    tip_err = max(np.linalg.norm(arm.tip(q) - p) for q, p in zip(plan.q, path.points, strict=True))
    steps = np.abs(arm.joint_difference(plan.q[1:], plan.q[:-1])).max()
    inside = bool(np.all((plan.q >= arm.lower) & (plan.q <= arm.upper)))
    print(
        f"planned {samples} samples: {1e3 * plan_cpu / samples:.0f} ms CPU per sample; "
        f"max |tip - path| {tip_err:.2e} m; largest joint step {steps:.3f} rad"
    )
    gains_ic = [self_motion_gain(arm, p, GA["bits"]) for p in path.points[:: max(1, samples // 5)]]
    ratio = [g["best_ic_searched"] / g["best_ic_neutral"] for g in gains_ic]
    gain = {
        "task_points": len(gains_ic),
        "best_ic_searched": [g["best_ic_searched"] for g in gains_ic],
        "best_ic_neutral": [g["best_ic_neutral"] for g in gains_ic],
        "gain_median": float(np.median(ratio) - 1.0),
        "gain_max": float(np.max(ratio) - 1.0),
    }

    gains = default_gains(arm, macro_hz=3.0, micro_hz=15.0)
    # dt = 0.2 ms: the flexible UR5 diverges numerically with 1 ms steps (modes up to 58 Hz)
    sims = {s: mmm.simulate(arm, plan, strategy=s, dt=2e-4, gains=gains) for s in ("full", "none")}
    mmm.view(arm, plan=plan, sim=sims["full"], html=out / "ur5_macro.html")
    if args.screenshot:  # a PNG of the page, when a headless Chromium is available
        from mmm.viewer.browser import find_chromium, screenshot

        if find_chromium() is not None:
            screenshot(out / "ur5_macro.html", out / "ur5_macro_page.png", budget_ms=1500)

    fig, ax = plt.subplots(figsize=(7, 3.2))
    for s, sim in sims.items():
        ax.plot(sim.t, 1e3 * np.linalg.norm(sim.tip - sim.tip_desired, axis=1), label=s, lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|tip error| (mm)")
    ax.set_title("whole UR5 (flexible upper arm, forearm) + micro_3dof at the flange")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "ur5_macro_tip_error.png", dpi=120)
    plt.close(fig)

    summary = {
        "arm": repr(arm),
        "samples": samples,
        "ga": GA,
        "plan_ms_per_sample_cpu": 1e3 * plan_cpu / samples,
        "max_plan_tip_error_m": float(tip_err),
        "largest_joint_step_rad": float(steps),
        "within_joint_limits": inside,
        "mean_compensability": float(np.mean(plan.compensability)),
        "first_sample_self_motion": gain,
        "natural_frequencies_hz": [
            float(f) for f in mmm.natural_frequencies(arm, plan.q[0]) / (2 * np.pi)
        ],
        "tip_error": {
            s: {"rms_m": float(sim.tip_error_rms), "max_m": float(sim.tip_error_max)}
            for s, sim in sims.items()
        },
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    for s, v in summary["tip_error"].items():
        print(f"{s:>5}: tip error RMS {1e3 * v['rms_m']:.3f} mm, max {1e3 * v['max_m']:.3f} mm")
    print(
        f"first-sample self-motion search at {gain['task_points']} task points: best Ic "
        f"+{100 * gain['gain_median']:.1f} % (median), +{100 * gain['gain_max']:.1f} % (max)"
    )
    print(f"wrote {out}/ur5_macro.html, ur5_macro_tip_error.png, summary.json")
    return summary


if __name__ == "__main__":
    main()
