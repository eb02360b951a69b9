"""Issue 21's 10^6-step soak (docs/soak.md, seed 21): no flying lump ever has a sphere inside the
pan's 3 mm metal. A lump thrown at rest beside the wall while the pan is shaken at 8 g falls
12 mm against the pan in one step; the flight's sub-steps were sized from its speed at the step's
start (zero), so it crossed the wall's mid-surface in one sub-step and the push-out put it out on
the far side, straddling the metal. Checked against the pan's exact distance (chahan.grains.pan)."""

import math

import numpy as np
import pytest

from chahan import Control, Simulation, load_config
from chahan.grains.pan import distances
from chahan.hybrid.bodies import LUMP

G = 9.81


def throw_beside_the_wall(sim, direction_deg, height, gap):
    """A two-sphere lump at rest in the air, level at ``height`` [m] up, its centre on +x and its
    axis ``direction_deg`` from the radius, its outer sphere ``gap`` [m] clear of a radius from
    the wall's inner face (world frame = pan frame + origin: the pan level at rest)."""
    s, p = sim.engine.bodies.state, sim.engine.bodies.params
    r, radius = p.particle_radius, sim.config.pan.radius
    a = math.radians(direction_deg)
    offsets = r * np.array([[math.cos(a), 0.0, math.sin(a)], [-math.cos(a), 0.0, -math.sin(a)]])
    # the outer sphere's radius |c + o| = R - r - gap, c = (x, height, 0)
    x = -offsets[0, 0] + math.sqrt((radius - r - gap) ** 2 - offsets[0, 2] ** 2)
    members = np.array([x, height, 0.0]) + offsets + s.pan_origin
    columns = dict(flight_role=LUMP, flight_id=9999, flight_volume=0.0, flight_tag=0, flight_kind=-1,
                   flight_velocity=np.zeros(3), flight_landed=-1.0, flight_exit=(x, 0.0), flight_spilled=False,
                   flight_particle_count=2, flight_radius=r, flight_size=0.0)  # the last two: a lump's, where held
    s.flight.append(members=members, **{k: v for k, v in columns.items() if k in s.flight._columns})
    return s.flight.count - 1


@pytest.mark.parametrize("direction_deg", [0.0, 40.0, 90.0])
@pytest.mark.parametrize("shake_g", [4.0, 8.0])
def test_a_lump_thrown_beside_the_wall_under_a_hard_shake_stays_out_of_the_metal(direction_deg, shake_g):
    """The pan level, shaken toward -x at ``shake_g``: a free lump feels g - a, (shake_g g, -g, 0)
    in the pan's frame, so it falls onto the wall at the step's 1/2 a dt^2 (6 and 12 mm at 4 and
    8 g, dt = 1/60 s), against 3 mm of metal. Every sphere must end a radius clear of it (the
    exact signed distance), the lump inside the pan (its centre's radius below the wall's inner
    face) and pressed to it. On main all six crossed the wall: 3 to 7 mm into the metal."""
    sim = Simulation(load_config(overrides={"grid.rings": 10, "proposed.toss": False}), model="proposed")
    level = Control(orientation=np.eye(3), acceleration=np.zeros(3))
    sim.step(level)
    k = throw_beside_the_wall(sim, direction_deg, 0.036, 1e-4)
    f = sim.engine.bodies.state.flight
    shake = Control(orientation=np.eye(3), acceleration=np.array([-shake_g * G, 0.0, 0.0]))
    params, r, radius = sim.pan_shape.params, sim.particle_radius, sim.config.pan.radius
    for step in range(3):
        sim.step(shake)
        start = f.member_start()
        assert f.count > k and f.flight_id[k] == 9999, "the lump must still fly (pressed to the wall)"
        pan = f.flight_particles[start[k]:start[k + 1]] - sim.engine.bodies.state.pan_origin
        d = distances(params, np.ascontiguousarray(pan))
        assert d.min() >= r - 1e-6, f"step {step}: a sphere {(r - d.min()) * 1e3:.2f} mm into the metal"
        c = pan.mean(axis=0)
        assert math.hypot(c[0], c[2]) < radius, "the lump went through the wall"
        # pressed to the wall: its outer sphere a radius from the inner face (the push-out's 1e-9)
        assert np.hypot(pan[:, 0], pan[:, 2]).max() == pytest.approx(radius - r, abs=1e-6)
