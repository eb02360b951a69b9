"""``chahan record KIND --out FILE``: record a controller's raw accelerometer readings to a trace.

The trace (``t,mx,my,mz`` in Wii Remote axes [g], ``# device: KIND`` and the calibration in
its header) replays through the same filter as live play: ``chahan play --device trace FILE``
(and ``chahan simulate --trace FILE``). Stop with Ctrl-C or ``--seconds``.
"""

from __future__ import annotations

import time

from chahan.commands.common import positive_float
from chahan.devices.base import DeviceLost
from chahan.imu import PROFILES
from chahan.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("record", help="record a controller's raw accelerometer readings to a trace",
                       description=__doc__)
    p.add_argument("kind", choices=sorted(PROFILES), help="which controller")
    p.add_argument("--out", required=True, metavar="FILE", help="the trace CSV to write")
    p.add_argument("--seconds", type=positive_float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--backend", choices=("evdev", "sdl"), default=None, help="force a backend (default: evdev, "
                   "then SDL)")
    p.set_defaults(func=run)


def open_raw(kind: str, backend: str | None, on_sample):
    """The controller, with ``on_sample`` called for every reading (evdev first, then SDL)."""
    from chahan.devices.settings import load_settings

    settings = load_settings()
    errors = []
    for b in ((backend,) if backend else ("evdev", "sdl")):
        try:
            if b == "evdev":
                from chahan.devices.evdev_imu import open_evdev
                return open_evdev(kind, settings.filter, on_sample=on_sample)
            from chahan.devices.sdl import open_sdl_sensor
            return open_sdl_sensor(kind, settings.filter, on_sample=on_sample)
        except UserError as err:
            errors.append(f"{b}: {err}")
    raise UserError(f"cannot record {kind}: " + "; ".join(errors) + " (see `chahan devices`)")


def run(args, sleep=time.sleep, clock=time.monotonic) -> int:
    from chahan.devices.recording import AccelerometerRecorder

    from chahan.commands.outputs import output_file
    from chahan.runner import StopSignals

    profile = PROFILES[args.kind]
    output_file(args.out, "--out")  # before the controller is looked for
    holder = {}

    def on_sample(t, accel, gyro):
        holder["rec"].sample(t, accel, gyro)

    device = open_raw(args.kind, args.backend, on_sample)
    calibration = getattr(device, "calibration", None)
    holder["rec"] = AccelerometerRecorder(args.out, args.kind, profile.range_g, source=device.name,
                                          calibration=calibration.describe() if calibration else "")
    print(f"recording {device.name} to {args.out}" + (f" for {args.seconds:g} s" if args.seconds else
                                                     "; Ctrl-C stops"))
    start = clock()
    try:
        with StopSignals() as stop:  # Ctrl-C or SIGTERM: stop polling, keep every reading
            while (args.seconds is None or clock() - start < args.seconds) and not stop.requested:
                device.poll(0.01)
                sleep(0.01)
    except KeyboardInterrupt:
        pass
    except DeviceLost as err:
        print(f"  {device.name} went away ({err}); the readings so far are kept")
    finally:
        device.close()
        path = holder["rec"].close()
    print(f"  {holder['rec'].count} readings in {path}; replay: chahan play --device 'trace {path}'")
    return 0
