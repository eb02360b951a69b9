"""Motion controllers read through Linux evdev (python-evdev): Wii Remote, DualShock 4 / DualSense, Joy-Con.

The kernel drivers make a separate input device of each controller's motion sensor:
hid-wiimote ``Nintendo Wii Remote Accelerometer`` (ABS_RX/RY/RZ, about 100 counts per g,
uncalibrated), hid-playstation / hid-sony ``... Motion Sensors`` (ABS_X/Y/Z at 8192 per g,
gyro ABS_RX/RY/RZ at 1024 per deg/s) and hid-nintendo ``... (IMU)`` (ABS_X/Y/Z at 4096 per g,
gyro at 14247 per deg/s). A report ends with SYN_REPORT; an ABS value that did not change is
not sent again, so the last value of each axis is kept.

:class:`ImuDevice` reads an :class:`EventSource`: :class:`EvdevSource` for a real
``/dev/input/eventN``, or any object with the same three members (the tests feed
``evdev.InputEvent`` lists). evdev is imported only when a real device is opened.
"""

from __future__ import annotations

import errno
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Protocol

import numpy as np

from chahan.control import Control
from chahan.devices.base import Device, DeviceLost
from chahan.imu import PROFILES, ImuProfile, TiltFilter
from chahan.devices.settings import Calibration, FilterSettings, load_calibration
from chahan.errors import DeviceError

__all__ = ["EventSource", "EvdevSource", "ImuDevice", "EvdevNode", "list_nodes", "find_node", "open_evdev",
           "UDEV_RULE", "UDEV_RULE_PATH"]

EV_SYN, EV_ABS, EV_MSC = 0, 3, 4
SYN_REPORT, SYN_DROPPED = 0, 3
MSC_TIMESTAMP = 5
UNCALIBRATED_TOLERANCE = 0.15  # [g] eq. (51)'s allowance for a controller without calibration

UDEV_RULE_PATH = "/etc/udev/rules.d/70-chahan-controllers.rules"
UDEV_RULE = """\
# chahan: let the person at the seat read game controllers' motion sensors
SUBSYSTEM=="input", KERNEL=="event*", ATTRS{name}=="Nintendo Wii Remote*", TAG+="uaccess"
SUBSYSTEM=="input", KERNEL=="event*", ATTRS{name}=="*Motion Sensors", TAG+="uaccess"
SUBSYSTEM=="input", KERNEL=="event*", ATTRS{name}=="*(IMU)", TAG+="uaccess"
# SDL's own (hidapi) drivers read hidraw: Sony 054c, Nintendo 057e
KERNEL=="hidraw*", ATTRS{idVendor}=="054c", TAG+="uaccess"
KERNEL=="hidraw*", ATTRS{idVendor}=="057e", TAG+="uaccess"
KERNEL=="hidraw*", KERNELS=="*054C:*", TAG+="uaccess"
KERNEL=="hidraw*", KERNELS=="*057E:*", TAG+="uaccess"
"""


class EventSource(Protocol):
    """What :class:`ImuDevice` reads. ``read()`` returns the events waiting (maybe none) and
    raises :class:`DeviceLost` when the device has gone; ``resolution(code)`` is the driver's
    counts per unit for an ABS axis (0 when it gives none)."""

    name: str
    uniq: str

    def read(self) -> list: ...

    def resolution(self, code: int) -> int: ...

    def close(self) -> None: ...


class EvdevSource:
    """A real evdev node, opened non-blocking."""

    def __init__(self, path: str):
        try:
            import evdev
        except ImportError:
            raise DeviceError("python-evdev is not installed: pip install evdev (Linux only)") from None
        try:
            self._dev = evdev.InputDevice(path)
        except PermissionError:
            raise DeviceError(f"no permission to read {path}: install the udev rule of `chahan devices` "
                              f"({UDEV_RULE_PATH}) or add yourself to the 'input' group") from None
        except OSError as err:
            raise DeviceError(f"cannot open {path}: {err.strerror or err}") from None
        self.path = path
        self.name = self._dev.name
        self.uniq = self._dev.uniq or ""

    def read(self) -> list:
        try:
            return list(self._dev.read())
        except BlockingIOError:
            return []
        except OSError as err:
            if err.errno in (errno.ENODEV, errno.EBADF, errno.EIO, errno.ENOENT):
                raise DeviceLost(f"{self.name} at {self.path} went away ({err.strerror})") from None
            raise DeviceLost(f"{self.name} at {self.path}: {err}") from None

    def resolution(self, code: int) -> int:
        try:
            return int(self._dev.absinfo(code).resolution)
        except (OSError, AttributeError, TypeError):
            return 0

    def value(self, code: int) -> int | None:
        try:
            return int(self._dev.absinfo(code).value)
        except (OSError, AttributeError, TypeError):
            return None

    def close(self) -> None:
        try:
            self._dev.close()
        except Exception:  # noqa: BLE001 - closing a vanished device must never raise
            pass


class ImuDevice(Device):
    """A motion controller read through an :class:`EventSource`, filtered to Controls.

    profile: which controller (axes, scales, mapping); calibration: per-axis zero and
    counts per g (default: the driver's resolution, else the profile's nominal scale);
    on_sample: optional callback ``(t [s], accel_pan [g] (3,), gyro_pan [rad/s] (3,) or None)``
    for each reading (``chahan record`` uses it).
    """

    def __init__(self, source: EventSource, profile: ImuProfile, calibration: Calibration | None = None,
                 settings: FilterSettings | None = None, on_sample: Callable | None = None,
                 backend: str = "evdev"):
        self.source = source
        self.profile = profile
        self.kind = profile.kind
        self.name = f"{source.name} ({backend})"
        self.on_sample = on_sample
        if calibration is None:
            res = [source.resolution(c) for c in profile.accel_codes]
            if all(r > 0 for r in res):
                calibration = Calibration((0.0, 0.0, 0.0), tuple(float(r) for r in res), source="driver resolution")
            else:
                calibration = profile.nominal_calibration()
        self.calibration = calibration
        self._gyro_scale = None
        if profile.gyro_codes is not None:
            res = [source.resolution(c) for c in profile.gyro_codes]
            per_dps = [float(r) if r > 0 else float(profile.gyro_counts_per_dps) for r in res]
            self._gyro_scale = np.radians(1.0) / np.array(per_dps)  # rad/s per count
        settings = settings or FilterSettings()
        if calibration.source == "nominal" and settings.still_tolerance < UNCALIBRATED_TOLERANCE:
            # Uncalibrated offsets of ~0.1 g would make every still reading look "moved" (eq. 51).
            settings = replace(settings, still_tolerance=UNCALIBRATED_TOLERANCE)
        self.filter = TiltFilter(settings)
        self._values: dict[int, int] = {}
        initial = getattr(source, "value", None)
        codes = profile.accel_codes + (profile.gyro_codes or ())
        for code in codes:
            v = initial(code) if initial else None
            self._values[code] = 0 if v is None else v
        self._have_accel = False
        self._dropping = False
        self._last_time: float | None = None
        self._last_stamp: int | None = None
        self._stamp: int | None = None
        self._closed = False
        self._status = "waiting for the first reading"

    @property
    def status(self) -> str:
        return self._status

    def _reading(self) -> tuple[np.ndarray, np.ndarray | None]:
        raw = [self._values[c] for c in self.profile.accel_codes]
        accel = self.profile.to_pan @ np.array(self.calibration.apply(raw))
        gyro = None
        if self._gyro_scale is not None:
            counts = np.array([self._values[c] for c in self.profile.gyro_codes], dtype=float)
            gyro = self.profile.to_pan @ (counts * self._gyro_scale)
        return accel, gyro

    def _interval(self, event_time: float) -> float:
        if self._stamp is not None and self._last_stamp is not None:
            step = ((self._stamp - self._last_stamp) % (1 << 32)) * 1e-6  # MSC_TIMESTAMP wraps at 2^32 us
        elif self._last_time is not None:
            step = event_time - self._last_time
        else:
            step = 0.0
        return step if math.isfinite(step) and step >= 0 else 0.0

    def feed(self, events: Iterable) -> int:
        """Process events (InputEvent-like: type, code, value, sec, usec); returns readings taken."""
        taken = 0
        accel_codes = set(self.profile.accel_codes)
        known = accel_codes | set(self.profile.gyro_codes or ())
        for ev in events:
            if ev.type == EV_ABS and ev.code in known:
                self._values[ev.code] = ev.value
                if ev.code in accel_codes:
                    self._have_accel = True
            elif ev.type == EV_MSC and ev.code == MSC_TIMESTAMP:
                self._stamp = ev.value & 0xFFFFFFFF
            elif ev.type == EV_SYN and ev.code == SYN_DROPPED:
                self._dropping = True  # the kernel's buffer overflowed: skip to the next report
            elif ev.type == EV_SYN and ev.code == SYN_REPORT:
                if self._dropping:
                    self._dropping = False
                    continue
                if not self._have_accel and self._last_time is None:
                    continue
                t = ev.sec + ev.usec * 1e-6
                interval = self._interval(t)
                accel, gyro = self._reading()
                self.filter.update(accel, gyro, interval)
                if self.on_sample is not None:
                    self.on_sample(t, accel, gyro)
                self._last_time = t
                self._last_stamp = self._stamp
                taken += 1
        return taken

    def poll(self, dt: float) -> Control:
        if self._closed:
            raise DeviceLost(f"{self.name} is closed")
        try:
            events = self.source.read()
        except DeviceLost:
            self._status = "lost"
            raise
        self.feed(events)
        if self.filter.samples:
            self._status = "moving" if self.filter.moving else "ok"
            if self.calibration.source == "nominal" and self.kind == "wiimote":
                self._status += " (uncalibrated: run `chahan calibrate wiimote`)"
        return self.filter.control()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.source.close()


# --- finding the nodes -------------------------------------------------------------------
@dataclass(frozen=True)
class EvdevNode:
    path: str       # /dev/input/eventN
    name: str       # the driver's device name
    uniq: str       # usually the Bluetooth address
    readable: bool  # this user may open it


def _sys_read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return ""


def list_nodes(input_dir: str = "/dev/input", sys_dir: str = "/sys/class/input") -> list[EvdevNode]:
    """Every evdev node, its name read from sysfs (no permission needed, nothing opened)."""
    nodes = []
    base = Path(input_dir)
    if not base.is_dir():
        return nodes
    for entry in sorted(base.glob("event*"), key=lambda p: (len(p.name), p.name)):
        sysdev = Path(sys_dir) / entry.name / "device"
        name = _sys_read(sysdev / "name")
        uniq = _sys_read(sysdev / "uniq")
        nodes.append(EvdevNode(str(entry), name, uniq, os.access(entry, os.R_OK)))
    return nodes


def find_node(profile: ImuProfile, nodes: list[EvdevNode] | None = None) -> EvdevNode | None:
    """The first node of this controller kind, readable ones first."""
    found = [n for n in (list_nodes() if nodes is None else nodes) if profile.matches(n.name)]
    found.sort(key=lambda n: not n.readable)
    return found[0] if found else None


def open_evdev(kind: str, settings: FilterSettings | None = None, on_sample: Callable | None = None,
               calibration: Calibration | None = None) -> ImuDevice:
    """Open the first controller of ``kind`` through evdev; DeviceError (with the fix) if none."""
    profile = PROFILES[kind]
    if not Path("/dev/input").is_dir():
        raise DeviceError(f"{profile.label}: /dev/input does not exist (not Linux, or a container without "
                          f"input devices): `--device {kind}` tries SDL next, or use --device keyboard")
    node = find_node(profile)
    if node is None:
        raise DeviceError(f"{profile.label}: no input device named {' or '.join(profile.names)!r}; connect it "
                          f"(Bluetooth or USB) and check the {profile.driver} driver is loaded (`chahan devices`)")
    if not node.readable:
        raise DeviceError(f"{profile.label}: no permission to read {node.path}: install the udev rule that "
                          f"`chahan devices` prints ({UDEV_RULE_PATH}), then reconnect the controller")
    source = EvdevSource(node.path)
    if calibration is None:
        calibration = load_calibration(kind, source.uniq)
    return ImuDevice(source, profile, calibration, settings, on_sample)
