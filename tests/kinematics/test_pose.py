"""The 6-D pose task (docs/pose.md): annotation, deflection Jacobian, compensation, split IK,
orientations on paths."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, load_example
from scipy.spatial.transform import Rotation

import mmm
from mmm.kinematics import pose

#: examples/ur5_micro_boom.py: the boom with the whole UR5 hanging from it (pose task)
EXAMPLE = load_example("ur5_micro_boom")
Q = EXAMPLE.Q_CENTRE
DOWN = EXAMPLE.DOWN  # tool z axis pointing down


@pytest.fixture(scope="module")
def arm() -> mmm.Arm:
    return EXAMPLE.boom_ur5_arm()


def test_pose_task_annotation(arm):
    assert arm.task == "pose" and (arm.n_macro, arm.n_micro) == (3, 6)
    assert mmm.load(arm.urdf_xml).task == "pose"  # the combined URDF keeps it
    assert mmm.load(ROOT / "urdf" / "spatial_6dof.urdf").task == "position"


def test_pose_task_needs_a_six_joint_micro():
    xml = (
        (ROOT / "urdf" / "spatial_6dof.urdf")
        .read_text()
        .replace('tip_frame="tip"/>', 'tip_frame="tip" task="pose"/>')
    )
    with pytest.raises(mmm.AnnotationError, match=r'task="pose": the micro has 3 joints'):
        mmm.load(xml)
    bad = xml.replace('task="pose"', 'task="orientation"')
    with pytest.raises(mmm.AnnotationError, match=r"task='orientation' is not a task"):
        mmm.load(bad)


def test_pose_deflection_jacobian_against_finite_differences(arm):
    J = pose.pose_deflection_jacobian(arm, Q)
    M0 = pose.tip_pose(arm, Q)
    h = 1e-6

    def err(delta):
        return pose.pose_error(pose.tip_pose(arm, Q, *arm.split_deflection(delta)), M0)

    for k in range(arm.n_deflection):
        d = np.zeros(arm.n_deflection)
        d[k] = h
        fd = (err(d) - err(-d)) / (2 * h)
        np.testing.assert_allclose(fd, J[:, k], atol=1e-8)


def test_pose_jacobian_against_finite_differences(arm):
    J = pose.pose_jacobian(arm, Q)
    M0 = pose.tip_pose(arm, Q)
    h = 1e-6
    for k in range(arm.n_joints):
        dq = np.zeros(arm.n_joints)
        dq[k] = h
        fd = (
            pose.pose_error(pose.tip_pose(arm, Q + dq), M0)
            - pose.pose_error(pose.tip_pose(arm, Q - dq), M0)
        ) / (2 * h)
        np.testing.assert_allclose(fd, J[:, k], atol=1e-8)


def test_pose_compensation_second_order_and_exact(arm):
    rng = np.random.default_rng(2)
    d = rng.normal(size=arm.n_deflection)
    eps, alpha = arm.split_deflection(1e-3 * d)
    full = pose.compensate_pose(arm, Q, eps, alpha, iterations=20)
    assert full.position_before > 1e-4 and full.orientation_before > 1e-4
    assert full.position_residual < 1e-12 and full.orientation_residual < 1e-12
    one = pose.compensate_pose(arm, Q, eps, alpha)
    half = pose.compensate_pose(arm, Q, eps / 2, alpha / 2)
    assert one.position_residual / half.position_residual == pytest.approx(4.0, rel=0.05)
    assert one.orientation_residual / half.orientation_residual == pytest.approx(4.0, rel=0.05)
    assert one.position_residual < 0.05 * one.position_before


def test_square_micro_compensability_does_not_depend_on_the_scale(arm):
    a = pose.pose_compensability(arm, Q)
    assert 0 < a < np.inf
    assert pose.pose_compensability(arm, Q, L=0.1) == pytest.approx(a, rel=1e-9)
    with pytest.raises(mmm.InputError, match="orientation scale"):
        pose.pose_compensability(arm, Q, L=-1.0)


def test_split_ik_pose_within_1e6(arm):
    p_M = arm.division_point(Q)
    for dx in (0.0, 0.03, -0.05):
        p = arm.tip(Q) + np.array([dx, 0.02, 0.0])
        s = pose.split_ik_pose(arm, p, DOWN, p_M, q_seed=Q)
        assert s.position_residual < 1e-6 and s.orientation_residual < 1e-6
        assert np.linalg.norm(s.division_point - p_M) < 1e-6
        assert np.all(s.q >= arm.lower) and np.all(s.q <= arm.upper)


def test_split_ik_pose_refuses_a_non_rotation(arm):
    with pytest.raises(mmm.InputError, match="not a rotation matrix"):
        pose.split_ik_pose(arm, arm.tip(Q), 2 * DOWN, arm.division_point(Q), q_seed=Q)


def test_path_orientations_and_quaternion_order():
    path = mmm.paths.line([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], samples=4)
    rot = Rotation.from_rotvec(np.outer(np.linspace(0, 1, 4), [0.0, 0.0, 1.0]))
    with_q = path.with_orientations(rot.as_quat())  # scipy: scalar last (x, y, z, w)
    np.testing.assert_allclose(with_q.orientations, rot.as_matrix(), atol=1e-15)
    np.testing.assert_allclose(np.abs(with_q.orientation_quaternions()), np.abs(rot.as_quat()))
    again = mmm.Path.from_dict(with_q.to_dict())
    np.testing.assert_allclose(again.orientations, with_q.orientations)
    assert path.with_orientations(DOWN).orientations.shape == (4, 3, 3)
    with pytest.raises(mmm.PathError, match="not a rotation matrix"):
        path.with_orientations(2 * DOWN)
    with pytest.raises(mmm.PathError, match="unit quaternions"):
        path.with_orientations([0.0, 0.0, 0.0, 2.0])
    with pytest.raises(mmm.PathError, match="3-D path"):
        mmm.paths.line([0.0, 0.0], [1.0, 0.0], samples=4).with_orientations(DOWN)


def test_pose_plan_on_the_path_within_1e6(arm):
    """The pose planner's tip is on the path's positions and orientations (1e-6 m, 1e-6 rad),
    within the joint limits, and moves continuously."""
    path = EXAMPLE.pose_path(arm, 4)
    plan = mmm.planner.plan_pose(arm, path, bits=2, q_start=Q)
    for q, p, R in zip(plan.q, path.points, path.orientations, strict=True):
        M = pose.tip_pose(arm, q)
        assert np.linalg.norm(M.translation - p) < 1e-6
        assert np.linalg.norm(pose.pose_error(M, type(M)(R, p))[3:]) < 1e-6
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
    assert np.all(plan.compensability > 0)
    assert np.abs(arm.joint_difference(plan.q[1:], plan.q[:-1])).max() < 0.5


def test_pose_plan_refuses_position_paths(arm):
    path = mmm.paths.line(arm.tip(Q), arm.tip(Q) + np.array([0.05, 0.0, 0.0]), samples=3)
    with pytest.raises(mmm.InputError, match="no orientations"):
        mmm.planner.plan_pose(arm, path)


def test_mmm_plan_grid_is_the_pose_search(arm, tmp_path):
    """mmm.plan's grid without refinement on a pose-task arm is plan_pose's exhaustive search
    (the batched pose evaluator): the same configurations, the 6-D Ic, the tip on the path's
    poses within 1e-6 m / 1e-6 rad, the orientations kept (also through a plan file)."""
    path = EXAMPLE.pose_path(arm, 3)
    plan = mmm.plan(
        arm, path, optimizer="grid", bits=2, refine=False, q_start=Q, check_limits=False
    )
    direct = mmm.planner.plan_pose(arm, path, bits=2, q_start=Q)
    np.testing.assert_allclose(plan.q, direct.q, atol=1e-9)
    np.testing.assert_allclose(plan.compensability, direct.compensability, rtol=1e-9)
    assert plan.settings["evaluator"] == "PoseEvaluator"
    for q, p, R in zip(plan.q, path.points, path.orientations, strict=True):
        M = pose.tip_pose(arm, q)
        assert np.linalg.norm(M.translation - p) < 1e-6
        assert np.linalg.norm(pose.pose_error(M, type(M)(R, p))[3:]) < 1e-6
    plan.save(tmp_path / "pose.json")
    back = mmm.Plan.load(tmp_path / "pose.json", arm=arm)
    np.testing.assert_array_equal(back.path.orientations, path.orientations)


def test_pose_task_planning_refuses_what_it_cannot_do(arm):
    """No orientations, an unknown optimiser or option, a position evaluator, or a baseline:
    each a one-line InputError naming what would do."""
    pts = EXAMPLE.pose_path(arm, 3)
    bare = mmm.paths.circle(pts.points[0], pts.points[1], samples=3, duration=2.0)
    with pytest.raises(mmm.InputError, match="needs a tip orientation per sample"):
        mmm.plan(arm, bare)
    with pytest.raises(mmm.InputError, match=r"optimizer = 'sa'; valid"):
        mmm.plan(arm, pts, optimizer="sa")
    with pytest.raises(mmm.InputError, match="unknown option"):
        mmm.plan(arm, pts, colony=10)
    with pytest.raises(mmm.InputError, match=r"evaluator = 'general'.*pose task"):
        mmm.plan(arm, pts, evaluator="general")
    with pytest.raises(mmm.InputError, match=r"pose task.*mmm\.plan\(arm"):
        mmm.plan_baseline(arm, pts, strategy="tip")


def test_cli_plans_a_pose_task_with_orientation(tmp_path, capsys):
    """``mmm compose`` writes the boom + UR5, ``mmm plan --orientation`` plans it; the
    orientation is refused on a position-task arm and required on a pose-task one."""
    from mmm.cli import main

    urdf = tmp_path / "boom_ur5.urdf"
    compose = ["compose", str(ROOT / "urdf" / "boom_3dof.urdf"), "ur5", "boom_tip"]
    compose += ["--annotations", str(ROOT / "urdf" / "boom_ur5.toml"), "--prefix", "ur5_"]
    compose += ["--rpy", repr(np.pi), "0", "0", "--xyz", "0", "0", "0.089159"]
    assert main([*compose, "--out", str(urdf), "-q"]) == 0
    c = EXAMPLE.boom_ur5_arm().tip(Q)
    start = c + np.array([0.1, 0.0, 0.0])
    circle = ["--circle", *(repr(float(v)) for v in c), "--start", *(repr(float(v)) for v in start)]
    out = tmp_path / "pose.json"
    argv = ["plan", str(urdf), *circle, "--samples", "3", "--duration", "2"]
    argv += ["--no-limit-check", "--out", str(out), "-q"]
    assert main([*argv, "--orientation", "1", "0", "0", "0"]) == 0
    plan = mmm.Plan.load(out)
    np.testing.assert_allclose(plan.path.orientations, np.broadcast_to(DOWN, (3, 3, 3)))
    capsys.readouterr()
    assert main(argv) == 2
    assert "give the tool's orientation, --orientation" in capsys.readouterr().err
    paper = ["plan", "paper_4dof", "--circle", "0.6", "0.3", "--start", "0.6", "0.05"]
    assert main([*paper, "--orientation", "1", "0", "0", "0", "--out", str(out), "-q"]) == 2
    assert "has a position task" in capsys.readouterr().err


def test_closed_loop_maps_cancel_the_6d_error(arm):
    """The simulator's compensation map of a pose-task arm cancels the first-order tip error
    in position and orientation (not only in position)."""
    from mmm.simulation import compensation_maps

    maps = compensation_maps(arm, Q[None], threshold=1e-3)
    rng = np.random.default_rng(4)
    delta = 1e-3 * rng.normal(size=arm.n_deflection)
    dq = maps.deflection[0] @ delta
    J = pose.pose_jacobian(arm, Q)[:, arm.micro_idx]
    residual = J @ dq + pose.pose_deflection_jacobian(arm, Q) @ delta
    assert np.max(np.abs(residual)) < 1e-12
    assert np.max(np.abs(pose.pose_deflection_jacobian(arm, Q) @ delta)) > 1e-4


def test_batch_orientation_error_is_the_per_row_log3(arm):
    from mmm.kinematics.pose_batch import batch_orientation_error

    rng = np.random.default_rng(5)
    qs = Q + rng.normal(0.0, 0.3, (12, arm.n_joints))
    # errors up to about 1.7 rad: near pi the angle of a rotation is ill-conditioned (the two
    # forward kinematics' 1e-13 differences grow by 1 / sin(theta)); log3 there is tested with
    # the pose kernel
    R = np.array([pose.tip_pose(arm, q).rotation @ pin.exp3(rng.uniform(-1, 1, 3)) for q in qs])
    want = [
        np.linalg.norm(pin.log3(pose.tip_pose(arm, q).rotation @ r.T))
        for q, r in zip(qs, R, strict=True)
    ]
    np.testing.assert_allclose(batch_orientation_error(arm, qs, R), want, rtol=0, atol=1e-10)
