"""``mmm.view``: look at an arm, a plan or a simulation in the browser (meshcat).

The scene is the URDF's visual geometry (through Pinocchio's ``MeshcatVisualizer``) placed on the
*deflected* kinematics, the flexible links drawn along their deflected shape, the task path
(blue), the division-point trajectory (green), the current division region (the disc, or ball,
of radius = micro reach around the task point, eq. 20) and, for a simulation, the actual tip
trace (red).  The motion plays as a meshcat animation with a time slider ("Animations" panel).
A planar arm is seen from above its plane with an orthographic camera, a spatial one framed to
its bounding box; a floor grid and the world axes give scale and orientation (``grid=False``
hides them).  Exported pages and the live viewer's page carry a legend, the animation's time and
the exaggeration factor; ``page.html#t=1.5`` shows the moment 1.5 s of an exported page, paused.

Deflections drawn (``deflection="auto"``): a simulation's own ``eps``/``alpha``; for a plan
alone the *quasi-static* deflection of the planned rigid motion
(:func:`mmm.dynamics.quasi_static_deflection`: inertial and gravity loads on clamped
cantilevers, no vibration); nothing for a single configuration.  They are multiplied by
``exaggeration`` for display only (the joint angles are those of the plan or simulation, so an
exaggerated deflection moves the drawn tip off the path).  A plan's drawing is compensated
for the drawn deflection (the drawn tip stays on the path); a simulation's is not (its joint
angles hold its controller's correction of the *true* deflection), so with an exaggeration
above 1 the true tip is drawn as a red dot beside the drawn one, labelled in the legend.
"""

from __future__ import annotations

import warnings
import webbrowser
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..dynamics import DeflectionTrack, quasi_static_deflection
from ..errors import InputError
from ..files import atomic_write_text
from ..linalg import checked_real
from .scene import Frames, build_scene, compensate_track
from .window import ServerWindow

if TYPE_CHECKING:
    import os

    from ..kinematics import Arm
    from ..planner import Plan
    from ..simulation import Simulation

__all__ = ["View", "auto_exaggeration", "open_in_browser", "view"]


class View(str):
    """The viewer's URL (a ``str``: ``http://...`` for a live server, ``file://...`` for an
    exported page), with ``html`` (Path of the exported page or ``None``), ``exaggeration`` (the
    display factor used), ``deflection`` (where the drawn deflections come from: "zero",
    "quasi-static", "simulation" or "user"), ``server_pid`` (``None`` without a live server) and
    :meth:`close` (stops the live server; also a context manager).

    Args:
        url: the viewer's URL.
        html: the exported page, or ``None`` for a live server.
        server: the live server, or ``None``.
        exaggeration: the display factor of the deflections.
        deflection: where the drawn deflections come from.
    """

    url: str
    html: Path | None
    exaggeration: float
    deflection: str
    _server: ServerWindow | None

    def __new__(
        cls,
        url: str,
        *,
        html: Path | None = None,
        server: ServerWindow | None = None,
        exaggeration: float = 1.0,
        deflection: str = "zero",
    ) -> View:
        obj = super().__new__(cls, url)
        obj.url = url
        obj.html = html
        obj.exaggeration = float(exaggeration)
        obj.deflection = deflection
        obj._server = server
        return obj

    @property
    def server_pid(self) -> int | None:
        """The live server's process id, or ``None``."""
        return self._server.pid if self._server is not None else None

    def close(self) -> None:
        """Stop the meshcat server, if any (idempotent)."""
        if self._server is not None:
            self._server.close()

    def _repr_html_(self) -> str:
        """An IFrame for Jupyter: the live viewer's URL, or the exported page inline."""
        import html as _html

        style = 'style="width: 100%; height: 520px; border: 1px solid #ccc;"'
        if self.html is not None and self.html.is_file():
            doc = _html.escape(self.html.read_text(), quote=True)
            return f'<iframe {style} srcdoc="{doc}"></iframe>'
        return f'<iframe {style} src="{_html.escape(self.url, quote=True)}"></iframe>'

    def __enter__(self) -> View:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_CONSOLE_BROWSERS = ("www-browser", "links", "elinks", "lynx", "w3m")


def open_in_browser(url: str) -> bool:
    """Open ``url`` in a graphical web browser if there is one; return whether it was opened.

    Console browsers (lynx, w3m, ...), which cannot show WebGL, are skipped, as is a machine
    without any browser (no error).

    Args:
        url: the page to open.

    Returns:
        Whether a graphical browser was asked to open it.
    """
    try:
        browser = webbrowser.get()
    except webbrowser.Error:
        return False
    if getattr(browser, "name", "") in _CONSOLE_BROWSERS:
        return False
    return bool(browser.open(url, new=2))


def auto_exaggeration(arm: Arm, eps: ArrayLike) -> float:
    """Display factor making the tip deflections (their 90th percentile over time and links)
    about 15 % of the longest flexible link, rounded to the nearest 1, 2 or 5 times a power of
    ten, never below 1.

    Args:
        arm: the arm.
        eps: tip displacements of the flexible links (any shape, e.g. (T, F)), m.

    Returns:
        The display factor (>= 1).
    """
    peak = float(np.percentile(np.abs(eps), 90)) if np.size(eps) else 0.0
    if peak <= 0 or not arm.flexible:
        return 1.0
    raw = 0.15 * max(f.length for f in arm.flexible) / peak
    if raw <= 1:
        return 1.0
    decade = 10 ** np.floor(np.log10(raw))
    nice = np.array([1, 2, 5, 10]) * decade
    return float(nice[np.argmin(np.abs(np.log(nice / raw)))])


def _next_smaller(x: float) -> float:
    """The 1-2-5 step below ``x`` (>= 1)."""
    decade = 10 ** np.floor(np.log10(x) + 1e-9)
    for m in (5, 2, 1):
        if m * decade < x * (1 - 1e-9):
            return float(m * decade)
    return float(max(decade / 2, 1.0))


def _check_hash(arm: Arm, obj: Any, what: str) -> None:
    check = getattr(obj, "check_arm", None)
    if callable(check):
        check(arm)
    else:
        arm.check_hash(getattr(obj, "arm_hash", None), what)


def _traj(arm: Arm, t: ArrayLike, q: ArrayLike, what: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != arm.n_joints or q.shape[0] != t.size:
        raise InputError(
            f"{what}.q has shape {q.shape}; expected ({t.size}, {arm.n_joints}) (one row per time)"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise InputError(f"{what} contains NaN or inf joint angles or times")
    return t, q


def _deflection_shape(arm: Arm, n: int) -> tuple[int, ...]:
    nf = len(arm.flexible)
    return (n, nf) if arm.planes_per_link == 1 else (n, nf, 2)


def _user_deflection(arm: Arm, deflection: Any, n: int) -> DeflectionTrack:
    if isinstance(deflection, DeflectionTrack):
        eps, alpha = deflection.eps, deflection.alpha
    else:
        try:
            eps, alpha = deflection
        except (TypeError, ValueError):
            raise InputError(
                f"deflection = {deflection!r}; expected 'auto', 'quasi-static', 'none', a "
                "DeflectionTrack or a pair (eps, alpha)"
            ) from None
    shape = _deflection_shape(arm, n)
    eps = np.broadcast_to(np.asarray(eps, dtype=float), shape)
    alpha = np.broadcast_to(np.asarray(alpha, dtype=float), shape)
    return DeflectionTrack(eps, alpha, "user")


def _resample(t_src: np.ndarray, values: ArrayLike, t_dst: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    flat = values.reshape(len(t_src), -1)
    out = np.zeros((len(t_dst), flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.interp(t_dst, t_src, flat[:, k])
    return out.reshape((len(t_dst), *values.shape[1:]))


def _legend(
    arm: Arm,
    frames: Frames,
    *,
    exaggeration: float,
    source: str,
    how: str,
    duration: float,
    grid_step: float,
    skeleton: bool = False,
) -> str:
    """The HTML legend and readouts shown over an exported page."""
    import html

    from .scene import DIVISION_COLOR, PATH_COLOR, TIP_COLOR

    def line(color: int, text: str, dashed: bool = False) -> str:
        style = f"border-top-color: #{color:06x};" + (
            " border-top-style: dotted;" if dashed else ""
        )
        return f'<div><span class="mmm-key" style="{style}"></span>{text}</div>'

    def swatch(css: str, text: str) -> str:
        return f'<div><span class="mmm-swatch" style="{css}"></span>{text}</div>'

    rows = [f'<div class="mmm-title">{html.escape(arm.name)}</div>']
    if frames.path is not None:
        rows.append(line(PATH_COLOR, "task path (blue; dot: the task point)"))
    if frames.division is not None:
        rows.append(line(DIVISION_COLOR, "division-point trajectory (green; ball: the point)"))
    if frames.target is not None:
        rows.append(swatch("background: rgba(26, 158, 58, 0.25);",
                           "division region: where the division point may be (micro reach)"))  # fmt: skip
    if frames.tip is not None:
        rows.append(line(TIP_COLOR, "simulated tip trace (red)"))
    if frames.true_tip is not None:
        rows.append(swatch("background: #d0202a; border-radius: 50%; width: 10px;",
                           "true tip (not exaggerated)"))  # fmt: skip
    if arm.task == "pose":
        rows.append(swatch("background: #1f4fd6;", "tool orientation (x red, y green, z blue)"))
    if arm.flexible:
        rows.append(swatch("background: #8c9198;", "flexible links, drawn deflected"))
        rows.append(swatch("background: rgba(140, 145, 152, 0.3);",
                           "the same links undeformed (translucent)"))  # fmt: skip
    rows.append(swatch("background: linear-gradient(90deg, #262629, #d95a1a);",
                       "rigid links and motors: URDF colours"))  # fmt: skip
    if skeleton:
        rows.append(swatch("background: linear-gradient(90deg, #3a3f4a, #d9591a);",
                           "rigid links without visuals: joint-to-joint segments "
                           "(grey macro, orange micro)"))  # fmt: skip
    if grid_step > 0:
        rows.append(f"<div>grid: {grid_step:g} m squares; axes x red, y green, z blue</div>")
    rows.append(
        f'<div style="margin-top: 4px;"><b>t = <span id="mmm-time">0.00</span> s</b> of '
        f"{duration:.2f} s</div>"
    )
    rows.append(
        f"<div><b>deflection x{exaggeration:g}</b> ({html.escape(source)}; {html.escape(how)})"
        "</div>"
    )
    return '    <div id="mmm-overlay">' + "".join(rows) + "</div>"


def view(
    arm: Arm,
    plan: Plan | None = None,
    sim: Simulation | None = None,
    html: str | os.PathLike[str] | None = None,
    open_browser: bool = False,
    exaggeration: float | None = None,
    *,
    q: ArrayLike | None = None,
    deflection: str | DeflectionTrack | tuple[ArrayLike, ArrayLike] = "auto",
    compensate: bool | None = None,
    at: float | None = None,
    fps: float = 30.0,
    max_frames: int = 900,
    segments: int = 12,
    grid: bool = True,
    host: str = "127.0.0.1",
    port: int | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> View:
    """Show ``arm`` (at ``q``, playing ``plan`` and/or ``sim``) in meshcat; return its URL.

    The live server (``html=None``) runs until ``View.close()`` or interpreter exit.

    Args:
        arm: the arm.
        plan: a plan made for ``arm`` (:func:`mmm.plan`), or ``None``.
        sim: a simulation of ``arm`` (:func:`mmm.simulate`), or ``None``.
        html: write a standalone page there (meshcat static export, plays from disk, no
            server) instead of starting a live server.
        open_browser: open a browser on it (when a graphical one exists,
            :func:`open_in_browser`).
        exaggeration: display factor for deflections (``None``: :func:`auto_exaggeration`,
            lowered in 1-2-5 steps until the micro can compensate every frame when
            ``compensate``).
        q: joint angles (n_joints,) rad shown without ``plan`` and ``sim`` (default: the
            neutral configuration).
        deflection: "auto" (see the module docstring), "quasi-static", "none", a
            :class:`~mmm.dynamics.DeflectionTrack`, or user tip deflections ``(eps, alpha)``
            (m, rad) with one row per plan sample.
        compensate: correct the micro joints for the drawn deflection (exactly,
            :func:`mmm.viewer.scene.compensate_track`) so the tip stays on the path, as the
            scheme intends (default: True for a plan, False for a simulation, whose joint
            angles already hold its controller's correction).
        at: show the moment ``at`` seconds (from the start) paused, instead of playing from the
            start (the animation stays available in the page's controls).
        fps: animation frame rate (Hz), lowered so that at most ``max_frames`` frames are
            recorded.
        max_frames: the most animation frames recorded.
        segments: boxes per flexible link.
        grid: draw the floor grid and the world axes.
        host: live server: the address it listens on (127.0.0.1: this machine only;
            ``"0.0.0.0"``: every interface).
        port: live server: the web port (``None``: the first free one from 7000).
        progress: called as ``progress(done, total)`` while the animation frames are recorded
            (e.g. a progress bar).

    Returns:
        The :class:`View`: the page's URL, with the exported page, the exaggeration used, the
        source of the drawn deflections and the live server.

    Raises:
        InputError: malformed joint angles, deflections, exaggeration or ``at``.
        ArmMismatchError: ``plan`` or ``sim`` made for another arm.
    """
    if plan is not None:
        _check_hash(arm, plan, "plan")
    if sim is not None:
        _check_hash(arm, sim, "simulation")
    path = division = target = tip = None
    if sim is not None:
        t, qs = _traj(arm, sim.t, sim.q, "sim")
        target = getattr(sim, "tip_desired", None)
        tip = getattr(sim, "tip", None)
        source = DeflectionTrack(np.asarray(sim.eps), np.asarray(sim.alpha), "simulation")
    elif plan is not None:
        t, qs = _traj(arm, plan.t, plan.q, "plan")
        target = np.asarray(plan.path.points, dtype=float)
        source = None
    else:
        q0 = arm.neutral() if q is None else arm.check_q(q)
        t, qs = np.zeros(1), q0[None, :]
        source = None
    if plan is not None:
        path = np.asarray(plan.path.points, dtype=float)
        division = np.asarray(plan.division_points, dtype=float)
    elif target is not None:
        path = np.asarray(target, dtype=float)
    if sim is not None and plan is None:
        division = np.array([arm.division_point(qk) for qk in qs[:: max(1, len(qs) // 400)]])

    n = len(t)
    if isinstance(deflection, str):
        if deflection not in ("auto", "quasi-static", "none"):
            raise InputError(
                f"deflection = {deflection!r}; expected 'auto', 'quasi-static', 'none', a "
                "DeflectionTrack or a pair (eps, alpha)"
            )
        if deflection == "none":
            z = np.zeros(_deflection_shape(arm, n))
            source = DeflectionTrack(z, z, "zero")
        elif deflection == "quasi-static" or (source is None and n > 1):
            source = quasi_static_deflection(arm, t, qs)
        elif source is None:
            z = np.zeros(_deflection_shape(arm, n))
            source = DeflectionTrack(z, z, "zero")
    else:
        source = _user_deflection(arm, deflection, n)
    shape = _deflection_shape(arm, n)
    if source.eps.shape != shape or source.alpha.shape != shape:
        raise InputError(
            f"deflections have shapes {source.eps.shape}, {source.alpha.shape}; expected {shape}"
        )
    auto = exaggeration is None
    if exaggeration is None:
        exaggeration = auto_exaggeration(arm, source.eps)
    exaggeration = checked_real(exaggeration, "exaggeration", InputError, "a number >= 0")
    if not np.isfinite(exaggeration) or exaggeration < 0:
        raise InputError(f"exaggeration = {exaggeration!r}; expected a finite number >= 0")

    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (0 < fps < np.inf):
        raise InputError(f"fps = {fps!r}; expected a frame rate > 0 (Hz)")
    # animation frames at a fixed rate
    duration = float(t[-1] - t[0]) if n > 1 else 0.0
    if duration > 0:
        fps = min(float(fps), (max_frames - 1) / duration)
        t_frames = t[0] + np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps
    else:
        t_frames = t[:1]
    q_frames = _resample(t, qs, t_frames)
    eps_frames = _resample(t, source.eps, t_frames)
    alpha_frames = _resample(t, source.alpha, t_frames)
    if compensate is None:
        compensate = sim is None and plan is not None
    if compensate and arm.flexible and (np.any(eps_frames != 0) or np.any(alpha_frames != 0)):
        # automatic factor: the largest 1-2-5 step the micro can still compensate everywhere
        while True:
            last = not auto or exaggeration <= 1
            track = compensate_track(
                arm,
                q_frames,
                exaggeration * eps_frames,
                exaggeration * alpha_frames,
                stop_on_failure=not last,
            )
            if np.all(track.ok) or last:
                break
            exaggeration = _next_smaller(exaggeration)
        q_frames = track.q
        if not np.all(track.ok):
            warnings.warn(
                f"the micro cannot compensate the drawn deflection (x{exaggeration:g}) at "
                f"{int(np.sum(~track.ok))} of {len(track.ok)} frames (tip error up to "
                f"{np.max(track.residual):.3g} m); those frames are drawn uncompensated: "
                "lower the exaggeration",
                UserWarning,
                stacklevel=2,
            )
    eps_frames = exaggeration * eps_frames
    alpha_frames = exaggeration * alpha_frames
    true_tip = None
    uncompensated = bool(compensate) and "track" in locals() and not np.all(track.ok)
    if sim is not None and tip is not None and exaggeration != 1 and np.any(eps_frames != 0):
        true_tip = _resample(t, np.asarray(tip, dtype=float), t_frames)
    elif uncompensated and target is not None:
        true_tip = _resample(t, target, t_frames)
    frames = Frames(
        t=t_frames - t[0],
        q=q_frames,
        eps=eps_frames,
        alpha=alpha_frames,
        target=None if target is None else _resample(t, target, t_frames),
        path=path,
        division=division,
        tip=None if tip is None else np.asarray(tip, dtype=float),
        true_tip=true_tip,
    )
    pose = 0
    if at is not None:
        if not np.isfinite(at):
            raise InputError(f"at = {at!r} s; expected a time within the motion")
        if not -1e-9 <= at <= frames.t[-1] + 1e-9:
            raise InputError(f"at = {at!r} s; the motion lasts {frames.t[-1]:g} s")
        pose = int(np.argmin(np.abs(frames.t - at)))
    title = f"mmm: {arm.name} (deflection x{exaggeration:g}, {source.source})"
    if source.source == "zero" or not arm.flexible:
        how = "none drawn"
    elif compensate and not uncompensated:
        how = "compensated by the micro: the drawn tip stays on the path"
    elif compensate:
        how = "too large for the micro at some frames: the red dot is the true tip"
    elif true_tip is not None:
        how = "the red dot is the true (unexaggerated) tip"
    else:
        how = "as given"
    scene = build_scene(
        arm,
        frames,
        fps=fps,
        segments=segments,
        title=title,
        pose_frame=pose,
        play=at is None,
        grid=grid,
        progress=progress,
    )
    scene.window.overlay = _legend(
        arm,
        frames,
        exaggeration=exaggeration,
        source=source.source,
        how=how,
        duration=float(frames.t[-1]),
        grid_step=scene.grid_step if grid else 0.0,
        skeleton=bool(scene.skeleton),
    )
    if html is not None:
        out = Path(html)
        atomic_write_text(out, scene.window.get_scene())
        url = out.resolve().as_uri()
        if open_browser:
            open_in_browser(url)
        return View(url, html=out, exaggeration=exaggeration, deflection=source.source)
    server = ServerWindow(host=host, port=port, page=scene.window.live_page())
    try:
        server.replay(scene.window.commands)
    except BaseException:
        server.close()
        raise
    if open_browser:
        open_in_browser(server.web_url)
    return View(server.web_url, server=server, exaggeration=exaggeration, deflection=source.source)
