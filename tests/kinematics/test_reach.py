"""Reach of any sub-arm (prismatic and limited joints included) against closed forms and
sampling of the joint ranges."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.description import bundled


def _arm(j2: str, macro_tip: str = "0.5 0 0") -> mmm.Arm:
    """Planar arm: j1 about z, a 1 m link, joint j2 (given), then a 2R micro of 0.16 + 0.16 m."""
    return mmm.load(
        f"""<robot name="r" xmlns:mmm="urn:mmm:1">
  <mmm:arm macro="j1 j2" micro="j3 j4" tip_frame="t"/>
  <link name="b"/>
  <joint name="j1" type="continuous"><parent link="b"/><child link="l1"/><axis xyz="0 0 1"/></joint>
  <link name="l1"/>
  {j2}
  <link name="l2"/>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="{macro_tip}"/><axis xyz="0 0 1"/></joint>
  <link name="l3"/>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.16 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="l4"/>
  <joint name="jt" type="fixed"><parent link="l4"/><child link="t"/><origin xyz="0.16 0 0"/></joint>
  <link name="t"/>
</robot>"""
    )


PRISMATIC = (
    '<joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>'
    '<origin xyz="1.0 0 0"/><axis xyz="0 1 0"/>'
    '<limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>'
)
LIMITED_ELBOW = (
    '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
    '<origin xyz="1.0 0 0"/><axis xyz="0 0 1"/>'
    '<limit lower="0.5" upper="2.0" effort="1" velocity="1"/></joint>'
)


def _sampled(arm: mmm.Arm, which: str, n: int, seed: int) -> np.ndarray:
    """Base-to-end distances (m) at ``n`` random configurations within the joint ranges."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    q = rng.uniform(lo, hi, (n, arm.n_joints))
    first = int((arm.macro_idx if which == "macro" else arm.micro_idx)[0])
    pts = arm.serial_chain.points(q)
    end = pts.division if which == "macro" else pts.tip
    return np.linalg.norm(end - pts.origins[:, first], axis=-1)


def test_prismatic_macro_reach_in_closed_form():
    """Distance from j1 to the division point: sqrt(1 + s^2), s in [0, 0.3] m."""
    r = _arm(PRISMATIC, macro_tip="0 0 0").reach()
    assert (r.macro_min, r.macro_max) == pytest.approx((1.0, np.sqrt(1.09)), abs=1e-9)
    assert (r.micro_min, r.micro_max) == pytest.approx((0.0, 0.32), abs=1e-9)
    assert r.closed_form == (False, True)


def test_limited_elbow_reach_in_closed_form():
    """r^2 = a^2 + b^2 + 2ab cos(q2), q2 in [0.5, 2.0] rad, a = 1, b = 0.5 m."""
    r = _arm(LIMITED_ELBOW).reach()
    expect = np.sqrt(1.25 + np.cos([2.0, 0.5]))
    assert (r.macro_min, r.macro_max) == pytest.approx(tuple(expect), abs=1e-9)
    assert r.closed_form == (False, True)


@pytest.mark.parametrize(
    "make",
    [
        lambda: _arm(PRISMATIC, macro_tip="0 0 0"),
        lambda: _arm(PRISMATIC, macro_tip="0.2 0.1 0"),
        lambda: _arm(LIMITED_ELBOW),
        lambda: mmm.load(bundled("spatial_6dof.urdf")),
        lambda: mmm.load("ur5_flexible"),
    ],
    ids=["prismatic", "prismatic-offset", "limited-elbow", "spatial_6dof", "ur5_flexible"],
)
def test_reach_bounds_every_sample_and_is_attained(make):
    arm = make()
    r = arm.reach()
    for which, (rmin, rmax) in (
        ("macro", (r.macro_min, r.macro_max)),
        ("micro", (r.micro_min, r.micro_max)),
    ):
        d = _sampled(arm, which, 40000, seed=3)
        assert d.min() >= rmin - 1e-9 and d.max() <= rmax + 1e-9
        # the extremes are reached: sampling comes within 2 % of the range
        assert d.min() - rmin <= 0.02 * (rmax - rmin)
        assert rmax - d.max() <= 0.02 * (rmax - rmin)
