"""How far the grains model's rice moves on a tilted pan: the centroid and the depth by sector.

    python tools/grains_flow.py                           # 25 and 35 deg, 150 cm^3, 2 s
    python tools/grains_flow.py --tilts 25 35 45 --stack-scales 0 200 1600

The pan is ramped to each tilt over 0.5 s (a snap would be a flick) and held; the figures are
read at ``--seconds`` from the start of the ramp. ``--stack-scales`` replaces the solver's shock
propagation k [1/m] (``GrainParams.stack_scale``) to show what it does to the flow; the depth by
sector is the mean depth of the rice outside 5 cm in 30-degree sectors, downhill (+x) first.
With ``--compare``, the conventional model on the same input beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from chahan import Control, Simulation, load_config
from chahan.metrics import sector_depths


def run(model: str, volume: float, tilt_deg: float, seconds: float, stack_scale: float | None) -> dict:
    sim = Simulation(load_config(overrides={"rice.volume": volume}), model)
    if stack_scale is not None and model == "grains":
        solver = sim.engine.solver
        solver.params = dataclasses.replace(solver.params, stack_scale=stack_scale)
    ramp = int(round(0.5 / sim.config.sim.dt))
    for k in range(int(round(seconds / sim.config.sim.dt))):
        sim.step(Control.from_tilt(math.radians(tilt_deg) * min(1.0, (k + 1) / ramp), 0.0))
    depth = sector_depths(sim.grid, sim.heights)
    return {"centroid_mm": [v * 1e3 for v in sim.centroid()], "downhill_mm": depth[0] * 1e3,
            "sides_mm": 0.5 * (depth[3] + depth[9]) * 1e3, "deepest_sector_deg": int(np.argmax(depth)) * 30}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--volume", type=float, default=1.5e-4, help="the portion [m^3] (default 1.5e-4)")
    p.add_argument("--tilts", type=float, nargs="+", default=[25.0, 35.0], help="[deg]")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--stack-scales", type=float, nargs="*", default=None, help="k [1/m] (default: the config's)")
    p.add_argument("--compare", action="store_true", help="the conventional model too")
    args = p.parse_args(argv)
    scales = args.stack_scales or [None]
    print(f"portion {args.volume * 1e6:.0f} cm3, {args.seconds:g} s from the start of a 0.5 s ramp")
    for tilt in args.tilts:
        cases = [("grains", k) for k in scales] + ([("conventional", None)] if args.compare else [])
        for model, k in cases:
            r = run(model, args.volume, tilt, args.seconds, k)
            label = model + ("" if k is None else f" k={k:g}/m")
            print(f"{tilt:5.1f} deg  {label:22s} centroid x {r['centroid_mm'][0]:6.1f} mm  depth downhill "
                  f"{r['downhill_mm']:5.2f} mm, sides {r['sides_mm']:5.2f} mm, deepest at {r['deepest_sector_deg']} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
