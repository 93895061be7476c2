"""A whole UR5 (6 joints, pose task) as the micro, hanging from a flexible aluminium boom.

``urdf/boom_3dof.urdf`` is a 3-joint boom (yaw, shoulder pitch, elbow pitch) of two aluminium
tubes (1.2 m and 1.0 m, outer diameter 100 mm, wall 3 mm, EI = 75400 N m^2); the UR5 of
example-robot-data hangs upside down from its tip (:func:`mmm.compose`, no joint removed) and
``urdf/boom_ur5.toml`` gives the arm a 6-D pose task (docs/pose.md): the macro places the
division point (the UR5's shoulder), the 6-joint micro places the tool's position *and*
orientation, so it is square.  The script plans a circle with the tool pointing down
(:func:`mmm.plan`: the whole-path optimiser with the batched 6-D pose evaluator,
docs/pose.md), then

* simulates it closed loop on the flexible model, without and with gravity (:func:`mmm.simulate`
  with its defaults: 1 ms control period, the integrator's substeps chosen from the model's
  fastest free mode, rotor inertias by the 10:1 load rule of
  :func:`mmm.simulation.default_rotor_inertia`; macro loop 1 Hz, micro 8 Hz) with the 6-D
  compensation (the endpoint law on the normalised 6-D
  Jacobians) and without, and reports the tip's position and orientation error against the
  plan's rigid pose (:func:`mmm.simulation.pose_tracking`);
* at every planned sample, computes the boom's static sag under gravity with the joints locked
  (:func:`mmm.dynamics.equilibrium.static_equilibrium`, the UR5's 18 kg at the tip) and the tip
  pose error without compensation, with the paper's one-step correction in 6-D and with the
  iterated one (:func:`mmm.kinematics.pose.compensate_pose`).

    python examples/ur5_micro_boom.py --out ur5_boom_out [--quick] [--screenshot]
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
from mmm.dynamics import FlexibleModel
from mmm.dynamics.equilibrium import static_equilibrium
from mmm.dynamics.measure import measured_deflection
from mmm.files import atomic_write_text, save_figure
from mmm.kinematics import pose
from mmm.kinematics.pose_batch import batch_orientation_error, batch_split_ik_pose, batch_tip_pose
from mmm.simulation import default_gains, default_rotor_inertia, pose_tracking

HERE = Path(__file__).resolve().parent
URDF_DIR = HERE.parent / "urdf"

#: boom up and forward, the UR5 in a comfortable hanging configuration (rad)
Q_CENTRE = np.array([0.2, 0.3, -0.9, 0.3, -1.2, 1.6, -1.0, -1.5, 0.3])
#: the tool's orientation along the path: its z axis pointing down (world from tool)
DOWN = np.diag([1.0, -1.0, -1.0])
#: division-region bits per coordinate of the pose planner (the default for a pose task)
BITS = 3


def boom_ur5_arm() -> mmm.Arm:
    """The boom with the whole UR5 hanging from its tip, pose task."""
    return mmm.compose(
        URDF_DIR / "boom_3dof.urdf",
        "ur5",
        "boom_tip",
        URDF_DIR / "boom_ur5.toml",
        placement=pin.SE3(pin.utils.rotate("x", np.pi), np.array([0.0, 0.0, 0.089159])),
        prefix="ur5_",
    )


def pose_path(arm: mmm.Arm, samples: int) -> mmm.Path:
    """A horizontal circle of radius 0.1 m about the tool at Q_CENTRE, tool pointing down, 2 s."""
    c = arm.tip(Q_CENTRE)
    path = mmm.paths.circle(
        center=c, start=c + np.array([0.1, 0.0, 0.0]), samples=samples, duration=2.0
    )
    return path.with_orientations(DOWN)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="ur5_boom_out", help="output folder")
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--screenshot", action="store_true", help="also render the page to PNG")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arm = boom_ur5_arm()
    print(arm)
    samples = 6 if args.quick else 20
    path = pose_path(arm, samples)

    # the compiled pose IK kernel's one-time cost (numba: the on-disk cache loaded, or the
    # kernel compiled after an install), outside the planning time
    c0 = time.process_time()
    Q = Q_CENTRE[None]
    batch_split_ik_pose(
        arm, *batch_tip_pose(arm, Q), arm.batch.division_point(Q), Q, np.ones(1, int)
    )
    kernel_cpu = time.process_time() - c0

    c0 = time.process_time()
    plan = mmm.plan(arm, path, bits=BITS, q_start=Q_CENTRE, seed=0)
    plan_cpu = time.process_time() - c0
    steps = float(np.abs(arm.joint_difference(plan.q[1:], plan.q[:-1])).max())
    position_error = np.linalg.norm(arm.batch.tip(plan.q) - path.points, axis=1)
    orientation_error = batch_orientation_error(arm, plan.q, path.orientations)
    print(
        f"planned {samples} samples: {1e3 * plan_cpu / samples:.0f} ms CPU per sample; tip "
        f"within {position_error.max():.1e} m / {orientation_error.max():.1e} rad"
    )

    gains = default_gains(arm, macro_hz=1.0, micro_hz=8.0)
    closed, sims = {}, {}
    for s, gravity in (("full", False), ("none", False), ("full", True), ("none", True)):
        key = f"{s}, gravity" if gravity else s
        sims[key] = mmm.simulate(arm, plan, strategy=s, gains=gains, gravity=gravity)
        closed[key] = pose_tracking(arm, sims[key], every=1)

    fm = FlexibleModel(arm, gravity=[0.0, 0.0, -9.81], q_basis=Q_CENTRE)
    err = {k: {"position": [], "orientation": []} for k in ("none", "one-step", "iterated")}
    sags = []
    for q in plan.q:
        eq = static_equilibrium(fm, q)
        eps, alpha = arm.split_deflection(measured_deflection(fm, fm.state(q, eq.delta)))
        sags.append((eps, alpha))
        one = pose.compensate_pose(arm, q, eps, alpha)
        full = pose.compensate_pose(arm, q, eps, alpha, iterations=20)
        for key, pos, ori in (
            ("none", one.position_before, one.orientation_before),
            ("one-step", one.position_residual, one.orientation_residual),
            ("iterated", full.position_residual, full.orientation_residual),
        ):
            err[key]["position"].append(pos)
            err[key]["orientation"].append(ori)
    mmm.view(arm, q=plan.q[0], deflection=sags[0], html=out / "ur5_boom.html")
    if args.screenshot:
        from mmm.viewer.browser import find_chromium, screenshot

        if find_chromium() is not None:
            screenshot(out / "ur5_boom.html", out / "ur5_boom_page.png", budget_ms=1500)

    fig, axs = plt.subplots(2, 2, figsize=(9, 6))
    for s, tr in closed.items():
        # log axes: the compensated errors are 50-1000x below the uncompensated ones
        axs[0, 0].semilogy(tr.t, 1e3 * np.maximum(tr.position, 1e-9), lw=1, label=s)
        axs[0, 1].semilogy(tr.t, 1e3 * np.maximum(tr.orientation, 1e-9), lw=1, label=s)
    axs[0, 0].set_ylabel("tip position error (mm)")
    axs[0, 1].set_ylabel("tip orientation error (mrad)")
    axs[0, 0].set_title("closed loop", fontsize=9)
    for ax in axs[0]:
        ax.set_ylim(1e-4, None)
    for ax in axs[0]:
        ax.legend(fontsize=7)
    axs = axs[1]
    for key, e in err.items():
        axs[0].semilogy(plan.t, 1e3 * np.maximum(e["position"], 1e-16), "o-", ms=3, label=key)
        axs[1].semilogy(plan.t, 1e3 * np.maximum(e["orientation"], 1e-16), "o-", ms=3, label=key)
    axs[0].set_ylabel("tip position error (mm)")
    axs[1].set_ylabel("tip orientation error (mrad)")
    for ax in axs:
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    axs[0].set_title("static sag under gravity", fontsize=9)
    fig.suptitle("boom + whole UR5 (pose task), compensated in 6-D")
    fig.tight_layout()
    save_figure(fig, out / "ur5_boom_error.png", dpi=120)
    plt.close(fig)

    def stats(v: list[float]) -> dict:
        a = np.asarray(v)
        return {"rms": float(np.sqrt(np.mean(a**2))), "max": float(a.max())}

    summary = {
        "arm": repr(arm),
        "samples": samples,
        "bits": BITS,
        "plan_ms_per_sample_cpu": 1e3 * plan_cpu / samples,
        "pose_kernel_load_s_cpu": kernel_cpu,
        "max_plan_position_error_m": float(position_error.max()),
        "max_plan_orientation_error_rad": float(orientation_error.max()),
        "largest_joint_step_rad": steps,
        "mean_compensability": float(np.mean(plan.compensability)),
        "orientation_scale_m_per_rad": pose.orientation_scale(arm),
        "tip_error": {
            k: {"position_m": stats(e["position"]), "orientation_rad": stats(e["orientation"])}
            for k, e in err.items()
        },
        "simulation": {
            "dt_s": sims["full"].settings["dt"],
            "substeps": sims["full"].settings["substeps"],
            "rotor_inertia_kg_m2": default_rotor_inertia(arm).tolist(),
            "wall_time_s": {s: sim.wall_time for s, sim in sims.items()},
        },
        "closed_loop": {
            s: {
                "position_m": stats(list(tr.position)),
                "orientation_rad": stats(list(tr.orientation)),
            }
            for s, tr in closed.items()
        },
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    rows = {**{f"closed loop {k}": v for k, v in summary["closed_loop"].items()}}
    rows.update({f"static {k}": v for k, v in summary["tip_error"].items()})
    for k, v in rows.items():
        p, o = v["position_m"], v["orientation_rad"]
        print(
            f"{k:>18}: position RMS {1e3 * p['rms']:.3g} mm, max {1e3 * p['max']:.3g} mm; "
            f"orientation RMS {1e3 * o['rms']:.3g} mrad, max {1e3 * o['max']:.3g} mrad"
        )
    return summary


if __name__ == "__main__":
    main()
