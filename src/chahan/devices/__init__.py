"""Input devices: each yields a chahan.Control per model step (see base.Device).

    from chahan.devices import open_device
    device = open_device("auto", keyboard)        # or "wiimote", "trace FILE", ...
    control = device.poll(dt); device.name; device.status; device.close()

``open_device`` wraps controllers in a hot-unplug fallback to ``keyboard``;
``chahan.devices.recording.Recorder`` records a session for exact replay. Nothing here
imports evdev or SDL until a device needs it (docs/devices.md).
"""

from chahan.devices.base import Device, DeviceLost
from chahan.devices.fallback import FallbackDevice
from chahan.devices.registry import KINDS, Finding, open_device, parse_spec, probe_all

__all__ = ["Device", "DeviceLost", "FallbackDevice", "Finding", "KINDS", "open_device", "parse_spec", "probe_all"]
