"""The orbit camera: where the viewer stands, and the matrices that project the world to pixels.

World frame (chahan.control): ``y`` up, ``x`` to the user's right, ``z`` toward the user;
the pan's handle points to +z, so the default view looks from the user's side, above.
Matrices are column-vector convention (``clip = P @ V @ p``), float64, shape (4, 4);
upload them transposed (``.T``) because GLSL reads column-major.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CameraSettings", "OrbitCamera", "perspective", "look_at", "translate", "pan_matrix"]


@dataclass(frozen=True)
class CameraSettings:
    """The camera a view starts with. Angles [deg], lengths [m]."""

    yaw_deg: float = 24.0          # about world y, from +z (the user's side) toward +x
    pitch_deg: float = 38.0        # above the horizontal
    distance: float = 0.50         # from the target
    target: tuple[float, float, float] = (0.0, 0.17, 0.0)  # the pan, a little above its bottom
    fov_deg: float = 40.0          # vertical field of view
    near: float = 0.02
    far: float = 30.0
    min_distance: float = 0.2
    max_distance: float = 3.0
    min_pitch_deg: float = 3.0
    max_pitch_deg: float = 89.0


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (4, 4); ``fov_y`` [rad]."""
    f = 1.0 / math.tan(fov_y / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """View matrix (4, 4) of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def translate(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m


def pan_matrix(orientation: np.ndarray, origin) -> np.ndarray:
    """Model matrix (4, 4) taking pan-frame points [m] to the world: ``R p + origin``."""
    m = np.eye(4)
    m[:3, :3] = orientation
    m[:3, 3] = origin
    return m


class OrbitCamera:
    """A camera orbiting a target: drag orbits (:meth:`orbit`), the wheel zooms (:meth:`zoom`)."""

    def __init__(self, settings: CameraSettings | None = None):
        self.settings = settings or CameraSettings()
        self.reset()

    def reset(self) -> None:
        s = self.settings
        self.yaw = math.radians(s.yaw_deg)
        self.pitch = math.radians(s.pitch_deg)
        self.distance = s.distance
        self.target = np.array(s.target, dtype=float)

    def orbit(self, dx_pixels: float, dy_pixels: float, speed: float = 0.006) -> None:
        s = self.settings
        self.yaw -= dx_pixels * speed
        self.pitch = min(math.radians(s.max_pitch_deg), max(math.radians(s.min_pitch_deg),
                                                              self.pitch - dy_pixels * speed))

    def zoom(self, steps: float) -> None:
        """``steps`` > 0 moves closer (one wheel notch ~ 10 %)."""
        s = self.settings
        self.distance = min(s.max_distance, max(s.min_distance, self.distance * 0.9 ** steps))

    @property
    def eye(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return self.target + self.distance * np.array(
            [cp * math.sin(self.yaw), math.sin(self.pitch), cp * math.cos(self.yaw)])

    def view(self) -> np.ndarray:
        return look_at(self.eye, self.target)

    def projection(self, aspect: float) -> np.ndarray:
        s = self.settings
        return perspective(math.radians(s.fov_deg), aspect, s.near, s.far)

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()

    def project(self, points, width: int, height: int) -> np.ndarray:
        """World points (K, 3) [m] to pixel coordinates (K, 2): x from the left, y from the *top*
        (image row order, as a screenshot array is indexed ``image[y, x]``)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        clip = np.c_[p, np.ones(len(p))] @ self.view_projection(width / height).T
        ndc = clip[:, :3] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height]
