"""mmm.view: deflected kinematics, beam shapes, quasi-static loads, scene content, servers."""

from __future__ import annotations

import base64
import os
import re
import urllib.request
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import mmm
from mmm.dynamics import quasi_static_deflection
from mmm.viewer import (
    Frames,
    View,
    auto_exaggeration,
    beam_points,
    beam_transform,
    build_scene,
    open_in_browser,
    shape,
)
from mmm.viewer.scene import _frame_world

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
SPATIAL = ROOT / "urdf" / "spatial_6dof.urdf"


def ik_plan(arm, n=60, duration=2.0, radius=0.2, center=(0.8, 0.2), arm_hash=None):
    """A plan-like object built from split IK along a circle (division point 0.2 m inboard)."""
    t = np.linspace(0.0, duration, n)
    th = 2 * np.pi * t / duration
    p = np.column_stack([center[0] + radius * np.cos(th), center[1] + radius * np.sin(th)])
    d = p * (1 - 0.2 / np.linalg.norm(p, axis=1))[:, None]
    q = np.unwrap(
        np.array([arm.ik(pk, dk, branch=(1, 1)).q for pk, dk in zip(p, d, strict=True)]), axis=0
    )
    return SimpleNamespace(
        t=t,
        q=q,
        path=SimpleNamespace(points=p),
        division_points=d,
        arm_hash=arm.hash if arm_hash is None else arm_hash,
    )


@pytest.fixture(scope="module")
def arm():
    return mmm.load(PAPER)


@pytest.fixture(scope="module")
def plan(arm):
    return ik_plan(arm)


def decode_scene(window):
    """Recorded meshcat messages as dicts (type, path, ...)."""
    return [umsgpack.unpackb(data) for _, _, data in window.commands]


def html_messages(html: str):
    blobs = re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def animation_tracks(messages):
    """{node path: {"position": (F, 3) array, ...}} from the set_animation message."""
    (anim,) = [m for m in messages if m["type"] == "set_animation"]
    out = {}
    for entry in anim["animations"]:
        tracks = {}
        for tr in entry["clip"]["tracks"]:
            tracks[tr["name"].lstrip(".")] = np.array([k["value"] for k in tr["keys"]])
        out[entry["path"]] = tracks
    return out


def _root_shift(messages):
    (root,) = [m for m in messages if m["type"] == "set_transform" and m["path"] == "/meshcat"]
    return np.array(root["matrix"]).reshape(4, 4).T[:3, 3]


# --------------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("urdf", [PAPER, SPATIAL])
def test_drawn_beams_end_where_the_arm_puts_the_deflected_tips(urdf):
    """The viewer draws each beam (cubic shape, beam_transform) from the undeformed link frame;
    its tip must be where mmm.Arm's deflected kinematics puts the next joint and the frames."""
    arm = mmm.load(urdf)
    rng = np.random.default_rng(0)
    shape_ = (len(arm.flexible),) if arm.planes_per_link == 1 else (len(arm.flexible), 2)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, arm.n_joints)
        eps = rng.normal(0, 0.03, shape_)
        alpha = rng.normal(0, 0.1, shape_)
        oMi = arm.deflected_joint_placements(q, eps, alpha)
        tip = arm.to_task(_frame_world(arm, oMi, arm.tip_frame, eps, alpha))
        div = arm.to_task(_frame_world(arm, oMi, arm.division_frame, eps, alpha))
        np.testing.assert_allclose(tip, arm.tip(q, eps, alpha), atol=1e-12)
        np.testing.assert_allclose(div, arm.division_point(q, eps, alpha), atol=1e-12)
        for i, f in enumerate(arm.flexible):
            root = oMi[f.joint_id]
            end = root.act(beam_points(f, eps[i], alpha[i])[-1])
            np.testing.assert_allclose(end, oMi[f.tip_joint_id].translation, atol=1e-12)
            X = beam_transform(f, f.length, eps[i], alpha[i])
            k = [j.joint_id for j in arm.joints].index(f.tip_joint_id)
            motion = pin.SE3(pin.exp3(arm.joints[k].axis_local * q[k]), np.zeros(3))
            drawn = root * X * arm.model.jointPlacements[f.tip_joint_id] * motion
            np.testing.assert_allclose(
                drawn.homogeneous, oMi[f.tip_joint_id].homogeneous, atol=1e-12
            )
        # and zero deflection is the rigid arm
        z = np.zeros(shape_)
        oMi = arm.deflected_joint_placements(q, z, z)
        rigid = arm.to_task(_frame_world(arm, oMi, arm.tip_frame, z, z))
        np.testing.assert_allclose(rigid, arm.tip(q), atol=1e-12)


def test_shape_is_the_cantilever_under_tip_force_and_moment():
    L, EI, P, M = 0.5, 4.725, 0.7, -0.2
    s = np.linspace(0, L, 11)
    exact = P * s**2 * (3 * L - s) / (6 * EI) + M * s**2 / (2 * EI)
    slope = P * s * (2 * L - s) / (2 * EI) + M * s / EI
    eps = P * L**3 / (3 * EI) + M * L**2 / (2 * EI)
    alpha = P * L**2 / (2 * EI) + M * L / EI
    w, dw = shape(s, L, eps, alpha)
    np.testing.assert_allclose(w, exact, atol=1e-15)
    np.testing.assert_allclose(dw, slope, atol=1e-15)
    # the slope is the derivative of the displacement
    h = 1e-6
    w_p, _ = shape(s[1:-1] + h, L, eps, alpha)
    w_m, _ = shape(s[1:-1] - h, L, eps, alpha)
    np.testing.assert_allclose((w_p - w_m) / (2 * h), dw[1:-1], atol=1e-9)


# --------------------------------------------------------------------------------- quasi-static
# Bodies of urdf/paper_4dof.urdf outboard of link2's root, straight arm along x:
# (mass kg, x of the centre of mass m, izz kg m^2).  macro_tip sits on link2's tip.
OUTBOARD_LINK2 = [
    (0.12, 1.00, 2.4e-5),
    (0.04, 1.08, 8.53e-5),
    (0.06, 1.16, 6.75e-6),
    (0.03, 1.24, 6.4e-5),
    (0.02, 1.32, 8e-7),
]
EI, RHO, L = 4.725, 0.243, 0.5


def test_quasi_static_rigid_rotation_matches_closed_form(arm):
    """Straight arm at rest, joint 1 accelerating at c rad/s^2: link 2 is a cantilever loaded by
    the outboard inertia forces (tip force + moment) and by its own triangular-plus-uniform
    distributed load -rho_A c (0.5 + s)."""
    c = 2.0
    t = np.linspace(-1, 1, 21)
    q = np.zeros((21, 4))
    q[:, 0] = 0.5 * c * t**2  # v = 0, a = c at t = 0
    d = quasi_static_deflection(arm, t, q)
    P = -sum(m * c * x for m, x, _ in OUTBOARD_LINK2)
    M = -sum(m * c * x * (x - 1.0) + izz * c for m, x, izz in OUTBOARD_LINK2)
    e_dist = -RHO * c * (0.5 * L**4 / 8 + 11 * L**5 / 120)
    a_dist = -RHO * c * (0.5 * L**3 / 6 + L**4 / 8)
    eps2 = (P * L**3 / 3 + M * L**2 / 2 + e_dist) / EI
    alpha2 = (P * L**2 / 2 + M * L + a_dist) / EI
    assert d.source == "quasi-static"
    np.testing.assert_allclose(d.eps[10, 1], eps2, rtol=1e-9)
    np.testing.assert_allclose(d.alpha[10, 1], alpha2, rtol=1e-9)
    # rotating the other way mirrors the deflection
    d2 = quasi_static_deflection(arm, t, -q)
    np.testing.assert_allclose(d2.eps[10], -d.eps[10], rtol=1e-12)


def test_quasi_static_gravity_sag_in_a_vertical_plane():
    """The paper arm turned into the x-z plane (axes along y), straight and at rest: link 2 sags
    under gravity: tip weights + moment of the outboard bodies + uniform load rho_A g."""
    xml = PAPER.read_text().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>')
    arm = mmm.load(xml)
    assert arm.plane is not None
    g = 9.81
    t = np.linspace(0, 1, 5)
    d = quasi_static_deflection(arm, t, np.zeros((5, 4)))
    f = arm.flexible[1]
    n1 = f.beam_rotation[:, 1]  # a x u = y x x = -z: gravity is along +n1
    np.testing.assert_allclose(n1, [0, 0, -1], atol=1e-12)
    P = sum(m * g for m, _, _ in OUTBOARD_LINK2)
    M = sum(m * g * (x - 1.0) for m, x, _ in OUTBOARD_LINK2)
    eps2 = (P * L**3 / 3 + M * L**2 / 2 + RHO * g * L**4 / 8) / EI
    alpha2 = (P * L**2 / 2 + M * L + RHO * g * L**3 / 6) / EI
    np.testing.assert_allclose(d.eps[:, 1], eps2, rtol=1e-9)
    np.testing.assert_allclose(d.alpha[:, 1], alpha2, rtol=1e-9)


def _modal_static(fm, q, qd, qdd):
    """Deflection of the assumed-modes model held in quasi-static equilibrium along a rigid
    motion: modal rows of M xdd + h + K x = 0 with delta_dot = delta_ddot = 0, solved for delta
    (linear regime), then measured in mmm's convention."""
    from mmm.dynamics import measure_deflection

    nq = len(q)
    x0 = fm.state(q)
    xd = np.concatenate([qd, np.zeros(fm.n_modes)])
    xdd = np.concatenate([qdd, np.zeros(fm.n_modes)])
    rhs = fm.mass(x0)[nq:] @ xdd + fm.bias(x0, xd)[nq:]
    delta = np.linalg.solve(fm.K[nq:, nq:], -rhs)
    return measure_deflection(fm, fm.state(q, delta))


@pytest.mark.parametrize(
    "q0", [[0.0, 0.0, 0.0, 0.0], [0.3, -0.5, 0.8, 0.2], [-1.0, 2.0, -0.7, 1.5]]
)
def test_quasi_static_matches_the_assumed_modes_model(q0):
    """An independent Lagrangian model (mmm.dynamics, segments + assumed modes) in quasi-static
    equilibrium along the same rigid motion (velocity and acceleration at every joint) gives the
    same tip deflections, within its discretisation (0.1 %; 4 modes per link, since 2 modes
    miss the slope under a tip moment by about 1 %)."""
    from mmm.dynamics.model import FlexibleModel

    arm = mmm.load(PAPER.read_text().replace('modes="2"', 'modes="4"'))
    fm = FlexibleModel(arm, n_segments=48)
    q0 = np.array(q0)
    v0 = np.array([0.04, -0.03, 0.05, 0.02])
    a0 = np.array([0.1, -0.2, 0.15, -0.1])
    t = np.linspace(-0.5, 0.5, 11)
    q = q0 + t[:, None] * v0 + 0.5 * t[:, None] ** 2 * a0  # exact under central differences
    mine = quasi_static_deflection(arm, t, q)
    ref = _modal_static(fm, q0, v0, a0)
    # 0.1 % of the larger of the two links' deflections
    np.testing.assert_allclose(mine.eps[5], ref.eps, atol=1e-3 * np.max(np.abs(ref.eps)))
    np.testing.assert_allclose(mine.alpha[5], ref.alpha, atol=1e-3 * np.max(np.abs(ref.alpha)))


def test_quasi_static_gravity_matches_the_assumed_modes_model():
    """Gravity in the plane of motion (vertical-plane arm), bent configuration."""
    from mmm.dynamics.model import FlexibleModel

    xml = PAPER.read_text().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>')
    arm = mmm.load(xml.replace('modes="2"', 'modes="4"'))
    g = 1e-3 * 9.81  # a thousandth of g keeps the reference model in its linear regime
    fm = FlexibleModel(arm, n_segments=48, gravity=[0.0, 0.0, -g])
    q0 = np.array([-1.0, 2.0, -0.7, 1.5])
    mine = quasi_static_deflection(arm, np.linspace(0, 1, 3), np.tile(q0, (3, 1)))
    ref = _modal_static(fm, q0, np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(1e-3 * mine.eps[1], ref.eps, rtol=1e-3)
    np.testing.assert_allclose(1e-3 * mine.alpha[1], ref.alpha, rtol=1e-3)


def test_quasi_static_spatial_shapes():
    arm = mmm.load(SPATIAL)
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (7, arm.n_joints))
    d = quasi_static_deflection(arm, np.linspace(0, 1, 7), q)
    assert d.eps.shape == d.alpha.shape == (7, len(arm.flexible), 2)
    assert np.all(np.isfinite(d.eps)) and np.any(d.eps != 0)


def test_spatial_arm_plan_with_a_ball_region(tmp_path):
    """A spatial arm: two bending planes per link, the division region is a ball."""
    arm = mmm.load(SPATIAL)
    rng = np.random.default_rng(2)
    q0, q1 = rng.uniform(-0.8, 0.8, (2, arm.n_joints))
    t = np.linspace(0, 1.5, 25)
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    q = q0 + s[:, None] * (q1 - q0)
    plan = SimpleNamespace(
        t=t,
        q=q,
        path=SimpleNamespace(points=np.array([arm.tip(qk) for qk in q])),
        division_points=np.array([arm.division_point(qk) for qk in q]),
        arm_hash=arm.hash,
    )
    v = mmm.view(arm, plan, html=tmp_path / "s.html")
    assert v.deflection == "quasi-static"
    msgs = html_messages(v.html.read_text())
    region = next(m for m in msgs if m["path"] == "/meshcat/overlays/region")
    geom = region["object"]["geometries"][0]
    assert geom["type"] == "SphereGeometry"
    assert geom["radius"] == pytest.approx(arm.reach().micro_max)
    # the drawn tip (from the pose of the last link's visual) is on the path: compensated
    import pinocchio as pin

    tracks = animation_tracks(msgs)
    g, tip_in_g = _last_visual(arm)
    tr = tracks[f"/meshcat/arm/visuals/{g}"]
    tip = []
    for pos, (x, y, z, w) in zip(tr["position"], tr["quaternion"], strict=True):
        M = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), np.asarray(pos))
        tip.append(M.act(tip_in_g))
    t_frames = np.arange(len(tip)) / 30.0
    q_f = np.column_stack([np.interp(t_frames, t, q[:, k]) for k in range(arm.n_joints)])
    np.testing.assert_allclose(tip, [arm.tip(qk) for qk in q_f], atol=1e-6)


def _last_visual(arm):
    """Name of a visual on the last link and the tip's position in that visual's frame."""
    from mmm.viewer import visual_model

    fr = arm.model.frames[arm.model.getFrameId(arm.tip_frame)]
    for g in visual_model(arm).geometryObjects:
        if g.parentJoint == fr.parentJoint:
            return g.name, (g.placement.inverse() * fr.placement).translation
    raise AssertionError("no visual on the last link")


# --------------------------------------------------------------------------------- exaggeration
def test_auto_exaggeration_rule(arm):
    target = 0.15 * 0.5
    assert auto_exaggeration(arm, np.array([target / 22])) == 20
    assert auto_exaggeration(arm, np.array([target / 40])) == 50
    assert auto_exaggeration(arm, np.array([target / 0.5])) == 1
    assert auto_exaggeration(arm, np.zeros(3)) == 1
    # a rare spike does not set the scale: the 90th percentile does
    eps = np.full(100, target / 22)
    eps[0] = 100 * target
    assert auto_exaggeration(arm, eps) == 20


# --------------------------------------------------------------------------------- scenes
def test_static_export_plays_the_plan(arm, plan, tmp_path):
    out = tmp_path / "motion.html"
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        v = mmm.view(arm, plan, html=out)
    assert isinstance(v, View) and isinstance(v, str)
    assert v == out.resolve().as_uri() and v.html == out and v.server_pid is None
    assert v.deflection == "quasi-static" and v.exaggeration >= 2
    html = out.read_text()
    assert "MeshCat.Viewer" in html
    msgs = html_messages(html)
    tracks = animation_tracks(msgs)
    fps = 30.0
    n_frames = round(plan.t[-1] * fps) + 1
    tip_track = tracks["/meshcat/arm/visuals/tip_0"]["position"]
    assert tip_track.shape == (n_frames, 3)
    # compensate=True (default for a plan): the drawn tip stays on the rigid tip although the
    # macro is drawn deflected
    t_frames = np.arange(n_frames) / fps
    q_f = _frames_q(arm, plan, t_frames)
    rigid_tip = np.array([arm.tip(qk) for qk in q_f])
    np.testing.assert_allclose(arm.to_task(tip_track), rigid_tip, atol=1e-8)
    beam_tip = tracks["/meshcat/beams/link2/11"]["position"]
    macro_tip = tracks["/meshcat/arm/visuals/macro_tip_0"]["position"]
    rigid = np.array([arm.frame_position("macro_tip", qk) for qk in q_f])
    # the macro is visibly bent: its tip hub is centimetres away from the rigid one ...
    assert np.max(np.linalg.norm(macro_tip - rigid, axis=1)) > 0.02
    # ... and the last beam segment ends at the hub
    assert np.max(np.linalg.norm(beam_tip - macro_tip, axis=1)) < 0.5 / 12


def test_too_large_exaggeration_warns(arm, plan, tmp_path):
    with pytest.warns(UserWarning, match="cannot compensate"):
        v = mmm.view(arm, ik_plan(arm, n=20), html=tmp_path / "x.html", exaggeration=50)
    assert v.exaggeration == 50


def _frames_q(arm, plan, t_frames):
    return np.column_stack([np.interp(t_frames, plan.t, plan.q[:, k]) for k in range(arm.n_joints)])


def test_exaggeration_scales_the_drawn_deflection(arm, plan, tmp_path):
    """Drawn tip hub offsets from the rigid arm scale linearly with the factor (small ones)."""
    offsets = []
    for k in (0.0, 1.0, 2.0):
        v = mmm.view(arm, plan, html=tmp_path / f"x{k}.html", exaggeration=k, compensate=False)
        tracks = animation_tracks(html_messages(v.html.read_text()))
        offsets.append(tracks["/meshcat/arm/visuals/elbow_hub_0"]["position"])
    t_frames = np.arange(len(offsets[0])) / 30.0
    rigid = np.array([arm.frame_position("elbow_hub", qk) for qk in _frames_q(arm, plan, t_frames)])
    np.testing.assert_allclose(offsets[0], rigid, atol=1e-12)
    d1, d2 = offsets[1] - rigid, offsets[2] - rigid
    assert np.max(np.abs(d1)) > 1e-4
    np.testing.assert_allclose(d2, 2 * d1, atol=1e-12)  # the elbow hub is the link-1 tip


def test_overlays_and_camera(arm, plan):
    n = 5
    frames = Frames(
        t=np.arange(n) / 30.0,
        q=plan.q[:n],
        eps=np.zeros((n, 2)),
        alpha=np.zeros((n, 2)),
        target=plan.path.points[:n],
        path=plan.path.points,
        division=plan.division_points,
    )
    scene = build_scene(arm, frames)
    msgs = decode_scene(scene.window)
    objects = {m["path"] for m in msgs if m["type"] == "set_object"}
    for node in ("path", "division_path", "region", "division_point", "target"):
        assert f"/meshcat/overlays/{node}" in objects
    assert sum(p.startswith("/meshcat/beams/") for p in objects) == 2 * 12
    # the division region is a disc of the micro reach around the task point
    region = next(m for m in msgs if m["path"] == "/meshcat/overlays/region")
    geom = region["object"]["geometries"][0]
    assert geom["type"] == "CylinderGeometry"
    assert geom["radiusTop"] == pytest.approx(arm.reach().micro_max)
    tracks = animation_tracks(msgs)
    np.testing.assert_allclose(
        arm.to_task(tracks["/meshcat/overlays/region"]["position"]), plan.path.points[:n]
    )
    # the division-point marker is on the planned division point (no deflection drawn)
    np.testing.assert_allclose(
        arm.to_task(tracks["/meshcat/overlays/division_point"]["position"]),
        plan.division_points[:n],
        atol=1e-9,
    )
    # the scene is shifted so that the camera (which looks at the origin) sees its centre
    np.testing.assert_allclose(_root_shift(msgs), -scene.center)


def test_division_region_is_an_annulus_for_unequal_micro_links(tmp_path):
    """Micro links 0.16 and 0.10 m: the division point lies 0.06 to 0.26 m from the task point
    (eq. 20 with its inner radius), drawn as a ring."""
    xml = PAPER.read_text()
    xml = xml.replace(
        '<joint name="tip_mount" type="fixed">\n    <parent link="link4"/>\n    <child link="tip"/>\n'
        '    <origin xyz="0.16 0 0"/>',
        '<joint name="tip_mount" type="fixed">\n    <parent link="link4"/>\n    <child link="tip"/>\n'
        '    <origin xyz="0.10 0 0"/>',
    )
    arm = mmm.load(xml)
    r = arm.reach()
    assert (r.micro_min, r.micro_max) == pytest.approx((0.06, 0.26))
    plan = ik_plan(arm, n=5)
    v = mmm.view(arm, plan, html=tmp_path / "ring.html")
    msgs = html_messages(v.html.read_text())
    region = next(m for m in msgs if m["path"] == "/meshcat/overlays/region")
    geom = region["object"]["geometries"][0]
    assert geom["type"] == "BufferGeometry"
    pos = geom["data"]["attributes"]["position"]
    xyz = np.frombuffer(pos["array"].data, dtype=np.float32).reshape(-1, 3)
    radii = np.linalg.norm(xyz, axis=1)
    assert radii.min() == pytest.approx(0.06, rel=1e-6)
    assert radii.max() == pytest.approx(0.26, rel=1e-6)
    np.testing.assert_allclose(xyz[:, 1], 0.0)  # flat; rotated onto the plane of motion


def test_rigid_arm(tmp_path):
    """An arm without flexible links: no beams, nothing deflected, the plan still plays."""
    xml = re.sub(r"<mmm:flexible[^>]*/>", "", PAPER.read_text())
    arm = mmm.load(xml)
    assert arm.flexible == ()
    v = mmm.view(arm, ik_plan(arm, n=10), html=tmp_path / "rigid.html")
    assert v.exaggeration == 1 and v.deflection == "quasi-static"
    msgs = html_messages(v.html.read_text())
    assert not any(m["path"].startswith("/meshcat/beams") for m in msgs)
    assert "/meshcat/arm/visuals/tip_0" in animation_tracks(msgs)


def test_static_arm_and_user_deflection(arm, tmp_path):
    q = np.array([0.3, -0.6, 0.9, 0.4])
    v0 = mmm.view(arm, q=q, html=tmp_path / "a.html")
    assert v0.deflection == "zero"
    eps, alpha = np.array([0.03, -0.02]), np.array([0.05, 0.0])
    v1 = mmm.view(arm, q=q, deflection=(eps, alpha), exaggeration=1, html=tmp_path / "b.html")
    assert v1.deflection == "user"
    msgs = html_messages(v1.html.read_text())
    (tip,) = [m for m in msgs if m["type"] == "set_transform" and "visuals/tip_0" in m["path"]]
    p = np.array(tip["matrix"]).reshape(4, 4).T[:3, 3]
    comp = arm.compensate(q, eps, alpha, iterations=10).q
    # a static pose with a deflection is drawn compensated only when asked
    np.testing.assert_allclose(arm.to_task(p), arm.tip(q, eps, alpha), atol=1e-9)
    v2 = mmm.view(
        arm, q=q, deflection=(eps, alpha), exaggeration=1, compensate=True, html=tmp_path / "c.html"
    )
    msgs = html_messages(v2.html.read_text())
    (tip,) = [m for m in msgs if m["type"] == "set_transform" and "visuals/tip_0" in m["path"]]
    p = np.array(tip["matrix"]).reshape(4, 4).T[:3, 3]
    np.testing.assert_allclose(arm.to_task(p), arm.tip(comp, eps, alpha), atol=1e-9)
    np.testing.assert_allclose(arm.to_task(p), arm.tip(q), atol=1e-9)


def test_simulation_is_drawn_with_its_own_deflection(arm, plan, tmp_path):
    T = len(plan.t)
    eps = np.column_stack([0.01 * np.sin(plan.t), 0.004 * np.cos(plan.t)])
    sim = SimpleNamespace(
        t=plan.t,
        q=plan.q,
        eps=eps,
        alpha=2 * eps,
        tip=plan.path.points + 0.001,
        tip_desired=plan.path.points,
        arm_hash=arm.hash,
    )
    v = mmm.view(arm, sim=sim, html=tmp_path / "s.html", exaggeration=3)
    assert v.deflection == "simulation" and v.exaggeration == 3
    msgs = html_messages(v.html.read_text())
    assert any(m["path"] == "/meshcat/overlays/tip" for m in msgs if m["type"] == "set_object")
    tracks = animation_tracks(msgs)
    hub = tracks["/meshcat/arm/visuals/elbow_hub_0"]["position"]
    t_frames = np.arange(len(hub)) / 30.0
    q_f = _frames_q(arm, plan, t_frames)
    e_f = np.column_stack([np.interp(t_frames, plan.t, eps[:, k]) for k in range(2)])
    expect = np.array(
        [arm.frame_position("joint2", qk) for qk in q_f]
    )  # rigid link-1 tip, then displaced by 3 * eps_1 along the link normal
    normal = np.array([[-np.sin(qk[0]), np.cos(qk[0]), 0.0] for qk in q_f])
    np.testing.assert_allclose(hub, expect + 3 * e_f[:, :1] * normal, atol=1e-12)
    assert T == len(sim.t)


# --------------------------------------------------------------------------------- errors
def test_plan_for_another_arm_is_refused(arm, tmp_path):
    bad = ik_plan(arm, n=5, arm_hash="0" * 64)
    with pytest.raises(mmm.ArmMismatchError, match=r"made for"):
        mmm.view(arm, bad, html=tmp_path / "x.html")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"deflection": "wobbly"}, "deflection"),
        ({"deflection": 3.0}, "deflection"),
        ({"exaggeration": -1.0}, "exaggeration"),
        ({"exaggeration": float("nan")}, "exaggeration"),
    ],
)
def test_bad_options(arm, plan, tmp_path, kwargs, match):
    with pytest.raises(mmm.MmmError, match=match):
        mmm.view(arm, plan, html=tmp_path / "x.html", **kwargs)


def test_bad_plan_shape(arm, tmp_path):
    bad = ik_plan(arm, n=5)
    bad.q = bad.q[:, :3]
    with pytest.raises(mmm.InputError, match="shape"):
        mmm.view(arm, bad, html=tmp_path / "x.html")


# --------------------------------------------------------------------------------- live server
def _group_members(pgid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(d))
    return out


def test_live_server_serves_the_scene_and_stops(arm, plan):
    v = mmm.view(arm, plan)
    try:
        assert v.startswith("http://127.0.0.1:") and v.html is None
        pid = v.server_pid
        assert _group_members(pid)
        page = urllib.request.urlopen(v, timeout=20).read().decode()
        assert "meshcat" in page.lower()
    finally:
        v.close()
    assert _group_members(pid) == []
    v.close()  # idempotent


def test_recorded_page_is_meshcat_static_export(arm, plan):
    """The page mmm writes without a server has the drawing commands meshcat's own server
    exports (``get_scene``, what ``Visualizer.static_html()`` returns) for the same scene."""
    from mmm.viewer.window import ServerWindow

    frames = Frames(
        t=np.arange(4) / 30.0,
        q=plan.q[:4],
        eps=np.full((4, 2), 0.01),
        alpha=np.zeros((4, 2)),
        target=plan.path.points[:4],
        path=plan.path.points,
    )
    scene = build_scene(arm, frames)
    server = ServerWindow()
    try:
        server.replay(scene.window.commands)
        server.socket.send(b"get_scene")
        exported = server.socket.recv().decode()
    finally:
        server.close()
    ours = html_messages(scene.window.get_scene())
    theirs = html_messages(exported)
    assert len(ours) > 50
    assert ours == theirs


def test_live_server_stops_on_context_exit(arm):
    with mmm.view(arm) as v:
        pid = v.server_pid
        assert _group_members(pid)
    assert _group_members(pid) == []


def _tagged(tag: str) -> list[int]:
    found = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if f"MMM_TEST_TAG={tag}".encode() in Path(f"/proc/{d}/environ").read_bytes():
                    found.append(int(d))
            except OSError:
                continue
    return found


def _wait_gone(tag: str, timeout: float = 10.0) -> list[int]:
    import time

    end = time.monotonic() + timeout
    while _tagged(tag) and time.monotonic() < end:
        time.sleep(0.1)
    return _tagged(tag)


_START = (
    "import sys, mmm; arm = mmm.load(sys.argv[1]); mmm.view(arm); "
    "print('started', flush=True); {rest}"
)


def test_dropped_view_stays_up_then_stops_at_exit():
    """A View nobody keeps still serves (REPL use) and its server stops at interpreter exit."""
    import subprocess
    import sys
    import uuid

    tag = uuid.uuid4().hex
    env = dict(os.environ, MMM_TEST_TAG=tag)
    code = _START.format(rest="import gc; gc.collect(); print(len(mmm.viewer.window._LIVE))")
    r = subprocess.run(
        [sys.executable, "-c", code, str(PAPER)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["started", "1"]
    assert _wait_gone(tag) == []


def test_server_dies_with_a_killed_parent():
    """Even when the Python process is killed (no atexit), its meshcat server goes."""
    import signal
    import subprocess
    import sys
    import uuid

    tag = uuid.uuid4().hex
    env = dict(os.environ, MMM_TEST_TAG=tag)
    code = _START.format(rest="import time; time.sleep(60)")
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(PAPER)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "started"
        assert len(_tagged(tag)) == 2  # the Python process and its server
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert _wait_gone(tag) == []
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        for pid in _tagged(tag):  # only if the test failed: do not leave our server behind
            os.kill(pid, signal.SIGKILL)


class _FakeBrowser:
    def __init__(self, name):
        self.name = name
        self.opened = []

    def open(self, url, new=0):
        self.opened.append(url)
        return True


def test_open_uses_the_browser_with_the_returned_url(arm, tmp_path, monkeypatch):
    import webbrowser

    fake = _FakeBrowser("firefox")
    monkeypatch.setattr(webbrowser, "get", lambda using=None: fake)
    v = mmm.view(arm, html=tmp_path / "a.html", open_browser=True)
    assert fake.opened == [str(v)] and fake.opened[0].startswith("file://")
    with mmm.view(arm, open_browser=True) as live:
        assert fake.opened[-1] == str(live) and fake.opened[-1].startswith("http://")
    mmm.view(arm, html=tmp_path / "b.html")  # open_browser=False
    assert len(fake.opened) == 2


def test_open_skips_console_browsers_and_missing_ones(monkeypatch):
    import webbrowser

    lynx = _FakeBrowser("lynx")
    monkeypatch.setattr(webbrowser, "get", lambda using=None: lynx)
    assert open_in_browser("file:///x.html") is False and lynx.opened == []

    def none(using=None):
        raise webbrowser.Error("could not locate runnable browser")

    monkeypatch.setattr(webbrowser, "get", none)
    assert open_in_browser("file:///x.html") is False


def test_at_shows_a_paused_moment(arm, plan, tmp_path):
    v = mmm.view(arm, plan, html=tmp_path / "at.html", at=1.0)
    msgs = html_messages(v.html.read_text())
    (anim,) = [m for m in msgs if m["type"] == "set_animation"]
    assert anim["options"]["play"] is False
    track = animation_tracks(msgs)["/meshcat/arm/visuals/tip_0"]["position"]
    (static,) = [
        m for m in msgs if m["type"] == "set_transform" and m["path"].endswith("visuals/tip_0")
    ]
    p = np.array(static["matrix"]).reshape(4, 4).T[:3, 3]
    np.testing.assert_allclose(p, track[30], atol=1e-12)  # frame 30 at 30 fps = 1.0 s
    for bad in (-0.5, 10.0, float("nan")):
        with pytest.raises(mmm.InputError, match="at ="):
            mmm.view(arm, plan, html=tmp_path / "x.html", at=bad)


# --------------------------------------------------------------------------------- issue 14
@pytest.mark.parametrize("urdf", [PAPER, SPATIAL])
def test_meshes_are_drawn_at_pinocchio_placements(urdf, tmp_path):
    """A rigid pose (no deflection drawn): every URDF visual's recorded transform is the
    placement Pinocchio's ``updateGeometryPlacements`` gives it (scale aside)."""
    from mmm.viewer import visual_model

    arm = mmm.load(urdf)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, arm.n_joints)
    page = mmm.view(arm, q=q, deflection="none", html=tmp_path / "p.html")
    msgs = html_messages(page.html.read_text())
    shown = {m["path"]: np.array(m["matrix"]).reshape(4, 4).T
             for m in msgs if m["type"] == "set_transform"}  # fmt: skip
    geom = visual_model(arm)
    gdata = geom.createData()
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, arm.to_pin(q))
    pin.updateGeometryPlacements(arm.model, data, geom, gdata)
    checked = 0
    for k, g in enumerate(geom.geometryObjects):
        path = f"/meshcat/arm/visuals/{g.name}"
        if path not in shown:
            continue
        T = shown[path]
        R = T[:3, :3] / np.linalg.norm(T[:3, :3], axis=0)  # meshcat's scaling removed
        np.testing.assert_allclose(T[:3, 3], gdata.oMg[k].translation, atol=1e-9)
        np.testing.assert_allclose(R, gdata.oMg[k].rotation, atol=1e-9)
        checked += 1
    assert checked == len(geom.geometryObjects)


def test_planar_arm_is_seen_from_above_orthographic(arm, plan, tmp_path):
    """Planar: an orthographic camera on the plane's normal framing every drawn point;
    ``grid=False`` drops the grid and the axes; the legend names the grid's square size."""
    from mmm.viewer.scene import nice_step

    page = mmm.view(arm, plan, html=tmp_path / "p.html")
    text = page.html.read_text()
    msgs = html_messages(text)
    (cam,) = [m for m in msgs if m["type"] == "set_object" and "Cameras" in m["path"]]
    assert cam["object"]["object"]["type"] == "OrthographicCamera"
    (pos,) = [m["value"] for m in msgs if m["type"] == "set_property" and "Cameras" in m["path"]]
    C = np.array([pos[0], -pos[2], pos[1]])
    assert np.degrees(np.arccos(abs(C @ arm.normal) / np.linalg.norm(C))) < 0.01
    top = cam["object"]["object"]["top"]
    shift = _root_shift(msgs)
    pts = np.array([arm.from_task(p) for p in plan.path.points]) + shift  # screen-centred
    assert np.all(np.abs(pts[:, 1]) < top) and np.all(np.abs(pts[:, 0]) < top * 4 / 3)
    grid = [m for m in msgs if m["type"] == "set_object" and m["path"].startswith("/meshcat/grid")]
    assert {m["path"] for m in grid} >= {"/meshcat/grid/lines", "/meshcat/grid/axes/x"}
    step = nice_step(0.2)
    assert nice_step(0.13) == 0.2 and nice_step(0.2) == step and nice_step(0.21) == 0.5
    assert "m squares" in text and 'id="mmm-time"' in text and "deflection x" in text
    bare = mmm.view(arm, plan, html=tmp_path / "b.html", grid=False).html.read_text()
    assert not any(m["path"].startswith("/meshcat/grid") for m in html_messages(bare))
    assert "m squares" not in bare


def test_spatial_arm_is_framed_to_its_bounding_box(tmp_path):
    """Spatial: a perspective camera 30 degrees above the horizon whose 75-degree field of
    view holds the whole bounding sphere of the scene."""
    arm = mmm.load(SPATIAL)
    page = mmm.view(arm, q=arm.neutral(), html=tmp_path / "s.html")
    msgs = html_messages(page.html.read_text())
    assert not [m for m in msgs if m["type"] == "set_object" and "Cameras" in m["path"]]
    (pos,) = [m["value"] for m in msgs if m["type"] == "set_property" and "Cameras" in m["path"]]
    C = np.array([pos[0], -pos[2], pos[1]])
    assert np.degrees(np.arcsin(C[2] / np.linalg.norm(C))) == pytest.approx(30.0)


def test_simulation_with_exaggeration_draws_the_true_tip(arm, plan, tmp_path):
    """A simulation drawn exaggerated: the true tip rides on the simulated tip (a red dot),
    named in the legend."""
    n = len(plan.t)
    sim = SimpleNamespace(
        t=plan.t, q=plan.q, eps=np.full((n, 2), 0.004), alpha=np.full((n, 2), 0.01),
        tip=np.array([arm.tip(qk, [0.004] * 2, [0.01] * 2) for qk in plan.q]),
        tip_desired=plan.path.points, arm_hash=arm.hash,
    )  # fmt: skip
    page = mmm.view(arm, sim=sim, exaggeration=10, html=tmp_path / "s.html")
    text = page.html.read_text()
    assert "true tip (not exaggerated)" in text
    tracks = animation_tracks(html_messages(text))
    drawn = arm.to_task(tracks["/meshcat/overlays/true_tip"]["position"])
    frames_t = np.arange(len(drawn)) / 30.0
    expect = np.column_stack([np.interp(frames_t, sim.t, sim.tip[:, k]) for k in range(2)])
    np.testing.assert_allclose(drawn, expect, atol=1e-6)


def test_repr_html_is_an_iframe(arm, tmp_path):
    page = mmm.view(arm, q=arm.neutral(), html=tmp_path / "p.html")
    frame = page._repr_html_()
    assert frame.startswith("<iframe") and "srcdoc=" in frame and "&lt;html" in frame
    live = View("http://127.0.0.1:7000/static/")
    assert 'src="http://127.0.0.1:7000/static/"' in live._repr_html_()


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in open(table).read().splitlines()[1:]:
            f = line.split()
            addr, p = f[1].rsplit(":", 1)
            if f[3] == "0A" and int(p, 16) == port:
                out.append(addr)
    return out


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="needs Linux /proc/net/tcp")
def test_live_server_listens_on_localhost_only(arm):
    """The live server's web port is bound to 127.0.0.1 (not every interface), on the port
    asked for."""
    import socket

    with socket.socket() as s:  # a free port
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with mmm.view(arm, port=port) as v:
        assert v.startswith(f"http://127.0.0.1:{port}/")
        assert _listening(port) == ["0100007F"]
        assert "meshcat" in urllib.request.urlopen(v, timeout=20).read().decode().lower()


def test_view_reports_progress_per_frame(arm, plan, tmp_path):
    calls = []
    page = mmm.view(arm, plan, html=tmp_path / "p.html", progress=lambda d, t: calls.append((d, t)))
    frames = len(
        animation_tracks(html_messages(page.html.read_text()))["/meshcat/overlays/target"][
            "position"
        ]
    )
    assert calls == [(k, frames) for k in range(1, frames + 1)]


def test_rigid_links_without_visuals_are_drawn_as_a_skeleton(tmp_path):
    """A URDF written for dynamics only (the De Luca arm: no <visual> at all) still shows its
    rigid micro: one segment per link from its joint to the next joint (the last one to the
    tip frame), at the deflected kinematics, and a legend row saying so.  An arm with visuals
    (the paper arm) gets none."""
    arm = mmm.load("deluca_2link")
    q = np.array([0.3, 1.2, 0.4, 0.9])
    eps, alpha = np.array([0.01, -0.02]), np.array([0.05, 0.03])
    page = mmm.view(arm, q=q, deflection=(eps, alpha), exaggeration=1, html=tmp_path / "d.html")
    text = page.html.read_text()
    assert "rigid links without visuals" in text
    msgs = html_messages(text)
    T = {
        m["path"].split("/skeleton/")[1]: np.array(m["matrix"]).reshape(4, 4).T
        for m in msgs
        if m["type"] == "set_transform" and "/skeleton/" in m["path"]
    }
    assert set(T) == {"joint3/link", "joint3/hub", "joint4/link", "joint4/hub"}
    oMi = arm.deflected_joint_placements(q, eps, alpha)
    j3, j4 = (oMi[arm.model.getJointId(n)].translation for n in ("joint3", "joint4"))
    tip = arm.from_task(arm.tip(q, eps, alpha))
    for name, a, b in (("joint3", j3, j4), ("joint4", j4, tip)):
        M = T[f"{name}/link"]
        half = 0.5 * M[:3, 1]  # meshcat's cylinder runs along y, scaled to the length
        np.testing.assert_allclose(M[:3, 3] - half, a, atol=1e-12)
        np.testing.assert_allclose(M[:3, 3] + half, b, atol=1e-12)
        np.testing.assert_allclose(T[f"{name}/hub"][:3, 3], a, atol=1e-12)
    paper = mmm.view(mmm.load(PAPER), q=np.zeros(4), html=tmp_path / "p.html").html.read_text()
    assert "/skeleton/" not in "".join(m["path"] for m in html_messages(paper))
    assert "rigid links without visuals" not in paper
