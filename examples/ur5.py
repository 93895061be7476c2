"""A real robot description: the UR5 of example-robot-data as a flexible macro arm.

The UR5's upper arm and forearm are annotated as flexible beams (two bending planes each) by the
sidecar ``urdf/ur5_flexible.toml``; its wrist is replaced by the small rigid 3-DOF micro arm of
``urdf/micro_3dof.urdf`` with :func:`mmm.compose`.  The script plans a 3-D circle by task space
division (GA over a ball of division points, numeric split IK), simulates it on the flexible
model with the paper's compensation and without, and writes a static meshcat page, figures and
``summary.json`` into ``--out`` (default ``ur5_out/``).

    python examples/ur5.py --out ur5_out [--screenshot]

Runs in well under two minutes on a 2-core machine (``--quick`` for a shorter smoke run;
``--screenshot`` also renders the page to ``ur5_page.png`` with headless Chromium).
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
import pinocchio as pin

import mmm
from mmm import Progress
from mmm.files import atomic_write_text, save_figure
from mmm.kinematics import numeric_ik
from mmm.simulation import Disturbance, default_gains, sinusoid

HERE = Path(__file__).resolve().parent
URDF_DIR = HERE.parent / "urdf"

#: joint angles (rad) of a comfortable pose in front of the robot: the circle's centre
Q_CENTRE = np.array([0.3, -1.2, 1.6, 0.0, 0.9, -1.4])


def ur5_arm() -> mmm.Arm:
    """The UR5 (example-robot-data) with its wrist replaced by micro_3dof, annotated flexible."""
    share = mmm.example_robot_data_dir()
    ur5 = share / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    return mmm.compose(
        ur5,
        URDF_DIR / "micro_3dof.urdf",
        "wrist_1_joint",  # replaced, with everything outboard of it
        URDF_DIR / "ur5_flexible.toml",
        replace=True,
        # undo wrist_1's 90 deg pitch: the micro's yaw axis continues the forearm
        placement=pin.SE3(pin.utils.rotate("y", -np.pi / 2), np.zeros(3)),
        package_dirs=[share],
        name="ur5_flexible+micro_3dof",
    )


def error_norm(sim) -> np.ndarray:
    return np.linalg.norm(sim.tip - sim.tip_desired, axis=1)


def error_parts(arm, sim, every: int = 10) -> dict:
    """Split the tip error (m) into the deflection part ``tip - FK(q)`` (what the flexible
    links add to the rigid kinematics of the measured joints) and the joint part
    ``FK(q) - tip_desired`` (joint tracking, including the micro's correction)."""
    idx = np.arange(0, len(sim.t), every)
    rigid = np.array([arm.tip(q) for q in sim.q[idx]])
    defl = np.linalg.norm(sim.tip[idx] - rigid, axis=1)
    joint = np.linalg.norm(rigid - sim.tip_desired[idx], axis=1)
    return {
        "deflection_part_rms_m": float(np.sqrt(np.mean(defl**2))),
        "joint_part_rms_m": float(np.sqrt(np.mean(joint**2))),
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="ur5_out", help="output folder")
    ap.add_argument("--quick", action="store_true", help="fewer samples and generations")
    ap.add_argument(
        "--screenshot", action="store_true", help="also render the page to PNG (headless Chromium)"
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    t0 = time.perf_counter()

    arm = ur5_arm()
    print(arm)
    for f in arm.flexible:
        print(
            f"  flexible {f.link}: L = {f.length:.4f} m, rho_A = {f.rho_A:.2f} kg/m, "
            f"EI = {f.EI:g} / {f.EI_z:g} N m^2"
        )
    timings["load"] = time.perf_counter() - t0

    # a 3-D circle of radius 0.1 m, tilted 30 deg out of the vertical plane, 4 s
    centre = arm.tip(Q_CENTRE)
    normal = np.array([np.cos(0.5), np.sin(0.5), 0.6])
    normal /= np.linalg.norm(normal)
    radial = np.cross(normal, [0.0, 0.0, 1.0])
    radial /= np.linalg.norm(radial)
    samples = 30 if args.quick else 60
    path = mmm.paths.circle(
        center=centre, start=centre + 0.1 * radial, samples=samples, duration=2.0, normal=normal
    )

    t = time.perf_counter()
    ga = (
        {"population": 12, "generations": 8, "bits": 3}
        if args.quick
        else {"population": 16, "generations": 12}
    )
    bar = Progress(f"planning {samples} samples")  # a bar with ETA on a terminal, lines if piped
    plan = mmm.plan(arm, path, a1=1.0, a2=1.0, lam=2.5, seed=0, progress=bar, **ga)
    bar.done()
    timings["plan"] = time.perf_counter() - t
    tip_err = max(np.linalg.norm(arm.tip(q) - p) for q, p in zip(plan.q, path.points, strict=True))
    print(f"planned {samples} samples in {timings['plan']:.1f} s; max |tip - path| {tip_err:.2e} m")

    t = time.perf_counter()
    freqs = mmm.natural_frequencies(arm, plan.q[0]) / (2 * np.pi)
    # macro loop at 3 Hz (below the first flexural mode, about 4 Hz), the light rigid micro at
    # 15 Hz; the paper's Fig. 5 test: a sinusoidal deflection (5 mm, 5 mrad, 3 Hz) added to the
    # measured [eps; alpha] and, to first order, to the tip
    gains = default_gains(arm, macro_hz=3.0, micro_hz=15.0)
    wobble = Disturbance(deflection=sinusoid(np.full(arm.n_deflection, 0.005), 3.0))
    runs = {
        "full": ("full", None),
        "none": ("none", None),
        "full+sinusoid": ("full", wobble),
        "none+sinusoid": ("none", wobble),
    }
    sims = {}
    bar = Progress(f"simulating {len(runs)} runs")
    for k, (s, d) in runs.items():
        sims[k] = mmm.simulate(arm, plan, strategy=s, dt=1e-3, gains=gains, disturbance=d)
        bar(len(sims), len(runs), k)
    bar.done()
    timings["simulate"] = time.perf_counter() - t

    t = time.perf_counter()
    mmm.view(arm, plan=plan, sim=sims["full"], html=out / "ur5.html")
    timings["view"] = time.perf_counter() - t
    if args.screenshot:  # a PNG of the page, when a headless Chromium is available
        from mmm.viewer.browser import find_chromium, screenshot

        if find_chromium() is None:
            print("(no page screenshot: Chromium not found)")
        else:
            screenshot(out / "ur5.html", out / "ur5_page.png", budget_ms=1500)

    # ------------------------------------------------------------------ figures
    t = time.perf_counter()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for s, sim in sims.items():
        ax.plot(sim.t, 1e3 * error_norm(sim), label=s, lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|tip error| (mm)")
    ax.set_title("UR5 (flexible upper arm and forearm) + 3-DOF micro: 3-D circle")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "ur5_tip_error.png", dpi=120)
    plt.close(fig)

    fig = plt.figure(figsize=(6, 5))
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(*path.points.T, "k-", label="task path")
    ax3.plot(*plan.division_points.T, "o-", ms=3, label="division points")
    for q in plan.q[:: max(1, samples // 8)]:
        data = arm.model.createData()
        pin.framesForwardKinematics(arm.model, data, arm.to_pin(q))
        pts = np.array([data.oMi[j.joint_id].translation for j in arm.joints] + [arm.tip(q)])
        ax3.plot(*pts.T, "-", color="0.6", lw=1)
    every = np.vstack([path.points, plan.division_points, [[0.0, 0.0, 0.0]]])
    ax3.set_box_aspect(np.ptp(every, axis=0) + 0.05)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend(loc="upper left")
    ax3.set_title("plan: arm snapshots, division points")
    fig.tight_layout()
    save_figure(fig, out / "ur5_plan.png", dpi=120)
    plt.close(fig)

    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k, name in enumerate(arm.joint_names):
        axs[0].plot(plan.t, np.unwrap(plan.q[:, k]), label=name)
    axs[0].set_ylabel("planned q (rad)")
    axs[0].legend(fontsize=6, ncol=3)
    axs[1].plot(plan.t, plan.compensability)
    axs[1].set_ylabel("compensability Ic")
    axs[1].set_xlabel("t (s)")
    fig.tight_layout()
    save_figure(fig, out / "ur5_joints.png", dpi=120)
    plt.close(fig)
    timings["figures"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0

    settled = sims["full"].t >= 0.5
    summary_gains = {"macro_hz": 3.0, "micro_hz": 15.0}
    summary = {
        "arm": repr(arm),
        "arm_hash": arm.hash,
        "samples": samples,
        "ga": ga,
        "gains": summary_gains,
        "max_plan_tip_error_m": float(tip_err),
        "mean_compensability": float(np.mean(plan.compensability)),
        "branches": sorted({tuple(int(v) for v in b) for b in plan.branches}),
        "aspects_match_branches": bool(
            np.array_equal(numeric_ik.aspect(arm, plan.q), plan.branches)
        ),
        "natural_frequencies_hz": [float(f) for f in freqs],
        "tip_error": {
            s: {
                "rms_m": float(sim.tip_error_rms),
                "max_m": float(sim.tip_error_max),
                "rms_after_0.5s_m": float(np.sqrt(np.mean(error_norm(sim)[settled] ** 2))),
                "max_after_0.5s_m": float(error_norm(sim)[settled].max()),
                "max_eps_m": float(np.abs(sim.eps).max()),
                **error_parts(arm, sim),
            }
            for s, sim in sims.items()
        },
        "timings_s": timings,
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    for s, v in summary["tip_error"].items():
        print(
            f"{s:>14}: tip error RMS {1e3 * v['rms_m']:.2f} mm, max {1e3 * v['max_m']:.2f} mm "
            f"(after 0.5 s: RMS {1e3 * v['rms_after_0.5s_m']:.2f} mm, "
            f"max {1e3 * v['max_after_0.5s_m']:.2f} mm)"
        )
    print("timings (s):", {k: round(v, 2) for k, v in timings.items()})
    print(f"wrote {out}/ur5.html, ur5_tip_error.png, ur5_plan.png, ur5_joints.png, summary.json")
    return summary


if __name__ == "__main__":
    main()
