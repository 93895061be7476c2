"""The UR5 of example-robot-data as a flexible macro with the 3-DOF micro of urdf/ (compose)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

import mmm
from mmm.kinematics import numeric_ik

ROOT = Path(__file__).resolve().parents[1]


def _example():
    return load_example("ur5")


@pytest.fixture(scope="module")
def example():
    return _example()


@pytest.fixture(scope="module")
def arm(example):
    return example.ur5_arm()


def test_ur5_is_found_through_importlib_metadata_and_composed(arm):
    share = mmm.example_robot_data_dir()
    assert (share / "example-robot-data" / "robots" / "ur_description").is_dir()
    assert arm.joint_names == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "micro_yaw",
        "micro_pitch",
        "micro_elbow",
    )
    assert arm.task_dim == 3 and arm.division_frame == "micro_base"
    names = {f.name for f in arm.model.frames}
    assert "wrist_1_link" not in names and "ee_link" not in names  # the wrist was replaced
    # beams from the URDF geometry, rho_A from the URDF masses
    up, fore = arm.flexible
    assert up.link == "upper_arm_link" and fore.link == "forearm_link"
    assert up.length == pytest.approx(np.hypot(0.1197, 0.425))
    assert fore.length == pytest.approx(0.39225)
    assert up.rho_A * up.length == pytest.approx(8.393)
    assert fore.rho_A * fore.length == pytest.approx(2.275)
    assert (up.EI, up.EI_z) == (150.0, 225.0)


def test_ur5_meshes_resolve(arm):
    from mmm.viewer import visual_model

    geom = visual_model(arm)
    meshes = [g.meshPath for g in geom.geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) == 4 and all(Path(m).is_file() for m in meshes)  # base .. forearm
    assert len(geom.geometryObjects) == 4 + 5  # plus the micro's primitives


def test_ur5_micro_mount_is_where_the_wrist_was(arm):
    share = mmm.example_robot_data_dir()
    ur5 = pin.buildModelFromUrdf(
        str(share / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
    )
    data = ur5.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        q6 = np.concatenate([q[:3], np.zeros(3)])
        pin.framesForwardKinematics(ur5, data, q6)
        wrist = data.oMi[ur5.getJointId("wrist_1_joint")].translation
        np.testing.assert_allclose(arm.division_point(q), wrist, atol=1e-14)


def test_ur5_fk_of_ik_every_branch_within_limits(arm):
    rng = np.random.default_rng(1)
    for _ in range(6):
        q_true = rng.uniform(-2.5, 2.5, 6)
        q_true[2] = rng.uniform(0.3, 2.5)
        p_M, p = arm.division_point(q_true), arm.tip(q_true)
        macro = numeric_ik.sub_arm_solutions(arm, "macro", p_M, np.zeros(6))
        assert len(macro) >= 2  # elbow up / down at least
        for qm in macro.q:
            micro = numeric_ik.sub_arm_solutions(arm, "micro", p, qm)
            assert len(micro) >= 1
            for q in micro.q:
                assert np.linalg.norm(arm.tip(q) - p) < 1e-9
                assert np.linalg.norm(arm.division_point(q) - p_M) < 1e-9
                assert np.all(q >= arm.lower) and np.all(q <= arm.upper)


def test_ur5_deflection_jacobian_against_finite_differences(arm):
    q = np.array([0.3, -1.2, 1.6, 0.2, 0.9, -1.4])
    J = arm.deflection_jacobian(q)
    h = 1e-6
    fd = np.zeros_like(J)
    for c in range(J.shape[1]):
        d = np.zeros(J.shape[1])
        d[c] = h
        e, a = d[:4].reshape(2, 2), d[4:].reshape(2, 2)
        fd[:, c] = (arm.tip(q, e, a) - arm.tip(q, -e, -a)) / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-8)


def test_ur5_compensation_second_order(arm):
    q = np.array([0.3, -1.2, 1.6, 0.2, 0.9, -1.4])
    eps = np.array([[3e-3, -2e-3], [2e-3, 1e-3]])
    alpha = np.array([[8e-3, 4e-3], [-6e-3, 5e-3]])
    r1 = arm.compensate(q, eps, alpha).residual
    r2 = arm.compensate(q, eps / 2, alpha / 2).residual
    assert r1 / r2 == pytest.approx(4.0, rel=0.1)
    assert arm.compensate(q, eps, alpha, iterations=10).residual < 1e-12


def test_ur5_example_quick_run(example, tmp_path):
    """The example end to end (quick settings): files written, plan exact, the paper's Fig. 5
    disturbance cancelled by the compensation."""
    summary = example.main(["--quick", "--out", str(tmp_path)])
    for name in ("ur5.html", "ur5_tip_error.png", "ur5_plan.png", "ur5_joints.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert json.loads((tmp_path / "summary.json").read_text())["arm_hash"] == summary["arm_hash"]
    assert summary["max_plan_tip_error_m"] < 1e-9
    assert summary["aspects_match_branches"]
    err = summary["tip_error"]
    assert err["full+sinusoid"]["rms_m"] < 0.5 * err["none+sinusoid"]["rms_m"]
