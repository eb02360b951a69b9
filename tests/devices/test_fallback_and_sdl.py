"""Hot-unplug (fall back to the keyboard, re-acquire), SDL sticks and sensors with a fake SDL,
and open_device / `chahan devices` on a machine without controllers (this one)."""

import math

import numpy as np
import pytest

from chahan.control import G_STANDARD, Control
from chahan.devices import open_device
from chahan.devices.base import Device, DeviceLost
from chahan.devices.evdev_imu import ImuDevice
from chahan.devices.fallback import FallbackDevice
from chahan.imu import PROFILES
from chahan.devices.registry import parse_spec
from chahan.devices.sdl import (AXIS_LEFTX, AXIS_RIGHTX, SENSOR_ACCEL, GamepadDevice, SdlPad, SdlSensorDevice, classify, stick_control)
from chahan.devices.settings import Calibration, GamepadSettings
from chahan.errors import DeviceError
from chahan.simulation import Simulation

from synthetic_devices import FakeSource, raw_counts, report, specific_force

DT = 1.0 / 60.0


class Plug:
    """A Wii Remote that can be unplugged and plugged back (the factory of FallbackDevice)."""

    def __init__(self, roll_deg=20.0):
        self.present = True
        self.opened = []
        self.roll = math.radians(roll_deg)
        self.t = 1000.0

    def open(self):
        if not self.present:
            raise DeviceError("no 'Nintendo Wii Remote Accelerometer' device")
        source = FakeSource("Nintendo Wii Remote Accelerometer")
        dev = ImuDevice(source, PROFILES["wiimote"], Calibration((0, 0, 0), (100, 100, 100), "test"))
        self.opened.append((dev, source))
        return dev

    def feed(self):
        dev, source = self.opened[-1]
        counts = raw_counts(PROFILES["wiimote"], specific_force(self.roll, 0.0))
        for _ in range(2):
            self.t += 0.01
            source.push(report(self.t, dict(zip(PROFILES["wiimote"].accel_codes, counts))))


def test_unplugged_device_falls_back_to_keyboard_and_is_taken_back(keyboard):
    plug = Plug()
    messages = []
    device = FallbackDevice(plug.open, keyboard, "wiimote", label="Wii Remote", retry_interval=0.5,
                            on_change=messages.append)
    sim = Simulation(model="conventional")
    rolls = []
    for step in range(240):
        if step == 60:
            plug.opened[-1][1].gone = True   # unplugged mid-stream
            plug.present = False
        if step == 150:
            plug.present = True              # plugged back
        if not device.using_keyboard:
            plug.feed()
        control = device.poll(DT)
        sim.step(control)                    # the simulation goes on throughout
        rolls.append(math.degrees(control.roll_pitch()[0]))
    assert abs(rolls[55] - 20.0) < 1.0                      # the remote drove the pan
    assert rolls[61:150] == [0.0] * 89                      # the keyboard's pose: no stuck tilt
    assert keyboard.polls >= 89
    assert abs(rolls[-1] - 20.0) < 1.0                      # re-acquired, fresh filter
    assert len(plug.opened) == 2 and plug.opened[0][1].closed
    assert any("lost" in m and "keyboard" in m for m in messages)
    assert any("connected" in m for m in messages)
    assert sim.step_count == 240
    assert np.isfinite(sim.heights).all()


def test_a_device_that_raises_anything_falls_back(keyboard):
    class Broken(Device):
        name = "broken"

        def poll(self, dt):
            raise RuntimeError("driver hiccup")

    device = FallbackDevice(lambda: Broken(), keyboard, "gamepad")
    control = device.poll(DT)
    assert control is keyboard.control
    assert "lost (driver hiccup)" in device.status


def test_fallback_survives_a_failing_keyboard_too():
    class Dead(Device):
        def poll(self, dt):
            raise OSError("gone")

    device = FallbackDevice(lambda: Dead(), Dead(), "wiimote")
    c = device.poll(DT)
    assert np.array_equal(c.orientation, np.eye(3))


# --- SDL sticks and sensors, through a fake SDL -------------------------------------------
class FakeSdl:
    version = "2.32.10 (fake)"

    def __init__(self, pads, axes=None, accel=None, gyro=None, sensors=True):
        self._pads = pads
        self.axes = axes or {}
        self.accel = accel
        self.gyro = gyro
        self.sensors = sensors
        self.attached_now = True
        self.closed = 0

    def update(self):
        pass

    def pads(self):
        return self._pads

    def open(self, index):
        return object()

    def attached(self, handle):
        return self.attached_now

    def axis(self, handle, axis):
        return self.axes.get(axis, 0.0)

    def has_sensor(self, handle, sensor):
        return self.sensors and (sensor == SENSOR_ACCEL or self.gyro is not None)

    def enable_sensor(self, handle, sensor):
        return True

    def sensor(self, handle, sensor):
        return np.array(self.accel if sensor == SENSOR_ACCEL else self.gyro, dtype=float)

    def close(self, handle):
        self.closed += 1


def test_stick_mapping_and_dead_zone():
    s = GamepadSettings(dead_zone=0.15, max_tilt_deg=35.0)
    assert np.allclose(stick_control(0.1, -0.1, 0.14, 0.0, 0.1, 0.1, s).orientation, np.eye(3))  # in the dead zone
    right = stick_control(1.0, 0.0, 0, 0, 0, 0, s)
    assert math.degrees(right.roll_pitch()[0]) == pytest.approx(-35.0)   # right side down: rice runs right
    assert right.apparent_gravity()[0] > 0
    toward = stick_control(0.0, 1.0, 0, 0, 0, 0, s)
    assert math.degrees(toward.roll_pitch()[1]) == pytest.approx(35.0)   # near side down
    assert toward.apparent_gravity()[2] > 0
    just_out = stick_control(0.2, 0.0, 0, 0, 0, 0, s)
    assert 0 < -math.degrees(just_out.roll_pitch()[0]) < 3.0             # no jump at the dead zone's edge
    toss = stick_control(0, 0, 0, 0, 0.0, 1.0, s)
    assert toss.acceleration[1] == pytest.approx(s.max_vertical_acceleration)


def test_gamepad_device_reads_sdl_axes_and_unplug_is_device_lost():
    sdl = FakeSdl([SdlPad(0, "Xbox Series X Controller")], axes={AXIS_LEFTX: 1.0, AXIS_RIGHTX: 0.5})
    pad = GamepadDevice(sdl, sdl.pads()[0])
    c = pad.poll(DT)
    assert math.degrees(c.roll_pitch()[0]) == pytest.approx(-35.0)
    assert c.acceleration[0] > 0
    sdl.attached_now = False
    with pytest.raises(DeviceLost):
        pad.poll(DT)


def test_sdl_sensor_controller_rolled_30_reads_30():
    roll = math.radians(30.0)
    reading = specific_force(roll, 0.0) * G_STANDARD  # SDL: m/s^2, controller frame = pan frame
    sdl = FakeSdl([SdlPad(0, "PS5 Controller", 7)], accel=reading, gyro=(0.0, 0.0, 0.0))
    dev = SdlSensorDevice(sdl, sdl.pads()[0], "dualsense")
    for _ in range(120):
        c = dev.poll(DT)
    assert abs(math.degrees(c.roll_pitch()[0]) - 30.0) < 1.0 and dev.has_gyro


def test_sdl_classifies_controllers():
    assert classify(SdlPad(0, "PS4 Controller", 4)) == "dualsense"
    assert classify(SdlPad(0, "Nintendo Switch Joy-Con (R)", 0)) == "joycon"
    assert classify(SdlPad(0, "Nintendo Wii Remote", 0)) == "wiimote"
    assert classify(SdlPad(0, "Xbox 360 Controller", 1)) == "gamepad"


def test_sdl_controller_without_accelerometer_is_a_clear_error():
    sdl = FakeSdl([SdlPad(0, "PS4 Controller", 4)], sensors=False)
    with pytest.raises(DeviceError, match="no accelerometer"):
        SdlSensorDevice(sdl, sdl.pads()[0], "dualsense")


# --- open_device and the CLI on this machine ------------------------------------------------
def test_parse_spec():
    assert parse_spec("trace runs/a.csv") == ("trace", "runs/a.csv")
    assert parse_spec("trace:C:/a.csv") == ("trace", "C:/a.csv")
    assert parse_spec("wiimote:sdl") == ("wiimote", "sdl")
    for bad in ("nunchuk", "trace", "gamepad:evdev"):
        with pytest.raises(DeviceError):
            parse_spec(bad)


def test_open_device_without_controllers_never_crashes(keyboard):
    assert open_device("keyboard", keyboard) is keyboard
    assert open_device("mouse", keyboard) is keyboard
    auto = open_device("auto", keyboard)
    assert auto.poll(DT) is not None
    for kind in ("wiimote", "dualsense", "joycon", "gamepad"):
        try:
            device = open_device(kind, keyboard)
        except DeviceError as err:  # every backend blocked here: one line with the fix
            assert "\n" not in str(err)
            continue
        c = device.poll(DT)
        assert isinstance(c, Control)
        assert device.status and device.name
        device.close()


def test_chahan_devices_lists_every_kind_with_a_reason(run_cli):
    code, out, err = run_cli("devices")
    assert code == 0, err
    for kind in ("keyboard", "mouse", "gamepad", "wiimote", "dualsense", "joycon"):
        assert kind in out
    assert "fix:" in out and "auto picks:" in out
    assert 'TAG+="uaccess"' in out
    code, out, _ = run_cli("devices", "--json")
    assert code == 0 and '"findings"' in out


def test_calibrate_and_record_without_a_remote_are_one_line_errors(run_cli, tmp_path):
    code, _, err = run_cli("calibrate", "wiimote")
    assert code == 2 and err.startswith("chahan: error:") and err.count("\n") == 1
    assert "--device" not in err, "calibrate takes no --device (play's hint)"
    code, _, err = run_cli("record", "wiimote", "--out", tmp_path / "r.csv", "--seconds", "0.1")
    assert code == 2 and err.startswith("chahan: error:")
