"""The annotation schema: URDF elements, TOML sidecar, defaults and every error path."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import ROOT

import mmm


def strip_annotations(xml: str) -> str:
    return re.sub(r"\s*<mmm:[^>]*/>", "", xml)


def test_sidecar_equals_urdf_annotations(paper_xml, paper_arm, tmp_path):
    plain = strip_annotations(paper_xml)
    assert "mmm:flexible" not in plain
    arm = mmm.load(plain, annotations=ROOT / "urdf" / "paper_4dof.toml")
    assert [f.link for f in arm.flexible] == [f.link for f in paper_arm.flexible]
    for a, b in zip(arm.flexible, paper_arm.flexible, strict=True):
        assert (a.EI, a.rho_A, a.length, a.modes, a.damping) == (
            b.EI,
            b.rho_A,
            b.length,
            b.modes,
            b.damping,
        )
    q = [0.2, -0.4, 0.9, 0.5]
    assert arm.compensability(q) == paper_arm.compensability(q)


def test_defaults_from_geometry_and_inertia(paper_xml):
    xml = paper_xml.replace('EI="4.725" rho_A="0.243" modes="2" damping="0.02"', 'EI="2.0"')
    arm = mmm.load(xml)
    f = arm.flexible[0]
    assert f.length == pytest.approx(0.5)  # joint1 -> joint2
    assert f.rho_A == pytest.approx(0.1215 / 0.5)  # inertial mass / length
    assert (f.modes, f.damping, f.eps_max, f.alpha_max) == (2, 0.0, 1.0, 1.0)
    assert np.all(arm.costs == 1.0) and np.all(arm.weights == 1.0)


def test_sidecar_overrides_urdf(paper_xml, tmp_path):
    side = tmp_path / "arm.toml"
    side.write_text("[flexible.link1]\nEI = 9.0\nrho_A = 0.243\n[joint.joint4]\ncost = 3.0\n")
    arm = mmm.load(paper_xml, annotations=side)
    assert arm.flexible[0].EI == 9.0
    assert arm.flexible[1].EI == 4.725
    assert arm.costs.tolist() == [1.0, 1.0, 1.0, 3.0]


def test_partition_derived_from_frames(paper_xml):
    xml = paper_xml.replace('macro="joint1 joint2" micro="joint3 joint4" ', "")
    arm = mmm.load(xml)
    assert arm.joint_names == ("joint1", "joint2", "joint3", "joint4")
    assert arm.n_macro == 2


def test_hash_changes_with_annotations(paper_xml, tmp_path):
    side = tmp_path / "arm.toml"
    side.write_text("[flexible.link1]\nEI = 9.0\nrho_A = 0.243\n")
    assert mmm.load(paper_xml).hash != mmm.load(paper_xml, annotations=side).hash
    assert mmm.load(paper_xml).hash == mmm.load(paper_xml).hash


BAD = [
    # (substitution old, new, error regex)
    ('EI="4.725" rho_A="0.243" modes="2"', 'EI="-1" rho_A="0.243" modes="2"', r"EI=-1 must be > 0"),
    ('rho_A="0.243" modes="2"', 'rho_A="0.243" modes="0"', r"modes='0' must be an integer >= 1"),
    ('rho_A="0.243" modes="2"', 'rho_A="0.243" modes="1.5"', r"modes='1.5'"),
    ('damping="0.02"/>', 'damping="1.5"/>', r"damping=1.5 .* \[0, 1\)"),
    ('damping="0.02"/>', 'damping="0.02" colour="red"/>', r"unknown attribute 'colour'; valid"),
    ('EI="4.725" rho_A="0.243"', 'rho_A="0.243"', r"'EI' .* is required"),
    ('EI="4.725"', 'EI="stiff"', r"EI='stiff' is not a number"),
    ('rho_A="0.243" modes', 'rho_A="0.5" modes', r"must agree within 1 %"),
    ('rho_A="0.243" modes', 'length="0.7" rho_A="0.243" modes', r"length=0.7 m disagrees"),
    (
        'macro="joint1 joint2"',
        'macro="joint1 jointX"',
        r"joint 'jointX' is not a joint of the model",
    ),
    ('macro="joint1 joint2"', 'macro="joint1 joint2 joint3"', r"listed as both macro and micro"),
    ('macro="joint1 joint2"', 'macro="joint1"', r"does not match the chain"),
    ('micro="joint3 joint4"', 'micro="joint4 joint3"', r"does not match the chain"),
    (
        'division_frame="macro_tip"',
        'division_frame="nowhere"',
        r'division_frame="nowhere" is not a frame',
    ),
    (
        'tip_frame="tip"',
        'tip_frame="tipp"',
        r'tip_frame="tipp" is not a frame of the model; body frames',
    ),
    ('tip_frame="tip"', 'tip_frame="elbow_hub"', r"not on the chain"),
    (
        '<link name="link3">',
        '<link name="link3">\n    <mmm:flexible EI="1.0"/>',
        r"not a link of the macro chain",
    ),
    (
        "<mmm:arm ",
        '<mmm:joint name="joint9" cost="1"/>\n  <mmm:arm ',
        r"joint9.*not an actuated joint",
    ),
    ("<mmm:arm ", '<mmm:joint name="joint3" cost="0"/>\n  <mmm:arm ', r"cost=0 must be > 0"),
    ("<mmm:arm ", "<mmm:wobble/>\n  <mmm:arm ", r"unknown element <mmm:wobble>; valid"),
    ('xmlns:mmm="urn:mmm:1"', "", r'declare it on <robot>: xmlns:mmm="urn:mmm:1"'),
]


@pytest.mark.parametrize(("old", "new", "pattern"), BAD)
def test_malformed_annotation_errors(paper_xml, old, new, pattern):
    assert old in paper_xml
    with pytest.raises(mmm.AnnotationError, match=pattern) as info:
        mmm.load(paper_xml.replace(old, new, 1))
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, mmm.MmmError)


def test_sidecar_errors(paper_xml, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[flexibel.link1]\nEI = 1\n")
    with pytest.raises(mmm.AnnotationError, match=r"unknown table \[flexibel\]"):
        mmm.load(paper_xml, annotations=bad)
    bad.write_text("[flexible.link1\nEI = 1\n")
    with pytest.raises(mmm.AnnotationError, match="not valid TOML"):
        mmm.load(paper_xml, annotations=bad)
    with pytest.raises(mmm.MissingFileError, match="does not exist"):
        mmm.load(paper_xml, annotations=tmp_path / "missing.toml")
    yaml = tmp_path / "arm.yaml"
    yaml.write_text("arm: {}\n")
    with pytest.raises(mmm.AnnotationError, match=r"valid: \['.toml'\]"):
        mmm.load(paper_xml, annotations=yaml)
    flex = tmp_path / "flex.toml"
    flex.write_text("[flexible.nolink]\nEI = 1.0\n")
    with pytest.raises(mmm.AnnotationError, match="no link named 'nolink'"):
        mmm.load(paper_xml, annotations=flex)


def test_missing_arm_element(paper_xml):
    xml = re.sub(r"<mmm:arm[^>]*/>", "", paper_xml)
    with pytest.raises(mmm.AnnotationError, match="tip_frame is required"):
        mmm.load(xml)


def test_missing_file():
    with pytest.raises(mmm.MissingFileError, match="does not exist") as info:
        mmm.load("no/such/arm.urdf")
    assert isinstance(info.value, FileNotFoundError)
