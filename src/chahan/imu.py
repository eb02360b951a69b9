"""Accelerometer (and gyro) controllers: axes, scales, and the filter that turns readings into Controls.

Plain arithmetic on readings, below the simulation: a recorded trace replays through it
(``chahan.runner``) without importing a device; ``chahan.devices`` reads the hardware into it.

Thesis 4.1.1 (SPEC 5): an accelerometer at rest reads gravity, which gives the tilt
(``theta_x = arcsin(M_y)``, ``theta_z = atan2(M_z, M_x)``; the rotation about the vertical
cannot be measured); a reading whose magnitude is not 1 g (eq. 51, ``|M| > g``) means the
controller is being moved. :class:`TiltFilter` does that on a stream of readings:

1. the reading ``M`` [g], in pan axes, is lightly low-passed against sensor noise
   (``noise_time_constant``);
2. the gravity direction ``u`` (world up seen from the pan) is low-passed toward ``M/|M|``
   with a weight that is 1 while ``||M| - 1| <= still_tolerance`` and falls to 0 at twice it
   (eq. 51 with a noise allowance): a still tilt settles in ``tilt_time_constant``, a shake
   (``|M| != 1 g``) leaves the tilt where it was;
3. with a gyro, ``u`` is first rotated by the measured rate (``du/dt = u x omega``) and the
   accelerometer only corrects its drift (``gyro_time_constant``): a complementary filter,
   which keeps tracking a tilt made *while* the controller is moved, what eq. (51) alone cannot;
4. the Control: the pan's pose from ``u`` (roll and pitch, :meth:`Control.from_roll_pitch`;
   the yaw cannot be measured), and as its
   acceleration what the reading holds beyond gravity, ``a = g (R M) - g e_y`` [m/s^2].

The model sees only the apparent gravity, which step 4 keeps equal to ``-g M`` whatever the
split; the split decides what is drawn (the pan's pose) and where spilled lumps fly.

Axis mappings (controller axes -> pan axes; pan: x right, y up, z toward the user):

========================  =====================================  ==========================
controller                held like the pan                      pan (x, y, z) =
========================  =====================================  ==========================
Wii Remote (x right,      pointing away from the user, buttons   (x, z, -y)
y to the IR end, z out    up (the pan's handle; thesis Fig. 15)
of the buttons)
DualShock 4 / DualSense   flat in both hands, grips toward the   (x, y, z)
(x right, y up out of     user
the face, z toward the
grips; SDL's convention)
Joy-Con / Pro Controller  a Joy-Con pointing away (triggers at   (-y, z, -x)
(hid-nintendo: x toward   the far end), sticks up; a Pro
the triggers, y left,     Controller flat in both hands
z up)
SDL sensors (any)         as the gamepad (SDL's convention)      (x, y, z)
========================  =====================================  ==========================

Gyros use the same mapping (all are rotations, det = +1).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields
from typing import Iterator, Sequence

import numpy as np

from chahan.control import G_STANDARD, Control
from chahan.errors import DeviceError

__all__ = ["ImuProfile", "PROFILES", "TiltFilter", "controls_from_accelerometer", "remote_to_pan", "pan_to_remote",
           "profile_for_trace", "accelerometer_stream"]

# Wii Remote axes -> pan axes (as chahan.control documents: x -> x, y -> -z, z -> y).
@dataclass(frozen=True)
class FilterSettings:
    """The accelerometer filter that splits a reading into tilt and movement (thesis 4.1.1, eq. 51).

    tilt_time_constant: [s] low-pass of the gravity direction when there is no gyro: a still
        tilt settles to 95 % in 3x this; shorter follows faster but lets hand tremor through.
    gyro_time_constant: [s] with a gyro (complementary filter): how slowly the accelerometer
        corrects the gyro-integrated gravity direction (the gyro carries fast rotations).
    noise_time_constant: [s] light low-pass of the whole reading against sensor noise; what it
        lets through beyond the tilt is the pan's acceleration (a shake).
    still_tolerance: [g] eq. (51) with a noise allowance: a reading whose magnitude is within
        this of 1 g counts fully as "only tilted"; the weight falls linearly to 0 at twice it,
        beyond which the controller is "moved" and the tilt estimate is held.
    """

    tilt_time_constant: float = 0.15
    gyro_time_constant: float = 0.5
    noise_time_constant: float = 0.02
    still_tolerance: float = 0.05

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise DeviceError(f"filter.{f.name} = {value!r}: must be a number >= 0")
        if self.still_tolerance <= 0 or self.still_tolerance >= 0.5:
            raise DeviceError(f"filter.still_tolerance = {self.still_tolerance!r} g: must be in (0, 0.5)")


@dataclass(frozen=True)
class Calibration:
    """Per-axis accelerometer calibration in the controller's own axes (evdev axis order).

    reading [g] = (raw - zero) / counts_per_g, axis by axis. ``counts_per_g`` may be negative
    (an axis the driver reports the other way round). ``source``: 'nominal' or where it came from.
    """

    zero: tuple[float, float, float] = (0.0, 0.0, 0.0)
    counts_per_g: tuple[float, float, float] = (1.0, 1.0, 1.0)
    source: str = "nominal"

    def __post_init__(self):
        z = tuple(float(v) for v in self.zero)
        c = tuple(float(v) for v in self.counts_per_g)
        if len(z) != 3 or len(c) != 3 or not all(math.isfinite(v) for v in z + c):
            raise DeviceError("calibration: zero and counts_per_g must be 3 finite numbers each")
        if any(abs(v) < 1e-9 for v in c):
            raise DeviceError("calibration: counts_per_g must not be 0 (an axis that never moved?)")
        object.__setattr__(self, "zero", z)
        object.__setattr__(self, "counts_per_g", c)

    def apply(self, raw) -> tuple[float, float, float]:
        return tuple((float(r) - z) / c for r, z, c in zip(raw, self.zero, self.counts_per_g))

    def describe(self) -> str:
        return (f"zero={','.join(repr(v) for v in self.zero)} "
                f"counts_per_g={','.join(repr(v) for v in self.counts_per_g)} source={self.source}")


REMOTE_TO_PAN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
_IDENTITY = np.eye(3)
# hid-nintendo (x toward the triggers, y left, z up) -> pan: pan x = -y, pan y = z, pan z = -x.
_NINTENDO_TO_PAN = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def remote_to_pan(m) -> np.ndarray:
    """A Wii-Remote-axes vector (3,) as pan axes."""
    return REMOTE_TO_PAN @ np.asarray(m, dtype=float)


def pan_to_remote(v) -> np.ndarray:
    """A pan-axes vector (3,) as Wii Remote axes (the accelerometer trace form)."""
    return REMOTE_TO_PAN.T @ np.asarray(v, dtype=float)


@dataclass(frozen=True, eq=False)
class ImuProfile:
    """One kind of motion controller as the Linux driver (or SDL) presents it.

    kind: the ``--device`` kind; label: for people; names: evdev device-name patterns
    (``*`` at either end is a wildcard); accel_codes/gyro_codes: evdev ABS codes in the
    controller's axis order (None: no gyro); accel_counts_per_g: nominal scale when the
    driver reports no resolution (and for the Wii Remote, which the driver leaves
    uncalibrated); gyro_counts_per_dps: [counts per deg/s]; to_pan: (3, 3) controller axes
    -> pan axes; range_g: full scale [g]; timestamped: the driver sends MSC_TIMESTAMP [us].
    """

    kind: str
    label: str
    names: tuple[str, ...]
    accel_codes: tuple[int, int, int]
    gyro_codes: tuple[int, int, int] | None
    accel_counts_per_g: float
    gyro_counts_per_dps: float | None
    to_pan: np.ndarray = field(repr=False)
    range_g: float
    driver: str
    timestamped: bool

    def matches(self, name: str) -> bool:
        return any(_match(pattern, name) for pattern in self.names)

    def nominal_calibration(self) -> Calibration:
        c = self.accel_counts_per_g
        return Calibration((0.0, 0.0, 0.0), (c, c, c), source="nominal")


def _match(pattern: str, name: str) -> bool:
    if pattern.startswith("*") and pattern.endswith("*"):
        return pattern[1:-1] in name
    if pattern.startswith("*"):
        return name.endswith(pattern[1:])
    if pattern.endswith("*"):
        return name.startswith(pattern[:-1])
    return name == pattern


# evdev ABS codes (linux/input-event-codes.h), written out so this module imports without evdev.
ABS_X, ABS_Y, ABS_Z, ABS_RX, ABS_RY, ABS_RZ = 0, 1, 2, 3, 4, 5

PROFILES: dict[str, ImuProfile] = {
    "wiimote": ImuProfile(
        kind="wiimote", label="Nintendo Wii Remote", names=("Nintendo Wii Remote Accelerometer",),
        accel_codes=(ABS_RX, ABS_RY, ABS_RZ), gyro_codes=None, accel_counts_per_g=100.0,
        gyro_counts_per_dps=None, to_pan=REMOTE_TO_PAN, range_g=5.0, driver="hid-wiimote", timestamped=False),
    "dualsense": ImuProfile(
        kind="dualsense", label="Sony DualShock 4 / DualSense", names=("*Motion Sensors",),
        accel_codes=(ABS_X, ABS_Y, ABS_Z), gyro_codes=(ABS_RX, ABS_RY, ABS_RZ), accel_counts_per_g=8192.0,
        gyro_counts_per_dps=1024.0, to_pan=_IDENTITY, range_g=4.0, driver="hid-playstation or hid-sony",
        timestamped=True),
    "joycon": ImuProfile(
        kind="joycon", label="Nintendo Joy-Con / Pro Controller", names=("*(IMU)",),
        accel_codes=(ABS_X, ABS_Y, ABS_Z), gyro_codes=(ABS_RX, ABS_RY, ABS_RZ), accel_counts_per_g=4096.0,
        gyro_counts_per_dps=14247.0, to_pan=_NINTENDO_TO_PAN, range_g=8.0, driver="hid-nintendo",
        timestamped=True),
}


def profile_for_trace(device: str | None) -> ImuProfile | None:
    return PROFILES.get((device or "").lower())


class TiltFilter:
    """Readings -> Controls, the estimator of the module docstring. One per device; not thread-safe.

    update(accel, gyro, interval): accel (3,) [g] and gyro (3,) [rad/s] or None, both in pan
    axes, ``interval`` [s] since the previous reading. control(): this moment's Control.
    """

    def __init__(self, settings: FilterSettings | None = None, g: float = G_STANDARD):
        self.settings = settings or FilterSettings()
        self.g = g
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next reading starts the estimate (flat until then)."""
        self._up = np.array([0.0, 1.0, 0.0])   # world up seen from the pan (unit)
        self._reading = np.array([0.0, 1.0, 0.0])  # noise-filtered reading [g]
        self._started = False
        self.moving = False  # eq. (51) held for the last reading
        self.samples = 0

    def still_weight(self, magnitude: float) -> float:
        """Eq. (51) with a noise allowance: 1 when ``|M|`` is within tolerance of 1 g, 0 beyond twice it."""
        tol = self.settings.still_tolerance
        excess = abs(magnitude - 1.0)
        return min(1.0, max(0.0, (2.0 * tol - excess) / tol))

    def update(self, accel: Sequence[float], gyro: Sequence[float] | None = None, interval: float = 0.01) -> None:
        m = np.asarray(accel, dtype=float)
        if m.shape != (3,) or not np.all(np.isfinite(m)):
            return  # a damaged reading is dropped, never propagated into the pan
        h = min(max(float(interval), 0.0), 1.0)
        s = self.settings
        magnitude = float(np.linalg.norm(m))
        weight = self.still_weight(magnitude)
        self.moving = weight < 1.0
        self.samples += 1
        if not self._started:
            self._reading = m.copy()
            if magnitude > 0 and weight > 0:
                self._up = m / magnitude
            self._started = True
            return
        self._reading += _gain(h, s.noise_time_constant) * (m - self._reading)
        if gyro is not None:
            w = np.asarray(gyro, dtype=float)
            if w.shape == (3,) and np.all(np.isfinite(w)):
                # A world-fixed vector seen from a body turning at w: du/dt = -w x u = u x w.
                angle = float(np.linalg.norm(w)) * min(h, 0.1)
                if angle > 0:
                    self._up = _rotate(self._up, w / np.linalg.norm(w), -angle)
            tau = s.gyro_time_constant
        else:
            tau = s.tilt_time_constant
        if magnitude > 0 and weight > 0:
            k = weight * _gain(h, tau)
            self._up = self._up + k * (m / magnitude - self._up)
        norm = float(np.linalg.norm(self._up))
        self._up = self._up / norm if norm > 1e-9 else np.array([0.0, 1.0, 0.0])

    @property
    def up(self) -> np.ndarray:
        """The gravity estimate: world up in pan axes (3,), unit."""
        return self._up.copy()

    def control(self) -> Control:
        u = self._up
        # The yaw cannot be measured; take the pose form of the traces, R = Rx(pitch) Rz(roll),
        # whose world up seen from the pan is R^T e_y = (cos pitch sin roll, cos pitch cos roll, -sin pitch),
        # so that a recorded session's rows round-trip to (nearly) the same pose.
        pitch = math.asin(max(-1.0, min(1.0, -float(u[2]))))
        roll = math.atan2(float(u[0]), float(u[1]))
        rot = Control.from_roll_pitch(roll, pitch).orientation
        acceleration = self.g * (rot @ self._reading) - np.array([0.0, self.g, 0.0])
        return Control(rot, acceleration)


def _gain(h: float, tau: float) -> float:
    """The first-order low-pass gain for a step h [s] at time constant tau [s] (1 when tau = 0)."""
    if tau <= 0.0:
        return 1.0
    return 1.0 - math.exp(-h / tau)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * float(np.dot(axis, v)) * (1.0 - c)


def controls_from_accelerometer(trace, dt: float, seconds: float | None = None,
                                settings: FilterSettings | None = None) -> Iterator[Control]:
    """The Controls of an accelerometer trace (``t,mx,my,mz``, Wii Remote axes [g]) through the
    same :class:`TiltFilter` as a live controller: rows are fed at their own times, and at each
    model step ``t0 + k dt`` (k = 1..round(seconds/dt), seconds defaulting to the trace's
    duration) the filter's Control is taken. Past the trace's end the last reading holds.
    ``trace``: a :class:`chahan.traces.Trace` of kind ``accelerometer``.
    """
    if seconds is None:
        seconds = trace.duration
    steps = max(1, int(round(seconds / dt)))
    return itertools.islice(accelerometer_stream(trace, dt, settings), steps)


def accelerometer_stream(trace, dt: float, settings: FilterSettings | None = None) -> Iterator[Control]:
    """:func:`controls_from_accelerometer` without an end (the last reading holding forever)."""
    times = trace.times
    values = trace.values
    t0 = float(times[0])
    flt = TiltFilter(settings)
    row = 0
    last_t = t0
    k = 0
    while True:
        k += 1
        t = t0 + dt * float(k)  # the same floats as Trace.sample's t0 + dt * arange(1, ...)
        while row < len(times) and times[row] <= t:
            flt.update(remote_to_pan(values[row]), None, float(times[row]) - last_t)
            last_t = float(times[row])
            row += 1
        if row >= len(times) and t > last_t:
            flt.update(remote_to_pan(values[-1]), None, t - last_t)
            last_t = t
        yield flt.control()
