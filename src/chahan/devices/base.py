"""The one interface every input device implements.

A device turns what the user does into one :class:`chahan.Control` per model step. The
app calls :meth:`Device.poll` once per fixed step ``dt`` (never per rendered frame), shows
:attr:`Device.name` and :attr:`Device.status` on the HUD and calls :meth:`Device.close`
at the end. A device that is unplugged raises :class:`DeviceLost` from ``poll``; the app
(or a fallback wrapper) then switches to the keyboard, so nothing crashes and no tilt sticks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from chahan.control import Control


class DeviceLost(Exception):
    """The device went away mid-session (unplugged, out of range, permission revoked)."""


class Device(ABC):
    """An input device. Subclasses set ``name`` (shown to the user) and ``kind``."""

    name: str = "device"
    kind: str = "device"

    @property
    def status(self) -> str:
        """One short line for the HUD: 'ok', 'calibrating', 'lost: ...'."""
        return "ok"

    @abstractmethod
    def poll(self, dt: float) -> Control:
        """This step's pan pose and acceleration; ``dt`` [s] is the model step."""

    def close(self) -> None:
        """Release the device; calling it twice is harmless."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
