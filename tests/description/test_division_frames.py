"""Division frames as people write them: the same arm written three ways gives the same arm.

1. ``chain``: the URDF as bundled, the division link on the chain (the first micro joint's
   parent);
2. ``side``: the first micro joint hangs directly off the last macro link, and the division
   link is a ``flange`` on a side branch (a fixed child of that link at the micro's base);
3. ``omitted``: like 2 with no ``division_frame``: the ``macro``/``micro`` lists determine it.

Kinematics, Jacobians, compensability and plans must agree for a planar and a spatial arm.
"""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.description import bundled

# (bundled file, last macro link, hub link, first micro joint, its old origin, division origin)
ARMS = {
    "planar": ("paper_4dof.urdf", "link2", "macro_tip", "joint3", "0.5 0 0"),
    "spatial": ("spatial_6dof.urdf", "forearm", "macro_tip", "micro_yaw", "0.5 0 0"),
}


def _written(kind: str, how: str) -> str:
    name, last, hub, first, offset = ARMS[kind]
    xml = bundled(name).read_text()
    if how == "chain":
        return xml
    # the first micro joint: parent link -> the last macro link, origin -> the hub's offset
    start = xml.index(f'<joint name="{first}"')
    end = xml.index("</joint>", start)
    joint = xml[start:end]
    moved = joint.replace(f'<parent link="{hub}"/>', f'<parent link="{last}"/>')
    moved = moved.replace('<origin xyz="0 0 0"', f'<origin xyz="{offset}"', 1)
    assert moved != joint and offset in moved
    xml = xml[:start] + moved + xml[end:]
    if how == "omitted":
        xml = xml.replace(f'division_frame="{hub}"', "")
    return xml


@pytest.fixture(scope="module", params=["planar", "spatial"])
def arms(request):
    kind = request.param
    return kind, {how: mmm.load(_written(kind, how)) for how in ("chain", "side", "omitted")}


def _configurations(arm: mmm.Arm, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.2, 1.2, (n, arm.n_joints))


def test_the_flange_is_found_or_accepted(arms):
    _, by = arms
    for arm in by.values():
        assert arm.division_frame == "macro_tip"
        assert (arm.n_macro, arm.n_micro) == (by["chain"].n_macro, by["chain"].n_micro)
    # on the side branch the hub is no longer on the path to the tip: a different URDF
    assert by["side"].urdf_xml != by["chain"].urdf_xml


def test_identical_kinematics_jacobians_and_compensability(arms):
    _, by = arms
    ref = by["chain"]
    for how in ("side", "omitted"):
        arm = by[how]
        for q in _configurations(ref, 5, seed=1):
            np.testing.assert_allclose(arm.tip(q), ref.tip(q), atol=1e-12)
            np.testing.assert_allclose(arm.division_point(q), ref.division_point(q), atol=1e-12)
            ja, jr = arm.jacobians(q), ref.jacobians(q)
            for field in ("tip_macro", "tip_micro", "division_macro"):
                np.testing.assert_allclose(getattr(ja, field), getattr(jr, field), atol=1e-12)
            np.testing.assert_allclose(
                arm.deflection_jacobian(q), ref.deflection_jacobian(q), atol=1e-12
            )
            assert arm.compensability(q) == pytest.approx(ref.compensability(q), rel=1e-10)


def test_identical_plans(arms):
    kind, by = arms
    ref = by["chain"]
    q0 = (
        np.array([0.3, 0.8, -0.9, 0.6])
        if kind == "planar"
        else np.array([0.2, 0.5, -1.0, 0.0, 0.6, -1.2])
    )
    c = ref.tip(q0)
    if kind == "planar":
        path = mmm.paths.circle(center=c, start=c + np.array([0.05, 0.0]), samples=5)
        options: dict = {}
    else:
        path = mmm.paths.circle(
            center=c, start=c + np.array([0.0, 0.05, 0.0]), samples=3, normal=[1, 0, 0]
        )
        options = {"optimizer": "ga", "population": 8, "generations": 3}
    plans = {how: mmm.plan(arm, path, seed=0, **options) for how, arm in by.items()}
    for how in ("side", "omitted"):
        np.testing.assert_allclose(plans[how].q, plans["chain"].q, atol=1e-9)
        np.testing.assert_allclose(
            plans[how].compensability, plans["chain"].compensability, rtol=1e-9
        )


def test_a_frame_off_the_micro_base_is_refused_naming_the_flange():
    xml = _written("planar", "side").replace('division_frame="macro_tip"', 'division_frame="link2"')
    with pytest.raises(
        mmm.AnnotationError,
        match=r"division_frame=\"link2\" is 0.5 m from the micro's base .*'joint3'.*"
        r"\['macro_tip', 'macro_tip_mount'\]",
    ):
        mmm.load(xml)


def test_no_frame_at_the_micro_base_adds_one():
    """The first micro joint hangs off the last macro link and nothing marks its base."""
    xml = _written("planar", "omitted")
    start = xml.index('<joint name="macro_tip_mount"')
    xml = xml[:start] + xml[xml.index("</link>", xml.index('<link name="macro_tip">')) + 7 :]
    assert "macro_tip" not in xml
    arm = mmm.load(xml)
    assert arm.division_frame == "mmm_division"
    ref = mmm.load(_written("planar", "chain"))
    for q in _configurations(ref, 3, seed=2):
        np.testing.assert_allclose(arm.division_point(q), ref.division_point(q), atol=1e-12)
    # the same URDF with the division frame named wrongly: no frame would do, say what to do
    bad = xml.replace(
        '<mmm:arm macro="joint1 joint2" micro="joint3 joint4"', '<mmm:arm division_frame="link2"'
    )
    with pytest.raises(mmm.AnnotationError, match=r"no frame lies at the micro's base .* omit"):
        mmm.load(bad)


def test_division_frame_may_be_omitted_only_with_joint_lists():
    xml = _written("planar", "omitted").replace('macro="joint1 joint2" micro="joint3 joint4"', "")
    with pytest.raises(mmm.AnnotationError, match=r"division_frame is required unless macro="):
        mmm.load(xml)


def test_only_micro_listed_determines_the_division():
    xml = _written("planar", "omitted").replace('macro="joint1 joint2" ', "")
    arm = mmm.load(xml)
    assert arm.division_frame == "macro_tip" and arm.n_macro == 2
