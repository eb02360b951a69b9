"""Keyboard and mouse as pan controllers, fed by the window's events (no window library here).

The window translates its events into an :class:`InputState` (keys held by name, the left
button's drag); a device reads that state once per model step:

- :class:`KeyboardDevice` ("keyboard"): arrows tilt the pan (held: toward the maximum tilt;
  released: back to level), W/A/S/D push it away/left/toward/right, a left-button drag tilts.
- :class:`MouseDevice` ("mouse"): a left-button drag tilts (the pan follows the cursor while
  held, like holding the handle), W/A/S/D push.

A push moves the pan on a stiff, critically damped spring toward an offset of a few cm and
back when released; its second derivative is the pan's acceleration, which the model feels
as apparent gravity (SPEC 1), so the rice sloshes on the start and on the stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from chahan.control import Control
from chahan.devices.base import Device

__all__ = ["InputState", "KeyboardDevice", "MouseDevice", "KeyboardSettings"]


@dataclass
class InputState:
    """What the user holds right now. Key names: 'left', 'right', 'up', 'down', 'w', 'a', 's', 'd'."""

    held: set[str] = field(default_factory=set)
    dragging: bool = False
    drag_x: float = 0.0   # [px] cursor offset from where the left button went down (x right)
    drag_y: float = 0.0   # [px] (y up)
    events: int = 0       # counts every key or mouse input (the demo hands over on the first)

    def press(self, name: str) -> None:
        self.held.add(name)
        self.events += 1

    def release(self, name: str) -> None:
        self.held.discard(name)

    def button_down(self) -> None:
        self.dragging, self.drag_x, self.drag_y = True, 0.0, 0.0
        self.events += 1

    def drag(self, dx: float, dy: float) -> None:
        if self.dragging:
            self.drag_x += dx
            self.drag_y += dy

    def button_up(self) -> None:
        self.dragging = False

    def clear(self) -> None:
        self.held.clear()
        self.dragging = False


@dataclass(frozen=True)
class KeyboardSettings:
    """Feel of the keyboard and mouse. Angles [deg], rates [deg/s], lengths [m]."""

    max_tilt_deg: float = 35.0
    tilt_rate_deg: float = 70.0       # while an arrow is held
    return_rate_deg: float = 45.0     # back to level when released
    drag_deg_per_px: float = 0.15     # keyboard device's drag
    mouse_deg_per_px: float = 0.25    # mouse device's drag
    push_offset: float = 0.05         # [m] how far W/A/S/D move the pan
    push_stiffness: float = 14.0      # [rad/s] the spring's natural frequency
    max_acceleration: float = 30.0    # [m/s^2]


def _approach(value: float, target: float, step: float) -> float:
    if value < target:
        return min(target, value + step)
    return max(target, value - step)


class KeyboardDevice(Device):
    """Arrows tilt, W/A/S/D push, a left-button drag tilts."""

    name = "keyboard"
    kind = "keyboard"
    use_keys = True

    def __init__(self, state: InputState | None = None, settings: KeyboardSettings | None = None):
        self.state = state if state is not None else InputState()
        self.settings = settings or KeyboardSettings()
        self.roll = 0.0    # [rad] from the arrows
        self.pitch = 0.0
        self._drag_roll = 0.0
        self._drag_pitch = 0.0
        self._base_roll = 0.0  # pose at the last press of the button
        self._base_pitch = 0.0
        self._was_dragging = False
        self.position = np.zeros(2)   # [m] world (x, z) offset of the pan
        self.velocity = np.zeros(2)

    @property
    def offset(self) -> np.ndarray:
        """(3,) world offset [m] of the pan from its place (for drawing)."""
        return np.array([self.position[0], 0.0, self.position[1]])

    @property
    def status(self) -> str:
        return "ok"

    def set_pose(self, control: Control) -> None:
        """Start from this pose (the demo hands the pan over without a jump)."""
        self.roll, self.pitch = control.roll_pitch()
        self._drag_roll = self._drag_pitch = 0.0

    def poll(self, dt: float) -> Control:
        s, st = self.settings, self.state
        limit = math.radians(s.max_tilt_deg)
        if self.use_keys:
            self.roll, self.pitch = self._keys(dt, self.roll, self.pitch)
        roll, pitch = self._drag(dt)
        roll = max(-limit, min(limit, roll))
        pitch = max(-limit, min(limit, pitch))
        accel = self._push(dt)
        return Control.from_roll_pitch(roll, pitch, (accel[0], 0.0, accel[1]))

    def _keys(self, dt: float, roll: float, pitch: float) -> tuple[float, float]:
        s, held = self.settings, self.state.held
        limit = math.radians(s.max_tilt_deg)
        tilt, back = math.radians(s.tilt_rate_deg) * dt, math.radians(s.return_rate_deg) * dt
        # Left arrow: the rice runs left (roll > 0 lifts the right side); up: away from the user.
        want_roll = limit * (("left" in held) - ("right" in held))
        want_pitch = limit * (("down" in held) - ("up" in held))
        roll = _approach(roll, want_roll, tilt if want_roll else back)
        pitch = _approach(pitch, want_pitch, tilt if want_pitch else back)
        return roll, pitch

    def _drag(self, dt: float) -> tuple[float, float]:
        s, st = self.settings, self.state
        per_px = math.radians(s.drag_deg_per_px)
        back = math.radians(s.return_rate_deg) * dt
        if st.dragging:
            # Dragging right lowers the right side (rice runs right); dragging up, away.
            self._drag_roll = -st.drag_x * per_px
            self._drag_pitch = -st.drag_y * per_px
        else:
            self._drag_roll = _approach(self._drag_roll, 0.0, back)
            self._drag_pitch = _approach(self._drag_pitch, 0.0, back)
        return self.roll + self._drag_roll, self.pitch + self._drag_pitch

    def _push(self, dt: float) -> np.ndarray:
        s, held = self.settings, self.state.held
        target = s.push_offset * np.array([("d" in held) - ("a" in held), ("s" in held) - ("w" in held)], float)
        w = s.push_stiffness
        accel = w * w * (target - self.position) - 2.0 * w * self.velocity
        norm = float(np.linalg.norm(accel))
        if norm > s.max_acceleration:
            accel *= s.max_acceleration / norm
        # Semi-implicit Euler: stable for w dt < 2 (w = 14 rad/s, dt = 1/60 s: 0.23).
        self.velocity = self.velocity + accel * dt
        self.position = self.position + self.velocity * dt
        return accel


class MouseDevice(KeyboardDevice):
    """A left-button drag tilts the pan (it follows the cursor while held); W/A/S/D push."""

    name = "mouse"
    kind = "mouse"
    use_keys = False

    def __init__(self, state: InputState | None = None, settings: KeyboardSettings | None = None):
        super().__init__(state, settings)
        self.settings = settings or KeyboardSettings(drag_deg_per_px=KeyboardSettings().mouse_deg_per_px)
