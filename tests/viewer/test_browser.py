"""Real-browser test: exported viewer pages rendered by headless Chromium.

The must-show of the viewer: ``mmm plan ...`` then ``mmm view ARM plan.json --html out.html
--no-open`` gives a page on which Chromium draws the arm (its hubs where the camera model puts
them), moving (two moments of the animation differ) and deflected (a deflected pose puts the
tip where the deflected kinematics says, not where the rigid arm has it).

Skipped, with the reason shown, only when no Chromium is installed (``apt-get install
chromium``; ``.ci/run`` installs it).  ``MMM_UPDATE_SCREENSHOT=1`` also refreshes
``docs/img/viewer.png`` (the plan's moment of largest deflection, through ``mmm view --at``).
"""

from __future__ import annotations

import base64
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from conftest import load_example

import mmm
from mmm.cli import main
from mmm.viewer.browser import find_chromium, screenshot

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
SIZE = (1024, 768)
CHROMIUM = find_chromium()

pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (apt-get install chromium); the real-browser viewer "
    "test needs it",
)


def _image(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0


def _messages(html: str):
    blobs = re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


class Camera:
    """The camera the page sets: meshcat's perspective one (75 deg vertical field of view) or
    the orthographic one of planar arms (half-height ``top``, the window's aspect ratio), at
    the recorded position, looking at the origin, z up; the scene shifted by the root
    transform.  ``pixel(p)`` projects a world point (m) to (column, row)."""

    def __init__(self, html: str, size=SIZE, fov_deg: float = 75.0):
        msgs = _messages(html)
        (root,) = [m for m in msgs if m["type"] == "set_transform" and m["path"] == "/meshcat"]
        self.shift = np.array(root["matrix"]).reshape(4, 4).T[:3, 3]
        (cam,) = [
            m["value"]
            for m in msgs
            if m["type"] == "set_property" and m["path"].startswith("/Cameras/default/rotated")
        ]
        ortho = [
            m["object"]["object"]
            for m in msgs
            if m["type"] == "set_object" and m["path"].startswith("/Cameras/default/rotated")
        ]
        self.top = ortho[0]["top"] if ortho else None
        self.C = np.array([cam[0], -cam[2], cam[1]])  # y-up camera frame -> z-up world
        self.size = size
        self.tan = np.tan(np.radians(fov_deg) / 2)

    def pixel(self, p) -> np.ndarray:
        W, H = self.size
        f = -self.C / np.linalg.norm(self.C)
        r = np.cross(f, [0.0, 0.0, 1.0])
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        d = np.asarray(p, dtype=float) + self.shift - self.C
        x, y, z = d @ r, d @ u, d @ f
        if self.top is not None:  # orthographic: no perspective division
            return np.array([(x / (self.top * W / H) + 1) / 2 * W, (1 - y / self.top) / 2 * H])
        return np.array(
            [(x / (z * self.tan * W / H) + 1) / 2 * W, (1 - y / (z * self.tan)) / 2 * H]
        )


def _window(img, px, half=5):
    c, r = np.round(px).astype(int)
    return img[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1]


def _dark(img) -> np.ndarray:
    """Motor-hub pixels (URDF colour 0.15 0.15 0.18, shaded)."""
    return np.all(img < 0.3, axis=-1)


def _orange(img) -> np.ndarray:
    """Micro-arm pixels (URDF colour 0.85 0.35 0.1, shaded)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 0.5) & (r - g > 0.25) & (g - b > 0.05)


def _background_like(img) -> np.ndarray:
    """Pixels close to the page's background gradient (light, slightly blue)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 0.78) & (b >= r - 0.01) & (b - r < 0.12) & (np.abs(g - r) < 0.06)


@pytest.fixture(scope="module")
def cli_page(tmp_path_factory):
    """``mmm plan`` then ``mmm view --html --no-open``, exactly as a user would run them."""
    tmp = tmp_path_factory.mktemp("browser")
    plan = tmp / "plan.json"
    out = tmp / "out.html"
    args = ["--circle", "0.8", "0.2", "--start", "1.0", "0.2", "--samples", "60"]
    assert main(["plan", str(PAPER), *args, "--duration", "2", "--out", str(plan), "-q"]) == 0
    assert main(["view", str(PAPER), str(plan), "--html", str(out), "--no-open", "-q"]) == 0
    return out


def test_cli_page_renders_the_moving_arm(cli_page, tmp_path):
    """The page ``mmm view`` writes draws the arm, seen from above (orthographic); two moments
    of its animation differ.  The moments are set explicitly (``page.html#t=SECONDS``: the
    page seeks its animation there and pauses), not by letting Chromium's virtual clock play
    the animation: virtual time is not animation time, and a loaded machine's Chromium may
    render any moment."""
    html = cli_page.read_text()
    cam = Camera(html)
    assert cam.top is not None, "a planar arm is seen through an orthographic camera"
    url = cli_page.resolve().as_uri()
    shots = [screenshot(f"{url}#t={at}", tmp_path / f"m{at}.png", 300, SIZE) for at in (0.7, 1.6)]
    imgs = [_image(s) for s in shots]
    for img in imgs:
        assert img.shape == (SIZE[1], SIZE[0], 3)
        # the base hub never moves: it is drawn where the camera model puts it
        # (the hub, radius 0.04 m; the root of link 1 may cross it, so the window around its
        # centre is only mostly dark)
        base = _window(img, cam.pixel([0.0, 0.0, -0.03]), 12)
        assert _dark(base).mean() > 0.3, "base hub not drawn at its projected place"
        # while a point 0.14 m beside the base, mid-way between grid lines and off the axes,
        # is background (the arm never goes there: its path lies at x > 0.6 m)
        assert _background_like(_window(img, cam.pixel([-0.1, -0.1, 0.0]))).mean() > 0.95
        # enough of the page is not background, and both the hubs and the micro arm show
        assert (~_background_like(img)).sum() > 5000
        assert _dark(img).sum() > 300
        assert _orange(img).sum() > 100
    # the animation was driven to two moments: they differ, on many pixels
    changed = np.any(np.abs(imgs[0] - imgs[1]) > 0.1, axis=-1)
    assert changed.sum() > 500


def test_seeking_is_deterministic_and_matches_the_paused_page(cli_page, tmp_path):
    """``#t=1.0`` on the playing page draws what the page paused at 1.0 s (``--at 1.0``)
    draws, whatever virtual-time budget Chromium gets (it no longer plays the animation)."""
    url = cli_page.resolve().as_uri()
    short = _image(screenshot(f"{url}#t=1.0", tmp_path / "short.png", 200, SIZE))
    long = _image(screenshot(f"{url}#t=1.0", tmp_path / "long.png", 2500, SIZE))
    paused = _moment_page(cli_page.parent / "plan.json", 1.0, tmp_path / "p1.html")
    at = _image(screenshot(paused, tmp_path / "at.png", 300, SIZE))
    for other in (long, at):
        differ = np.any(np.abs(short - other) > 0.1, axis=-1)
        assert differ.mean() < 0.002, f"{differ.sum()} pixels differ"


def test_page_shows_legend_time_and_exaggeration(cli_page, tmp_path):
    """The legend names every overlay, and the readouts show the animation's time (from the
    page's clock) and the exaggeration factor; the legend box is drawn (light, top left)."""
    html = cli_page.read_text()
    overlay = html.split('<div id="mmm-overlay">')[1].split("</div></div>")[0]
    for text in ("task path", "division-point trajectory", "division region", "drawn deflected",
                 "undeformed", "grid:", 'id="mmm-time"', "deflection x"):  # fmt: skip
        assert text in overlay, text
    img = _image(screenshot(f"{cli_page.resolve().as_uri()}#t=1.0", tmp_path / "l.png", 300, SIZE))
    box = img[20:150, 20:300]
    assert (box.mean(axis=-1) > 0.9).mean() > 0.6 and (box.mean(axis=-1) < 0.4).mean() > 0.01


def _moment_page(plan_file: Path, at: float, out: Path) -> Path:
    argv = ["view", str(PAPER), str(plan_file), "--html", str(out), "--no-open", "--at", str(at)]
    assert main([*argv, "-q"]) == 0
    return out


def test_moments_of_the_plan_are_drawn_where_the_kinematics_puts_them(cli_page, tmp_path):
    """``--at``: a paused moment.  The drawn tip (compensated: on the rigid tip of the planned
    joint angles) is where the camera model projects it, at two moments, which differ."""
    from mmm.planner import Plan

    arm = mmm.load(PAPER)
    plan = Plan.load(cli_page.parent / "plan.json")
    imgs = []
    for at in (0.5, 1.5):  # whole frames at 30 fps
        page = _moment_page(cli_page.parent / "plan.json", at, tmp_path / f"at{at}.html")
        cam = Camera(page.read_text())
        img = _image(screenshot(page, tmp_path / f"at{at}.png", 1000, SIZE))
        q = np.array([np.interp(at, plan.t, plan.q[:, k]) for k in range(arm.n_joints)])
        tip = arm.from_task(arm.tip(q))
        assert _orange(_window(img, cam.pixel(tip), 3)).mean() > 0.3, f"tip not drawn at {at} s"
        imgs.append(img)
    assert np.any(np.abs(imgs[0] - imgs[1]) > 0.1, axis=-1).sum() > 500


def _keep(png: Path, name: str) -> None:
    """``MMM_UPDATE_SCREENSHOT=1``: copy a screenshot to ``docs/img/<name>`` (README's)."""
    if os.environ.get("MMM_UPDATE_SCREENSHOT"):
        dst = ROOT / "docs" / "img" / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(png, dst)


def test_readme_screenshot_of_the_paper_arm(cli_page, tmp_path):
    """README's picture of the paper arm: the moment of the largest quasi-static deflection,
    seen from above, with the legend and the readouts, and the arm where the camera puts it."""
    from mmm.dynamics import quasi_static_deflection
    from mmm.planner import Plan

    arm = mmm.load(PAPER)
    plan = Plan.load(cli_page.parent / "plan.json")
    d = quasi_static_deflection(arm, plan.t, plan.q)
    at = round(float(plan.t[np.argmax(np.max(np.abs(d.eps), axis=1))]) * 30) / 30
    png = screenshot(f"{cli_page.resolve().as_uri()}#t={at}", tmp_path / "paper.png", 500, SIZE)
    img = _image(png)
    cam = Camera(cli_page.read_text())
    assert _dark(_window(img, cam.pixel([0.0, 0.0, -0.03]), 12)).mean() > 0.3
    assert _orange(img).sum() > 100
    _keep(png, "viewer.png")


def test_readme_screenshot_of_the_ur5(tmp_path):
    """README's picture of the UR5 (flexible upper arm and forearm, 3-DOF micro) on a short
    3-D circle: framed to its bounding box (the whole path and the base on the page), legend
    shown, the micro (orange) drawn."""
    ex = load_example("ur5")
    arm = ex.ur5_arm()
    centre = arm.tip(ex.Q_CENTRE)
    normal = np.array([np.cos(0.5), np.sin(0.5), 0.6])
    normal /= np.linalg.norm(normal)
    radial = np.cross(normal, [0.0, 0.0, 1.0])
    radial /= np.linalg.norm(radial)
    path = mmm.paths.circle(center=centre, start=centre + 0.1 * radial, samples=12, duration=2.0,
                            normal=normal)  # fmt: skip
    plan = mmm.plan(arm, path, seed=0, population=12, generations=4, bits=3)
    page = mmm.view(arm, plan, html=tmp_path / "ur5.html")
    cam = Camera(page.html.read_text())
    assert cam.top is None  # spatial: perspective
    png = screenshot(f"{page.html.resolve().as_uri()}#t=1.0", tmp_path / "ur5.png", 500, SIZE)
    img = _image(png)
    for p in (*path.points, np.zeros(3)):
        c, r = cam.pixel(p)
        assert 0 < c < SIZE[0] and 0 < r < SIZE[1], f"{p} is off the page"
    assert _orange(img).sum() > 50
    assert (~_background_like(img)).mean() > 0.05
    _keep(png, "ur5/ur5_viewer.png")


def test_deflected_pose_is_drawn_deflected(tmp_path):
    """A static pose with a large tip deflection of link 1: Chromium draws the micro arm's tip
    where the deflected kinematics puts it, and not where the rigid arm has it."""
    arm = mmm.load(PAPER)
    q = np.array([0.3, -0.6, 0.9, 0.4])
    eps, alpha = np.array([0.08, 0.0]), np.array([0.2, 0.0])
    bent = mmm.view(arm, q=q, deflection=(eps, alpha), exaggeration=1, html=tmp_path / "b.html")
    rigid = mmm.view(arm, q=q, deflection="none", html=tmp_path / "r.html")
    tip_bent = arm.from_task(arm.tip(q, eps, alpha))
    tip_rigid = arm.from_task(arm.tip(q))
    assert np.linalg.norm(tip_bent - tip_rigid) > 0.1
    for page, here, there in ((bent, tip_bent, tip_rigid), (rigid, tip_rigid, tip_bent)):
        cam = Camera(page.html.read_text())
        img = _image(screenshot(page.html, tmp_path / "shot.png", 1500, SIZE))
        assert _orange(_window(img, cam.pixel(here), 4)).mean() > 0.3
        assert _orange(_window(img, cam.pixel(there), 4)).mean() == 0.0


def test_live_viewer_shows_the_same_scene_as_the_export(tmp_path):
    """Chromium on the live meshcat server's URL draws what the exported page draws, legend
    and readouts included (the live server serves mmm's page, not meshcat's bare one)."""
    arm = mmm.load(PAPER)
    q = np.array([0.3, -0.6, 0.9, 0.4])
    page = mmm.view(arm, q=q, html=tmp_path / "page.html")
    exported = _image(screenshot(page.html, tmp_path / "page.png", 3000, SIZE))
    with mmm.view(arm, q=q) as live:
        served = _image(screenshot(str(live), tmp_path / "live.png", 3000, SIZE))
    assert _dark(served).sum() > 300 and _orange(served).sum() > 100
    differ = np.any(np.abs(served - exported) > 0.1, axis=-1)
    assert differ.mean() < 0.002, f"{differ.sum()} pixels differ"
    # the legend (top left) is on both: its text, dark pixels where the scene has none
    legend = (slice(15, 60), slice(15, 200))
    assert np.all(served[legend] < 0.3, axis=-1).mean() > 0.02
    assert np.abs(served[legend] - exported[legend]).max() < 0.1
