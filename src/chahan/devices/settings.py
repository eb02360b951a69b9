"""Input-device settings and calibrations, kept in the user's config folder (not chahan.config).

Files (``$XDG_CONFIG_HOME/chahan/``, else ``~/.config/chahan/``; ``CHAHAN_CONFIG_DIR`` overrides):

- ``devices.toml``: optional; the filter and gamepad constants below, e.g.::

      [filter]
      tilt_time_constant = 0.15
      [gamepad]
      dead_zone = 0.2

- ``calibration.toml``: written by ``chahan calibrate KIND``; one table per controller,
  keyed ``KIND.ID`` (ID: the controller's Bluetooth address from evdev's ``uniq``, else
  ``default``).

Every value is checked; a bad one raises :class:`chahan.errors.DeviceError` naming the file
and key. Settings are frozen dataclasses: units in brackets.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from chahan.errors import DeviceError
from chahan.imu import Calibration, FilterSettings

__all__ = ["FilterSettings", "GamepadSettings", "DeviceSettings", "Calibration", "config_dir", "data_dir",
           "load_settings", "load_calibration", "save_calibration", "calibration_path", "settings_path"]


def config_dir() -> Path:
    """The user's chahan config folder (not created here)."""
    override = os.environ.get("CHAHAN_CONFIG_DIR")
    if override:
        return Path(override)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "chahan"


def data_dir() -> Path:
    """The user's chahan data folder (recordings): ``$XDG_DATA_HOME/chahan``, else ``~/.local/share/chahan``."""
    override = os.environ.get("CHAHAN_DATA_DIR")
    if override:
        return Path(override)
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "chahan"


def settings_path() -> Path:
    return config_dir() / "devices.toml"


def calibration_path() -> Path:
    return config_dir() / "calibration.toml"


@dataclass(frozen=True)
class GamepadSettings:
    """Stick mapping of ``--device gamepad`` (see docs/devices.md).

    dead_zone: fraction of a stick's (or trigger's) travel read as 0, radially, the rest
        rescaled to 0..1 so there is no jump at its edge.
    max_tilt_deg: [deg] the pan's tilt at full left-stick travel.
    max_acceleration: [m/s^2] the pan's horizontal acceleration at full right-stick travel.
    max_vertical_acceleration: [m/s^2] the vertical acceleration of a fully pressed trigger
        (right: up, a toss; left: down).
    """

    dead_zone: float = 0.15
    max_tilt_deg: float = 35.0
    max_acceleration: float = 12.0
    max_vertical_acceleration: float = 15.0

    def __post_init__(self):
        if not (0.0 <= self.dead_zone < 0.9):
            raise DeviceError(f"gamepad.dead_zone = {self.dead_zone!r}: must be in [0, 0.9)")
        if not (0.0 < self.max_tilt_deg <= 89.0):
            raise DeviceError(f"gamepad.max_tilt_deg = {self.max_tilt_deg!r}: must be in (0, 89]")
        for name in ("max_acceleration", "max_vertical_acceleration"):
            value = getattr(self, name)
            if not (0.0 <= value <= 50.0):
                raise DeviceError(f"gamepad.{name} = {value!r} m/s^2: must be in [0, 50]")


@dataclass(frozen=True)
class DeviceSettings:
    """All device settings. retry_interval: [s] how often a lost device is looked for again."""

    filter: FilterSettings = field(default_factory=FilterSettings)
    gamepad: GamepadSettings = field(default_factory=GamepadSettings)
    retry_interval: float = 1.0


def _table(cls, body: Any, where: str):
    if not isinstance(body, dict):
        raise DeviceError(f"{where}: must be a table")
    known = {f.name: f for f in fields(cls)}
    values = {}
    for key, value in body.items():
        if key not in known:
            raise DeviceError(f"{where}.{key}: unknown key; known: {', '.join(known)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DeviceError(f"{where}.{key} = {value!r}: must be a number")
        values[key] = float(value)
    try:
        return cls(**values)
    except DeviceError as err:
        raise DeviceError(f"{where}: {err}") from None


def load_settings(path: str | os.PathLike | None = None) -> DeviceSettings:
    """``devices.toml`` (default: in :func:`config_dir`); defaults where the file or a key is absent."""
    p = Path(path) if path is not None else settings_path()
    if not p.exists():
        return DeviceSettings()
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise DeviceError(f"device settings '{p}' cannot be read: {err}") from None
    out = DeviceSettings()
    for key, body in data.items():
        if key == "filter":
            out = replace(out, filter=_table(FilterSettings, body, f"{p}: [filter]"))
        elif key == "gamepad":
            out = replace(out, gamepad=_table(GamepadSettings, body, f"{p}: [gamepad]"))
        elif key == "retry_interval":
            if isinstance(body, bool) or not isinstance(body, (int, float)) or not (0.05 <= body <= 60):
                raise DeviceError(f"{p}: retry_interval = {body!r} s: must be a number in [0.05, 60]")
            out = replace(out, retry_interval=float(body))
        else:
            raise DeviceError(f"{p}: unknown key {key!r}; known: filter, gamepad, retry_interval")
    return out


# --- calibrations ------------------------------------------------------------------------
_ID_RE = re.compile(r"[^0-9A-Za-z_-]")


def _clean_id(device_id: str | None) -> str:
    cleaned = _ID_RE.sub("_", device_id or "").strip("_")
    return cleaned or "default"


def _read_calibrations(p: Path) -> dict:
    if not p.exists():
        return {}
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise DeviceError(f"calibration file '{p}' cannot be read: {err}; fix or delete it and run "
                          "`chahan calibrate` again") from None


def load_calibration(kind: str, device_id: str | None, path: str | os.PathLike | None = None) -> Calibration | None:
    """The stored calibration of this controller (its own id, else the kind's ``default``), or None."""
    p = Path(path) if path is not None else calibration_path()
    data = _read_calibrations(p).get(kind, {})
    for key in (_clean_id(device_id), "default"):
        body = data.get(key)
        if isinstance(body, dict):
            try:
                return Calibration(tuple(body["zero"]), tuple(body["counts_per_g"]),
                                   source=f"{p} [{kind}.{key}]")
            except (KeyError, TypeError, DeviceError) as err:
                raise DeviceError(f"calibration file '{p}' [{kind}.{key}] is damaged ({err}); "
                                  f"run `chahan calibrate {kind}` again") from None
    return None


def save_calibration(kind: str, device_id: str | None, calibration: Calibration,
                     path: str | os.PathLike | None = None, also_default: bool = True) -> Path:
    """Store ``calibration`` for this controller (and as the kind's default); returns the file."""
    import tomli_w

    p = Path(path) if path is not None else calibration_path()
    data = _read_calibrations(p)
    table = {"zero": list(calibration.zero), "counts_per_g": list(calibration.counts_per_g)}
    keys = {_clean_id(device_id)}
    if also_default:
        keys.add("default")
    for key in keys:
        data.setdefault(kind, {})[key] = dict(table)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("# chahan controller calibrations, written by `chahan calibrate`\n" + tomli_w.dumps(data),
                     encoding="utf-8")
    except OSError as err:
        raise DeviceError(f"cannot write the calibration to '{p}': {err}") from None
    return p
