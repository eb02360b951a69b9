"""The keyboard and mouse devices: arrows tilt, W/A/S/D push, a drag tilts; the poses they give."""

import math

import numpy as np

from chahan.control import Control
from chahan.devices.keyboard import InputState, KeyboardDevice, MouseDevice

DT = 1.0 / 60.0


def run(device, steps):
    c = None
    for _ in range(steps):
        c = device.poll(DT)
    return c


def test_left_arrow_tilts_so_the_rice_runs_left_then_levels_when_released():
    state = InputState()
    kb = KeyboardDevice(state)
    state.press("left")
    c = run(kb, 60)
    roll, pitch = c.roll_pitch()
    assert math.degrees(roll) == kb.settings.max_tilt_deg or abs(math.degrees(roll) - 35.0) < 1e-6
    g = c.apparent_gravity()
    assert g[0] < 0  # apparent gravity toward -x: the rice runs left
    state.release("left")
    c = run(kb, 120)
    assert abs(c.roll_pitch()[0]) < 1e-9


def test_up_arrow_sends_the_rice_away_from_the_user():
    state = InputState()
    kb = KeyboardDevice(state)
    state.press("up")
    g = run(kb, 30).apparent_gravity()
    assert g[2] < 0  # toward -z, away from the user


def test_a_push_accelerates_then_stops_and_the_pan_comes_back():
    state = InputState()
    kb = KeyboardDevice(state)
    state.press("d")
    first = kb.poll(DT)
    assert first.acceleration[0] > 0
    run(kb, 120)
    assert abs(kb.offset[0] - kb.settings.push_offset) < 1e-3
    state.release("d")
    c = kb.poll(DT)
    assert c.acceleration[0] < 0  # braking: the rice feels it
    run(kb, 240)
    assert np.abs(kb.offset).max() < 1e-3
    assert np.abs(kb.poll(DT).acceleration).max() < 0.05


def test_mouse_drag_tilts_and_keys_do_not():
    state = InputState()
    mouse = MouseDevice(state)
    state.press("left")
    assert np.allclose(run(mouse, 30).orientation, np.eye(3))
    state.release("left")
    state.button_down()
    state.drag(60, 0)  # right
    g = mouse.poll(DT).apparent_gravity()
    assert g[0] > 0  # the rice runs right
    assert state.events == 2


def test_set_pose_starts_from_the_given_pose():
    kb = KeyboardDevice()
    kb.set_pose(Control.from_roll_pitch(0.2, -0.1))
    roll, pitch = kb.poll(DT).roll_pitch()
    assert abs(roll - 0.2) < 0.03 and abs(pitch + 0.1) < 0.03
