"""The meshcat viewer: :func:`view` (an arm, a plan, a simulation in the browser), beam drawing,
the scene, meshcat windows without a long-lived server, headless screenshots."""

from .beam import beam_points, beam_transform, shape
from .browser import find_chromium, screenshot
from .scene import CompensatedTrack, Frames, SceneInfo, build_scene, compensate_track, visual_model
from .viewing import View, auto_exaggeration, open_in_browser, view
from .window import RecordingWindow, ServerWindow

__all__ = [
    "CompensatedTrack",
    "Frames",
    "RecordingWindow",
    "SceneInfo",
    "ServerWindow",
    "View",
    "auto_exaggeration",
    "beam_points",
    "beam_transform",
    "build_scene",
    "compensate_track",
    "find_chromium",
    "open_in_browser",
    "screenshot",
    "shape",
    "view",
    "visual_model",
]
