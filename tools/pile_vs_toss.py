"""The grains model's pile at 25 deg and its toss under GrainParams variants (docs/grains.md,
*The pile at 25 deg against the toss*).

    python tools/pile_vs_toss.py pile '{}'                        # the strict xfail's scenario
    python tools/pile_vs_toss.py toss '{"rest_speed": 0.02}'      # test_grain_toss.py's _toss
    python tools/pile_vs_toss.py toss '{"stack_scale": 0, "iterations": 32}'

The JSON names GrainParams fields to replace (``dataclasses.replace`` on what
``GrainParams.from_config`` gives). ``pile``: 150 cm^3 ramped to 25 deg over 30 steps and held
90, then the centroid x, the deepest 30-degree sector, and whether the pile test's three
assertions hold. ``toss``: 60 cm^3 (``--volume`` to change), the ``toss.*`` defaults, 20
tosses: the proportion tossed (mean of the full cycles), the least full cycle, the flight
height, the turn, and the fraction spilled (landed off the pan). One line of figures and the
CPU time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from chahan.grains import solver as grain_solver

_from_config = grain_solver.GrainParams.from_config.__func__


def _patch(variant: dict) -> None:
    def from_config(cls, config, grain_count=None):
        return dataclasses.replace(_from_config(cls, config, grain_count), **variant)
    grain_solver.GrainParams.from_config = classmethod(from_config)


def pile(tilt_deg: float = 25.0, volume: float = 1.5e-4) -> dict:
    from chahan import Control, Simulation
    from chahan.config import load_config
    from chahan.metrics import sector_depths

    sim = Simulation(load_config(overrides={"rice.volume": volume}), model="grains")
    n = sim.counts()["grains"]
    beta = math.radians(tilt_deg)
    for k in range(120):
        sim.step(Control.from_tilt(beta * min(1.0, (k + 1) / 30), 0.0))
    d = sector_depths(sim.grid, sim.heights)
    in_pan = sim.counts()["grains_in_pan"]
    return {"centroid_mm": round(sim.centroid()[0] * 1e3, 1), "deepest_deg": int(np.argmax(d)) * 30,
            "downhill_mm": round(float(d[0]) * 1e3, 2), "sides_mm": round(float(max(d[3], d[9])) * 1e3, 2),
            "in_pan": round(in_pan / n, 4),
            "test_passes": bool(np.argmax(d) == 0 and d[0] > 1.5 * max(d[3], d[9]) and in_pan >= 0.99 * n)}


def toss(volume: float = 6e-5) -> dict:
    from chahan import Simulation
    from chahan.config import load_config
    from chahan.toss import TossMotion
    from chahan.tossing import TossMeter
    from chahan.traces import scenario

    config = load_config(overrides={"rice.volume": volume})
    sim = Simulation(config, model="grains")
    meter = TossMeter(sim, TossMotion(config))
    for control in scenario("toss", config).controls(config.sim.dt):
        sim.step(control)
        meter.update()
    r = meter.result()
    per = r["proportion_tossed_per_cycle"]
    return {"tossed": round(r["proportion_tossed"], 3), "least_cycle": round(min(per[1:]), 3),
            "height_m": round(r["flight_height"], 4), "turn_deg": round(r["angular_displacement"], 1),
            "spilled": round(r["spilled_fraction"], 4), "landed": sim.counts()["grains_landed"],
            "grains": sim.counts()["grains"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=["pile", "toss"])
    p.add_argument("variant", nargs="?", default="{}", help="GrainParams fields, JSON")
    p.add_argument("--volume", type=float, default=None, help="the portion [m^3]")
    args = p.parse_args(argv)
    variant = json.loads(args.variant)
    _patch(variant)
    t0 = time.process_time()
    kw = {} if args.volume is None else {"volume": args.volume}
    out = pile(**kw) if args.what == "pile" else toss(**kw)
    print(args.what, variant, out, f"cpu {time.process_time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
