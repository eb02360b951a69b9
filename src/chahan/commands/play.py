"""``chahan play``: the pan in a window; you hold it (keyboard, mouse or a controller).

The model advances at its fixed dt by the wall clock, whatever the frame rate; the HUD says
when the machine cannot keep up. Keys: arrows tilt, W/A/S/D push, left-drag tilts, right-drag
orbits, wheel zooms, 1/2/3 switch the model live, R resets, Space pauses, O the overlay,
F5 records, Esc quits.
"""

from __future__ import annotations

import json
import sys

from chahan.commands.common import (add_config_options, add_ingredients_option, add_model_option, ingredients_setup,
                                    model_and_config, positive_int)
from chahan.commands.outputs import distinct, output_file
from chahan.errors import UserError
from chahan.runner import StopSignals


def register(sub) -> None:
    p = sub.add_parser("play", help="the pan in a window, in your hands", description=__doc__)
    add_model_option(p, default="proposed", from_trace=True)
    p.add_argument("--device", default=["auto"], nargs="+", metavar="DEVICE",
                   help="auto (default: the best controller present, else the keyboard), keyboard, mouse, "
                   "gamepad, wiimote, dualsense, joycon, or 'trace FILE' (see `chahan devices`)")
    p.add_argument("--exit-at-end", action="store_true",
                   help="with --device trace FILE: quit when the trace is over")
    p.add_argument("--save-state", metavar="FILE.npz", help="write the final state when the window closes")
    p.add_argument("--frames", type=positive_int, metavar="N",
                   help="run N frames, print a frame-time summary and exit (tests, benchmarks)")
    p.add_argument("--fps", type=float, default=None, metavar="F",
                   help="frame-rate cap (default: the display's refresh rate; 0: uncapped)")
    p.add_argument("--size", default=None, metavar="WxH", help="window size (default 1280x720)")
    p.add_argument("--samples", type=int, default=0, choices=(0, 2, 4, 8),
                   help="MSAA samples (default 0: llvmpipe pays for every sample)")
    p.add_argument("--overlay", action="store_true", help="start with the model overlay on (O toggles)")
    p.add_argument("--json", metavar="OUT", help="with --frames: write the summary as JSON here")
    add_ingredients_option(p)
    add_config_options(p)
    p.set_defaults(func=run)


def open_input(spec: str, keyboard, on_change=None):
    """The device for ``--device``: the keyboard/mouse here, anything else through
    ``chahan.devices.open_device`` (controllers with hot-unplug fallback, traces)."""
    from chahan.devices.keyboard import MouseDevice

    if spec == "keyboard":
        return keyboard
    if spec == "mouse":
        return MouseDevice(keyboard.state)
    try:
        from chahan.devices import open_device
    except ImportError:
        raise UserError(f"--device {spec!r}: that device is not built yet in this version; "
                        "use --device keyboard or --device mouse") from None
    return open_device(spec, keyboard=keyboard, on_change=on_change)


def make_settings(args):
    from chahan.render.settings import RenderSettings, parse_size

    size = (1280, 720)
    if args.size:
        try:
            size = parse_size(args.size)
        except ValueError as err:
            raise UserError(f"--size: {err}") from None
    return RenderSettings(width=size[0], height=size[1], samples=args.samples)


def print_summary(session, json_path=None) -> None:
    s = session.frame_time_summary()
    if "mean_ms" not in s:
        print(f"{s['frames']} frames")
        return
    print(f"{s['frames']} frames: frame time mean {s['mean_ms']:.2f} ms, median {s['median_ms']:.2f} ms, "
          f"p95 {s['p95_ms']:.2f} ms, max {s['max_ms']:.2f} ms ({s['fps']:.1f} FPS); "
          f"{s['steps']} model steps, {s['dropped_s']:.2f} s of wall time not simulated")
    if json_path:
        with open(json_path, "w") as f:
            json.dump(s, f, indent=1)


def run(args) -> int:
    from chahan.app.session import Session
    from chahan.app.window import has_display, run_window
    from chahan.devices.keyboard import KeyboardDevice
    from chahan.simulation import Simulation

    if args.fps is not None and args.fps < 0:
        raise UserError(f"--fps {args.fps:g} must be >= 0")
    if args.json and not args.frames and not args.exit_at_end:
        raise UserError("--json writes the frame-time summary of --frames N (or --exit-at-end); add one of them")
    out_json = output_file(args.json, "--json") if args.json else None
    out_state = output_file(args.save_state, "--save-state", ".npz") if args.save_state else None
    distinct(("--json", out_json), ("--save-state", out_state))
    settings = make_settings(args)
    if not has_display():
        raise UserError("`chahan play` needs a display (DISPLAY is not set); try `xvfb-run -a chahan play`, "
                        "or `chahan render`/`chahan demo` for a video")
    spec = " ".join(args.device)
    trace = None
    if spec.startswith("trace"):
        from chahan.devices.registry import parse_spec
        from chahan.traces import read_trace

        trace = read_trace(parse_spec(spec)[1])  # its header names the model and seed it was made with
    model, config = model_and_config(args, trace)
    setup = ingredients_setup(args)
    sim = Simulation(config, model)
    if setup is not None:
        setup(sim)
    keyboard = KeyboardDevice()
    messages = []
    device = open_input(spec, keyboard, on_change=messages.append)
    session = Session(sim, device, keyboard.state, keyboard)
    for text in messages:
        session.say(text)
    if getattr(device, "using_keyboard", False):  # asked for a controller that is not there (yet)
        print(f"chahan play: {device.message}; it is taken when it connects", file=sys.stderr)
        session.say(f"{device.label} not connected: using the keyboard until it is", 10.0)
    if hasattr(device, "on_change"):
        device.on_change = session.say
    session.overlay = args.overlay
    session.exit_at_end = args.exit_at_end
    session.setup = setup
    # Ctrl-C or SIGTERM closes the window as Escape would: the summary and the state are kept.
    with StopSignals(on_stop=lambda: setattr(session, "quit", True)) as stop:
        run_window(session, settings, frames=args.frames, fps=args.fps, caption=f"chahan play · {model}")
    if args.frames or args.exit_at_end:
        print_summary(session, out_json)
    if out_state is not None:
        session.sim.save_state(out_state)
        print(f"state: {out_state}")
    return stop.exit_status if stop.requested else 0
