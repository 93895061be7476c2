"""Planning benchmark: a 200-sample path on the paper arm, the default whole-path optimiser and
the paper's GA (100 generations).

Prints, all measured in the same run:
  * wall and CPU time of the default ``mmm.plan`` (``optimizer="path"``: lattice dynamic
    programming over the division cells, then continuous refinement) and its total objective
    ``sum_k G_k`` against the GA's;
  * wall time of ``mmm.plan`` and candidate evaluations per second (GA defaults: population 48
    on 4 branch islands, first sample 384; and a lean variant, population 32, no islands);
  * the per-candidate cost of a straightforward loop (closed-form IK, one Pinocchio FK /
    frame-Jacobian evaluation, ``np.linalg.pinv``, spectral norm) and the GA's speed-up;
  * the exhaustive grid planner's wall time on the same path (and the GA's speed-up);
  * the GA's optimality gap at every sample against the exhaustive search of the same grid
    with the same previous configuration, as a fraction of the objective's range over the
    region (median, 95th percentile, max), with and without warm start.

and, with ``--robots`` (alone: ``--robots-only``), the figures of real robot descriptions at
the default settings (``mmm.plan(arm, path)``: the whole-path optimiser), CPU ms per sample:
  * the paper arm with continuous joints and with limited revolute joints (20-sample circle);
  * the spatial 3 + 3 arm (urdf/spatial_6dof.urdf) and the UR5 example (``ur5_flexible``) on a
    30-sample 3-D circle of radius 0.08 m (the compiled kernel of their closed form is loaded
    first and its one-time cost printed: kept out of the per-sample figures, like the reach).
``--robots-samples N`` shortens the paths (the slow "before" code of the README table was
measured on fewer samples).

``--industrial`` (issue 12): the examples with whole industrial arms, at the settings of their
scripts, CPU ms per sample:
  * the whole UR5 (redundant macro) carrying micro_3dof (``examples/ur5_macro.py``, the GA);
  * the whole UR5 (pose task) hanging from the flexible boom (``examples/ur5_micro_boom.py``,
    :func:`mmm.plan`, the default whole-path optimiser, and the exhaustive
    :func:`mmm.planner.plan_pose` for comparison).

Run:  python benchmarks/plan_speed.py [--samples 200] [--robots | --robots-only | --industrial]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time
from pathlib import Path

import numpy as np

import mmm
from mmm.kinematics import solve_two_link
from mmm.kinematics.ypp_split import ClosedFormSplit
from mmm.planner import PlanarEvaluator, division_region

ROOT = Path(__file__).resolve().parents[1]


def gaps(arm, plan) -> np.ndarray:
    """Per-sample (G_ga - G_min) / (G_max - G_min) over every legal genome of the region."""
    ev = PlanarEvaluator(arm)
    s = plan.settings
    out = np.empty(len(plan))
    for i, p in enumerate(plan.path.points):
        reg = division_region(arm, p, s["bits"])
        a1, a2 = (1.0, 0.0) if i == 0 else (s["a1"], s["a2"])
        prev = None if i == 0 else ev.previous(plan.q[i - 1])
        f = ev.fitness_function(reg, prev, a1, a2, s["lam"])(reg.all_genomes())
        out[i] = (plan.fitness_history[i, -1] - f.min()) / (f.max() - f.min())
    return out


def path_total(plan) -> float:
    """The path's summed objective ``sum_k G_k = sum_k (a2 Ie_k - a1 Ic_k)`` (eq. 34)."""
    s = plan.settings
    return float(np.sum(s["a2"] * plan.energy - s["a1"] * plan.compensability))


def settle_generation(plan) -> float:
    """Median generation at which the final best fitness is first reached."""
    h = plan.fitness_history
    return float(np.median([np.argmax(r <= r[-1] + 1e-15) + 1 for r in h]))


def loop_cost(arm, path, n: int = 400, seed: int = 0) -> float:
    """Seconds per candidate of a straightforward per-candidate loop: closed-form 2R IK
    (:func:`mmm.kinematics.solve_two_link`, scalar), one Pinocchio FK + frame Jacobians
    (:meth:`Arm.jacobians`, :meth:`Arm.deflection_jacobian`), ``np.linalg.pinv`` and the
    spectral norm for Ic, wrapped differences for Ie."""
    rng = np.random.default_rng(seed)
    p = path.points[0]
    reg = division_region(arm, p, 7)
    g = reg.random_genomes(n, rng)
    pts, br = reg.division_points(g), reg.branches_of(g)
    macro, micro = arm.two_link
    ch = arm.planar_chain
    scale = arm.deflection_scale()
    costs = arm.costs[arm.micro_idx]
    q_prev = arm.ik(p, pts[0]).q
    t = time.process_time()
    for k in range(n):
        q = np.zeros(4)
        q[0], q[1], _ = solve_two_link(macro, ch.r0[0], 0.0, pts[k], br[k, 0])
        phi = q[0] + q[1]
        base = pts[k]
        q[2], q[3], _ = solve_two_link(micro, base, phi, p, br[k, 1])
        Jm = arm.jacobians(q).tip_micro
        Jt = (-np.linalg.pinv(Jm) @ arm.deflection_jacobian(q)) / costs[:, None] * scale
        ic = 1.0 / np.linalg.norm(Jt, 2) ** 2
        d = arm.joint_difference(q, q_prev)
        _ = 2.5 * np.sum(arm.weights * d * d) - ic
    per = (time.process_time() - t) / n
    # the loop computes the same Ic as the library
    ref = arm.ik(p, pts[-1], branch=(int(br[-1, 0]), int(br[-1, 1]))).q
    assert np.allclose(np.cos(ref - q), 1.0) and np.isclose(ic, arm.compensability(ref))
    return per


def _ur5_example() -> mmm.Arm:
    """The UR5 example arm (``examples/ur5.py``; the same arm as ``mmm.load("ur5_flexible")``)."""
    spec = importlib.util.spec_from_file_location("ur5_example", ROOT / "examples" / "ur5.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ur5_arm()


def limited_paper_arm() -> mmm.Arm:
    """The paper arm with revolute joints limited to +-2.8 rad (joint 1: +-3 rad)."""
    xml = (ROOT / "urdf" / "paper_4dof.urdf").read_text()
    for name, lim in (("joint1", 3.0), ("joint2", 2.8), ("joint3", 2.8), ("joint4", 2.8)):
        a = xml.index(f'<joint name="{name}" type="continuous">')
        b = xml.index("</joint>", a)
        seg = xml[a:b].replace('type="continuous"', 'type="revolute"')
        seg = seg.replace("<limit ", f'<limit lower="{-lim}" upper="{lim}" ')
        xml = xml[:a] + seg + xml[b:]
    return mmm.load(xml)


def kernel_load(arm: mmm.Arm) -> float:
    """CPU seconds of the first call of the compiled kernel of the yaw-pitch-pitch closed form
    in this process (numba's import and the load of its cache; compiled on the first run after
    an install), like ``arm.reach()`` a one-time cost kept out of the per-sample figures."""
    split = ClosedFormSplit.of(arm)
    assert split is not None and split.backend == "compiled"
    c = time.process_time()
    split.candidates(np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 2), int), np.zeros((1, 6)))
    return time.process_time() - c


def pose_kernel_load(arm, q) -> float:
    """CPU seconds of the pose IK kernel's first call in this process (numba import, then the
    on-disk cache loaded or the kernel compiled), on one candidate at ``q``."""
    from mmm.kinematics.pose_batch import _micro_chain, batch_split_ik_pose, batch_tip_pose

    assert _micro_chain(arm).backend == "compiled"
    Q = np.asarray(q, dtype=float)[None]
    p, R = batch_tip_pose(arm, Q)
    c = time.process_time()
    batch_split_ik_pose(arm, p, R, arm.batch.division_point(Q), Q, np.ones(1, int))
    return time.process_time() - c


def robot_figures(samples: int | None = None) -> dict[str, float]:
    """CPU ms per sample of ``mmm.plan`` at the default settings on real robot descriptions."""
    spatial = mmm.load(ROOT / "urdf" / "spatial_6dof.urdf")
    ur5 = _ur5_example()
    cases = []
    n2 = samples or 20
    circle2 = mmm.paths.circle(center=(0.8, 0.2), start=(1.0, 0.2), samples=n2)
    cases.append(
        ("paper arm, continuous joints", mmm.load(ROOT / "urdf" / "paper_4dof.urdf"), circle2)
    )
    cases.append(("paper arm, limited revolute joints", limited_paper_arm(), circle2))
    n3 = samples or 30
    for name, arm, q0 in (
        ("spatial 3 + 3 arm", spatial, [0.2, 0.5, -1.0, 0.0, 0.6, -1.2]),
        ("UR5 example (ur5_flexible)", ur5, [0.3, -1.2, 1.6, 0.0, 0.9, -1.4]),
    ):
        c = arm.tip(np.array(q0))
        path = mmm.paths.circle(
            center=c, start=c + np.array([0.0, 0.08, 0.0]), samples=n3, normal=[1, 0, 0]
        )
        cases.append((name, arm, path))
    out = {}
    load = kernel_load(spatial)
    print(
        f"\ncompiled closed-form kernel (numba, mmm.kinematics.ypp_kernel): {load:.2f} s CPU once "
        "per process (import and load of the on-disk cache), before the timed plans"
    )
    print(f"\n{'robot (default settings)':40s} {'samples':>7s} {'CPU ms/sample':>14s}  evaluator")
    for name, arm, path in cases:
        arm.reach()  # cached per arm, not part of planning
        c = time.process_time()
        plan = mmm.plan(arm, path, seed=0, check_limits=False)
        ms = 1000 * (time.process_time() - c) / len(path)
        out[name] = ms
        ev = plan.settings.get("evaluator", "?")
        print(f"{name:40s} {len(path):7d} {ms:14.1f}  {ev}")
    ratio = out["paper arm, limited revolute joints"] / out["paper arm, continuous joints"]
    print(f"limited / continuous: {ratio:.2f}")
    return out


def _example(name: str):
    """The module of ``examples/<name>.py``."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def industrial_figures(samples: int | None = None) -> dict[str, float]:
    """CPU ms per sample of the industrial-arm examples' plans, at their scripts' settings."""
    out = {}
    ex = _example("ur5_macro")
    arm = ex.ur5_macro_arm()
    arm.reach()  # cached per arm, not part of planning
    path = ex.circle_path(arm, samples or 40)
    print(f"\n{'industrial example (its settings)':44s} {'samples':>7s} {'CPU ms/sample':>14s}")
    c = time.process_time()
    mmm.plan(arm, path, seed=0, optimizer="ga", **ex.GA)
    ms = 1000 * (time.process_time() - c) / len(path)
    name = "whole UR5 macro + micro_3dof (GA)"
    out[name] = ms
    print(f"{name:44s} {len(path):7d} {ms:14.1f}")
    ex = _example("ur5_micro_boom")
    arm = ex.boom_ur5_arm()
    arm.reach()
    path = ex.pose_path(arm, samples or 20)
    load = pose_kernel_load(arm, ex.Q_CENTRE)
    print(
        f"compiled pose IK kernel (numba, mmm.kinematics.pose_kernel): {load:.2f} s CPU once per "
        "process (import and load of the on-disk cache), before the timed plans"
    )
    c = time.process_time()
    mmm.plan(arm, path, seed=0, q_start=ex.Q_CENTRE, check_limits=False)
    ms = 1000 * (time.process_time() - c) / len(path)
    name = "boom + whole UR5, pose task (mmm.plan)"
    out[name] = ms
    print(f"{name:44s} {len(path):7d} {ms:14.1f}")
    c = time.process_time()
    mmm.planner.plan_pose(arm, path, bits=ex.BITS, q_start=ex.Q_CENTRE)
    ms = 1000 * (time.process_time() - c) / len(path)
    name = "boom + whole UR5, pose task (plan_pose)"
    out[name] = ms
    print(f"{name:44s} {len(path):7d} {ms:14.1f}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--robots", action="store_true", help="also the real-robot figures")
    ap.add_argument("--robots-only", action="store_true", help="only the real-robot figures")
    ap.add_argument("--robots-samples", type=int, default=None, help="shorter robot paths")
    ap.add_argument("--industrial", action="store_true", help="only the industrial examples")
    args = ap.parse_args()
    if args.industrial:
        print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
        industrial_figures(args.robots_samples)
        return
    if args.robots_only:
        print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
        robot_figures(args.robots_samples)
        print(f"load average at end {os.getloadavg()[0]:.2f}")
        return
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    path = mmm.paths.circle(center=(0.6, 0.3), start=(0.6, 0.05), samples=args.samples)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    print(f"path: circle, centre (0.6, 0.3) m, start (0.6, 0.05) m, {len(path)} samples")
    mmm.plan(arm, mmm.paths.line([0.6, 0.1], [0.7, 0.2], samples=3))  # warm up caches

    t, c = time.perf_counter(), time.process_time()
    whole = mmm.plan(arm, path, seed=0)
    whole_wall, whole_cpu = time.perf_counter() - t, time.process_time() - c

    rows = {}
    ga = {"optimizer": "ga", "refine": False, "check_limits": False}  # the paper: no limits
    for name, opts in (
        ("GA default (pop 48, 4 islands)", ga),
        ("GA lean (pop 32, no islands)", {**ga, "population": 32, "islands": False}),
        ("GA default, no warm start", {**ga, "warm_start": False}),
    ):
        t, c = time.perf_counter(), time.process_time()
        plan = mmm.plan(arm, path, seed=0, **opts)
        rows[name] = (plan, time.perf_counter() - t, time.process_time() - c)
    t, c = time.perf_counter(), time.process_time()
    grid = mmm.plan(arm, path, optimizer="grid")
    grid_wall, grid_cpu = time.perf_counter() - t, time.process_time() - c
    per_loop = loop_cost(arm, path)
    ga_plan = rows["GA default (pop 48, 4 islands)"][0]
    print(
        f"\ndefault whole-path plan ({len(whole)} samples, {whole.settings['time_law']} time law): "
        f"{whole_wall:.2f} s wall, {whole_cpu:.2f} s CPU (target: under 3 s); "
        f"sum_k (a2 Ie - a1 Ic): {path_total(whole):.4f}, the GA's {path_total(ga_plan):.4f}"
    )

    print(f"\nstraightforward loop: {1e6 * per_loop:.1f} us (CPU) per candidate")
    print(
        f"exhaustive grid: {grid_wall:.2f} s wall, {grid_cpu:.2f} s CPU, "
        f"{grid.settings['evaluations']} candidates ({grid.settings['evaluations'] / grid_cpu:,.0f}"
        " /s CPU)\n"
    )
    head = (
        f"{'planner':34s} {'wall s':>7s} {'CPU s':>6s} {'evals':>8s} {'evals/s':>9s} {'x loop':>7s}"
    )
    head += f" {'x grid':>7s} {'gap med':>9s} {'gap p95':>9s} {'gap max':>9s} {'settle':>6s}"
    print(head)
    for name, (plan, wall, cpu) in rows.items():
        ev = plan.settings["evaluations"]
        per = cpu / ev
        gp = gaps(arm, plan)
        print(
            f"{name:34s} {wall:7.2f} {cpu:6.2f} {ev:8d} {ev / cpu:9,.0f} {per_loop / per:7.1f} "
            f"{grid_cpu / cpu:7.2f} {np.median(gp):9.2e} {np.percentile(gp, 95):9.2e} "
            f"{gp.max():9.2e} {settle_generation(plan):6.0f}"
        )
    plan, wall, cpu = rows["GA default (pop 48, 4 islands)"]
    gens = plan.fitness_history.size
    print(
        f"\npaper settings ({plan.fitness_history.shape[1]} generations per sample): "
        f"{wall:.2f} s wall, {cpu:.2f} s CPU for {len(plan)} samples, "
        f"{1e6 * cpu / gens:.0f} us CPU per generation, all planning costs included (target: under 3 s)"
    )
    print(
        "\nCPU: process time (robust to other load on the machine); evals/s, 'x loop' and "
        "'x grid' use it.\n'x loop': straightforward per-candidate time / GA time per "
        "evaluation (all GA costs included);\n'x grid': grid CPU time / GA CPU time; gap: "
        "fraction of the objective "
        "range over the region;\n'settle': median generation at which the final best is "
        f"first reached.  Load average at end {os.getloadavg()[0]:.2f}."
    )
    if args.robots:
        robot_figures(args.robots_samples)


if __name__ == "__main__":
    main()
