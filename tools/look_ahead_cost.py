"""cost21: the impact look-ahead (``hybrid.kernels.impact_ahead``) before and after its per-axis
reject, and how often it fires and is needed. The proposed model on Table 1's settings (the
``bench`` scenario: 2.4 s warm-up, then 1.2 s timed), 1 thread:

1. every timed step's look-ahead state is kept, and main's kernel (0713bf6, copied here) and
   this one are timed on them alternately, CPU seconds (``time.process_time``), with whether they
   answer alike in every state;
2. whole runs, each a fresh Simulation, main's kernel against this one alternated in one
   process: steps per CPU second and the ratio, and whether the bodies end bitwise alike;
3. of the timed steps whose look-ahead fires: how many latch an impact (so needed it; the step
   re-run a sub-step at a time, reading the contacts' impact flags), how many fire only by the
   gravity kick |g| dt (no pair closing faster than the trigger without it), and the earliest
   time a firing pair may meet (the gap over the relative speed plus the kick), as a share of dt.

    python tools/look_ahead_cost.py [--rings 10 20] [--reps 3]
"""
import argparse
import math
import os
import time

import numpy as np
from numba import njit

import chahan.hybrid.stages as stages
from chahan import Simulation
from chahan.bench.table1 import table1_config
from chahan.bench.workloads import scenario_controls
from chahan.hybrid import kernels as K
from chahan.particles.contacts import IMPACT
from chahan.particles.world import World

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--rings", type=int, nargs="+", default=[10, 20])
ap.add_argument("--reps", type=int, default=3)
args = ap.parse_args()
WARM, TIMED = 144, 72


@njit
def main_impact_ahead(particle_position, particle_velocity, particle_body, particle_count, static_position,
                      static_velocity, static_active, static_count, radius, horizon, trigger, kick):
    """main's kernels.impact_ahead (0713bf6), to the letter."""
    vb = 0.0
    for i in range(particle_count):
        vb = max(vb, math.sqrt(particle_velocity[i, 0] ** 2 + particle_velocity[i, 1] ** 2
                               + particle_velocity[i, 2] ** 2))
    vs = 0.0
    for j in range(static_count):
        if static_active[j]:
            vs = max(vs, math.sqrt(static_velocity[j, 0] ** 2 + static_velocity[j, 1] ** 2
                                   + static_velocity[j, 2] ** 2))
    reach = 2.0 * radius
    for i in range(particle_count):
        xi, vi = particle_position[i], particle_velocity[i]
        speed = math.sqrt(vi[0] ** 2 + vi[1] ** 2 + vi[2] ** 2)
        if speed + max(vb, vs) + kick <= trigger:
            continue
        if speed + vs + kick > trigger:
            for j in range(static_count):
                if static_active[j] and K._closing(xi, vi, static_position[j], static_velocity[j], reach, horizon,
                                                   trigger, kick):
                    return True
        for j in range(particle_count):
            if particle_body[j] != particle_body[i] and K._closing(xi, vi, particle_position[j],
                                                                   particle_velocity[j], reach, horizon, trigger,
                                                                   kick):
                return True
    return False


ORIGINAL = stages.impact_ahead
WORLD_STEP = World.step


def kept():
    """A stages.impact_ahead that keeps its arguments at each call, and their list."""
    out = []
    ahead = ORIGINAL

    def keep(p, s, gravity):
        st = s.world.state
        out.append((st.particle_position.copy(), st.particle_velocity.copy(), st.particle_body.copy(),
                    st.particle_count, st.static_position.copy(), st.static_velocity.copy(),
                    st.static_active.copy(), st.static_count, p.particle_radius, p.dt, p.impact_speed,
                    float(np.linalg.norm(gravity)) * p.dt))
        return ahead(p, s, gravity)
    return keep, out


def firing(a):
    """(fires by the kick only, earliest meeting / dt) of a firing state, by numpy over all pairs."""
    x, v, body, P, sx, sv, sa, S, r, dt, trigger, kick = a
    x, v, body = x[:P], v[:P], body[:P]
    sx, sv = sx[:S][sa[:S]], sv[:S][sa[:S]]
    reach, first, plain = 2.0 * r, math.inf, False
    for X, V, bodies in ((sx, sv, False), (x, v, True)):
        d = X[None, :, :] - x[:, None, :]
        u = v[:, None, :] - V[None, :, :]
        dn, un = np.linalg.norm(d, axis=2), np.linalg.norm(u, axis=2)
        near = (dn - reach <= (un + kick) * dt) & (dn > 0.0)
        if bodies:
            near &= body[:, None] != body[None, :]
        closing = np.einsum("ijk,ijk->ij", u, d) / np.maximum(dn, 1e-300)
        fire = near & (closing + kick > trigger)
        plain |= bool((fire & (closing > trigger)).any())
        if fire.any():
            first = min(first, float((np.maximum(0.0, dn - reach) / (un + kick))[fire].min()))
    return not plain, first / dt


latched = [0, False]  # steps that latched an impact; whether this step's look-ahead fired


def fired_ahead(p, s, gravity):
    latched[1] = ORIGINAL(p, s, gravity)
    return latched[1]


def step_by_one(self, substeps=1):
    """World.step a sub-step at a time where the look-ahead fired, reading the impact flags."""
    if not latched[1]:
        return WORLD_STEP(self, substeps)
    found = False
    for _ in range(substeps):
        WORLD_STEP(self, 1)
        st = self.state
        count, flags = st.hist_count[st.current], st.hist_sliding[st.current]
        found |= any(bool((flags[p, :count[p]] & IMPACT).any()) for p in range(st.particle_count))
    latched[0] += found
    latched[1] = False


for rings in args.rings:
    config = table1_config(rings)
    controls = scenario_controls("bench", config.sim.dt, WARM + TIMED)
    # 1. the kernels alone, on the timed steps' states
    keep, states = kept()
    stages.impact_ahead = keep
    sim = Simulation(config, "proposed")
    for c in controls[:WARM]:
        sim.step(c)
    del states[:]
    for c in controls[WARM:]:
        sim.step(c)
    stages.impact_ahead = ORIGINAL
    kernels = {"main": main_impact_ahead, "new": K.impact_ahead}
    alike = all(bool(main_impact_ahead(*a)) == bool(K.impact_ahead(*a)) for a in states)
    spent = dict.fromkeys(kernels, 0.0)
    for rep in range(20):
        for name, fn in kernels.items():
            t = time.process_time()
            for a in states:
                fn(*a)
            spent[name] += time.process_time() - t
    calls = 20 * len(states)
    print(f"n={rings} (load {os.getloadavg()[0]:.1f}): the look-ahead alone over {len(states)} calls: main "
          f"{1e6 * spent['main'] / calls:.1f} us a call, new {1e6 * spent['new'] / calls:.1f} us "
          f"({spent['main'] / spent['new']:.2f}x); alike in every state: {alike}", flush=True)
    # 3. how often it fires, why, and whether the step then latched an impact
    fired = [a for a in states if K.impact_ahead(*a)]
    kinds = [firing(a) for a in fired]
    shares = np.array([f for _, f in kinds])
    stages.impact_ahead, World.step = fired_ahead, step_by_one
    latched[0] = 0
    sim = Simulation(config, "proposed")
    for k, c in enumerate(controls):
        if k == WARM:
            latched[0] = 0
        sim.step(c)
    stages.impact_ahead, World.step = ORIGINAL, WORLD_STEP
    print(f"  fired in {len(fired)} of {len(states)} calls ({TIMED} timed steps), latched an impact in "
          f"{latched[0]}; by the kick only: {sum(k for k, _ in kinds)}; earliest meeting / dt: median "
          f"{np.median(shares):.2f}, 10/90 % {np.percentile(shares, 10):.2f} / {np.percentile(shares, 90):.2f}, "
          f"0 in {int((shares == 0).sum())}", flush=True)
    # 2. whole runs, main's kernel against this one
    spent = dict.fromkeys(kernels, 0.0)
    ends = {}
    for rep in range(args.reps + 1):  # the first round is not counted
        for name, fn in kernels.items():
            K.impact_ahead = fn
            sim = Simulation(config, "proposed")
            for c in controls[:WARM]:
                sim.step(c)
            t = time.process_time()
            for c in controls[WARM:]:
                sim.step(c)
            if rep:
                spent[name] += time.process_time() - t
            ends[name] = sim.engine.bodies.state.world.particle_positions()
    K.impact_ahead = kernels["new"]
    same = ends["main"].shape == ends["new"].shape and np.array_equal(ends["main"], ends["new"])
    steps = TIMED * args.reps
    print(f"  whole runs (load {os.getloadavg()[0]:.1f}): main {steps / spent['main']:.0f} steps/CPU s, new "
          f"{steps / spent['new']:.0f}: main/new {spent['main'] / spent['new']:.3f}x; bodies bitwise alike: {same}",
          flush=True)
