"""``chahan devices``: the input devices found here, and for each kind why it is not usable, with the fix."""

from __future__ import annotations

import json
import sys

from chahan.devices.registry import MOTION_KINDS, best_available, probe_all

_STATE = {"ok": "usable", "absent": "not connected", "blocked": "not usable"}


def register(sub) -> None:
    p = sub.add_parser("devices", help="list input devices and why a kind is not usable (with the fix)",
                       description=__doc__)
    p.add_argument("--json", action="store_true", help="print the findings as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from chahan.devices.evdev_imu import UDEV_RULE, UDEV_RULE_PATH

    findings = probe_all()
    best = best_available(findings)
    if args.json:
        print(json.dumps({"findings": [f.__dict__ for f in findings],
                          "auto": {"kind": best.kind, "backend": best.backend} if best else {"kind": "keyboard"}},
                         indent=1))
        return 0
    print("Input devices for `chahan play --device KIND`:")
    print(f"  {'keyboard':<10} {'window':<6} usable: the play window's keyboard (always there)")
    print(f"  {'mouse':<10} {'window':<6} usable: the play window's mouse (always there)")
    order = ("gamepad",) + MOTION_KINDS
    for kind in order:
        for f in (f for f in findings if f.kind == kind):
            print(f"  {kind:<10} {f.backend:<6} {_STATE[f.state]}: {f.detail}")
            if f.fix and not f.usable:
                print(f"  {'':<17} fix: {f.fix}")
    if best is None:
        print("auto picks: keyboard (no controller is usable here)")
    else:
        print(f"auto picks: {best.kind} through {best.backend} ({best.name or best.detail})")
    if sys.platform.startswith("linux"):
        print(f"\nudev rule for reading controllers without root ({UDEV_RULE_PATH}):")
        print("".join("  " + line + "\n" for line in UDEV_RULE.splitlines()), end="")
    print("\nSee docs/devices.md for each controller's connection, mapping and calibration.")
    return 0
