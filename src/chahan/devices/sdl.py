"""Controllers through SDL2's game-controller API (PySDL2): sticks for any gamepad, and the motion
sensors of those SDL reads them from (DualShock 4, DualSense, Joy-Con, Switch Pro, and with
SDL >= 2.26 its own Wii Remote driver) on Linux, Windows and macOS.

Stick mapping (``--device gamepad``; constants in ``[gamepad]`` of devices.toml):

- left stick: the pan's tilt. Right: the right side goes down (rice runs right); toward
  you: the near side goes down (rice runs toward you). Full travel = ``max_tilt_deg``.
- right stick: the pan's horizontal acceleration, the same directions, full travel =
  ``max_acceleration`` [m/s^2] (a flick is a shake).
- right trigger: upward acceleration (a toss), left trigger: downward, up to
  ``max_vertical_acceleration``.
- radial dead zone ``dead_zone`` on each stick (1-D on each trigger), the rest rescaled to 0..1.

Sensors: SDL reports acceleration in m/s^2 including gravity and rotation rates in rad/s in
its controller frame (x right, y up out of the face, z toward the user when held in front of
you), which is the pan frame for a gamepad held flat like the pan. The readings go through
:class:`chahan.imu.TiltFilter`, gyro included.

PySDL2 is imported only when a device is opened (:class:`SdlBackend`); the tests use a fake
backend with the same methods.
"""

from __future__ import annotations

import ctypes
import math
import warnings
from dataclasses import dataclass

import numpy as np

from chahan.control import G_STANDARD, Control
from chahan.devices.base import Device, DeviceLost
from chahan.imu import TiltFilter
from chahan.devices.settings import FilterSettings, GamepadSettings
from chahan.errors import DeviceError

__all__ = ["SdlBackend", "SdlPad", "GamepadDevice", "SdlSensorDevice", "stick_control", "radial_dead_zone",
           "classify", "open_sdl_gamepad", "open_sdl_sensor", "sdl_backend"]

# SDL_GameControllerAxis
AXIS_LEFTX, AXIS_LEFTY, AXIS_RIGHTX, AXIS_RIGHTY, AXIS_TRIGGERLEFT, AXIS_TRIGGERRIGHT = range(6)
SENSOR_ACCEL, SENSOR_GYRO = 1, 2
# SDL_GameControllerType values (SDL >= 2.24)
_TYPE_KIND = {4: "dualsense", 7: "dualsense", 5: "joycon", 11: "joycon", 12: "joycon", 13: "joycon"}
_NAME_KIND = (("dualsense", "dualsense"), ("ps5", "dualsense"), ("ps4", "dualsense"), ("dualshock", "dualsense"),
              ("joy-con", "joycon"), ("joycon", "joycon"), ("pro controller", "joycon"), ("wii", "wiimote"))


@dataclass(frozen=True)
class SdlPad:
    """A game controller SDL sees. index: SDL device index; type: SDL_GameControllerType."""

    index: int
    name: str
    type: int = 0


def classify(pad: SdlPad) -> str:
    """Which motion kind a controller is ('dualsense', 'joycon', 'wiimote') or 'gamepad'."""
    if pad.type in _TYPE_KIND:
        return _TYPE_KIND[pad.type]
    lower = pad.name.lower()
    for key, kind in _NAME_KIND:
        if key in lower:
            return kind
    return "gamepad"


class SdlBackend:
    """The few SDL2 calls the devices use (PySDL2, imported here)."""

    def __init__(self):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                import sdl2
        except ImportError as err:
            raise DeviceError(f"SDL2 for Python is missing ({err}): pip install pysdl2 pysdl2-dll") from None
        except Exception as err:  # noqa: BLE001 - pysdl2 raises RuntimeError when the library is missing
            raise DeviceError(f"the SDL2 library cannot be loaded ({err}): pip install pysdl2-dll") from None
        self.sdl = sdl2
        sdl2.SDL_SetHint(sdl2.SDL_HINT_JOYSTICK_ALLOW_BACKGROUND_EVENTS, b"1")
        if sdl2.SDL_InitSubSystem(sdl2.SDL_INIT_GAMECONTROLLER | sdl2.SDL_INIT_SENSOR) != 0:
            raise DeviceError(f"SDL cannot start its game-controller subsystem: {self.error()}")
        v = sdl2.SDL_version()
        sdl2.SDL_GetVersion(v)
        self.version = f"{v.major}.{v.minor}.{v.patch}"

    def error(self) -> str:
        return (self.sdl.SDL_GetError() or b"").decode("utf-8", "replace") or "unknown error"

    def update(self) -> None:
        self.sdl.SDL_GameControllerUpdate()
        # Nobody reads SDL's event queue here (the window is not SDL's): keep it from filling.
        self.sdl.SDL_FlushEvents(self.sdl.SDL_FIRSTEVENT, self.sdl.SDL_LASTEVENT)

    def pads(self) -> list[SdlPad]:
        self.update()
        out = []
        for i in range(self.sdl.SDL_NumJoysticks()):
            if self.sdl.SDL_IsGameController(i):
                name = (self.sdl.SDL_GameControllerNameForIndex(i) or b"game controller").decode("utf-8", "replace")
                kind = int(self.sdl.SDL_GameControllerTypeForIndex(i)) if hasattr(
                    self.sdl, "SDL_GameControllerTypeForIndex") else 0
                out.append(SdlPad(i, name, kind))
        return out

    def open(self, index: int):
        handle = self.sdl.SDL_GameControllerOpen(index)
        if not handle:
            raise DeviceError(f"SDL cannot open game controller {index}: {self.error()}")
        return handle

    def attached(self, handle) -> bool:
        return bool(self.sdl.SDL_GameControllerGetAttached(handle))

    def axis(self, handle, axis: int) -> float:
        return self.sdl.SDL_GameControllerGetAxis(handle, axis) / 32767.0

    def has_sensor(self, handle, sensor: int) -> bool:
        return bool(self.sdl.SDL_GameControllerHasSensor(handle, sensor))

    def enable_sensor(self, handle, sensor: int) -> bool:
        return self.sdl.SDL_GameControllerSetSensorEnabled(handle, sensor, self.sdl.SDL_TRUE) == 0

    def sensor(self, handle, sensor: int) -> np.ndarray | None:
        data = (ctypes.c_float * 3)()
        if self.sdl.SDL_GameControllerGetSensorData(handle, sensor, data, 3) != 0:
            return None
        return np.array([data[0], data[1], data[2]], dtype=float)

    def close(self, handle) -> None:
        try:
            self.sdl.SDL_GameControllerClose(handle)
        except Exception:  # noqa: BLE001
            pass


_BACKEND: SdlBackend | None = None


def sdl_backend() -> SdlBackend:
    """The process's one SDL backend (SDL is started once)."""
    global _BACKEND
    if _BACKEND is None:
        _BACKEND = SdlBackend()
    return _BACKEND


def radial_dead_zone(x: float, y: float, dead_zone: float) -> tuple[float, float]:
    """A stick's (x, y) with a radial dead zone, rescaled so the output starts at 0 at its edge and
    reaches 1 at full travel (clipped to the unit disc)."""
    r = math.hypot(x, y)
    if r <= dead_zone or r == 0.0:
        return 0.0, 0.0
    scale = min(1.0, (r - dead_zone) / (1.0 - dead_zone)) / r
    return x * scale, y * scale


def _axial_dead_zone(v: float, dead_zone: float) -> float:
    v = min(1.0, max(0.0, v))
    return 0.0 if v <= dead_zone else (v - dead_zone) / (1.0 - dead_zone)


def stick_control(left_x: float, left_y: float, right_x: float, right_y: float, trigger_left: float,
                  trigger_right: float, settings: GamepadSettings | None = None) -> Control:
    """The gamepad mapping of the module docstring. Axes in [-1, 1] (y positive toward the user,
    as SDL reports), triggers in [0, 1]."""
    s = settings or GamepadSettings()
    lx, ly = radial_dead_zone(left_x, left_y, s.dead_zone)
    rx, ry = radial_dead_zone(right_x, right_y, s.dead_zone)
    up = _axial_dead_zone(trigger_right, s.dead_zone) - _axial_dead_zone(trigger_left, s.dead_zone)
    tilt = math.radians(s.max_tilt_deg)
    # roll > 0 lifts the right side; pitch > 0 lowers the near side (Control.from_roll_pitch).
    return Control.from_roll_pitch(-lx * tilt, ly * tilt,
                                   (rx * s.max_acceleration, up * s.max_vertical_acceleration,
                                    ry * s.max_acceleration))


class _SdlDevice(Device):
    def __init__(self, backend, pad: SdlPad):
        self.backend = backend
        self.pad = pad
        self.handle = backend.open(pad.index)
        self._closed = False

    def _check(self) -> None:
        if self._closed:
            raise DeviceLost(f"{self.name} is closed")
        self.backend.update()
        if not self.backend.attached(self.handle):
            raise DeviceLost(f"{self.pad.name} was disconnected")

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.backend.close(self.handle)


class GamepadDevice(_SdlDevice):
    """Any SDL game controller's sticks and triggers (``--device gamepad``)."""

    kind = "gamepad"

    def __init__(self, backend, pad: SdlPad, settings: GamepadSettings | None = None):
        super().__init__(backend, pad)
        self.settings = settings or GamepadSettings()
        self.name = f"{pad.name} (SDL sticks)"

    def poll(self, dt: float) -> Control:
        self._check()
        b, h = self.backend, self.handle
        return stick_control(b.axis(h, AXIS_LEFTX), b.axis(h, AXIS_LEFTY), b.axis(h, AXIS_RIGHTX),
                             b.axis(h, AXIS_RIGHTY), b.axis(h, AXIS_TRIGGERLEFT), b.axis(h, AXIS_TRIGGERRIGHT),
                             self.settings)


class SdlSensorDevice(_SdlDevice):
    """A controller's accelerometer (and gyro) through SDL, filtered like the evdev devices.

    SDL gives the latest reading only, so the filter is stepped once per poll with ``dt``.
    on_sample: optional ``(t [s], accel_pan [g], gyro_pan [rad/s] or None)`` per reading.
    """

    def __init__(self, backend, pad: SdlPad, kind: str, settings: FilterSettings | None = None,
                 on_sample=None):
        super().__init__(backend, pad)
        self.kind = kind
        self.name = f"{pad.name} (SDL sensors)"
        if not backend.has_sensor(self.handle, SENSOR_ACCEL) or not backend.enable_sensor(self.handle, SENSOR_ACCEL):
            backend.close(self.handle)
            raise DeviceError(f"{pad.name}: SDL {getattr(backend, 'version', '')} reads no accelerometer from it")
        self.has_gyro = backend.has_sensor(self.handle, SENSOR_GYRO) and backend.enable_sensor(self.handle, SENSOR_GYRO)
        self.filter = TiltFilter(settings)
        self.on_sample = on_sample
        self._time = 0.0
        self._status = "waiting for the first reading"

    @property
    def status(self) -> str:
        return self._status

    def poll(self, dt: float) -> Control:
        self._check()
        accel = self.backend.sensor(self.handle, SENSOR_ACCEL)
        gyro = self.backend.sensor(self.handle, SENSOR_GYRO) if self.has_gyro else None
        self._time += dt
        if accel is not None and np.any(accel != 0.0):  # all zeros: no report yet
            reading = accel / G_STANDARD
            self.filter.update(reading, gyro, dt)
            if self.on_sample is not None:
                self.on_sample(self._time, reading, gyro)
            self._status = "moving" if self.filter.moving else "ok"
        return self.filter.control()


def _pick(backend, want: str) -> SdlPad | None:
    pads = backend.pads()
    if want == "gamepad":
        return pads[0] if pads else None
    for pad in pads:
        if classify(pad) == want:
            return pad
    return None


def open_sdl_gamepad(settings: GamepadSettings | None = None, backend=None) -> GamepadDevice:
    backend = backend or sdl_backend()
    pad = _pick(backend, "gamepad")
    if pad is None:
        raise DeviceError(f"no game controller found by SDL {getattr(backend, 'version', '')}: connect one by USB "
                          "or Bluetooth (on Linux, check `chahan devices` for permissions)")
    return GamepadDevice(backend, pad, settings)


def open_sdl_sensor(kind: str, settings: FilterSettings | None = None, on_sample=None, backend=None) -> SdlSensorDevice:
    backend = backend or sdl_backend()
    pad = _pick(backend, kind)
    if pad is None:
        raise DeviceError(f"SDL {getattr(backend, 'version', '')} finds no {kind} controller: connect it by USB or "
                          "Bluetooth")
    return SdlSensorDevice(backend, pad, kind, settings, on_sample)
