"""Which devices exist, which can be used and why not, and :func:`open_device` for ``--device SPEC``.

Kinds: ``keyboard`` and ``mouse`` (the play window's own, passed in by the app), ``gamepad``
(SDL sticks), ``wiimote``, ``dualsense`` (DualShock 4 too), ``joycon`` (Switch Pro too) and
``trace FILE``. A motion kind is tried through evdev first (Linux), then SDL's sensors;
``KIND:evdev`` or ``KIND:sdl`` picks one. ``auto`` takes the first usable of
dualsense, joycon, wiimote (evdev, then SDL), then a gamepad's sticks, then the keyboard.

Every probe catches what it runs into and says it as a :class:`Finding` (what is missing and
the fix); nothing here imports evdev or SDL until a probe or an open needs it.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from chahan.devices.base import Device
from chahan.imu import PROFILES
from chahan.devices.settings import DeviceSettings, load_settings
from chahan.errors import DeviceError

__all__ = ["Finding", "KINDS", "MOTION_KINDS", "probe", "probe_all", "open_device", "parse_spec", "best_available",
           "DRIVER_MODULES"]

MOTION_KINDS = ("dualsense", "joycon", "wiimote")
KINDS = ("auto", "keyboard", "mouse", "gamepad") + MOTION_KINDS + ("trace",)
BACKENDS = {"gamepad": ("sdl",), "dualsense": ("evdev", "sdl"), "joycon": ("evdev", "sdl"), "wiimote": ("evdev", "sdl")}
# Kernel modules (as /sys/module names) that create each kind's evdev motion device.
DRIVER_MODULES = {"wiimote": ("hid_wiimote",), "dualsense": ("hid_playstation", "hid_sony"),
                  "joycon": ("hid_nintendo",)}
_DRIVER_HINT = {
    "wiimote": "pair the remote (bluetoothctl: scan on, then pair/trust/connect its address while 1+2 are held); "
               "the hid-wiimote driver (Linux >= 3.1) loads then, else `sudo modprobe hid-wiimote`",
    "dualsense": "connect it by USB, or pair it (hold Create/Share + PS until the light flashes); hid-playstation "
                 "(Linux >= 5.12; DualShock 4: hid-sony) loads then, else `sudo modprobe hid-playstation`",
    "joycon": "pair it (hold the sync button); hid-nintendo (Linux >= 5.16) loads then, else "
              "`sudo modprobe hid-nintendo`",
}


@dataclass(frozen=True)
class Finding:
    """One kind through one backend. state: 'ok' (usable now: ``name`` is the controller),
    'absent' (nothing connected; may appear later) or 'blocked' (the user must fix something
    first: ``fix`` says what)."""

    kind: str
    backend: str
    state: str
    detail: str
    fix: str = ""
    name: str = ""

    @property
    def usable(self) -> bool:
        return self.state == "ok"


def _module_loaded(names: tuple[str, ...]) -> str | None:
    for name in names:
        if Path("/sys/module", name).exists():
            return name
    return None


def probe_evdev(kind: str) -> Finding:
    from chahan.devices import evdev_imu

    profile = PROFILES[kind]
    if not sys.platform.startswith("linux"):
        return Finding(kind, "evdev", "blocked", "evdev is Linux only", "use the SDL backend (tried next)")
    try:
        import evdev  # noqa: F401
    except ImportError:
        return Finding(kind, "evdev", "blocked", "python-evdev is not installed", "pip install evdev")
    if not Path("/dev/input").is_dir():
        return Finding(kind, "evdev", "blocked", "/dev/input does not exist: no input devices are visible here "
                       "(a container or VM?)", "run chahan on the computer the controller is connected to, or "
                       "pass the devices in (docker run --device /dev/input/eventN ...)")
    nodes = evdev_imu.list_nodes()
    node = evdev_imu.find_node(profile, nodes)
    if node is None:
        loaded = _module_loaded(DRIVER_MODULES[kind])
        pattern = " or ".join(repr(n) for n in profile.names)
        if loaded:
            return Finding(kind, "evdev", "absent", f"driver {loaded} is loaded but no {pattern} device is connected",
                           _DRIVER_HINT[kind])
        return Finding(kind, "evdev", "absent", f"no {pattern} device, and driver {profile.driver} is not loaded",
                       _DRIVER_HINT[kind])
    if not node.readable:
        return Finding(kind, "evdev", "blocked", f"{node.name} is {node.path}, but this user may not read it",
                       f"install the udev rule below as {evdev_imu.UDEV_RULE_PATH}, run `sudo udevadm control "
                       "--reload && sudo udevadm trigger`, reconnect the controller (or: sudo usermod -aG input "
                       "$USER, then log in again)", node.name)
    return Finding(kind, "evdev", "ok", f"{node.name} at {node.path}", name=node.name)


def probe_sdl(kind: str) -> Finding:
    from chahan.devices import sdl

    try:
        backend = sdl.sdl_backend()
    except DeviceError as err:
        return Finding(kind, "sdl", "blocked", str(err), "pip install pysdl2 pysdl2-dll")
    except Exception as err:  # noqa: BLE001
        return Finding(kind, "sdl", "blocked", f"SDL failed to start: {err}", "pip install --force-reinstall "
                       "pysdl2 pysdl2-dll")
    try:
        pads = backend.pads()
    except Exception as err:  # noqa: BLE001
        return Finding(kind, "sdl", "blocked", f"SDL {backend.version} cannot list controllers: {err}", "")
    if kind == "gamepad":
        if pads:
            return Finding(kind, "sdl", "ok", f"{pads[0].name} (SDL {backend.version})", name=pads[0].name)
        return Finding(kind, "sdl", "absent", f"SDL {backend.version} sees no game controller",
                       "connect one by USB or Bluetooth" + _linux_sdl_hint())
    matching = [p for p in pads if sdl.classify(p) == kind]
    if not matching:
        others = f" (it sees: {', '.join(p.name for p in pads)})" if pads else ""
        return Finding(kind, "sdl", "absent", f"SDL {backend.version} sees no {kind} controller{others}",
                       "connect it by USB or Bluetooth" + _linux_sdl_hint())
    pad = matching[0]
    try:
        handle = backend.open(pad.index)
    except DeviceError as err:
        return Finding(kind, "sdl", "blocked", str(err), _linux_sdl_hint().lstrip("; "), pad.name)
    try:
        has_accel = backend.has_sensor(handle, sdl.SENSOR_ACCEL)
        has_gyro = backend.has_sensor(handle, sdl.SENSOR_GYRO)
    finally:
        backend.close(handle)
    if not has_accel:
        return Finding(kind, "sdl", "blocked", f"{pad.name}: SDL {backend.version} reads no accelerometer from it",
                       "on Linux use the evdev backend; elsewhere update SDL (pip install -U pysdl2-dll)", pad.name)
    return Finding(kind, "sdl", "ok", f"{pad.name} (SDL {backend.version}, accelerometer"
                   f"{' + gyro' if has_gyro else ''})", name=pad.name)


def _linux_sdl_hint() -> str:
    if sys.platform.startswith("linux"):
        if not os.access("/dev/input", os.R_OK | os.X_OK):
            return "; on Linux SDL needs /dev/input (and hidraw) access: see the udev rule below"
        return "; on Linux SDL needs read access to /dev/input/event* and /dev/hidraw*: see the udev rule below"
    return ""


def probe(kind: str, backend: str) -> Finding:
    try:
        return probe_evdev(kind) if backend == "evdev" else probe_sdl(kind)
    except Exception as err:  # noqa: BLE001 - a probe never takes the program down
        return Finding(kind, backend, "blocked", f"probe failed: {type(err).__name__}: {err}", "")


def probe_all() -> list[Finding]:
    """Every kind through every backend, in ``auto``'s order of preference."""
    out = []
    for kind in MOTION_KINDS:
        out.append(probe(kind, "evdev"))
    for kind in MOTION_KINDS:
        out.append(probe(kind, "sdl"))
    out.append(probe("gamepad", "sdl"))
    return out


def best_available(findings: list[Finding] | None = None) -> Finding | None:
    """What ``auto`` picks (None: the keyboard)."""
    for f in findings if findings is not None else probe_all():
        if f.usable:
            return f
    return None


# --- opening ------------------------------------------------------------------------------
def parse_spec(spec: str) -> tuple[str, str | None]:
    """``'wiimote'`` -> ('wiimote', None); ``'wiimote:sdl'`` -> ('wiimote', 'sdl');
    ``'trace FILE'`` or ``'trace:FILE'`` -> ('trace', 'FILE')."""
    text = (spec or "").strip()
    for sep in (" ", ":", "="):
        head, found, rest = text.partition(sep)
        if found and head.lower() == "trace":
            path = rest.strip()
            if not path:
                break
            return "trace", path
    if text.lower() == "trace":
        raise DeviceError("--device trace needs a file: --device 'trace FILE' or --device trace:FILE")
    kind, _, backend = text.lower().partition(":")
    if kind not in KINDS:
        raise DeviceError(f"--device {spec!r} is not known; it must be one of "
                          "auto, keyboard, mouse, gamepad, wiimote, dualsense, joycon, 'trace FILE'")
    if backend:
        allowed = BACKENDS.get(kind, ())
        if backend not in allowed:
            raise DeviceError(f"--device {spec!r}: backend {backend!r} is not one of {', '.join(allowed) or 'none'} "
                              f"for {kind}")
    return kind, backend or None


def _opener(kind: str, backend: str, settings: DeviceSettings) -> Callable[[], Device]:
    def open_it() -> Device:
        if kind == "gamepad":
            from chahan.devices.sdl import open_sdl_gamepad
            return open_sdl_gamepad(settings.gamepad)
        if backend == "evdev":
            from chahan.devices.evdev_imu import open_evdev
            return open_evdev(kind, settings.filter)
        from chahan.devices.sdl import open_sdl_sensor
        return open_sdl_sensor(kind, settings.filter)
    return open_it


def _first_of(openers: list[Callable[[], Device]]) -> Callable[[], Device]:
    def open_any() -> Device:
        errors = []
        for open_it in openers:
            try:
                return open_it()
            except Exception as err:  # noqa: BLE001
                errors.append(str(err).splitlines()[0] if str(err) else type(err).__name__)
        raise DeviceError("; ".join(errors) or "not found")
    return open_any


def open_device(spec: str, keyboard: Device, settings: DeviceSettings | None = None,
                on_change: Callable[[str], None] | None = None) -> Device:
    """The Device for ``--device SPEC``.

    keyboard: the app's own keyboard-and-mouse device; returned as is for ``keyboard`` and
    ``mouse`` (the app builds whichever it was asked for) and used as the fallback of every
    controller. A controller comes wrapped in :class:`~chahan.devices.fallback.FallbackDevice`:
    unplugged, it hands over to the keyboard and is taken back when it returns; asked for but
    not connected yet, the session starts on the keyboard and picks it up when it appears.
    Raises :class:`DeviceError` (one line with the fix) when the kind cannot work here at all
    (library missing, no permission, no input devices visible) and for a bad spec;
    :class:`chahan.errors.TraceError` for a bad trace file.
    """
    from chahan.devices.fallback import FallbackDevice

    kind, extra = parse_spec(spec)
    if kind in ("keyboard", "mouse"):
        return keyboard
    if kind == "trace":
        from chahan.devices.trace_device import TraceDevice
        return TraceDevice(extra)
    settings = settings or load_settings()
    if kind == "auto":
        best = best_available()
        if best is None:
            return keyboard
        factory = _opener(best.kind, best.backend, settings)
        try:
            initial = factory()
        except Exception:  # noqa: BLE001 - it went between the probe and the open: keyboard
            return keyboard
        return FallbackDevice(factory, keyboard, best.kind, label=best.name or best.kind,
                              retry_interval=settings.retry_interval, initial=initial, on_change=on_change)
    backends = (extra,) if extra else BACKENDS[kind]
    findings = [probe(kind, b) for b in backends]
    if all(f.state == "blocked" for f in findings):
        raise DeviceError(f"--device {spec}: " + "; ".join(
            f"{f.backend}: {f.detail}" + (f" (fix: {f.fix})" if f.fix else "") for f in findings))
    openers = [_opener(kind, f.backend, settings) for f in findings if f.state != "blocked"]
    factory = _first_of(openers)
    label = PROFILES[kind].label if kind in PROFILES else "gamepad"
    initial = None
    try:
        initial = factory()
    except Exception:  # noqa: BLE001 - not connected yet: start on the keyboard, keep looking
        initial = None
    device = FallbackDevice(factory, keyboard, kind, label=label, retry_interval=settings.retry_interval,
                            initial=initial, on_change=on_change)
    if initial is None:
        device._next_try = settings.retry_interval
        device.message = f"waiting for {label} ({'; '.join(f.detail for f in findings)}); using the keyboard"
    return device
