"""Split inverse kinematics (eqs. 14-20)."""

from __future__ import annotations

import numpy as np
import pytest

import mmm

BRANCHES = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def test_fk_of_ik_all_branches(paper_arm):
    rng = np.random.default_rng(11)
    solved = 0
    while solved < 100:
        p = rng.uniform(-1.2, 1.2, 2)
        ang = rng.uniform(-np.pi, np.pi)
        r = rng.uniform(0.02, 0.31)
        p_M = p + r * np.array([np.cos(ang), np.sin(ang)])
        if not (0.02 < np.linalg.norm(p_M) < 0.99):
            continue
        for b in BRANCHES:
            s = paper_arm.ik(p, p_M, branch=b)
            assert np.linalg.norm(paper_arm.tip(s.q) - p) < 1e-12
            assert np.linalg.norm(paper_arm.division_point(s.q) - p_M) < 1e-12
            assert s.residual < 1e-12
            # branch = sign of the elbow angle
            assert np.sign(s.q[1]) == b[0] and np.sign(s.q[3]) == b[1]
        solved += 1


def test_branches_are_distinct(paper_arm):
    sols = [paper_arm.ik([0.8, 0.3], [0.7, 0.15], branch=b).q for b in BRANCHES]
    for i in range(4):
        for j in range(i + 1, 4):
            assert not np.allclose(sols[i], sols[j])


def test_unreachable_division_point(paper_arm):
    with pytest.raises(mmm.UnreachableError, match="macro's reach") as info:
        paper_arm.ik([1.2, 0.0], [1.1, 0.0])
    assert info.value.missing == pytest.approx(0.1)
    assert isinstance(info.value, ValueError)


def test_unreachable_task_point_from_division(paper_arm):
    with pytest.raises(mmm.UnreachableError, match="micro's reach") as info:
        paper_arm.ik([0.9, 0.5], [0.5, 0.5])
    d = np.hypot(0.4, 0.0)
    assert info.value.missing == pytest.approx(d - 0.32)


def test_inner_radius_enforced(paper_xml):
    """A macro with unequal links has a hole of radius |l1 - l2| (eq. 19 with inner radius)."""
    xml = paper_xml.replace(
        '<joint name="joint2" type="continuous">\n    <parent link="link1"/>\n'
        '    <child link="link2"/>\n    <origin xyz="0.5 0 0" rpy="0 0 0"/>',
        '<joint name="joint2" type="continuous">\n    <parent link="link1"/>\n'
        '    <child link="link2"/>\n    <origin xyz="0.5 0 0" rpy="0 0 0"/>',
    ).replace(
        '<joint name="macro_tip_mount" type="fixed">\n    <parent link="link2"/>\n'
        '    <child link="macro_tip"/>\n    <origin xyz="0.5 0 0"/>',
        '<joint name="macro_tip_mount" type="fixed">\n    <parent link="link2"/>\n'
        '    <child link="macro_tip"/>\n    <origin xyz="0.3 0 0"/>',
    )
    xml = xml.replace(
        '<link name="link2">\n    <mmm:flexible EI="4.725" rho_A="0.243"',
        '<link name="link2">\n    <mmm:flexible EI="4.725" rho_A="0.405"',
    )
    arm = mmm.load(xml)
    r = arm.reach()
    assert r.macro_min == pytest.approx(0.2) and r.macro_max == pytest.approx(0.8)
    with pytest.raises(mmm.UnreachableError, match=r"missing 0\.05"):
        arm.ik([0.3, 0.0], [0.15, 0.0])
    s = arm.ik([0.35, 0.1], [0.25, 0.0])
    assert np.linalg.norm(arm.tip(s.q) - [0.35, 0.1]) < 1e-12


def test_bad_branch_and_point_shape(paper_arm):
    with pytest.raises(mmm.MmmError, match="branch"):
        paper_arm.ik([0.8, 0.3], [0.7, 0.15], branch=(1, 0))
    with pytest.raises(mmm.MmmError, match=r"expected \(2,\)"):
        paper_arm.ik([0.8, 0.3, 0.0], [0.7, 0.15])


def test_reach_of_paper_arm(paper_arm):
    r = paper_arm.reach()
    assert (r.macro_min, r.macro_max) == pytest.approx((0.0, 1.0))
    assert (r.micro_min, r.micro_max) == pytest.approx((0.0, 0.32))
    assert r.closed_form == (True, True)
