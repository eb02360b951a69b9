"""Issue 21 point 7: what the impact springs cost. CPU seconds (``time.process_time``) of the
proposed model's steps on Table 1's settings (the ``bench`` scenario of ``chahan bench table1``:
2.4 s warm-up, then 1.2 s timed), the old contacts (``particles.impact_speed=0``: the soft spring
alone, main's before this) against the default, each a fresh Simulation, alternated run by run in
one process so that a shared machine's load falls on both alike; the ratio old/new of the summed
CPU time, and how many of the timed steps took an impact's sub-steps.

    python tools/impact_cost.py [--rings 10 20] [--reps 3] [--scenario bench]
"""
import argparse
import time

import chahan.hybrid.stages as stages
from chahan import Simulation
from chahan.bench.table1 import table1_config
from chahan.bench.workloads import scenario_controls

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--rings", type=int, nargs="+", default=[10, 20])
ap.add_argument("--reps", type=int, default=3)
ap.add_argument("--scenario", default="bench")
args = ap.parse_args()
CONFIGS = {"old": {"particles.impact_speed": 0.0}, "new": {}}
WARM, TIMED = 144, 72

ahead = stages.impact_ahead
fast = [0]


def counted(p, s, gravity):
    hit = ahead(p, s, gravity)
    fast[0] += hit
    return hit


stages.impact_ahead = counted
for rings in args.rings:
    controls = scenario_controls(args.scenario, table1_config(rings).sim.dt, WARM + TIMED)
    spent = {name: 0.0 for name in CONFIGS}
    fast_steps = {name: 0 for name in CONFIGS}
    for rep in range(args.reps + 1):  # the first round compiles and is not counted
        for name, over in CONFIGS.items():
            sim = Simulation(table1_config(rings, (None, over)), "proposed")
            for c in controls[:WARM]:
                sim.step(c)
            fast[0] = 0
            t = time.process_time()
            for c in controls[WARM:]:
                sim.step(c)
            if rep:
                spent[name] += time.process_time() - t
                fast_steps[name] += fast[0]
    p = Simulation(table1_config(rings), "proposed").engine.bodies.params
    print(f"n={rings} {args.scenario}: old {TIMED * args.reps / spent['old']:.0f} steps/CPU s, new "
          f"{TIMED * args.reps / spent['new']:.0f}: old/new {spent['old'] / spent['new']:.2f}x; impact steps "
          f"{fast_steps['new']} of {TIMED * args.reps} ({p.substeps} -> {p.impact_substeps} sub-steps), "
          f"k_n {p.k_n:.1f} + {p.k_impact:.1f} N/m above {p.impact_speed} m/s", flush=True)
