"""Hot-unplug: a device that goes away mid-session hands over to the keyboard, and is taken back
when it returns. Never a crash, never a stuck tilt.

:class:`FallbackDevice` wraps a *factory* (a function that opens the wanted device, or raises
when it cannot). While the device works, its Control is returned. When ``poll`` raises
(:class:`DeviceLost`, or anything else: a driver error must not end a cooking lesson), the
device is closed, the keyboard's Control is returned from that same step on, and
:attr:`status` / :attr:`message` say what happened for the HUD. Every ``retry_interval``
seconds of polled time (the sum of the ``dt`` given to ``poll``, so tests are deterministic)
the factory is tried again; when it succeeds the device is back, with a fresh filter.
"""

from __future__ import annotations

from typing import Callable

from chahan.control import Control
from chahan.devices.base import Device

__all__ = ["FallbackDevice"]


def _reason(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0]


class FallbackDevice(Device):
    """``factory()`` -> Device, with ``keyboard`` (a Device) while it is missing or lost.

    kind: the wanted kind ('wiimote', ...); label: how to call it while it is missing.
    ``initial``: an already opened device (else the factory is tried at the first poll).
    ``on_change(message)``: optional callback for each switch (the HUD's message line).
    """

    def __init__(self, factory: Callable[[], Device], keyboard: Device, kind: str, label: str | None = None,
                 retry_interval: float = 1.0, initial: Device | None = None,
                 on_change: Callable[[str], None] | None = None):
        self.factory = factory
        self.keyboard = keyboard
        self.kind = kind
        self.label = label or kind
        self.retry_interval = float(retry_interval)
        self.on_change = on_change
        self.active: Device | None = initial
        self._clock = 0.0
        self._next_try = 0.0
        self._closed = False
        self.message = f"{initial.name}" if initial is not None else f"looking for {self.label}"
        self.switches = 0  # how many times the input changed hands (for tests and the HUD)

    # --- what the HUD shows -------------------------------------------------------------
    @property
    def name(self) -> str:  # type: ignore[override]
        if self.active is not None:
            return self.active.name
        return f"{getattr(self.keyboard, 'name', 'keyboard')} (waiting for {self.label})"

    @property
    def status(self) -> str:
        if self.active is not None:
            try:
                return self.active.status
            except Exception:  # noqa: BLE001
                return "ok"
        return self.message

    @property
    def using_keyboard(self) -> bool:
        return self.active is None

    def _say(self, message: str) -> None:
        self.message = message
        self.switches += 1
        if self.on_change is not None:
            try:
                self.on_change(message)
            except Exception:  # noqa: BLE001 - a HUD callback must not break input
                pass

    # --- stepping -----------------------------------------------------------------------
    def _try_acquire(self) -> None:
        self._next_try = self._clock + self.retry_interval
        try:
            device = self.factory()
        except Exception as err:  # noqa: BLE001 - missing now; try again later
            self.message = f"{self.label} not available ({_reason(err)}); using the keyboard"
            return
        self.active = device
        reset = getattr(self.keyboard, "reset", None)
        if callable(reset):
            try:
                reset()
            except Exception:  # noqa: BLE001
                pass
        self._say(f"{device.name} connected")

    def _lose(self, err: BaseException) -> None:
        device, self.active = self.active, None
        try:
            device.close()
        except Exception:  # noqa: BLE001
            pass
        self._next_try = self._clock + self.retry_interval
        self._say(f"{self.label} lost ({_reason(err)}); using the keyboard until it returns")

    def poll(self, dt: float) -> Control:
        self._clock += dt
        if self._closed:
            return Control.rest()
        if self.active is None and self._clock >= self._next_try:
            self._try_acquire()
        if self.active is not None:
            try:
                return self.active.poll(dt)
            except Exception as err:  # noqa: BLE001 - DeviceLost, or a driver's own error
                self._lose(err)
        try:
            return self.keyboard.poll(dt)
        except Exception:  # noqa: BLE001 - even the fallback failing must not stick a tilt
            return Control.rest()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.active is not None:
            try:
                self.active.close()
            except Exception:  # noqa: BLE001
                pass
            self.active = None
