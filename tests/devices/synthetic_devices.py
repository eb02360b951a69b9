"""Synthetic controllers for the device tests: evdev InputEvents, fake sources, a fake keyboard."""

import math

import numpy as np
from evdev import InputEvent

from chahan.control import G_STANDARD, Control
from chahan.devices.base import Device, DeviceLost
from chahan.devices.evdev_imu import EV_ABS, EV_MSC, EV_SYN, MSC_TIMESTAMP, SYN_REPORT


def specific_force(roll, pitch, accel=(0.0, 0.0, 0.0)):
    """What an accelerometer fixed to the pan reads [g], in pan axes: R^T (a - g) / g."""
    r = Control.from_roll_pitch(roll, pitch).orientation
    return r.T @ (np.asarray(accel, dtype=float) / G_STANDARD + np.array([0.0, 1.0, 0.0]))


def raw_counts(profile, pan_reading, zero=(0.0, 0.0, 0.0), counts=None):
    """Integer counts the driver would report for a pan-axes reading [g]."""
    counts = (profile.accel_counts_per_g,) * 3 if counts is None else counts
    device = profile.to_pan.T @ np.asarray(pan_reading)
    return [int(round(z + c * v)) for z, c, v in zip(zero, counts, device)]


def report(t, values, stamp=None):
    """One driver report at time t [s]: (MSC_TIMESTAMP,) ABS values, SYN_REPORT."""
    sec = int(t)
    usec = int(round((t - sec) * 1e6))
    events = []
    if stamp is not None:
        events.append(InputEvent(sec, usec, EV_MSC, MSC_TIMESTAMP, stamp))
    events += [InputEvent(sec, usec, EV_ABS, code, value) for code, value in values.items()]
    events.append(InputEvent(sec, usec, EV_SYN, SYN_REPORT, 0))
    return events


class FakeSource:
    """An EventSource fed by the test: ``push(events)`` queues a batch for the next read."""

    def __init__(self, name="fake", uniq="00:11:22:33:44:55", resolutions=None):
        self.name = name
        self.uniq = uniq
        self.resolutions = resolutions or {}
        self.batches = []
        self.gone = False
        self.closed = False

    def push(self, events):
        self.batches.append(list(events))

    def read(self):
        if self.gone:
            raise DeviceLost(f"{self.name} went away (No such device)")
        return self.batches.pop(0) if self.batches else []

    def resolution(self, code):
        return self.resolutions.get(code, 0)

    def close(self):
        self.closed = True


class FakeKeyboard(Device):
    """The app's keyboard: a fixed, recognisable pose."""

    name = "keyboard"
    kind = "keyboard"

    def __init__(self):
        self.polls = 0
        self.resets = 0
        self.control = Control.from_roll_pitch(0.0, math.radians(-5.0))

    def poll(self, dt):
        self.polls += 1
        return self.control

    def reset(self):
        self.resets += 1
