"""Drawing chahan: the 3D pan and rice with moderngl, in a window or headless (EGL).

Depends on the simulation only through :class:`~chahan.render.frame.FrameView`, a snapshot
of what to draw; the simulation never imports this package.
"""

from chahan.render.camera import CameraSettings, OrbitCamera
from chahan.render.frame import FrameView
from chahan.render.settings import RenderSettings

__all__ = ["CameraSettings", "OrbitCamera", "FrameView", "RenderSettings"]
