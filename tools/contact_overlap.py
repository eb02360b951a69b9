"""Issue 21 point 7: how deep a sphere, and a whole lump end on, sinks into a still surface particle at
landing speeds, in the proposed model's own World (its k_n, damping and sub-steps; gravity on), at
n = 10 and 20, beside the two-slope spring's undamped overlap (the damping takes a little off), at the
sub-steps of a step with something fast in it (``--soft``: at the resting sub-steps). The default is the
two-slope spring; ``--set particles.impact_speed=0`` the linear spring alone (main's before issue 21 point 7;
docs/model.md, "Contacts that hold flying rice").

    python tools/contact_overlap.py [--soft] [--set KEY=VALUE ...]
"""
import argparse
import math

import numpy as np

import chahan
from chahan.particles import World

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--set", action="append", default=[], help="KEY=VALUE config overrides")
ap.add_argument("--soft", action="store_true", help="at the resting sub-steps, not an impact step's")
args = ap.parse_args()
extra = dict(chahan.config.parse_override(s) for s in args.set)


def undamped(mass, speed, k_n, trigger, k_impact):
    """The spring's deepest overlap [m] for a body of ``mass`` meeting a still particle: the
    impact's k_n + k_impact above the trigger speed, else k_n."""
    return speed * math.sqrt(mass / (k_n + (k_impact if speed > trigger else 0.0)))


for rings in (10, 20):
    sim = chahan.Simulation(chahan.load_config(overrides={**extra, "grid.rings": rings}), model="proposed")
    p = sim.engine.bodies.params
    pc = p.particles
    r = p.particle_radius
    substeps = p.substeps if args.soft else p.impact_substeps
    for name, offsets in (("sphere", np.zeros((1, 3))), ("lump", p.lump_offsets[:, [1, 0, 2]])):
        for speed in (1.0, 1.4, 2.0, 3.0):
            w = World(radius=r, k_n=p.k_n, k_s=p.k_s, eta=p.eta, mu_s=pc.mu_static, mu_k=pc.mu_kinetic,
                      density=sim.config.rice.density, gravity=(0.0, -9.81, 0.0), dt=p.dt / substeps, skin=0.0,
                      impact_speed=p.impact_speed, k_impact=p.k_impact)
            w.add_static(np.array([[0.0, 0.0, 0.0]]))
            w.add_body(offsets, (0.0, 2.0 * r + 0.0001 - offsets[:, 1].min(), 0.0), velocity=(0.0, -speed, 0.0))
            deepest, through = 0.0, False
            for _ in range(60 * substeps):
                w.step(1)
                y = w.particle_positions()[:, 1].min()
                deepest = max(deepest, 2.0 * r - y)
                through |= y < 0.0
            spring = undamped(len(offsets) * w.params.particle_mass, speed, p.k_n, p.impact_speed, p.k_impact)
            print(f"n={rings} r={r*1e3:.1f} mm k_n={p.k_n:.1f} + {p.k_impact:.1f} N/m above {p.impact_speed} m/s, "
                  f"substeps/step={substeps} {name:6s}: {speed} m/s -> "
                  f"overlap {deepest/r:.2f} r (undamped spring {spring/r:.2f} r)" + ("  (passed through)" if through else ""))
