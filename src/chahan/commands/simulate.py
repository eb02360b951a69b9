"""``chahan simulate``: run a model headless on a scenario or trace and report what happened."""

from __future__ import annotations

import json
from pathlib import Path

from chahan.commands.common import (add_config_options, add_ingredients_option, add_input_options, add_model_option,
                                    ingredients_setup, is_terminal, model_and_config, require_input)
from chahan.errors import UserError
from chahan.runner import simulate_report
from chahan.simulation import Simulation
from chahan.traces import load_input


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run a model headless and write a JSON report", description=__doc__)
    add_model_option(p, default="conventional", from_trace=True)
    add_input_options(p)
    p.add_argument("--json", metavar="OUT", help="write the report (schema chahan.simulate/1) to this file")
    p.add_argument("--save-state", metavar="FILE.npz", help="write the final state (heights, lumps, config)")
    add_ingredients_option(p)
    add_config_options(p)
    p.set_defaults(func=run)


def _writable(path: str, what: str) -> Path:
    p = Path(path)
    if p.parent and not p.parent.exists():
        raise UserError(f"{what} '{p}': folder '{p.parent}' does not exist")
    return p


def run(args) -> int:
    require_input(args)
    trace = load_input(args.scenario, args.trace)
    model, config = model_and_config(args, trace)
    out_json = _writable(args.json, "--json") if args.json else None
    out_state = _writable(args.save_state, "--save-state") if args.save_state else None
    setup = ingredients_setup(args)
    sim = Simulation(config, model=model)
    if setup is not None:
        setup(sim)
    desc = {"scenario": args.scenario} if args.scenario else {"trace": args.trace}
    desc["kind"] = trace.kind
    report = simulate_report(sim, trace, args.seconds, desc, progress=is_terminal())
    totals, timing = report["totals"], report["timing"]
    v = totals["final_volumes"]
    print(f"{model}: {totals['steps']} steps ({totals['simulated_seconds']:.2f} s simulated) "
          f"at {timing['steps_per_s']:.0f} steps/s")
    print(f"  volume in pan {v['base'] * 1e6:.2f} cm^3, spilled {v['spilled'] * 1e6:.2f} cm^3, "
          f"largest volume error {totals['volume_error_max']:.1e} (relative)")
    print(f"  noise condition held on {totals['noise_condition_steps']} steps; "
          f"final centroid ({report['samples'][-1]['centroid'][0]:+.4f}, {report['samples'][-1]['centroid'][1]:+.4f}) m")
    for line in sim.summary_lines():
        print("  " + line)
    if out_json is not None:
        out_json.write_text(json.dumps(report, indent=1))
        print(f"  report: {out_json}")
    if out_state is not None:
        sim.save_state(out_state)
        print(f"  state: {out_state}")
    return 0
