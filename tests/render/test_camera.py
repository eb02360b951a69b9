import math

import numpy as np

from chahan.geometry import RingGrid
from chahan.render.camera import CameraSettings, OrbitCamera, look_at, perspective
from chahan.render.renderer import surface_normals


def test_target_projects_to_the_image_centre():
    cam = OrbitCamera()
    px = cam.project(cam.target, 1280, 720)[0]
    assert np.allclose(px, (640, 360), atol=1e-6)


def test_point_above_target_projects_above_centre_and_right_is_right():
    cam = OrbitCamera(CameraSettings(yaw_deg=0.0, pitch_deg=30.0))
    up = cam.project(cam.target + [0, 0.05, 0], 800, 600)[0]
    right = cam.project(cam.target + [0.05, 0, 0], 800, 600)[0]
    assert up[1] < 300 and abs(up[0] - 400) < 1e-6
    assert right[0] > 400


def test_orbit_and_zoom_stay_in_limits():
    cam = OrbitCamera()
    cam.orbit(0, -1e6)
    assert math.degrees(cam.pitch) <= cam.settings.max_pitch_deg + 1e-9
    cam.zoom(1e3)
    assert cam.distance >= cam.settings.min_distance
    cam.reset()
    assert cam.distance == cam.settings.distance


def test_look_at_and_perspective_send_the_target_to_the_view_axis():
    v = look_at((0, 0, 1), (0, 0, 0))
    p = perspective(math.radians(60), 1.0, 0.1, 10.0)
    clip = p @ v @ np.array([0, 0, 0, 1.0])
    assert np.allclose(clip[:2] / clip[3], 0.0)
    assert -1 < clip[2] / clip[3] < 1


def test_normals_of_flat_and_sloped_surfaces():
    grid = RingGrid.build(0.12, 6)
    flat = surface_normals(grid, np.zeros(grid.vertex_count))
    assert np.allclose(flat, [0, 1, 0])
    slope = 0.3
    n = surface_normals(grid, slope * grid.positions[:, 0])
    expected = np.array([-slope, 1.0, 0.0]) / math.hypot(slope, 1.0)
    assert np.allclose(n, expected, atol=1e-9)
