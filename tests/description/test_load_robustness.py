"""Loading URDFs that users did not write: fixed/mimic/continuous joints, limits, package://
meshes, and a clear error (asserted here) for each structure mmm cannot use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import mmm

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
SPATIAL = ROOT / "urdf" / "spatial_6dof.urdf"

INERTIAL = (
    '<inertial><mass value="0.1"/>'
    '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'
)


def link(name, inner=INERTIAL):
    return f'<link name="{name}">{inner}</link>'


def joint(name, parent, child, kind="continuous", xyz="0 0 0", axis="0 0 1", extra=""):
    lim = '<limit lower="-2" upper="2" effort="1" velocity="1"/>' if kind == "revolute" else ""
    ax = f'<axis xyz="{axis}"/>' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/>{ax}{lim}{extra}</joint>'
    )


def robot(*parts, arm='division_frame="d" tip_frame="t"'):
    body = "\n".join(parts)
    return f'<robot name="r" xmlns:mmm="urn:mmm:1"><mmm:arm {arm}/>{body}</robot>'


def planar_2_2(extra_parts=(), arm='division_frame="d" tip_frame="t"', flex="l1"):
    """A planar 2 + 2 arm (base b, links l1 l2 0.5 m, micro l3 l4 0.2 m, frames d and t)."""
    parts = [
        link("b"),
        joint("j1", "b", "l1"),
        link("l1", INERTIAL + ('<mmm:flexible EI="2"/>' if flex == "l1" else "")),
        joint("j2", "l1", "l2", xyz="0.5 0 0"),
        link("l2"),
        joint("dm", "l2", "d", "fixed", xyz="0.5 0 0"),
        link("d"),
        joint("j3", "d", "l3"),
        link("l3"),
        joint("j4", "l3", "l4", xyz="0.2 0 0"),
        link("l4"),
        joint("tm", "l4", "t", "fixed", xyz="0.2 0 0"),
        link("t"),
        *extra_parts,
    ]
    return robot(*parts, arm=arm)


def test_planar_builder_is_a_valid_arm():
    arm = mmm.load(planar_2_2())
    assert arm.task_dim == 2 and arm.joint_names == ("j1", "j2", "j3", "j4")
    np.testing.assert_allclose(arm.tip(np.zeros(4)), [1.4, 0.0], atol=1e-15)


# ---------------------------------------------------------------- supported structures
def test_fixed_joints_inside_a_flexible_link():
    """l1 = two URDF links joined by a fixed joint: one beam from j1 to j2 (0.3 + 0.2 m)."""
    xml = planar_2_2()
    xml = xml.replace(
        joint("j2", "l1", "l2", xyz="0.5 0 0"),
        joint("f", "l1", "l1b", "fixed", xyz="0.3 0 0")
        + link("l1b")
        + joint("j2", "l1b", "l2", xyz="0.2 0 0"),
    )
    arm, ref = mmm.load(xml), mmm.load(planar_2_2())
    assert arm.flexible[0].length == pytest.approx(0.5)
    q = np.array([0.3, -0.4, 0.5, 0.6])
    np.testing.assert_allclose(arm.tip(q), ref.tip(q), atol=1e-15)
    np.testing.assert_allclose(arm.deflection_jacobian(q), ref.deflection_jacobian(q), atol=1e-15)


def test_tip_frame_on_a_fixed_link_and_division_on_a_fixed_joint_frame():
    arm = mmm.load(planar_2_2(arm='division_frame="dm" tip_frame="t"'))
    assert arm.tip_frame == "t" and arm.n_macro == 2
    np.testing.assert_allclose(arm.division_point(np.zeros(4)), [1.0, 0.0], atol=1e-15)


def test_continuous_joints_roundtrip_and_wrap():
    arm = mmm.load(SPATIAL)
    q = np.array([3.0, 0.5, -0.4, -3.0, 0.2, 2.5])
    np.testing.assert_allclose(arm.from_pin(arm.to_pin(q)), q, atol=1e-15)
    q2 = q.copy()
    q2[0] += 2 * np.pi
    np.testing.assert_allclose(arm.tip(q2), arm.tip(q), atol=1e-14)


def test_mimic_joint_off_the_chain_is_held_at_neutral():
    finger = joint("fa", "l4", "fl", "revolute") + link("fl")
    mimic = joint("fb", "l4", "fr", "revolute", extra='<mimic joint="fa" multiplier="-1"/>')
    arm = mmm.load(planar_2_2((finger, mimic, link("fr"))))
    assert arm.joint_names == ("j1", "j2", "j3", "j4")
    np.testing.assert_allclose(arm.tip(np.zeros(4)), [1.4, 0.0], atol=1e-15)


def test_joint_limits_are_read():
    arm = mmm.load(SPATIAL)
    np.testing.assert_allclose(arm.lower[[1, 2, 4]], [-2.6, -3.0, -2.8])
    assert arm.lower[0] == -np.inf and arm.upper[3] == np.inf


def test_package_uris_resolve_with_package_dirs():
    share = mmm.example_robot_data_dir()
    ur5 = share / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    xml = ur5.read_text().replace(
        "</robot>",
        '<mmm:arm xmlns:mmm="urn:mmm:1" macro="shoulder_pan_joint shoulder_lift_joint '
        'elbow_joint" tip_frame="ee_link"/></robot>',
    )
    # UR5 with its wrist as micro: macro and micro of 3 joints each; the wrist hangs directly off
    # forearm_link, so the division point is a frame mmm adds at wrist_1_joint's origin
    arm = mmm.load(xml, package_dirs=[share])
    assert arm.n_macro == 3 and arm.n_micro == 3 and arm.task_dim == 3
    assert arm.division_frame == "mmm_division"
    q = np.array([0.3, -0.7, 1.1, 0.2, -0.4, 0.5])
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.to_pin(q))
    wrist = data.oMi[arm.model.getJointId("wrist_1_joint")].translation
    np.testing.assert_allclose(arm.division_point(q), arm.to_task(wrist), atol=1e-12)
    # the forearm link's own frame is at the elbow, not at the wrist: refused, naming the fix
    bad = xml.replace(
        'macro="shoulder_pan_joint', 'division_frame="forearm_link" macro="shoulder_pan_joint'
    )
    with pytest.raises(
        mmm.AnnotationError, match=r"0.392 m from the micro's base .* omit division"
    ):
        mmm.load(bad)
    with pytest.raises(mmm.UrdfError, match=r"package:// mesh\(es\) not found in package_dirs"):
        mmm.load(xml, package_dirs=[ROOT])


# ---------------------------------------------------------------- refused structures
def test_two_root_links():
    xml = planar_2_2((link("stray"),))
    with pytest.raises(mmm.UrdfError, match=r"2 root links \['b', 'stray'\].*exactly one"):
        mmm.load(xml)


def test_closed_loop_link_with_two_parents():
    xml = planar_2_2((joint("loop", "l3", "l2", "fixed"),))
    with pytest.raises(mmm.UrdfError, match=r"link 'l2' is the child of two joints.*loops"):
        mmm.load(xml)


def test_joint_with_unknown_link():
    xml = planar_2_2((joint("bad", "l3", "ghost", "fixed"),))
    with pytest.raises(mmm.UrdfError, match=r"child link 'ghost' is not a link"):
        mmm.load(xml)


def test_micro_joint_on_a_branch_off_the_path():
    """A branching (non-serial) partition: a listed micro joint on a side branch."""
    side = joint("js", "d", "side") + link("side")
    xml = planar_2_2((side,), arm='micro="js j4" division_frame="d" tip_frame="t"')
    with pytest.raises(
        mmm.AnnotationError, match=r"joint 'js' is not an actuated joint on the chain"
    ):
        mmm.load(xml)


def test_division_frame_on_a_fixed_side_link():
    """A camera bracket fixed to l2 is on joint j2's body but not on the path to the tip."""
    cam = joint("cm", "l2", "camera", "fixed", xyz="0.2 0.1 0") + link("camera")
    xml = planar_2_2((cam,), arm='division_frame="camera" tip_frame="t"')
    with pytest.raises(
        mmm.AnnotationError,
        match=r"division_frame=\"camera\" is 0.316 m from the micro's base .*\['d', 'dm'\]",
    ):
        mmm.load(xml)


def test_division_frame_on_a_moving_side_branch():
    side = joint("js", "l1", "side") + link("side")
    xml = planar_2_2((side,), arm='division_frame="side" tip_frame="t"')
    with pytest.raises(mmm.AnnotationError, match=r'division_frame="side" is not on the chain'):
        mmm.load(xml)


@pytest.mark.parametrize("leaf", ["t", "side_plate"])
def test_flexible_link_without_child_joint(leaf):
    plate = joint("pm", "l1", "side_plate", "fixed", xyz="0.2 0 0") + link("side_plate")
    xml = planar_2_2((plate,), flex=None)
    xml = xml.replace(f'<link name="{leaf}">', f'<link name="{leaf}"><mmm:flexible EI="2"/>')
    with pytest.raises(mmm.AnnotationError, match=rf"link '{leaf}' has no child joint"):
        mmm.load(xml)


def test_flexible_link_off_the_macro_path():
    xml = planar_2_2(flex=None).replace(
        '<link name="l3">', '<link name="l3"><mmm:flexible EI="2"/>'
    )
    with pytest.raises(mmm.AnnotationError, match=r"link 'l3' is not a link of the macro chain"):
        mmm.load(xml)


def test_mimic_joint_on_the_chain():
    xml = planar_2_2().replace(
        joint("j4", "l3", "l4", xyz="0.2 0 0"),
        joint("j4", "l3", "l4", xyz="0.2 0 0", extra='<mimic joint="j3" multiplier="1"/>'),
    )
    with pytest.raises(mmm.UrdfError, match=r"joint 'j4' mimics 'j3'.*only off that chain"):
        mmm.load(xml)


def test_redundant_macro_is_accepted():
    """A sub-arm with more joints than task dimensions is redundant, not an error
    (docs/redundancy.md)."""
    xml = planar_2_2().replace(
        joint("j2", "l1", "l2", xyz="0.5 0 0"),
        joint("j2", "l1", "l2a", xyz="0.3 0 0")
        + link("l2a")
        + joint("j2b", "l2a", "l2", xyz="0.2 0 0"),
    )
    arm = mmm.load(xml)
    assert arm.joint_names[: arm.n_macro] == ("j1", "j2", "j2b")
    assert arm.task_dim == 2


def test_deficient_spatial_micro_is_refused():
    xml = (
        SPATIAL.read_text()
        .replace('micro="micro_yaw micro_pitch micro_elbow"', "")
        .replace('tip_frame="tip"', 'tip_frame="micro_link1"')
    )
    with pytest.raises(
        mmm.AnnotationError, match=r"the micro has 2 joints .* 3 dimensions.*deficient"
    ):
        mmm.load(xml)


def test_unsupported_joint_type_on_chain():
    xml = planar_2_2().replace('name="j3" type="continuous"', 'name="j3" type="floating"')
    with pytest.raises(mmm.UrdfError, match=r"joint 'j3' is of type .*supported on the chain"):
        mmm.load(xml)
