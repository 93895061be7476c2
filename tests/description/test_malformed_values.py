# ruff: noqa: E501  (a table of URDF snippets and messages, one case per line)
"""Every inertial, origin, axis and limit value is checked at load (one test per malformed case).

Without these checks urdfdom prints an error, drops the element and Pinocchio builds a different
arm (a hub 0.25 kg lighter, a revolute joint locked at [0, 0]).
"""

from __future__ import annotations

import pytest

import mmm
from mmm.description import bundled

PAPER = bundled("paper_4dof.urdf").read_text()
HUB_MASS = '<mass value="0.25"/>'
HUB_IZZ = 'izz="7.8e-5"'
J2_ORIGIN = '<origin xyz="0.5 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n    <limit effort="10"'
J3 = '<joint name="joint3" type="continuous">'
J3_LIMIT = '<limit effort="2" velocity="6"/>'

# (replacements, error class, message pattern)
BAD_VALUES = [
    (
        [(HUB_MASS, '<mass value="nan"/>')],
        mmm.UrdfError,
        r'link "elbow_hub" .*value="nan" must be finite',
    ),
    (
        [(HUB_MASS, '<mass value="heavy"/>')],
        mmm.UrdfError,
        r'link "elbow_hub" .*value="heavy" is not numeric',
    ),
    (
        [(HUB_MASS, '<mass value="-0.25"/>')],
        mmm.UrdfError,
        r'link "elbow_hub" .*value="-0.25" must be >= 0 kg',
    ),
    (
        [(HUB_MASS, "<mass/>")],
        mmm.UrdfError,
        r'link "elbow_hub" <inertial> <mass>: attribute value',
    ),
    (
        [(HUB_IZZ, 'izz="inf"')],
        mmm.UrdfError,
        r'link "elbow_hub" <inertial> <inertia>: izz="inf" must be finite',
    ),
    ([(HUB_IZZ, 'izz="-1e-5"')], mmm.UrdfError, r'link "elbow_hub" .*izz="-1e-5" must be >= 0'),
    (
        [
            (
                '<origin xyz="0.25 0 0"/>\n      <mass value="0.1215"/>',
                '<origin xyz="0.25 0"/>\n      <mass value="0.1215"/>',
            )
        ],
        mmm.UrdfError,
        r'link "link1" <inertial> <origin>: xyz="0.25 0" must be 3 numbers',
    ),
    (
        [(J2_ORIGIN, J2_ORIGIN.replace('xyz="0.5 0 0"', 'xyz="0.5 nan 0"'))],
        mmm.UrdfError,
        r'joint "joint2" <origin>: xyz="0.5 nan 0" must be finite',
    ),
    (
        [(J2_ORIGIN, J2_ORIGIN.replace('rpy="0 0 0"', 'rpy="0 0 x"'))],
        mmm.UrdfError,
        r'joint "joint2" <origin>: rpy="0 0 x" is not numeric',
    ),
    (
        [(J2_ORIGIN, J2_ORIGIN.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'))],
        mmm.UrdfError,
        r'joint "joint2" <axis>: xyz="0 0 0" has zero length',
    ),
    (
        [(J2_ORIGIN, J2_ORIGIN.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 inf 1"/>'))],
        mmm.UrdfError,
        r'joint "joint2" <axis>: xyz="0 inf 1" must be finite',
    ),
    (
        [(J3, J3.replace("continuous", "revolute"))],
        mmm.UrdfError,
        r'joint "joint3": a revolute joint needs <limit lower=.* type="continuous"',
    ),
    (
        [(J3, J3.replace("continuous", "revolute")), (J3_LIMIT, "")],
        mmm.UrdfError,
        r'joint "joint3": a revolute joint needs <limit',
    ),
    (
        [(J3, J3.replace("continuous", "prismatic"))],
        mmm.UrdfError,
        r'joint "joint3": a prismatic joint needs <limit lower="..." upper="..."/> \(m\)',
    ),
    (
        [
            (J3, J3.replace("continuous", "revolute")),
            (J3_LIMIT, '<limit lower="1" upper="-1" effort="2" velocity="6"/>'),
        ],
        mmm.UrdfError,
        r'joint "joint3" <limit>: lower="1" > upper="-1"; need lower <= upper',
    ),
    (
        [
            (J3, J3.replace("continuous", "revolute")),
            (J3_LIMIT, '<limit lower="-1" upper="nan" effort="2" velocity="6"/>'),
        ],
        mmm.UrdfError,
        r'joint "joint3" <limit>: upper="nan" must be finite',
    ),
    (
        [(J3_LIMIT, '<limit effort="2" velocity="fast"/>')],
        mmm.UrdfError,
        r'joint "joint3" <limit>: velocity="fast" is not numeric',
    ),
    (
        [(J3_LIMIT, '<limit effort="-2" velocity="6"/>')],
        mmm.UrdfError,
        r'joint "joint3" <limit>: effort="-2" must be >= 0',
    ),
    (
        [
            (
                '<mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>\n    <inertial>\n      <origin xyz="0.25 0 0"/>\n      <mass value="0.1215"/>',
                '<mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>\n    <mmm:flexible EI="9"/>\n    <inertial>\n      <origin xyz="0.25 0 0"/>\n      <mass value="0.1215"/>',
            )
        ],
        mmm.AnnotationError,
        r'two <mmm:flexible> elements in link "link1"',
    ),
    (
        [('tip_frame="tip"/>', 'tip_frame="tip"/>\n  <mmm:arm tip_frame="link4"/>')],
        mmm.AnnotationError,
        r"two <mmm:arm> elements",
    ),
    (
        [
            (
                'tip_frame="tip"/>',
                'tip_frame="tip"/>\n  <mmm:joint name="joint3" cost="2"/>\n  <mmm:joint name="joint3" cost="3"/>',
            )
        ],
        mmm.AnnotationError,
        r'two <mmm:joint> elements for joint "joint3"',
    ),
    (
        [('xmlns:mmm="urn:mmm:1"', 'xmlns:mmm="urn:mmm:2"')],
        mmm.AnnotationError,
        r'xmlns:mmm="urn:mmm:2" is not the mmm annotation namespace; valid: xmlns:mmm="urn:mmm:1"',
    ),
    (
        [('xmlns:mmm="urn:mmm:1"', 'xmlns:mmm="urn:mm:1"')],
        mmm.AnnotationError,
        r'xmlns:mmm="urn:mm:1" is not the mmm annotation namespace',
    ),
]


@pytest.mark.parametrize(("edits", "error", "pattern"), BAD_VALUES)
def test_malformed_value_is_refused_with_a_one_line_message(edits, error, pattern):
    xml = PAPER
    for old, new in edits:
        assert old in xml, old
        xml = xml.replace(old, new, 1)
    with pytest.raises(error, match=pattern) as info:
        mmm.load(xml)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_misspelt_prefix_namespace_on_another_prefix_is_refused():
    """An mmm-like URN bound to another prefix (the annotations would be silently ignored)."""
    xml = PAPER.replace('xmlns:mmm="urn:mmm:1"', 'xmlns:mmm="urn:mmm:1" xmlns:m2="urn:mmm:1.1"')
    with pytest.raises(mmm.AnnotationError, match=r'xmlns:m2="urn:mmm:1.1"'):
        mmm.load(xml)


def test_valid_limits_and_zero_velocity_still_load():
    """The checks refuse only what is malformed: a limited revolute joint and velocity="0"."""
    xml = PAPER.replace(J3, J3.replace("continuous", "revolute")).replace(
        J3_LIMIT, '<limit lower="-2" upper="2.5" effort="0" velocity="0"/>'
    )
    arm = mmm.load(xml)
    assert arm.joints[2].kind == "revolute"
    assert (arm.joints[2].lower, arm.joints[2].upper) == (-2.0, 2.5)
    assert arm.joints[2].velocity_limit == float("inf")
