"""Each controller's mapping with synthetic evdev events: still = flat, 30 deg roll and pitch read
as 30 deg (+-1), a shake (|M| != g, eq. 51) is movement, not tilt; DualSense and Joy-Con scales."""

import math

import numpy as np
import pytest

from chahan.control import G_STANDARD, Control
from chahan.devices.evdev_imu import ImuDevice
from chahan.imu import PROFILES, TiltFilter, remote_to_pan
from chahan.devices.settings import Calibration, FilterSettings, load_calibration, save_calibration

from synthetic_devices import FakeSource, raw_counts, report, specific_force

DT = 1.0 / 60.0
RATE = 100.0  # readings per second
WII_ZERO = (4.0, -7.0, 11.0)
WII_COUNTS = (97.0, 103.0, 99.0)
DEG = math.radians(1.0)


def drive(device, source, readings, gyros=None, rate=RATE, t0=1000.0, stamps=False):
    """Feed readings (pan axes, g) at ``rate`` and poll at DT; returns the Controls polled."""
    p = device.profile
    controls = []
    n = len(readings)
    per_poll = rate * DT
    fed = 0.0
    k = 0
    while k < n:
        fed += per_poll
        batch = []
        while k < n and k < fed:
            t = t0 + k / rate
            values = dict(zip(p.accel_codes, raw_counts(p, readings[k], *_cal(device))))
            if gyros is not None:
                g = p.to_pan.T @ np.asarray(gyros[k])  # rad/s, device axes
                per_dps = p.gyro_counts_per_dps
                values.update(dict(zip(p.gyro_codes, (int(round(v / DEG * per_dps)) for v in g))))
            batch += report(t, values, stamp=int(k * 1e6 / rate) if stamps else None)
            k += 1
        source.push(batch)
        controls.append(device.poll(DT))
    return controls


def _cal(device):
    c = device.calibration
    return (c.zero, c.counts_per_g)


def wiimote(calibration=Calibration(WII_ZERO, WII_COUNTS, "test")):
    source = FakeSource("Nintendo Wii Remote Accelerometer")
    return ImuDevice(source, PROFILES["wiimote"], calibration), source


def still(roll, pitch, seconds=2.0, rate=RATE):
    return [specific_force(roll, pitch)] * int(seconds * rate)


def degrees(control):
    """(roll, pitch, tilt of the pan's pose) [deg]; the pose, not the apparent gravity."""
    roll, pitch = control.roll_pitch()
    beta = math.acos(max(-1.0, min(1.0, float(control.orientation[1, 1]))))
    return math.degrees(roll), math.degrees(pitch), math.degrees(beta)


# --- Wii Remote (accelerometer only, thesis 4.1.1) -------------------------------------
def test_calibrated_wiimote_lying_still_reads_flat():
    device, source = wiimote()
    roll, pitch, beta = degrees(drive(device, source, still(0.0, 0.0))[-1])
    assert abs(roll) < 0.2 and abs(pitch) < 0.2 and beta < 0.2
    assert device.status == "ok"


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("angle", [30.0, -30.0])
def test_calibrated_wiimote_tilted_30_reads_30(axis, angle):
    device, source = wiimote()
    r, p = (math.radians(angle), 0.0) if axis == "roll" else (0.0, math.radians(angle))
    control = drive(device, source, still(r, p))[-1]
    roll, pitch, beta = degrees(control)
    measured, other = (roll, pitch) if axis == "roll" else (pitch, roll)
    assert abs(measured - angle) <= 1.0
    assert abs(other) <= 1.0
    assert abs(beta - 30.0) <= 1.0
    assert abs(math.degrees(control.tilt(9.81)[0]) - 30.0) <= 1.0  # still: the model feels the same tilt
    # The thesis's single-reading rule agrees (same axes and signs, SPEC 5).
    thesis = Control.from_accelerometer(*np.linalg.solve(np.array(PROFILES["wiimote"].to_pan), specific_force(r, p)))
    assert np.allclose(thesis.roll_pitch(), control.roll_pitch(), atol=math.radians(0.5))


def test_uncalibrated_wiimote_is_off_and_says_so():
    """The raw counts of a flat remote read through the nominal scale: a few degrees off."""
    nominal, source2 = wiimote(calibration=None)
    counts = raw_counts(PROFILES["wiimote"], specific_force(0.0, 0.0), WII_ZERO, WII_COUNTS)
    for k in range(200):
        source2.push(report(1000 + k / RATE, dict(zip(PROFILES["wiimote"].accel_codes, counts))))
        control = nominal.poll(DT)
    assert degrees(control)[2] > 1.0  # a few degrees off without calibration
    assert "chahan calibrate wiimote" in nominal.status


def test_shaken_wiimote_is_movement_not_tilt():
    """A flat remote shaken left-right at 3 Hz, 1.5 g: |M| > g nearly all the time (eq. 51)."""
    device, source = wiimote()
    t = np.arange(int(3 * RATE)) / RATE
    ax = 1.5 * G_STANDARD * np.sin(2 * math.pi * 3.0 * t)
    readings = still(0.0, 0.0, 1.0) + [specific_force(0.0, 0.0, (a, 0.0, 0.0)) for a in ax]
    controls = drive(device, source, readings)[60:]
    tilts = [degrees(c)[2] for c in controls]
    accel = np.array([c.acceleration for c in controls])
    assert max(tilts) < 3.0, "a shake leaked into the pan's tilt"
    assert np.abs(accel[:, 0]).max() > 0.8 * G_STANDARD  # ... and came through as movement
    assert np.abs(accel[:, 1]).max() < 0.2 * G_STANDARD
    # The model still feels it: apparent gravity swings sideways (SPEC 1, Fig. 16).
    assert max(abs(c.apparent_gravity(9.81)[0]) for c in controls) > 5.0


def test_eq51_a_reading_above_g_does_not_move_the_tilt_estimate():
    flt = TiltFilter()
    flt.update(remote_to_pan((0.0, 0.0, 1.0)), None, 0.01)
    before = flt.up
    for _ in range(100):  # a steady push sideways: |M| = 1.12 g
        flt.update(remote_to_pan((0.5, 0.0, 1.0)), None, 0.01)
    assert np.array_equal(flt.up, before)
    assert flt.moving
    c = flt.control()
    assert abs(c.acceleration[0] - 0.5 * G_STANDARD) < 0.05 and degrees(c)[2] < 1e-9


def test_filter_time_constant_sets_the_settling():
    slow = TiltFilter(FilterSettings(tilt_time_constant=1.0))
    fast = TiltFilter(FilterSettings(tilt_time_constant=0.05))
    for f in (slow, fast):
        f.update(specific_force(0.0, 0.0), None, 0.01)
        for _ in range(30):
            f.update(specific_force(math.radians(30), 0.0), None, 0.01)
    assert degrees(fast.control())[0] > 29.0 and degrees(slow.control())[0] < 15.0


# --- DualShock 4 / DualSense (8192 per g, 1024 per deg/s, SDL axes) ----------------------
def dualsense():
    p = PROFILES["dualsense"]
    res = dict(zip(p.accel_codes, (8192,) * 3)) | dict(zip(p.gyro_codes, (1024,) * 3))
    source = FakeSource("Sony Interactive Entertainment DualSense Wireless Controller Motion Sensors",
                        resolutions=res)
    return ImuDevice(source, p), source


def joycon():
    p = PROFILES["joycon"]
    res = dict(zip(p.accel_codes, (4096,) * 3)) | dict(zip(p.gyro_codes, (14247,) * 3))
    source = FakeSource("Nintendo Switch Right Joy-Con (IMU)", resolutions=res)
    return ImuDevice(source, p), source


@pytest.mark.parametrize("make", [dualsense, joycon], ids=["dualsense", "joycon"])
def test_gyro_controllers_still_flat_and_30_degrees(make):
    for r, p in ((0.0, 0.0), (math.radians(30), 0.0), (0.0, math.radians(30)), (0.0, math.radians(-30))):
        device, source = make()
        readings = still(r, p, 3.0, rate=250.0)
        control = drive(device, source, readings, gyros=[np.zeros(3)] * len(readings), rate=250.0, stamps=True)[-1]
        roll, pitch, beta = degrees(control)
        assert abs(roll - math.degrees(r)) <= 1.0 and abs(pitch - math.degrees(p)) <= 1.0
        assert device.calibration.source == "driver resolution"


def test_scales_and_axes_of_the_raw_counts():
    """Flat: DualSense reads +8192 on its y (up out of the face); a Joy-Con +4096 on its z."""
    flat = specific_force(0.0, 0.0)
    assert raw_counts(PROFILES["dualsense"], flat) == [0, 8192, 0]
    assert raw_counts(PROFILES["joycon"], flat) == [0, 0, 4096]
    # Right side up: DualSense x = +1 g; Joy-Con (y points left) y = -1 g.
    right_up = np.array([1.0, 0.0, 0.0])
    assert raw_counts(PROFILES["dualsense"], right_up) == [8192, 0, 0]
    assert raw_counts(PROFILES["joycon"], right_up) == [0, -4096, 0]
    # Far end up: Joy-Con x (toward the triggers) = +1 g; Wii Remote y (toward the IR end) = +1 g.
    far_up = np.array([0.0, 0.0, -1.0])
    assert raw_counts(PROFILES["joycon"], far_up) == [4096, 0, 0]
    assert raw_counts(PROFILES["wiimote"], far_up) == [0, 100, 0]


@pytest.mark.parametrize("make", [dualsense, joycon], ids=["dualsense", "joycon"])
def test_shaken_gyro_controller_is_movement(make):
    device, source = make()
    rate = 250.0
    t = np.arange(int(2 * rate)) / rate
    ax = 1.2 * G_STANDARD * np.sin(2 * math.pi * 4.0 * t)
    readings = still(0.0, 0.0, 1.0, rate) + [specific_force(0.0, 0.0, (0.0, 0.0, a)) for a in ax]
    controls = drive(device, source, readings, gyros=[np.zeros(3)] * len(readings), rate=rate, stamps=True)[60:]
    assert max(degrees(c)[2] for c in controls) < 3.0
    assert max(abs(c.acceleration[2]) for c in controls) > 0.7 * G_STANDARD


def test_gyro_tracks_a_tilt_made_while_shaking_where_eq51_alone_cannot():
    """Roll 0 -> 30 deg in 0.5 s while shaking (|M| != g throughout): the gyro follows the tilt."""
    rate = 250.0
    n = int(1.5 * rate)
    t = np.arange(n) / rate
    roll = np.radians(30.0) * np.clip(t / 0.5, 0.0, 1.0)
    rate_z = np.where(t < 0.5, np.radians(30.0) / 0.5, 0.0)
    shake = 0.6 * G_STANDARD * np.sign(np.sin(2 * math.pi * 5.0 * t) + 1e-9)  # always |a| = 0.6 g
    readings = [specific_force(r, 0.0, (0.0, 0.0, a)) for r, a in zip(roll, shake)]
    gyros = [np.array([0.0, 0.0, w]) for w in rate_z]  # about the pan's z axis (roll), rad/s
    lead = still(0.0, 0.0, 0.5, rate)
    device, source = dualsense()
    with_gyro = drive(device, source, lead + readings, gyros=[np.zeros(3)] * len(lead) + gyros, rate=rate,
                      stamps=True)[-1]
    accel_only = TiltFilter()
    for m in lead + readings:
        accel_only.update(m, None, 1.0 / rate)
    assert abs(degrees(with_gyro)[0] - 30.0) < 2.0
    assert abs(degrees(accel_only.control())[0]) < 3.0  # eq. (51) alone holds the old tilt


# --- calibration store --------------------------------------------------------------------
def test_calibration_is_stored_per_remote_and_as_default(tmp_path):
    cal = Calibration(WII_ZERO, WII_COUNTS, "test")
    path = save_calibration("wiimote", "00:1F:32:AA:BB:CC", cal)
    assert path.parent.name == "config" and path.exists()
    mine = load_calibration("wiimote", "00:1F:32:AA:BB:CC")
    other = load_calibration("wiimote", "00:1F:32:00:00:00")
    assert mine.zero == WII_ZERO and mine.counts_per_g == WII_COUNTS
    assert other.zero == WII_ZERO  # the default
    assert load_calibration("joycon", None) is None


def test_filter_pose_matches_gravity_for_combined_tilts():
    """Roll and pitch together: the pose's world-up seen from the pan is the reading's direction."""
    for roll, pitch in ((20.0, 25.0), (-35.0, 10.0), (5.0, -40.0)):
        m = specific_force(math.radians(roll), math.radians(pitch))
        flt = TiltFilter()
        flt.update(m, None, 0.01)
        c = flt.control()
        assert np.allclose(c.orientation.T @ [0.0, 1.0, 0.0], m, atol=1e-12)
        assert np.allclose(np.degrees(c.roll_pitch()), (roll, pitch), atol=1e-9)
        assert np.allclose(c.acceleration, 0.0, atol=1e-12)
