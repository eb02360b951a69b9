"""Input devices: each yields a chahan.Control per model step (see base.Device)."""

from chahan.devices.base import Device, DeviceLost

__all__ = ["Device", "DeviceLost"]
