"""Issue 21's soak, seed 24 (docs/soak.md): in a `snap` episode (a new pose every few steps) the
pan turned 113 deg in one step and a flying lump ended with a sphere 6.8 mm in its metal. The
flight moves the pan through the step in sub-steps sized so that nothing moves more than half a
radius against it in one, but the count was capped at 64: a turn that fast sweeps the metal
tens of m/s past a lump, the wall moved more than the 7.5 mm from a sphere to the metal's
mid-surface in one sub-step, and the push-out took the far side. Here a lump falls onto the
bottom near the rim while the pan flips over it in one step; the bottom, which sweeps up into
it, must carry it: every sphere a radius clear of the metal (the pan's exact signed distance,
chahan.grains.pan) and on the cooking side: above the bottom, below the rim, inside the wall."""

import math

import numpy as np
import pytest

from chahan import Control, Simulation, load_config
from chahan.grains.pan import distances
from chahan.hybrid.bodies import LUMP


def rotation_about_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def random_rotation(rng):
    """A rotation matrix drawn uniformly (a unit quaternion from four normal deviates)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def lump_falling_onto_the_bottom(sim, z, speed):
    """A two-sphere lump level a tenth of a millimetre above the bottom, across the radius at
    (0, z), falling at ``speed`` [m/s] (world frame = pan frame + origin: the pan level)."""
    s = sim.engine.bodies.state
    r = sim.particle_radius
    members = np.array([[r, r + 1e-4, z], [-r, r + 1e-4, z]]) + s.pan_origin
    columns = dict(flight_role=LUMP, flight_id=9999, flight_volume=0.0, flight_tag=0, flight_kind=-1,
                   flight_velocity=np.array([0.0, -speed, 0.0]), flight_landed=-1.0, flight_exit=(0.0, z),
                   flight_spilled=False, flight_particle_count=2, flight_radius=r, flight_size=0.0)
    s.flight.append(members=members, **columns)


@pytest.mark.parametrize("angle_deg, speed, z", [
    (90.0, 20.0, 0.105), (112.0, 20.0, 0.09), (150.0, 15.0, 0.105), (179.0, 10.0, 0.105), (179.0, 20.0, 0.05)])
def test_a_lump_under_a_pan_that_snaps_over_it_stays_on_the_cooking_side(angle_deg, speed, z):
    """The pan level, then posed ``angle_deg`` about x in one step (a pose with no angular
    velocity, as the soak's snaps set it), the +z side of the bottom sweeping up at 9 to 20 m/s
    into a lump falling onto it there at ``speed``: 29 to 32 m/s between them, ~8 mm a sub-step
    at 64. On main each of these went through the metal (the bottom, or the corner and wall)."""
    sim = Simulation(load_config(overrides={"grid.rings": 10, "proposed.toss": False}), model="proposed")
    sim.step(Control(orientation=np.eye(3), acceleration=np.zeros(3)))
    lump_falling_onto_the_bottom(sim, z, speed)
    sim.step(Control(orientation=rotation_about_x(-math.radians(angle_deg)), acceleration=np.zeros(3)))
    s = sim.engine.bodies.state
    f = s.flight
    assert 9999 in f.flight_id, "the lump must still fly (pressed to the bottom, not landed: it is not on the rice)"
    k = int(np.nonzero(f.flight_id == 9999)[0][0])
    start = f.member_start()
    pan = (f.flight_particles[start[k]:start[k + 1]] - s.pan_origin) @ s.pan_orientation
    r, radius = sim.particle_radius, sim.config.pan.radius
    d = distances(sim.pan_shape.params, np.ascontiguousarray(pan))
    assert d.min() >= r - 1e-6, f"a sphere {(r - d.min()) * 1e3:.2f} mm into the metal"
    assert pan[:, 1].min() >= r - 1e-6, f"through the bottom: a sphere at y = {pan[:, 1].min() * 1e3:.1f} mm"
    # carried by the bottom, not out of the pan: a lump that went through the bottom is swept round
    # the outside and can end over the pan's mouth (main: 142 mm up at 179 deg)
    assert pan[:, 1].max() <= sim.config.pan.wall_height, f"out of the pan: y = {pan[:, 1].max() * 1e3:.1f} mm"
    assert np.hypot(pan[:, 0], pan[:, 2]).max() <= radius - r + 1e-6, "through the wall"


def test_lumps_beside_the_metal_stay_out_of_it_whatever_turn_the_pan_makes_in_a_step():
    """Brute force over the flight alone (``kernels.fly`` on ``_pan_path``'s sub-steps): a
    two-sphere lump within 1 mm of the pan's metal, anywhere around it (inside, outside, under),
    moving at up to ~15 m/s, the pan turned between two random poses in one step; nothing lands
    (no counter). Every sphere must end a radius clear of the metal. On main (64 sub-steps at
    most) 2 of these 3000 trials (fixed seed) end in it, the deeper 6.91 mm (trial 2617); 0 of
    6000 now."""
    from chahan.hybrid import kernels as K
    from chahan.hybrid.stages import _pan_path

    sim = Simulation(load_config(overrides={"grid.rings": 10, "proposed.toss": False}), model="proposed")
    sim.step(Control(orientation=np.eye(3), acceleration=np.zeros(3)))
    s, p = sim.engine.bodies.state, sim.engine.bodies.params
    r, params = p.particle_radius, sim.pan_shape.params
    rng = np.random.default_rng(0)
    gravity = np.array([[0.0, -p.g, 0.0]])
    gone = np.empty(1, dtype=np.bool_)
    worst = 0.0
    for _ in range(3000):
        s.flight.remove(np.ones(s.flight.count, dtype=bool))
        before, after = random_rotation(rng), random_rotation(rng)
        while True:
            c = np.array([rng.uniform(-0.14, 0.14), rng.uniform(-0.02, 0.07), rng.uniform(-0.14, 0.14)])
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            pan = np.array([c + r * u, c - r * u])
            if r < distances(params, pan).min() < r + 1e-3:
                break
        v = rng.normal(size=3) * rng.uniform(0.0, 15.0)
        s.flight.append(members=pan @ before.T + s.pan_origin, flight_role=LUMP, flight_id=1, flight_volume=0.0,
                        flight_tag=0, flight_kind=-1, flight_velocity=v, flight_landed=-1.0, flight_exit=(0.0, 0.0),
                        flight_spilled=False, flight_particle_count=2, flight_radius=r, flight_size=0.0)
        s.previous_pan_orientation, s.pan_orientation = before, after
        s.previous_pan_velocity = s.pan_velocity = np.zeros(3)
        s.previous_pan_origin = s.pan_origin
        f = s.flight
        K.fly(f.flight_particles, f.member_start(), f.flight_velocity, f.flight_landed, np.zeros(1, dtype=bool),
              gravity, p.dt, f.flight_radius, (-1.0, p.landed_lifetime, -0.9), _pan_path(p, s, gravity), gone)
        end = (f.flight_particles - s.pan_origin) @ after
        worst = max(worst, r - float(distances(params, np.ascontiguousarray(end)).min()))
    assert worst <= 1e-6, f"a sphere {worst * 1e3:.2f} mm into the metal"
