"""``chahan compare``: the models on the same input, side by side (thesis 4.4, measured): the
thesis's three and the grains model, every grain (skipped, and said so, with ingredients: it has none yet)."""

from __future__ import annotations

import contextlib

from chahan.commands.common import (add_config_options, add_ingredients_option, add_input_options, config_from_args,
                                    ingredients_setup, is_terminal, require_input)
from chahan.commands.outputs import output_file
from chahan.errors import UserError
from chahan.runner import JsonObjectStream, ReportStream, StopSignals, report_head, simulate_report
from chahan.simulation import MODELS, Simulation
from chahan.traces import load_input


def register(sub) -> None:
    p = sub.add_parser("compare", help="run the four models on the same input and compare them",
                       description=__doc__)
    add_input_options(p)
    p.add_argument("--json", metavar="OUT", help="write the reports and the table to this file")
    add_ingredients_option(p)
    add_config_options(p)
    p.set_defaults(func=run)


class _LumpCount:
    """A sample sink that counts the lumps in the pan (mean, max) and hands each sample on."""

    def __init__(self, inner):
        self.inner, self.total, self.most, self.count = inner, 0, 0, 0

    def append(self, item) -> None:
        n = item.get("lumps", {}).get("in_pan", 0)
        self.total, self.most, self.count = self.total + n, max(self.most, n), self.count + 1
        self.inner.append(item)

    @property
    def last(self):
        return self.inner.last


def compare(config, trace, seconds, input_desc, progress=False, setup=None, out=None, stop=None) -> dict:
    """Rows of the comparison table for each model on the same input; with ``out`` (a
    :class:`JsonObjectStream`) each model's report is written into it as it runs, and only
    the rows are returned ("reports" is then empty). ``stop`` (:class:`StopSignals`) ends the
    run early: the models done so far, and the one interrupted, are reported."""
    rows, reports = [], {}
    seconds = trace.duration if seconds is None else seconds
    streams = out.object("reports") if out is not None else None
    for model in MODELS:
        if stop is not None and stop.requested:
            break
        sim = Simulation(config, model=model)
        if setup is not None:
            try:
                setup(sim)
            except UserError as err:
                if model != "grains":
                    raise
                rows.append({"model": model, "skipped": str(err)})
                continue
        if streams is not None:
            with ReportStream(streams.object(model), report_head(sim, input_desc, seconds)) as stream:
                lumps = _LumpCount(stream.samples)
                report = simulate_report(sim, trace, seconds, input_desc, progress=progress, samples=lumps, stop=stop)
                stream.finish(report)
        else:
            lumps = _LumpCount([])
            report = simulate_report(sim, trace, seconds, input_desc, progress=progress, samples=lumps, stop=stop)
            report["samples"] = lumps.inner
            reports[model] = report
        totals = report["totals"]
        rows.append({
            "model": model,
            "warp_volume_cm3": totals["warp"]["volume"] * 1e6,
            "warp_max_step_cm3": totals["warp"]["max_step_volume"] * 1e6,
            "centroid_jump_max_mm": totals["warp"]["centroid_jump_max"] * 1e3,
            "spilled_cm3": totals["final_volumes"]["spilled"] * 1e6,
            "lumps_mean": lumps.total / lumps.count,
            "lumps_max": lumps.most,
            "grid_to_lump": totals.get("lumps_created", 0),
            "lump_to_grid": totals.get("lumps_returned", 0),
            "volume_error_max": totals["volume_error_max"],
            "steps_per_s": report["timing"]["steps_per_s"],
        })
        if report["interrupted"]:
            rows[-1]["interrupted"] = True
        if setup is not None and "ingredients" in totals:
            rows[-1]["ingredients_in_pan"] = sum(totals["ingredients"]["in_pan"].values())
            rows[-1]["ingredients_spilled"] = sum(totals["ingredients"]["spilled"].values())
    if streams is not None:
        streams.close()
    return {"rows": rows, "reports": reports}


def run(args) -> int:
    require_input(args)
    config = config_from_args(args)
    trace = load_input(args.scenario, args.trace)
    out_json = output_file(args.json, "--json") if args.json else None
    desc = {"scenario": args.scenario} if args.scenario else {"trace": args.trace}
    with StopSignals() as stop, contextlib.ExitStack() as files:
        out = None
        if out_json is not None:
            out = JsonObjectStream(files.enter_context(out_json.open("w")))
            files.callback(out.close)
        result = compare(config, trace, args.seconds, desc, progress=is_terminal(), setup=ingredients_setup(args),
                         out=out, stop=stop)
        if out is not None:
            out.put("rows", result["rows"])
            out.put("interrupted", stop.requested)
    head = (f"{'model':15s} {'warp cm3':>9s} {'max/step':>9s} {'jump mm':>8s} {'spilled cm3':>11s} "
            f"{'lumps mean':>10s} {'max':>5s} {'grid>lump':>9s} {'lump>grid':>9s} {'steps/s':>9s}")
    print(head)
    for r in result["rows"]:
        if "skipped" in r:
            print(f"{r['model']:15s} skipped: {r['skipped']}")
            continue
        print(f"{r['model']:15s} {r['warp_volume_cm3']:9.3f} {r['warp_max_step_cm3']:9.3f} "
              f"{r['centroid_jump_max_mm']:8.2f} {r['spilled_cm3']:11.2f} {r['lumps_mean']:10.1f} {r['lumps_max']:5d} "
              f"{r['grid_to_lump']:9d} {r['lump_to_grid']:9d} {r['steps_per_s'] or 0:9.0f}"
              + (f"   ingredients {r['ingredients_in_pan']} in the pan, {r['ingredients_spilled']} spilled"
                 if "ingredients_in_pan" in r else "") + ("   (interrupted)" if r.get("interrupted") else ""))
    print("warp: volume that appeared farther than metrics.warp_distance from all rice of the step before "
          "(summed, and the largest step); jump: largest one-step move of the displayed centroid")
    if out_json is not None:
        print(f"report: {out_json}")
    return stop.exit_status if stop.requested else 0
