import numpy as np
import pytest

from chahan.app.session import ScriptedDevice, Session
from chahan.control import Control
from chahan.devices.base import Device, DeviceLost
from chahan.devices.keyboard import KeyboardDevice
from chahan.simulation import Simulation
from chahan.traces import scenario

DT = 1.0 / 60.0


def session(**kw):
    kb = KeyboardDevice()
    return Session(Simulation(), kw.pop("device", kb), kb.state, kb, **kw)


def test_update_steps_by_the_wall_clock_and_pause_stops_it():
    s = session()
    assert s.update(0.5) == 6  # capped at max_steps: this frame was too long
    assert s.update(2 * DT + 1e-6) == 2
    s.on_key("space")
    assert s.paused and s.update(1.0) == 0
    s.on_key("space")
    assert s.update(DT + 1e-6) == 1


def test_a_model_that_cannot_start_is_told_on_the_hud_not_a_crash(monkeypatch):
    from chahan.errors import UserError

    s = session()

    def refuse(model):
        raise UserError(f"model {model!r} is not built yet in this version of chahan")

    monkeypatch.setattr(s.sim, "set_model", refuse)
    s.on_key("2")
    assert s.sim.model == "conventional"
    assert "not built yet" in s.message
    assert any("not built yet" in text for text, _ in s.hud_lines())


def test_reset_gives_fresh_rice():
    s = session()
    s.keyboard.state.press("left")
    s.update(0.1)
    s.update(0.1)
    s.on_key("r")
    assert s.sim.step_count == 0
    assert "reset" in s.message


def test_a_lost_device_falls_back_to_the_keyboard():
    class Flaky(Device):
        name = "flaky pad"

        def poll(self, dt):
            raise DeviceLost("unplugged")

    s = session(device=Flaky())
    s.update(DT + 1e-6)
    assert s.device is s.keyboard
    assert "flaky pad lost" in s.message


def test_a_missing_controller_is_a_short_yellow_input_line():
    """Not the 'ok' colour, and short: its reasons went to the terminal (issue 22)."""
    from chahan.app.session import GREEN, YELLOW
    from chahan.devices.fallback import FallbackDevice

    kb = KeyboardDevice()

    def missing():
        raise DeviceLost("Nintendo Wii Remote: /dev/input does not exist (not Linux, or a container without "
                         "input devices): `--device wiimote` tries SDL next, or use --device keyboard")

    s = Session(Simulation(), FallbackDevice(missing, kb, "wiimote", "Wii Remote"), kb.state, kb)
    s.update(DT + 1e-6)
    (line, colour), = [(t, c) for t, c in s.hud_lines() if t.startswith("input:")]
    assert colour == YELLOW and colour != GREEN
    assert "Wii Remote" in line and "keyboard" in line and len(line) <= 60, line


def test_the_demo_hands_over_at_the_first_input():
    kb = KeyboardDevice()
    s = Session(Simulation(), ScriptedDevice(scenario("demo"), DT), kb.state, kb, handover=True)
    for _ in range(30):
        s.update(5 * DT + 1e-6)
    assert isinstance(s.device, ScriptedDevice)
    pose = s.sim.control.roll_pitch()
    kb.state.press("w")
    s.update(DT + 1e-6)
    assert s.device is kb
    assert np.allclose(s.sim.control.roll_pitch(), pose, atol=0.03)  # no jump


def test_hud_says_model_fps_steps_lumps_spilled_device_and_controls():
    s = session()
    s.update(DT)
    s.update(DT)
    text = " ".join(t for t, _ in s.hud_lines())
    for word in ("conventional", "FPS", "steps/s", "lumps", "spilled", "keyboard", "R reset"):
        assert word in text
    assert any("deformation" in t for t, _ in s.legend_lines())


def test_switching_the_model_live_keeps_the_volume_and_the_rice_where_it_was():
    pytest.importorskip("chahan.hybrid")
    s = session()
    tilt = Control.from_tilt(0.35, 0.0)
    for _ in range(60):
        s.sim.step(tilt)
    for key, model in (("2", "proposed"), ("3", "proposed+noise"), ("1", "conventional")):
        before = s.sim.volumes()
        centroid = np.array(s.sim.centroid())
        s.on_key(key)
        assert s.sim.model == model
        after = s.sim.volumes()
        total_before = before["display"] + before["spilled"]
        total_after = after["display"] + after["spilled"]
        assert total_after == pytest.approx(total_before, rel=1e-9, abs=0.0)
        assert np.allclose(s.sim.centroid(), centroid, atol=0.01)
        for _ in range(30):
            s.sim.step(tilt)


def test_the_hud_names_the_pans_tilt_apart_from_the_apparent_gravitys():
    """Issue 21.9: held at 35 deg and shaken, the HUD's one "tilt" read the apparent gravity's
    (8.4 deg) under a name that reads as the pan's. It says both, each by its name."""
    import math

    s = session()
    shaken = Control.from_tilt(math.radians(35), 0.0, acceleration=(8.0, 4.0, 0.0))
    s.sim.step(shaken)
    beta, _ = shaken.tilt(9.81)
    assert abs(math.degrees(beta) - 35) > 10, "the shake moves the apparent gravity off the pan's tilt"
    text = " ".join(t for t, _ in s.hud_lines())
    assert "pan tilt 35.0°" in text and f"g_app {math.degrees(beta):4.1f}°" in text
