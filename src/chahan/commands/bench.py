"""``chahan bench``: reproduce the thesis's measurements on this machine (docs/bench.md).

    chahan bench table1 [--quick] [--threads N] [--out DIR] [--no-draw]
    chahan bench scale  [--quick] [--threads N] [--out DIR]
    chahan bench grains [--quick] [--threads N] [--no-draw] [--json OUT]

table1: thesis Table 1 (n = 10 ... 20 rings) beside the thesis's numbers; scale: the three
models from n = 10 to 100 and the particle engine alone at 1 000 ... 100 000 spheres, with
power-law fits. Each writes CSV, JSON and a PNG plot (table1 also a Markdown table) into the
current folder or --out DIR. grains: the grains model's steps/s at 1/4 ... 2 x the portion, the
largest portion that keeps real time, and the drawn FPS (--json OUT: the figures as JSON).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from chahan.commands.common import add_config_options, is_terminal
from chahan.config import parse_override
from chahan.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("bench", help="reproduce the thesis's Table 1 and measure how far the models scale",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = p.add_subparsers(dest="bench", metavar="BENCH", parser_class=type(p))
    t = which.add_parser("table1", help="thesis Table 1 on this machine (a few minutes; --quick: about a minute)",
                         description="Thesis Table 1 (SPEC 6) on this machine: vertices, surface particles, "
                         "particles in contact tests, steps/s without drawing, FPS with drawing at 1280x720, "
                         "beside the thesis's numbers.")
    t.add_argument("--no-draw", action="store_true", help="skip the FPS with drawing (no OpenGL needed)")
    t.add_argument("--model", default="proposed", choices=("proposed", "proposed+noise"),
                   help="which proposed model (default proposed)")
    s = which.add_parser("scale", help="the three models n = 10 ... 100 and the engine at 1k ... 100k spheres",
                         description=__doc__.split("\n\n")[0] + " Cost of a step against size, power-law fits.")
    g = which.add_parser("grains", help="the grains model's steps/s against the portion, and its drawn FPS",
                         description="The grains model (every grain) at 1/4, 1/2, 1 and 2 x the portion "
                         "(rice.volume): steps/s without drawing, the largest portion that keeps real time, "
                         "and the FPS with a 1280x720 frame drawn each step.")
    g.add_argument("--no-draw", action="store_true", help="skip the FPS with drawing (no OpenGL needed)")
    g.add_argument("--json", metavar="OUT", default=None, help="also write the figures to this JSON file")
    for q in (t, s, g):
        q.add_argument("--quick", action="store_true", help="a short run (about a minute): fewer repeats, "
                       "shorter windows" + ("" if q is t else ", fewer sizes"))
        q.add_argument("--threads", metavar="N", default="2" if q is g else "1",
                       help="numba threads (default 1: the thesis's goals are single-thread; the "
                       "heightfield kernels are serial whatever N)" if q is t else
                       "numba threads for the grains solver (default 2)" if q is g else
                       "numba threads for the models; the engine is measured at 1 and at N (default 1)")
        q.add_argument("--repeats", metavar="K", default=None, help="timed runs a measurement (default 5, --quick 2)")
        q.add_argument("--scenario", metavar="NAME", default="bench",
                       help="the input, looped if shorter than needed (default bench; see `chahan scenarios`)")
        if q is not g:
            q.add_argument("--out", metavar="DIR", default=".", help="folder for the files (default: the current one)")
        add_config_options(q)
        q.set_defaults(func=run)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def parse_threads(text: str) -> int:
    import numba

    most = int(numba.config.NUMBA_NUM_THREADS)
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= most:
        raise UserError(f"--threads {text!r}: give an integer from 1 to {most} (numba's threads on this machine, "
                        f"NUMBA_NUM_THREADS)")
    return n


def parse_repeats(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise UserError(f"--repeats {text!r}: give an integer >= 1")
    return n


def out_folder(text: str) -> Path:
    """--out DIR: an existing folder that takes files, or a new one whose parent does (made here)."""
    from chahan.commands.outputs import output_folder

    p = output_folder(text, "--out")
    try:
        p.mkdir(exist_ok=True)
    except OSError as err:
        raise UserError(f"--out '{p}': cannot make the folder ({err.strerror})") from None
    return p


def command_line(args) -> str:
    parts = ["chahan", "bench", args.bench]
    if args.quick:
        parts.append("--quick")
    if getattr(args, "no_draw", False):
        parts.append("--no-draw")
    if getattr(args, "model", "proposed") != "proposed":
        parts += ["--model", args.model]
    if args.scenario != "bench":
        parts += ["--scenario", args.scenario]
    if args.threads_n != 1:
        parts += ["--threads", str(args.threads_n)]
    if args.repeats:
        parts += ["--repeats", str(args.repeats)]
    if args.config:
        parts += ["--config", args.config]
    for o in args.overrides:
        parts += ["--set", o]
    return " ".join(parts)


def run(args) -> int:
    import numba

    from chahan.bench import machine, output

    threads = parse_threads(args.threads)
    args.threads_n = threads
    repeats = parse_repeats(args.repeats)
    from chahan.traces import scenario

    scenario(args.scenario)  # an unknown name is a one-line error before any work
    if args.bench == "grains":
        return _grains(args, threads, repeats)
    out = out_folder(args.out)
    base = (args.config, dict(parse_override(text) for text in args.overrides))
    numba.set_num_threads(threads)
    progress = is_terminal()
    print(f"machine: {machine.summary_line(machine.describe(threads))}", flush=True)
    if args.bench == "table1":
        from dataclasses import replace

        from chahan.bench import table1

        plan = table1.Table1Plan.quick() if args.quick else table1.Table1Plan()
        plan = replace(plan, model=args.model, draw=not args.no_draw, scenario=args.scenario)
        if repeats:
            plan = replace(plan, repeats=repeats, draw_repeats=repeats)
        result = table1.run(plan, progress=progress, base=base)
        result = {"schema": result.pop("schema"), "command": command_line(args),
                  "machine": machine.describe(threads, result.pop("gl_renderer")), **result}
        print(output.table1_text(result))
        paths = output.write_table1(result, out)
    else:
        from dataclasses import replace

        from chahan.bench import scale

        engine_threads = tuple(sorted({1, threads}))
        plan = scale.ScalePlan.quick(engine_threads) if args.quick else scale.ScalePlan(engine_threads=engine_threads)
        plan = replace(plan, scenario=args.scenario)
        if repeats:
            plan = replace(plan, repeats=repeats, engine_repeats=repeats)
        result = scale.run(plan, progress=progress, base=base)
        result = {"schema": result.pop("schema"), "command": command_line(args),
                  "machine": machine.describe(threads), **result}
        print(output.scale_text(result))
        paths = output.write_scale(result, out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _grains(args, threads: int, repeats: int | None) -> int:
    import json
    from dataclasses import replace

    import numba

    from chahan.bench import grains, machine
    from chahan.commands.outputs import output_file

    out = output_file(args.json, "--json") if args.json else None
    base = (args.config, dict(parse_override(text) for text in args.overrides))
    grains.portion_config(base, 1.0)  # a bad --config or --set is one line before any work
    numba.set_num_threads(threads)
    plan = grains.GrainsPlan.quick() if args.quick else grains.GrainsPlan()
    plan = replace(plan, scenario=args.scenario, draw=not args.no_draw)
    if repeats:
        plan = replace(plan, repeats=repeats)
    print(f"machine: {machine.summary_line(machine.describe(threads))}", flush=True)
    result = grains.run(plan, progress=is_terminal(), base=base)
    result = {"schema": result.pop("schema"), "command": command_line(args),
              "machine": machine.describe(threads), **result}
    print(grains.text(result))
    if out is not None:
        out.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {out}")
    return 0
