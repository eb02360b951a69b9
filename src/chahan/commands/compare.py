"""``chahan compare``: the three models on the same input, side by side (thesis 4.4, measured)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from chahan.commands.common import (add_config_options, add_ingredients_option, add_input_options, config_from_args,
                                    ingredients_setup, is_terminal, require_input)
from chahan.errors import UserError
from chahan.runner import simulate_report
from chahan.simulation import MODELS, Simulation
from chahan.traces import load_input


def register(sub) -> None:
    p = sub.add_parser("compare", help="run the three models on the same input and compare them",
                       description=__doc__)
    add_input_options(p)
    p.add_argument("--json", metavar="OUT", help="write the three reports and the table to this file")
    add_ingredients_option(p)
    add_config_options(p)
    p.set_defaults(func=run)


def compare(config, trace, seconds, input_desc, progress=False, setup=None) -> dict:
    """Reports of each model on the same input, and the comparison table's rows."""
    rows, reports = [], {}
    for model in MODELS:
        sim = Simulation(config, model=model)
        if setup is not None:
            setup(sim)
        report = simulate_report(sim, trace, seconds, input_desc, progress=progress)
        reports[model] = report
        lumps = [s.get("lumps", {}).get("in_pan", 0) for s in report["samples"]]
        totals = report["totals"]
        rows.append({
            "model": model,
            "warp_volume_cm3": totals["warp"]["volume"] * 1e6,
            "warp_max_step_cm3": totals["warp"]["max_step_volume"] * 1e6,
            "centroid_jump_max_mm": totals["warp"]["centroid_jump_max"] * 1e3,
            "spilled_cm3": totals["final_volumes"]["spilled"] * 1e6,
            "lumps_mean": float(np.mean(lumps)),
            "lumps_max": int(np.max(lumps)),
            "grid_to_lump": totals.get("lumps_created", 0),
            "lump_to_grid": totals.get("lumps_returned", 0),
            "volume_error_max": totals["volume_error_max"],
            "steps_per_s": report["timing"]["steps_per_s"],
        })
        if setup is not None and "ingredients" in totals:
            rows[-1]["ingredients_in_pan"] = sum(totals["ingredients"]["in_pan"].values())
            rows[-1]["ingredients_spilled"] = sum(totals["ingredients"]["spilled"].values())
    return {"rows": rows, "reports": reports}


def run(args) -> int:
    require_input(args)
    config = config_from_args(args)
    trace = load_input(args.scenario, args.trace)
    if args.json and not Path(args.json).parent.exists():
        raise UserError(f"--json '{args.json}': folder '{Path(args.json).parent}' does not exist")
    desc = {"scenario": args.scenario} if args.scenario else {"trace": args.trace}
    result = compare(config, trace, args.seconds, desc, progress=is_terminal(), setup=ingredients_setup(args))
    head = (f"{'model':15s} {'warp cm3':>9s} {'max/step':>9s} {'jump mm':>8s} {'spilled cm3':>11s} "
            f"{'lumps mean':>10s} {'max':>5s} {'grid>lump':>9s} {'lump>grid':>9s} {'steps/s':>9s}")
    print(head)
    for r in result["rows"]:
        print(f"{r['model']:15s} {r['warp_volume_cm3']:9.3f} {r['warp_max_step_cm3']:9.3f} "
              f"{r['centroid_jump_max_mm']:8.2f} {r['spilled_cm3']:11.2f} {r['lumps_mean']:10.1f} {r['lumps_max']:5d} "
              f"{r['grid_to_lump']:9d} {r['lump_to_grid']:9d} {r['steps_per_s']:9.0f}"
              + (f"   ingredients {r['ingredients_in_pan']} in the pan, {r['ingredients_spilled']} spilled"
                 if "ingredients_in_pan" in r else ""))
    print("warp: volume that appeared farther than metrics.warp_distance from all rice of the step before "
          "(summed, and the largest step); jump: largest one-step move of the displayed centroid")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
        print(f"report: {args.json}")
    return 0
