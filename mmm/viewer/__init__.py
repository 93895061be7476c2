"""Viewer internals: deflected beam shapes, the meshcat scene and meshcat windows.

The public entry point is :func:`mmm.view`.
"""

from .deflection import Deflection, beam_points, beam_transform, quasi_static_deflection, shape
from .scene import Frames, SceneInfo, build_scene, visual_model
from .window import RecordingWindow, ServerWindow

__all__ = [
    "Deflection",
    "Frames",
    "RecordingWindow",
    "SceneInfo",
    "ServerWindow",
    "beam_points",
    "beam_transform",
    "build_scene",
    "quasi_static_deflection",
    "shape",
    "visual_model",
]
