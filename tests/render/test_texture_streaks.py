"""Issue 21 point 9: on steep slopes the rice's grain texture must not stretch into streaks.

A straight ramp of rice (a plane face at beta from the horizontal, rising toward -z or -x) is
drawn with the camera square to the face, so an isotropic texture on the face shows isotropic on
the screen. The measure is the texture's correlation length in every direction of the frame:
the half-height contour of the luminance's autocorrelation about zero lag, found along 36
directions from the centre, and the ellipse fitted through it; its anisotropy is the ratio of
the ellipse's axes (1 for
round grains; s for a texture stretched s times along one direction). A texture laid on the
bottom's plane (x, z) alone stretches 1/cos(beta) along the slope, 2.0 to 2.9 times at 60-70
deg; laid on the plane the face faces most (triplanar), at most 1/cos(45 deg) = 1.41. Measured
here at 40 / 50 / 60 / 70 deg, rising toward -x and -z: before the triplanar mapping (07369ff^)
3.6 / 8.1 / 7.2 / 2.7 and 1.6 / 2.0 / 2.5 / 3.5 (its x offset by 0.7 y sheared it too); the
triplanar mapping with that shear (07369ff) 3.6 / 1.2 / 1.0 / 1.4 and 1.6 / 1.4 / 1.4 / 1.3
(the face toward -x at 30-45 deg, where the bottom's plane is still used, 1.7-5.7); without it
1.2 / 1.2 / 1.0 / 1.4 and 1.4 / 1.4 / 1.4 / 1.3.
"""

import math

import numpy as np
import pytest

from chahan.config import default_config
from chahan.geometry import RingGrid
from chahan.render.camera import CameraSettings, OrbitCamera
from chahan.render.frame import FrameView
from chahan.render.offscreen import Offscreen
from chahan.render.renderer import Renderer
from chahan.render.settings import RenderSettings

W, H = 640, 360
CFG = default_config()
R, WALL = CFG.pan.radius, CFG.pan.wall_height
ORIGIN = np.array([0.0, CFG.pan.height_above_counter, 0.0])
TOP, EDGE = 0.04, 0.03   # [m] the ramp's height, and where its foot is (pan frame)
ISOTROPIC = 1.6          # round grains measure 1.0-1.46 here (30-70 deg); streaks 2-12


def correlation_anisotropy(patch: np.ndarray, directions: int = 36, reach: int = 30) -> float:
    """The ratio of the axes of the ellipse through the half-height contour of ``patch``'s (h, w)
    autocorrelation (zero-padded, so no wrap), the contour found along ``directions`` rays."""
    lum = patch - patch.mean()
    spectrum = np.fft.fft2(lum, s=(2 * lum.shape[0], 2 * lum.shape[1]))
    ac = np.fft.fftshift(np.fft.ifft2(np.abs(spectrum) ** 2).real)
    ac /= ac.max()
    cy, cx = np.array(ac.shape) // 2
    steps = np.arange(0.0, reach, 0.25)
    points = []
    for theta in np.linspace(0.0, math.pi, directions, endpoint=False):
        c, s = math.cos(theta), math.sin(theta)
        # ac is symmetric about zero lag (ac(-d) = ac(d)): half a turn covers every direction.
        along = ac[np.rint(cy + s * steps).astype(int), np.rint(cx + c * steps).astype(int)]
        below = np.flatnonzero(along < 0.5)
        k = below[0] if len(below) else len(steps) - 1
        # linear between the last sample above a half and the first below
        t = steps[k - 1] + 0.25 * (along[k - 1] - 0.5) / max(along[k - 1] - along[k], 1e-9)
        points.append((t * c, t * s))
    # the ellipse p^T Q p = 1 through them (least squares): its axes are Q's 1 / sqrt(eigenvalues)
    x, y = np.array(points).T
    q = np.linalg.lstsq(np.c_[x * x, 2 * x * y, y * y], np.ones(len(x)), rcond=None)[0]
    eig = np.linalg.eigvalsh(np.array([[q[0], q[1]], [q[1], q[2]]]))
    return float(math.sqrt(eig[1] / eig[0])) if eig[0] > 0.0 else math.inf  # not closed: a streak


def luminance(image: np.ndarray) -> np.ndarray:
    return image.astype(float) @ np.array([0.299, 0.587, 0.114])


def ramp(grid, beta: float, heading: str):
    """Heights (N,) of a plane face of rice at ``beta`` [rad] rising toward -``heading`` (a flat
    top at TOP beyond), the camera square to the face, and the face's middle as a pixel box."""
    x, z = grid.positions[:, 0], grid.positions[:, 1]
    run = TOP / math.tan(beta)
    up = x if heading == "x" else z
    heights = np.clip((EDGE - up) * math.tan(beta), 0.0, TOP)
    def point(s, w):  # s along the slope 0..1, w across [m]: pan frame -> world
        u = EDGE - run * s
        return ORIGIN + ([u, TOP * s, w] if heading == "x" else [w, TOP * s, u])
    camera = OrbitCamera(CameraSettings(yaw_deg=90.0 if heading == "x" else 0.0, pitch_deg=90.0 - math.degrees(beta),
                                        distance=0.13, target=tuple(point(0.5, 0.0))))
    corners = camera.project(np.array([point(s, w) for s in (0.3, 0.7) for w in (-0.02, 0.02)]), W, H)
    (x0, y0), (x1, y1) = corners.min(axis=0).astype(int), corners.max(axis=0).astype(int)
    return heights, camera, (x0, x1, y0, y1)


@pytest.fixture(scope="module")
def faces(gl_context):
    grid = RingGrid.build(R, 40)  # 3 mm between rings: the face's middle is planar
    off = Offscreen(W, H, samples=0, ctx=gl_context)
    renderer = Renderer(gl_context, grid, R, WALL, RenderSettings(width=W, height=H, samples=0))
    out = {}
    for degrees in (40, 50, 60, 70):
        for heading in ("x", "z"):
            heights, camera, (x0, x1, y0, y1) = ramp(grid, math.radians(degrees), heading)
            off.begin()
            renderer.draw(FrameView(heights=heights, pan_origin=ORIGIN), camera, off.viewport)
            out[degrees, heading] = off.read()[y0:y1, x0:x1]
    off.resolve.release()
    return out


def test_the_measure_sees_round_cells_round_and_a_stretch_as_its_factor():
    """The measure itself, on a known texture: random round blobs of ~6 px, then the same
    stretched 2 and 3 times along a row or a column (np.repeat)."""
    rng = np.random.default_rng(3)
    image = np.zeros((240, 240))
    yy, xx = np.mgrid[0:240, 0:240]
    for cy, cx, v in zip(rng.uniform(0, 240, 900), rng.uniform(0, 240, 900), rng.uniform(-1, 1, 900)):
        image += v * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * 3.0 ** 2))
    assert correlation_anisotropy(image[:120, :120]) < 1.2
    for factor in (2, 3):
        assert correlation_anisotropy(np.repeat(image[:60, :120], factor, axis=0)) == pytest.approx(factor, rel=0.2)
        assert correlation_anisotropy(np.repeat(image[:120, :60], factor, axis=1)) == pytest.approx(factor, rel=0.2)


@pytest.mark.parametrize("degrees", [40, 50, 60, 70])
@pytest.mark.parametrize("heading", ["x", "z"])
def test_a_steep_face_of_rice_shows_round_grains_not_streaks(faces, degrees, heading):
    patch = faces[degrees, heading]
    assert patch.shape[0] > 40 and patch.shape[1] > 100, patch.shape  # the face's middle, seen
    lum = luminance(patch)
    assert lum.std() > 10.0  # grains, not a flat colour
    assert correlation_anisotropy(lum) < ISOTROPIC
