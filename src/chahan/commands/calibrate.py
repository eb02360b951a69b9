"""``chahan calibrate KIND``: measure a controller's accelerometer zero and scale in three still poses.

The Wii Remote's driver reports raw counts (about 100 per g, offsets of a few counts, each
axis its own), so a tilt read from it is off by degrees until it is calibrated. Each pose puts
one axis at +1 g and the other two at 0 g; three poses give every axis its zero (the mean of
the two poses where it reads 0 g) and its counts per g (signed). The result goes to
``calibration.toml`` in the user's config folder, keyed by the controller's Bluetooth address
(and as the kind's default). DualSense and Joy-Con can be calibrated the same way.
"""

from __future__ import annotations

import time

import numpy as np

from chahan.commands.common import positive_float
from chahan.imu import PROFILES, ImuProfile
from chahan.devices.settings import Calibration, save_calibration
from chahan.errors import DeviceError

# Each pose: world up as seen in pan axes, and how to hold each controller for it.
POSES = (
    ("flat", (0.0, 1.0, 0.0), {
        "wiimote": "Lay the Wii Remote flat on a table, buttons up.",
        "dualsense": "Lay the controller flat on a table, buttons up.",
        "joycon": "Lay the Joy-Con (or Pro Controller) flat on a table, sticks and buttons up."}),
    ("right side up", (1.0, 0.0, 0.0), {
        "wiimote": "Stand the Wii Remote on its left edge (buttons facing left), still.",
        "dualsense": "Stand the controller on its left edge (buttons facing left), still.",
        "joycon": "Stand the Joy-Con on its left edge, pointing away from you (buttons facing left), still."}),
    ("far end up", (0.0, 0.0, -1.0), {
        "wiimote": "Stand the Wii Remote on its end, pointing at the ceiling (buttons facing you), still.",
        "dualsense": "Stand the controller on its grips, triggers up (buttons facing you), still.",
        "joycon": "Stand the Joy-Con on its end, triggers up (buttons facing you), still."}),
)
STILL_LIMIT_G = 0.03  # a pose whose readings scatter more than this [g] (std) was not held still


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate a controller's accelerometer (Wii Remote: needed)",
                       description=__doc__)
    p.add_argument("kind", choices=sorted(PROFILES), help="which controller")
    p.add_argument("--seconds", type=positive_float, default=1.5, metavar="S",
                   help="how long each pose is measured (default 1.5)")
    p.add_argument("--file", metavar="TOML", help="where to store it (default: calibration.toml in the config folder)")
    p.set_defaults(func=run)


def solve(profile: ImuProfile, means: list[np.ndarray]) -> Calibration:
    """The calibration from the mean raw counts (3,) of each of the three POSES (in order)."""
    expected = [profile.to_pan.T @ np.array(up) for _, up, _ in POSES]  # device-axis reading [g] per pose
    zero, counts = [], []
    for axis in range(3):
        one = [k for k in range(3) if abs(expected[k][axis]) > 0.5]
        rest = [k for k in range(3) if abs(expected[k][axis]) < 0.5]
        z = float(np.mean([means[k][axis] for k in rest]))
        c = float((means[one[0]][axis] - z) / expected[one[0]][axis])
        nominal = profile.accel_counts_per_g
        if not (0.5 * nominal <= abs(c) <= 2.0 * nominal):
            raise DeviceError(f"calibration: axis {'xyz'[axis]} changed by {abs(c):.0f} counts between poses, "
                              f"expected about {nominal:.0f} per g: was pose '{POSES[one[0]][0]}' held as asked? "
                              "Run `chahan calibrate` again")
        zero.append(z)
        counts.append(c)
    return Calibration(tuple(zero), tuple(counts), source="chahan calibrate")


def measure(device, seconds: float, poll_dt: float = 0.01, sleep=time.sleep) -> tuple[np.ndarray, float]:
    """Mean raw counts (3,) and their scatter [counts] over ``seconds`` of polling a device built with
    a unit calibration (so its readings are counts)."""
    samples = []
    device.on_sample = lambda t, accel, gyro: samples.append(device.profile.to_pan.T @ np.asarray(accel))
    for _ in range(max(1, int(round(seconds / poll_dt)))):
        device.poll(poll_dt)
        sleep(poll_dt)
    if not samples:
        raise DeviceError(f"{device.name} sent no readings in {seconds:g} s: is it connected and awake?")
    data = np.array(samples)
    return data.mean(axis=0), float(np.linalg.norm(data.std(axis=0)))


def calibrate(device, profile: ImuProfile, seconds: float, ask=input, say=print, sleep=time.sleep) -> Calibration:
    """Walk through the poses on an opened device (unit calibration); returns the calibration."""
    means = []
    for name, _, how in POSES:
        while True:
            ask(f"{how}  Press Enter when it lies still... ")
            mean, scatter = measure(device, seconds, sleep=sleep)
            if scatter <= STILL_LIMIT_G * profile.accel_counts_per_g:
                break
            say(f"  it moved (scatter {scatter / profile.accel_counts_per_g:.3f} g); again, please")
        say(f"  {name}: raw {mean[0]:.1f}, {mean[1]:.1f}, {mean[2]:.1f}")
        means.append(mean)
    return solve(profile, means)


def run(args, ask=input, sleep=time.sleep) -> int:
    from chahan.devices.evdev_imu import open_evdev

    from pathlib import Path

    from chahan.commands.outputs import output_file
    from chahan.devices.settings import calibration_path

    profile = PROFILES[args.kind]
    # Where it will be saved is checked before the poses are asked for.
    target = Path(args.file) if args.file else calibration_path()
    if args.file or target.parent.exists():
        output_file(target, "--file")
    unit = Calibration((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), source="raw")
    try:
        device = open_evdev(args.kind, calibration=unit)
    except DeviceError as err:  # its hint is play's (`--device ...`), an option calibrate does not take
        reason = str(err).split(": `--device")[0]
        raise DeviceError(f"chahan calibrate {args.kind}: {reason}; calibration reads the controller through "
                          "evdev (Linux)") from None
    try:
        print(f"Calibrating {device.name}: three poses, {args.seconds:g} s each.")
        calibration = calibrate(device, profile, args.seconds, ask=ask, sleep=sleep)
        uniq = getattr(device.source, "uniq", "")
    finally:
        device.close()
    path = save_calibration(args.kind, uniq, calibration, args.file)
    print(f"  zero {', '.join(f'{v:.1f}' for v in calibration.zero)}; counts per g "
          f"{', '.join(f'{v:.1f}' for v in calibration.counts_per_g)}")
    print(f"  saved to {path} ({args.kind}.{uniq or 'default'}); `chahan play --device {args.kind}` uses it")
    return 0
