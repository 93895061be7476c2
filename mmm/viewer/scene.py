"""Build the meshcat scene of an arm in motion: rigid geometry, deflected beams, task overlays.

The rigid geometry is the URDF's visual ``GeometryModel`` loaded through Pinocchio's
``MeshcatVisualizer``; its placements are computed here on the *deflected* kinematics (each
flexible link's tip displaced by its ``eps``/``alpha`` times the exaggeration factor) and recorded
as a meshcat animation (one keyframe per frame, slider in the viewer's "Animations" panel).
A flexible link is drawn as a chain of short boxes along its deflected cubic shape
(:mod:`mmm.viewer.beam`); its undeformed URDF visual stays as a translucent ghost.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .beam import beam_points, beam_transform
from .window import RecordingWindow

if TYPE_CHECKING:
    from ..description import FlexibleLink
    from ..kinematics import Arm

__all__ = [
    "CompensatedTrack",
    "Frames",
    "SceneInfo",
    "build_scene",
    "compensate_track",
    "nice_step",
    "skeleton_links",
    "visual_model",
]

PATH_COLOR = 0x1F5FBF
DIVISION_COLOR = 0x1A9E3A
TIP_COLOR = 0xD0202A
GHOST_OPACITY = 0.25
GRID_COLOR = 0xB8BEC8
#: skeleton segments of rigid links without visual geometry: macro, micro
SKELETON_COLORS = (0x3A3F4A, 0xD9591A)


@dataclass(frozen=True)
class Frames:
    """What to animate: times ``t`` (F,) s, joint angles ``q`` (F, nq) rad, drawn deflections
    ``eps``/``alpha`` (already multiplied by the exaggeration), task points ``target`` (F, d) m
    or ``None``, and overlays (task-space polylines, m): ``path``, ``division`` (division-point
    trajectory), ``tip`` (e.g. a simulated tip); ``true_tip`` (F, d) m: the real
    (unexaggerated) tip at each frame, drawn as a moving marker beside the drawn tip, or
    ``None``."""

    t: np.ndarray
    q: np.ndarray
    eps: np.ndarray
    alpha: np.ndarray
    target: np.ndarray | None = None
    path: np.ndarray | None = None
    division: np.ndarray | None = None
    tip: np.ndarray | None = None
    true_tip: np.ndarray | None = None


@dataclass(frozen=True)
class SceneInfo:
    """A built scene: the recording ``window`` (holds the HTML), the ``fps`` of the animation,
    the world-frame ``center`` (m) the camera looks at, the floor grid's ``grid_step`` (m, 0
    without a grid) and the joints whose links are drawn as a ``skeleton`` (no visuals)."""

    window: RecordingWindow
    fps: float
    center: np.ndarray
    grid_step: float = 0.0
    skeleton: tuple[str, ...] = ()


#: length of the tool triad drawn at the tip of a pose-task arm, m
TOOL_TRIAD_LENGTH = 0.15


def _triad(length: float) -> Any:
    """Three segments of ``length`` m along x (red), y (green), z (blue) of a frame (a
    ``meshcat.geometry.LineSegments``)."""
    import meshcat.geometry as mg

    pts = np.zeros((3, 6))
    cols = np.zeros((3, 6))
    for a in range(3):
        pts[a, 2 * a + 1] = length
        cols[a, 2 * a : 2 * a + 2] = 1.0
    return mg.LineSegments(
        mg.PointsGeometry(pts, color=cols), mg.LineBasicMaterial(vertexColors=True, linewidth=3)
    )


def visual_model(arm: Arm) -> pin.GeometryModel:
    """The URDF's visual ``GeometryModel`` (meshes resolved with ``arm.package_dirs`` and the
    URDF's folder).

    Args:
        arm: the arm.

    Returns:
        The visual geometry of ``arm.model``.
    """
    dirs = list(arm.package_dirs)
    if arm.urdf_path:
        dirs.append(str(Path(arm.urdf_path).resolve().parent))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pin.buildGeomFromUrdfString(
            arm.model, arm.urdf_xml, pin.GeometryType.VISUAL, package_dirs=dirs
        )


def skeleton_links(arm: Arm, geom: pin.GeometryModel) -> list[tuple[str, int, str | None]]:
    """The rigid chain links that have no visual geometry (a URDF written for dynamics only):
    each is drawn as a segment from its joint to the next chain joint (or to the tip frame).

    Args:
        arm: the arm.
        geom: its visual geometry (:func:`visual_model`).

    Returns:
        ``(joint name, Pinocchio joint id, next joint name or None for the tip frame)``, base
        to tip.
    """
    with_visuals = {g.parentJoint for g in geom.geometryObjects}
    flexible = {f.joint_id for f in arm.flexible}
    chain = list(arm.joints)
    out = []
    for k, j in enumerate(chain):
        if j.joint_id in with_visuals or j.joint_id in flexible:
            continue
        nxt = chain[k + 1].name if k + 1 < len(chain) else None
        out.append((j.name, j.joint_id, nxt))
    return out


def _cylinder_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 4x4 transform of meshcat's unit-height cylinder (axis y) from ``a`` to ``b`` (m):
    rotated so that y runs along ``b - a``, scaled to the distance, centred between them."""
    d = b - a
    n = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    if n < 1e-12:
        T[:3, :3] *= 1e-9
        return T
    y = d / n
    x = np.cross(y, [0.0, 0.0, 1.0] if abs(y[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T[:3, :3] = np.column_stack([x, n * y, z])
    return T


def _segment_frames(P: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """4x4 frames of the segments between consecutive points ``P`` (n+1, 3): origin at the
    midpoint, x along the chord, y towards ``y_hint`` (orthogonalised)."""
    x = np.diff(P, axis=0)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = y_hint[None, :] - x * (x @ y_hint)[:, None]
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    T = np.zeros((len(x), 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, y, np.cross(x, y)
    T[:, :3, 3] = 0.5 * (P[1:] + P[:-1])
    T[:, 3, 3] = 1.0
    return T


def _color_int(rgba: np.ndarray) -> int:
    r, g, b = (round(float(c) * 255) for c in rgba[:3])
    return r * 65536 + g * 256 + b


def _local_box(g: Any) -> tuple[np.ndarray, np.ndarray]:
    """Centre (m, parent joint frame) and extents along that frame's axes of a geometry's
    bounding box (its origin and zero extents when the box is unavailable)."""
    try:
        g.geometry.computeLocalAABB()
        box = g.geometry.aabb_local
        lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
    except (AttributeError, RuntimeError, TypeError):
        return g.placement.translation.copy(), np.zeros(3)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return g.placement.translation.copy(), np.zeros(3)
    R = g.placement.rotation
    center = g.placement.rotation @ (0.5 * (lo + hi)) + g.placement.translation
    return center, np.abs(R) @ (hi - lo)


def _beam_section(
    geom: pin.GeometryModel, flex: FlexibleLink, model: pin.Model
) -> tuple[float, float, np.ndarray]:
    """Drawn cross-section (along n1, n2; m) and colour of a flexible link's beam.

    A box visual gives its own cross-section; any other visual (a mesh, a cylinder) gives a
    thin spine.  Either way at least 2 % of the length, so that it shows.
    """
    import coal

    R = flex.beam_rotation
    min_side = 0.02 * flex.length
    for g in geom.geometryObjects:
        if _is_beam(g, flex, model):
            rgba = np.array(g.meshColor, dtype=float)
            if np.all(rgba[:3] > 0.85):  # white / untextured meshes: a visible grey
                rgba[:3] = (0.55, 0.58, 0.62)
            if isinstance(g.geometry, coal.Box):
                sides = 2 * np.asarray(g.geometry.halfSide)
                Rg = g.placement.rotation
                t1 = float(np.abs(R[:, 1] @ Rg) @ sides)
                t2 = float(np.abs(R[:, 2] @ Rg) @ sides)
                return max(t1, min_side), max(t2, min_side), rgba
            return 2 * min_side, 2 * min_side, rgba
    return min_side, min_side, np.array([0.7, 0.7, 0.75, 1.0])


def _is_beam(g: Any, flex: FlexibleLink, model: pin.Model) -> bool:
    """Whether a geometry object is the flexible link's own beam: a visual of the link itself
    whose bounding box is centred between 10 % and 90 % of its length (hubs at the root or
    the tip are not)."""
    if g.parentJoint != flex.joint_id or model.frames[g.parentFrame].name != flex.link:
        return False
    center, _ = _local_box(g)
    s = float(flex.beam_rotation[:, 0] @ center)
    return 0.1 * flex.length < s < 0.9 * flex.length


def _to_world(arm: Arm, pts: ArrayLike) -> np.ndarray:
    pts = np.asarray(pts, dtype=float)
    if arm.plane is None:
        return pts
    return pts @ arm.plane.T


def _polyline(node: Any, points_world: np.ndarray, color: int) -> None:
    import meshcat.geometry as mg

    node.set_object(
        mg.Line(
            mg.PointsGeometry(np.ascontiguousarray(points_world.T, dtype=np.float32)),
            mg.LineBasicMaterial(color=color, linewidth=2),
        )
    )


def _ring(r_in: float, r_out: float, n: int = 96) -> Any:
    """Flat annulus mesh (m) in the x-z plane, normal y (meshcat's cylinder axis)."""
    import meshcat.geometry as mg

    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(th), np.zeros(n), np.sin(th)])
    vertices = np.vstack([r_in * ring, r_out * ring])
    k = np.arange(n)
    k1 = (k + 1) % n
    faces = np.vstack([np.column_stack([k, n + k, n + k1]), np.column_stack([k, n + k1, k1])])
    return mg.TriangularMeshGeometry(vertices, faces)


def _disc_rotation(normal: ArrayLike) -> np.ndarray:
    """4x4 rotation taking meshcat's cylinder axis (y) onto ``normal``."""
    y = np.array([0.0, 1.0, 0.0])
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    v = np.cross(y, n)
    c = float(y @ n)
    T = np.eye(4)
    if np.linalg.norm(v) < 1e-12:
        T[:3, :3] = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        T[:3, :3] = pin.exp3(v / np.linalg.norm(v) * np.arctan2(np.linalg.norm(v), c))
    return T


def build_scene(
    arm: Arm,
    frames: Frames,
    fps: float = 30.0,
    segments: int = 12,
    title: str = "mmm",
    pose_frame: int = 0,
    play: bool = True,
    grid: bool = True,
    overlay: str = "",
    progress: Callable[[int, int], object] | None = None,
) -> SceneInfo:
    """Record the animated scene of ``frames`` into a :class:`RecordingWindow`.

    ``pose_frame``: the frame also set as the static pose (what the page shows before, or
    without, playing); ``play``: start the animation when the page opens.

    Args:
        arm: the arm.
        frames: what to animate (:class:`Frames`).
        fps: animation frame rate, Hz (``frames.t`` is rounded to its frames).
        segments: boxes per flexible link.
        title: the page title.
        pose_frame: index of the frame shown as the static pose.
        play: start the animation when the page opens.
        grid: draw a floor grid (in the plane of motion for a planar arm) and the world axes
            at the base (x red, y green, z blue).
        overlay: HTML shown over the exported page (legend, readouts).
        progress: called as ``progress(done, total)`` after each recorded frame.

    Returns:
        The :class:`SceneInfo`: the recording window, the frame rate and the camera's centre.
    """
    with warnings.catch_warnings():  # meshcat 0.3 imports zmq.eventloop.ioloop (deprecated)
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.geometry as mg
        from meshcat.animation import Animation
        from pinocchio.visualize import MeshcatVisualizer
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

    window = RecordingWindow(title=title, overlay=overlay)
    vis = meshcat.Visualizer(window=window)
    geom = visual_model(arm)
    viz = MeshcatVisualizer(arm.model, geom, geom)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="arm")
    flex_of = {f.joint_id: (i, f) for i, f in enumerate(arm.flexible)}
    beams = {
        i
        for i, g in enumerate(geom.geometryObjects)
        if g.parentJoint in flex_of and _is_beam(g, flex_of[g.parentJoint][1], arm.model)
    }
    for i in sorted(beams):
        g = geom.geometryObjects[i]
        color = np.array(g.meshColor, dtype=float)
        color[3] = GHOST_OPACITY
        viz.loadViewerGeometryObject(g, pin.GeometryType.VISUAL, color)
    names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in geom.geometryObjects]

    # flexible beams as chains of boxes
    sections = [_beam_section(geom, f, arm.model) for f in arm.flexible]
    for i, f in enumerate(arm.flexible):
        t1, t2, rgba = sections[i]
        mat = mg.MeshLambertMaterial(color=_color_int(rgba))
        for j in range(segments):
            seg = f.length / segments
            vis[f"beams/{f.link}/{j:02d}"].set_object(mg.Box([seg * 1.02, t1, t2]), mat)

    # rigid links without visual geometry: segments (and hubs) along the kinematic chain
    skeleton = skeleton_links(arm, geom)
    # the joint each segment ends at (None: the tip frame), looked up once
    skeleton_next = [None if n is None else arm.model.getJointId(n) for _, _, n in skeleton]
    micro_names = set(arm.joint_names[arm.n_macro :])
    reach = arm.reach()
    thick = 0.01 * max(float(reach.macro_max + reach.micro_max), 0.1)
    for name, _, _ in skeleton:
        mat = mg.MeshLambertMaterial(color=SKELETON_COLORS[name in micro_names])
        vis[f"skeleton/{name}/link"].set_object(mg.Cylinder(1.0, 0.35 * thick), mat)
        vis[f"skeleton/{name}/hub"].set_object(mg.Sphere(0.7 * thick), mat)

    # static overlays
    # planar arms have both a plane and its normal, spatial ones neither
    normal = arm.normal if arm.normal is not None else np.array([0.0, 0.0, 1.0])
    if frames.path is not None:
        _polyline(vis["overlays/path"], _to_world(arm, frames.path), PATH_COLOR)
    if frames.division is not None:
        _polyline(vis["overlays/division_path"], _to_world(arm, frames.division), DIVISION_COLOR)
    if frames.tip is not None:
        _polyline(vis["overlays/tip"], _to_world(arm, frames.tip), TIP_COLOR)
    r_out = float(reach.micro_max)
    if frames.target is not None:
        # the division region of the current task point: disc (planar) or ball, eq. (20)
        region = vis["overlays/region"]
        r_in = float(reach.micro_min)
        if arm.plane is not None and r_in > 1e-6 * r_out:
            region.set_object(  # an annulus: |l3 - l4| <= |p - p_M| <= l3 + l4
                _ring(r_in, r_out),
                mg.MeshLambertMaterial(color=DIVISION_COLOR, opacity=0.18, transparent=True),
            )
        elif arm.plane is not None:
            region.set_object(
                mg.Cylinder(0.002, r_out),
                mg.MeshLambertMaterial(color=DIVISION_COLOR, opacity=0.18, transparent=True),
            )
        else:
            region.set_object(
                mg.Sphere(r_out),
                mg.MeshLambertMaterial(
                    color=DIVISION_COLOR, opacity=0.07, transparent=True, depthWrite=False
                ),
            )
        vis["overlays/target"].set_object(
            mg.Sphere(0.008), mg.MeshLambertMaterial(color=PATH_COLOR)
        )
    vis["overlays/division_point"].set_object(
        mg.Sphere(0.012), mg.MeshLambertMaterial(color=DIVISION_COLOR)
    )
    if frames.true_tip is not None:
        vis["overlays/true_tip"].set_object(
            mg.Sphere(0.009), mg.MeshLambertMaterial(color=TIP_COLOR)
        )
    if (
        arm.task == "pose"
    ):  # the tool's orientation: a triad at the tip frame (x red, y green, z blue)
        vis["overlays/tool_triad"].set_object(_triad(TOOL_TRIAD_LENGTH))

    # animation
    anim = Animation(default_framerate=fps)
    disc_R = _disc_rotation(normal)
    nf = len(frames.t)
    points = []
    for k in range(nf):
        # frame 0 is also the static pose (shown before / without the animation)
        fr = _Both(anim.at_frame(vis, round(frames.t[k] * fps)), vis if k == pose_frame else None)
        q = frames.q[k]
        oMi = arm.deflected_joint_placements(q, frames.eps[k], frames.alpha[k])
        for gi, g in enumerate(geom.geometryObjects):
            j = g.parentJoint
            if j in flex_of and gi not in beams:
                i, f = flex_of[j]
                s = float(np.clip(f.beam_rotation[:, 0] @ g.placement.translation, 0, f.length))
                M = oMi[j] * beam_transform(f, s, frames.eps[k][i], frames.alpha[k][i])
                M = M * g.placement
            else:
                M = oMi[j] * g.placement
            T = applyScalingOnHomegeneousTransform(M.homogeneous, g.meshScale)
            fr[names[gi]].set_transform(T)
            points.append(M.translation)
        for i, f in enumerate(arm.flexible):
            P = beam_points(f, frames.eps[k][i], frames.alpha[k][i], segments)
            oM = oMi[f.joint_id]
            Pw = (oM.rotation @ P.T).T + oM.translation
            n1w = oM.rotation @ f.beam_rotation[:, 1]
            for j, T in enumerate(_segment_frames(Pw, n1w)):
                fr[f"beams/{f.link}/{j:02d}"].set_transform(T)
            points.extend(Pw)
        for (name, jid, _), nxt_id in zip(skeleton, skeleton_next, strict=True):
            a = oMi[jid].translation
            if nxt_id is None:
                b = _frame_world(arm, oMi, arm.tip_frame, frames.eps[k], frames.alpha[k])
            else:
                b = oMi[nxt_id].translation
            fr[f"skeleton/{name}/link"].set_transform(_cylinder_between(a, b))
            T = np.eye(4)
            T[:3, 3] = a
            fr[f"skeleton/{name}/hub"].set_transform(T)
            points.extend([a, b])
        p_div = _frame_world(arm, oMi, arm.division_frame, frames.eps[k], frames.alpha[k])
        T = np.eye(4)
        T[:3, 3] = p_div
        fr["overlays/division_point"].set_transform(T)
        if frames.target is not None:
            p = _to_world(arm, frames.target[k])
            T = disc_R.copy()
            T[:3, 3] = p
            fr["overlays/region"].set_transform(T)
            T = np.eye(4)
            T[:3, 3] = p
            fr["overlays/target"].set_transform(T)
        if frames.true_tip is not None:
            T = np.eye(4)
            T[:3, 3] = _to_world(arm, frames.true_tip[k])
            fr["overlays/true_tip"].set_transform(T)
        if arm.task == "pose":
            tip = arm.model.frames[arm.tip_frame_id]
            fr["overlays/tool_triad"].set_transform(
                (oMi[tip.parentJoint] * tip.placement).homogeneous
            )
        if progress is not None:
            progress(k + 1, nf)
    if nf > 1:
        vis.set_animation(anim, play=play, repetitions=1)
    for extra in (frames.path, frames.division, frames.tip):
        if extra is not None:
            points.extend(_to_world(arm, extra))
    if frames.target is not None:  # the division region around the task points
        axes = arm.plane.T if arm.plane is not None else np.eye(3)
        for p in _to_world(arm, frames.target):
            points.extend(p + r_out * axes)
            points.extend(p - r_out * axes)
    pts = np.array(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    planar = arm.plane is not None
    step = _draw_grid(vis, lo, hi, normal, planar, grid)
    _set_camera(vis, lo, hi, normal, planar)
    return SceneInfo(
        window=window,
        fps=fps,
        center=center,
        grid_step=step,
        skeleton=tuple(name for name, _, _ in skeleton),
    )


class _Both:
    """Write transforms to an animation frame and, optionally, to the static scene."""

    def __init__(self, frame: Any, static: Any) -> None:
        self.frame, self.static = frame, static

    def __getitem__(self, path: str) -> _Both:
        return _Both(self.frame[path], None if self.static is None else self.static[path])

    def set_transform(self, T: np.ndarray) -> None:
        # what meshcat's AnimationFrameVisualizer.set_transform records, with Pinocchio's
        # (fast) quaternion; three.js order x, y, z, w
        clip = self.frame.get_clip()
        R = np.asarray(T[:3, :3], dtype=float)
        U, _, Vt = np.linalg.svd(R) if abs(np.linalg.det(R) - 1) > 1e-9 else (R, None, None)
        rot = U @ Vt if Vt is not None else R  # scaled meshes: keep the rotation
        quat = pin.Quaternion(rot).coeffs()
        clip.set_property(self.frame.current_frame, "position", "vector3", list(T[:3, 3]))
        clip.set_property(self.frame.current_frame, "quaternion", "quaternion", list(quat))
        if self.static is not None:
            self.static.set_transform(T)


def _frame_world(arm: Arm, oMi: Any, frame: str, eps: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """World position (m) of a model frame on the deflected arm whose joint placements are
    ``oMi`` (:meth:`mmm.Arm.deflected_joint_placements`); frames along a flexible link ride on
    its drawn (cubic) shape."""
    fr = arm.model.frames[arm.model.getFrameId(frame)]
    M = oMi[fr.parentJoint]
    for i, f in enumerate(arm.flexible):
        if f.joint_id == fr.parentJoint:
            s = float(np.clip(f.beam_rotation[:, 0] @ fr.placement.translation, 0, f.length))
            M = M * beam_transform(f, s, eps[i], alpha[i])
    return (M * fr.placement).translation.copy()


def nice_step(x: float) -> float:
    """The 1-2-5 step (times a power of ten) nearest above ``x`` > 0."""
    decade = 10 ** np.floor(np.log10(x))
    for m in (1, 2, 5, 10):
        if m * decade >= x * (1 - 1e-9):
            return float(m * decade)
    return float(10 * decade)  # pragma: no cover


def _plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``normal`` (the world x and y for z)."""
    n = normal / np.linalg.norm(normal)
    u = np.array([1.0, 0.0, 0.0]) - n * n[0]
    if np.linalg.norm(u) < 1e-6:
        u = np.array([0.0, 1.0, 0.0]) - n * n[1]
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _draw_grid(
    vis: Any, lo: np.ndarray, hi: np.ndarray, normal: ArrayLike, planar: bool, show: bool
) -> float:
    """A floor grid below the scene (in the plane of motion for a planar arm, at the lowest
    point or z = 0 for a spatial one) and axes at the world origin; returns the grid step (m).
    meshcat's own 20 m grid and axes are hidden either way."""
    import meshcat.geometry as mg

    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    extent = float(np.max(hi - lo))
    step = nice_step(max(extent, 0.2) / 8)
    if not show:
        return step
    n = np.asarray(normal, dtype=float) if planar else np.array([0.0, 0.0, 1.0])
    n = n / np.linalg.norm(n)
    u, v = _plane_axes(n)
    corners = np.array(
        [[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
    )
    level = float(np.min(corners @ n)) - 0.01 * extent
    if not planar:
        level = min(level, 0.0)
    cu, cv = corners @ u, corners @ v
    us = np.arange(np.floor(cu.min() / step) - 1, np.ceil(cu.max() / step) + 2) * step
    vs = np.arange(np.floor(cv.min() / step) - 1, np.ceil(cv.max() / step) + 2) * step
    segs = []
    for a in us:
        segs += [a * u + vs[0] * v + level * n, a * u + vs[-1] * v + level * n]
    for b in vs:
        segs += [us[0] * u + b * v + level * n, us[-1] * u + b * v + level * n]
    pts = np.ascontiguousarray(np.array(segs).T, dtype=np.float32)
    vis["grid/lines"].set_object(
        mg.LineSegments(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=GRID_COLOR))
    )
    L = 2 * step
    for axis, color in zip(np.eye(3), (0xE02020, 0x20A020, 0x2050E0), strict=True):
        ends = np.ascontiguousarray(np.array([np.zeros(3), L * axis]).T, dtype=np.float32)
        name = "xyz"[int(np.argmax(axis))]
        vis[f"grid/axes/{name}"].set_object(
            mg.Line(mg.PointsGeometry(ends), mg.LineBasicMaterial(color=color, linewidth=3))
        )
    return step


def _set_camera(vis: Any, lo: ArrayLike, hi: ArrayLike, normal: ArrayLike, planar: bool) -> None:
    """Frame the scene's bounding box ``lo``..``hi`` (m).

    A planar arm is seen from above its plane of motion with an orthographic camera (no
    perspective: circles stay circles); a spatial arm with meshcat's perspective camera from
    30 degrees above the horizon, across the box's longer horizontal side, far enough for the
    whole box to fit.  meshcat's orbit controls always look at the world origin, so the scene
    root ``/meshcat`` is shifted by ``-center`` instead of moving the camera target.
    """
    import meshcat.geometry as mg

    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    center = 0.5 * (lo + hi)
    T = np.eye(4)
    T[:3, 3] = -center
    vis.set_transform(T)
    half = 0.5 * (hi - lo)
    radius = max(float(np.linalg.norm(half)), 0.1)
    if planar:
        n = np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        u, v = _plane_axes(n)
        # half-height: the box's extent along the screen's vertical (v) and horizontal (u) axes
        # (a 4:3 window), with a margin
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                            for c in (lo[2], hi[2])]) - center  # fmt: skip
        h = max(float(np.max(np.abs(corners @ v))), float(np.max(np.abs(corners @ u))) * 0.75)
        top = 1.15 * max(h, 0.05)
        vis["/Cameras/default/rotated"].set_object(
            mg.OrthographicCamera(-top * 4 / 3, top * 4 / 3, top, -top, 0.01, 100 * radius)
        )
        # straight above, a hair towards -v so that v points up on the screen
        offset = 10 * radius * n - 1e-4 * radius * v
    else:
        d = np.array([0.0, -1.0, 0.0]) if half[0] >= half[1] else np.array([1.0, 0.0, 0.0])
        elev = np.radians(30.0)
        view = np.cos(elev) * d + np.sin(elev) * np.array([0.0, 0.0, 1.0])
        # meshcat's perspective camera: 75 degrees vertical field of view
        offset = view * radius / np.sin(np.radians(75.0) / 2) * 1.05
    # the camera lives in a y-up frame: (x, y, z) world -> (x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )
    vis["/Background"].set_property("top_color", [0.96, 0.97, 0.99])
    vis["/Background"].set_property("bottom_color", [0.82, 0.85, 0.9])


@dataclass(frozen=True)
class CompensatedTrack:
    """Result of :func:`compensate_track`: joint angles ``q`` (F, nq) rad with the micro joints
    corrected, ``residual`` (F,) tip error left (m), ``ok`` (F,) where it is below ``tol``
    (elsewhere ``q`` keeps the uncompensated angles)."""

    q: np.ndarray
    residual: np.ndarray
    ok: np.ndarray


def compensate_track(
    arm: Arm,
    q: ArrayLike,
    eps: np.ndarray,
    alpha: np.ndarray,
    tol: float = 1e-9,
    iterations: int = 60,
    stop_on_failure: bool = False,
) -> CompensatedTrack:
    """Micro joints putting the deflected arm's tip back on the rigid tip, frame after frame.

    Exact compensation (the converged form of eq. 11, :meth:`mmm.Arm.compensate` with
    ``iterations`` Newton steps), warm-started from the previous frame's correction and, when
    that fails, by continuation in the deflection (scaled 1/4, 1/2, 3/4, 1), so that large drawn
    (exaggerated) deflections stay on the compensated branch.

    Args:
        arm: the arm.
        q: joint angles per frame (F, n_joints), rad.
        eps, alpha: drawn deflections per frame (F, ...) (m, rad).
        tol: residual (m) under which a frame counts as compensated.
        iterations: Newton steps per attempt.
        stop_on_failure: return at the first frame the micro cannot compensate (the later
            frames are then left uncompensated and not ``ok``).

    Returns:
        A :class:`CompensatedTrack`; frames the micro cannot compensate keep the uncompensated
        angles (``ok`` is False there).
    """
    micro = arm.micro_idx
    q = np.asarray(q, dtype=float)
    out = q.copy()
    res = np.zeros(len(q))
    ok = np.zeros(len(q), dtype=bool)

    def attempt(qk, e, a, start):
        return arm.compensate(
            qk, e, a, iterations=iterations, tol=tol, micro_start=start, warn=False
        )

    prev = None
    for k in range(len(q)):
        start = None
        if prev is not None:
            start = prev[micro] + (q[k][micro] - q[k - 1][micro])
        c = attempt(q[k], eps[k], alpha[k], start)
        if c.residual >= tol:
            guess = q[k][micro]
            for scale in (0.25, 0.5, 0.75, 1.0):
                c = attempt(q[k], scale * np.asarray(eps[k]), scale * np.asarray(alpha[k]), guess)
                guess = c.q[micro]
        res[k] = c.residual
        if c.residual < tol:
            out[k], ok[k], prev = c.q, True, c.q
        elif stop_on_failure:
            res[k + 1 :] = np.inf
            break
        else:
            prev = None
    return CompensatedTrack(q=out, residual=res, ok=ok)
