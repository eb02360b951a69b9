"""Issue 21 point 2: a lump rests on the rice it was cut from, never buried in it.

After a reversal the scan line (41) through G lies on the new uphill side, where (47) switches the
surface particles off; before the fix the lumps cut there fell through the rice to the pan bottom
(tilt-reverse at n = 10: 34.9 mm, 5.8 r, under the surface). The surface is the composite grid C
(40), linearly interpolated on the mesh triangle under the lump's lowest sphere. A sphere resting
in the hollow of three surface particles (spacing 2r, tops on C) lies 0.37 r into the surface, and
the contact springs add their overlap: with the soft ones (a lump carried into the pile at the
bulk's 0.3-0.5 m/s overlaps it by 0.3-0.5 r; the default, whose impacts stiffen only contacts that
begin faster than 0.8 m/s, docs/model.md, and particles.impact_speed = 0) the bound is 1.5 r.
"""

import numpy as np
import pytest

from chahan import Simulation, load_config
from chahan.hybrid.state import LUMP
from chahan.traces import scenario


def surface_under(grid, heights, x, z):
    """``heights`` at the plan point (x, z), linear on the mesh triangle holding it (brute force)."""
    tri = grid.triangles
    a, b, c = (grid.positions[tri[:, k]] for k in range(3))
    v0, v1, q = b - a, c - a, np.array([x, z]) - a
    den = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    u = (q[:, 0] * v1[:, 1] - q[:, 1] * v1[:, 0]) / den
    w = (v0[:, 0] * q[:, 1] - v0[:, 1] * q[:, 0]) / den
    inside = np.nonzero((u >= -1e-12) & (w >= -1e-12) & (u + w <= 1 + 1e-12))[0]
    if len(inside) == 0:  # beyond the inscribed polygon, by the wall: the nearest vertex's
        return float(heights[np.argmin(np.hypot(*(grid.positions - [x, z]).T))])
    t = inside[0]
    h = heights[tri[t]]
    return float((1 - u[t] - w[t]) * h[0] + u[t] * h[1] + w[t] * h[2])


@pytest.mark.parametrize("overrides,bound", [
    ({}, 1.5),
    ({"particles.impact_speed": 0.0}, 1.5),
])
def test_no_lump_sinks_under_the_rice_over_tilt_reverse(overrides, bound):
    sim = Simulation(load_config(overrides={"grid.rings": 10, **overrides}), model="proposed")
    s, r = sim.engine.bodies.state, sim.engine.bodies.params.particle_radius
    deepest, seen = 0.0, 0
    for c in scenario("tilt-reverse").controls(sim.config.sim.dt):
        sim.step(c)
        if s.lumps.count == 0:
            continue
        for members in s.particles_by_body(LUMP):
            low = members[np.argmin(members[:, 1])]
            deepest = max(deepest, surface_under(s.grid, s.composite, low[0], low[2]) - (low[1] - r))
            seen += 1
    assert seen > 300  # lumps were cut, after the reversal too
    assert deepest <= bound * r, f"a lump lay {deepest * 1e3:.1f} mm ({deepest / r:.2f} r) under the rice surface"
