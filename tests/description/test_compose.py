"""mmm.compose: one arm from a macro URDF and a micro URDF (pinocchio.appendModel)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import mmm

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
MICRO3 = ROOT / "urdf" / "micro_3dof.urdf"
SPATIAL = ROOT / "urdf" / "spatial_6dof.urdf"

MICRO_LINKS = {"macro_tip", "link3", "wrist_hub", "link4", "tip"}
MICRO_JOINTS = {"joint3", "wrist_hub_mount", "joint4", "tip_mount"}


def _split(path, micro_links, micro_joints, cut_joint):
    """The paper arm's URDF cut in two: macro (without the micro and ``cut_joint``) and micro."""
    parser = etree.XMLParser(remove_comments=True)
    text = Path(path).read_bytes()
    mac, mic = etree.fromstring(text, parser), etree.fromstring(text, parser)
    for el in list(mac):
        if el.tag in ("link", "joint") and el.get("name") in micro_links | micro_joints | {
            cut_joint
        }:
            mac.remove(el)
        elif el.tag.endswith("}arm"):
            mac.remove(el)
    for el in list(mic):
        if el.tag in ("link", "joint") and el.get("name") not in micro_links | micro_joints:
            mic.remove(el)
        elif el.tag.endswith("}arm") or el.tag.endswith("}flexible"):
            mic.remove(el)
    return etree.tostring(mac).decode(), etree.tostring(mic).decode()


@pytest.fixture(scope="module")
def paper():
    return mmm.load(PAPER)


@pytest.fixture(scope="module")
def composed():
    macro, micro = _split(PAPER, MICRO_LINKS, MICRO_JOINTS, "macro_tip_mount")
    return mmm.compose(macro, micro, "link2", placement=[0.5, 0.0, 0.0])


def _configs(arm, n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, arm.n_joints))


def test_composed_paper_arm_has_the_paper_arms_partition(composed, paper):
    assert composed.joint_names == paper.joint_names
    assert composed.n_macro == 2 and composed.task_dim == 2
    assert composed.division_frame == "macro_tip" and composed.tip_frame == "tip"
    assert [f.link for f in composed.flexible] == ["link1", "link2"]
    for a, b in zip(composed.flexible, paper.flexible, strict=True):
        assert a.length == pytest.approx(b.length) and a.rho_A == pytest.approx(b.rho_A)
        np.testing.assert_allclose(a.beam_rotation, b.beam_rotation, atol=1e-15)


def test_composed_paper_arm_kinematics_equal(composed, paper):
    rng = np.random.default_rng(1)
    for q in _configs(paper, 20, 0):
        np.testing.assert_allclose(composed.tip(q), paper.tip(q), atol=1e-14)
        np.testing.assert_allclose(composed.division_point(q), paper.division_point(q), atol=1e-14)
        Jc, Jp = composed.jacobians(q), paper.jacobians(q)
        np.testing.assert_allclose(Jc.tip_macro, Jp.tip_macro, atol=1e-14)
        np.testing.assert_allclose(Jc.tip_micro, Jp.tip_micro, atol=1e-14)
        np.testing.assert_allclose(Jc.division_macro, Jp.division_macro, atol=1e-14)
        np.testing.assert_allclose(
            composed.deflection_jacobian(q), paper.deflection_jacobian(q), atol=1e-14
        )
        eps, alpha = rng.normal(0, 0.01, 2), rng.normal(0, 0.02, 2)
        np.testing.assert_allclose(
            composed.tip(q, eps, alpha), paper.tip(q, eps, alpha), atol=1e-14
        )
        assert composed.compensability(q) == pytest.approx(paper.compensability(q), rel=1e-10)


def test_composed_paper_arm_dynamics_equal(composed, paper):
    """appendModel merges the micro's root link inertia into the macro's last body."""
    assert composed.model.nq == paper.model.nq
    for q in _configs(paper, 5, 2):
        Mc = pin.crba(composed.model, composed.data, composed.to_pin(q))
        Mp = pin.crba(paper.model, paper.data, paper.to_pin(q))
        np.testing.assert_allclose(Mc, Mp, atol=1e-14)
    np.testing.assert_allclose(
        pin.computeTotalMass(composed.model), pin.computeTotalMass(paper.model)
    )


def test_composed_urdf_xml_reloads_to_the_same_arm(composed):
    again = mmm.load(composed.urdf_xml)
    assert again.hash == composed.hash
    assert again.joint_names == composed.joint_names
    for q in _configs(composed, 5, 3):
        np.testing.assert_allclose(again.tip(q), composed.tip(q), atol=1e-14)
        assert again.compensability(q) == pytest.approx(composed.compensability(q), rel=1e-12)
    assert "mmm_mount" in composed.urdf_xml


def test_compose_spatial_micro_on_planar_macro_is_spatial():
    """The 3-DOF micro on the paper macro (planar 2R) is refused: the macro would be
    deficient for the 3-D task the micro makes."""
    macro, _ = _split(PAPER, MICRO_LINKS, MICRO_JOINTS, "macro_tip_mount")
    with pytest.raises(mmm.AnnotationError, match=r"the macro has 2 joints .* 3 dimensions"):
        mmm.compose(macro, MICRO3, "link2", placement=[0.5, 0, 0])


def test_compose_spatial_arm_equals_spatial_urdf():
    links = {"macro_tip", "micro_turret", "micro_link1", "micro_link2", "tip"}
    joints = {"micro_yaw", "micro_pitch", "micro_elbow", "tip_mount"}
    macro, micro = _split(SPATIAL, links, joints, "macro_tip_mount")
    whole = mmm.load(SPATIAL)
    arm = mmm.compose(macro, micro, "forearm", placement=pin.SE3(np.eye(3), np.array([0.5, 0, 0])))
    for q in _configs(whole, 10, 4):
        np.testing.assert_allclose(arm.tip(q), whole.tip(q), atol=1e-14)
        np.testing.assert_allclose(
            arm.deflection_jacobian(q), whole.deflection_jacobian(q), atol=1e-14
        )


def test_placement_rotation_is_applied():
    macro, micro = _split(PAPER, MICRO_LINKS, MICRO_JOINTS, "macro_tip_mount")
    R = pin.utils.rotate("z", 0.4)
    arm = mmm.compose(macro, micro, "link2", placement=pin.SE3(R, np.array([0.5, 0, 0])))
    paper = mmm.load(PAPER)
    q = np.array([0.1, 0.2, 0.3, 0.4])
    shifted = q.copy()
    shifted[2] += 0.4  # a rotation of the micro base about z = an offset of joint3
    np.testing.assert_allclose(arm.tip(q), paper.tip(shifted), atol=1e-14)


def test_name_clash_is_refused_and_prefix_resolves_it():
    with pytest.raises(mmm.ComposeError, match=r"share link/joint names .*prefix="):
        mmm.compose(SPATIAL, SPATIAL, "tip")
    links = {"macro_tip", "micro_turret", "micro_link1", "micro_link2", "tip"}
    joints = {"micro_yaw", "micro_pitch", "micro_elbow", "tip_mount"}
    macro, _ = _split(SPATIAL, links, joints, "macro_tip_mount")
    arm = mmm.compose(macro, MICRO3, "forearm", placement=[0.5, 0, 0], prefix="m_")
    assert arm.joint_names[3:] == ("m_micro_yaw", "m_micro_pitch", "m_micro_elbow")
    assert arm.division_frame == "m_micro_base" and arm.tip_frame == "m_micro_tip"


def test_unknown_mount_frame():
    with pytest.raises(mmm.ComposeError, match=r"mount_frame='nowhere' is not a link or joint"):
        mmm.compose(SPATIAL, MICRO3, "nowhere")


def test_replace_needs_a_joint():
    with pytest.raises(
        mmm.ComposeError, match=r"replace=True: mount_frame='forearm' must be a joint"
    ):
        mmm.compose(SPATIAL, MICRO3, "forearm", replace=True)


def test_replace_removes_the_subtree_and_mounts_at_the_joint():
    """Replacing the spatial arm's micro (from joint micro_yaw on) by micro_3dof."""
    arm = mmm.compose(SPATIAL, MICRO3, "micro_yaw", replace=True, annotations=None, name="swapped")
    names = [f.name for f in arm.model.frames]
    assert "micro_turret" in names  # the new micro's link (same name, the old one was removed)
    assert "micro_link1" in names and "micro_tip" in names and "tip" not in names
    whole = mmm.load(SPATIAL)
    q = np.array([0.3, 0.4, -0.5, 0.0, 0.0, 0.0])
    # the new micro's base sits where the old micro_yaw joint was: the old macro tip
    np.testing.assert_allclose(arm.division_point(q), whole.division_point(q), atol=1e-14)
    np.testing.assert_allclose(
        arm.tip(q), whole.division_point(q) + _rot(whole, q) @ np.array([0.22, 0, 0]), atol=1e-14
    )


def _rot(arm, q):
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(q))
    return data.oMf[arm.model.getFrameId("macro_tip")].rotation


def test_tip_frame_required_when_ambiguous():
    micro = MICRO3.read_text().replace('<mmm:arm tip_frame="micro_tip"/>', "")
    micro = micro.replace(
        "</robot>",
        '<joint name="side" type="revolute"><parent link="micro_turret"/><child link="cam"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<link name="cam"/><joint name="side2" type="revolute"><parent link="cam"/>'
        '<child link="cam2"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
        'velocity="1"/></joint><link name="cam2"/></robot>',
    )
    with pytest.raises(mmm.ComposeError, match=r"2 leaf links .*tip_frame"):
        mmm.compose(SPATIAL, micro, "micro_yaw", replace=True)


def test_sidecar_annotations_override(tmp_path):
    links = {"macro_tip", "micro_turret", "micro_link1", "micro_link2", "tip"}
    joints = {"micro_yaw", "micro_pitch", "micro_elbow", "tip_mount"}
    macro, _ = _split(SPATIAL, links, joints, "macro_tip_mount")
    side = tmp_path / "a.toml"
    side.write_text("[flexible.forearm]\nEI = 50.0\n\n[joint.micro_pitch]\ncost = 3.0\n")
    arm = mmm.compose(macro, MICRO3, "forearm", side, placement=[0.5, 0, 0])
    assert [f.EI for f in arm.flexible] == [199.0, 50.0]
    assert arm.costs[4] == 3.0
