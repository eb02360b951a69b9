"""Issue 21's 10^6-step soak (docs/soak.md, seed 27): rice tossed together lands together, and it
heaps at its angle of repose, not as a column. Flying lumps do not meet one another, so a portion
thrown off a tilted pan came down on one 7 x 3 cm patch: 84 lumps, 234 cm^3, deposited in one
step as a column 295 mm high, past the 218 mm the pile may reach (the wall plus the heap a 35 deg
slope makes across the pan), and the conventional stage's collapse, bounded to an avalanche's
speed, took five steps to bring it down."""

import math

import numpy as np

from chahan import Control, Simulation, load_config
from chahan.hybrid.bodies import LUMP

LUMPS, EACH = 40, 5e-6  # 200 cm^3 of the 300 in flight, all over the pan's centre


def test_a_portion_landing_on_one_spot_heaps_at_the_angle_of_repose():
    config = load_config(overrides={"grid.rings": 10, "proposed.toss": False})
    sim = Simulation(config, model="proposed")
    level = Control(orientation=np.eye(3), acceleration=np.zeros(3))
    sim.step(level)
    s, p = sim.engine.bodies.state, sim.engine.bodies.params
    areas, r = sim.grid.areas, p.particle_radius
    # take the lumps' rice out of the pan's grids, as the toss does (the ledger stays exact)
    left = s.base.target_volume - LUMPS * EACH
    for heights in (s.base.heights, s.composite):
        heights *= left / float(heights @ areas)
    s.base.target_volume = left
    top = float(s.composite[0])
    offsets = r * np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    for k in range(LUMPS):
        members = np.array([0.0, top + r, 0.0]) + offsets + s.pan_origin
        s.flight.append(members=members, flight_role=LUMP, flight_id=5000 + k, flight_volume=EACH, flight_tag=0,
                        flight_kind=-1, flight_velocity=np.array([0.0, -0.5, 0.0]), flight_landed=-1.0,
                        flight_exit=(0.0, 0.0), flight_spilled=False, flight_particle_count=2, flight_radius=r,
                        flight_size=0.0)
    v = sim.volumes()
    assert abs(v["base"] + v["in_flight"] - v["initial"]) < 1e-15
    sim.step(level)
    assert s.flight.count == 0, "every lump lands"
    v = sim.volumes()
    assert abs(v["base"] - v["initial"]) <= 1e-12 * v["initial"]
    assert abs(v["display"] - v["initial"]) <= 1e-12 * v["initial"]
    # a cone of 200 cm^3 at 35 deg, H = (3 V tan^2 / pi)^(1/3) = 45 mm, on the 2.2 mm left spread
    # over the pan; one grid spacing (12 mm) at 35 deg for the heightfield's corners. Deposited as
    # it fell (before): 207 mm over the 18 mm conversion radius.
    tan = math.tan(math.radians(config.conventional.repose_angle_deg))
    cone = (3.0 * LUMPS * EACH * tan**2 / math.pi) ** (1.0 / 3.0)
    bound = cone + left / float(areas.sum()) + sim.grid.spacing * tan
    for name, h in (("base", sim.base_heights), ("display", sim.heights)):
        assert float(h.max()) <= bound, f"{name}: {h.max() * 1e3:.1f} mm, a heap may stand {bound * 1e3:.1f} mm"
