"""Issue 21 point 7: the proposed model's contacts hold rice that meets them fast, by default.

A contact that begins closing faster than particles.impact_trigger is an impact: its normal spring
is k_n + k_impact while it closes and the soft k_n from its deepest on (particles/contacts.py). In
the model's own World (its springs, damping and an impact step's sub-steps, no gravity), a body
meeting a still particle head on is, until its deepest, the damped linear spring x'' + 2 zeta w x' +
w^2 x = 0, x(0) = 0, x'(0) = v, w = sqrt(k / m_eff), zeta = eta / (2 sqrt(k m_eff)), k = k_n +
k_impact, whose deepest overlap is (v / w) exp(-zeta / sqrt(1 - zeta^2) atan(sqrt(1 - zeta^2) /
zeta)), worked out by hand (and v sqrt(m_eff / k) undamped). On main (k_n alone) a sphere passes
through a still particle from 3 m/s at n = 10 (2 m/s at n = 20), and a lump landing at 1.4 m/s sinks
1.0-1.4 r into it; the impact spring holds them, and contacts that begin slowly are main's to the bit.
"""

import math

import numpy as np
import pytest

from chahan import Simulation, load_config
from chahan.hybrid import kernels as K
from chahan.particles import World


def model_world(rings, substeps=None, **overrides):
    sim = Simulation(load_config(overrides={"grid.rings": rings, **overrides}), model="proposed")
    p = sim.engine.bodies.params
    pc = p.particles
    world = World(radius=p.particle_radius, k_n=p.k_n, k_s=p.k_s, eta=p.eta, mu_s=pc.mu_static, mu_k=pc.mu_kinetic,
                  density=sim.config.rice.density, gravity=(0.0, 0.0, 0.0), dt=p.dt / (substeps or p.impact_substeps),
                  skin=0.0, impact_speed=p.impact_speed, k_impact=p.k_impact)
    return world, p, sim.config


def deepest_overlap(world, p, offsets, speed, steps=40):
    """A body of spheres at ``offsets`` (k, 3) moving down at ``speed`` [m/s] onto a still particle at
    the origin, its lowest sphere starting 0.1 mm above contact: (deepest overlap [m], whether a
    sphere's centre passed below the still one's)."""
    r = p.particle_radius
    world.add_static(np.array([[0.0, 0.0, 0.0]]))
    lowest = offsets[:, 1].min()
    world.add_body(offsets, (0.0, 2.0 * r + 1e-4 - lowest, 0.0), velocity=(0.0, -speed, 0.0))
    deepest, through = 0.0, False
    for _ in range(steps * p.substeps):
        world.step(1)
        y = world.particle_positions()[:, 1].min()
        deepest = max(deepest, 2.0 * r - y)
        through |= y < 0.0
    return deepest, through


def damped_peak(speed, k, m_eff, eta):
    w = math.sqrt(k / m_eff)
    zeta = eta / (2.0 * math.sqrt(k * m_eff))
    s = math.sqrt(1.0 - zeta * zeta)
    return speed / w * math.exp(-zeta / s * math.atan(s / zeta))


def end_on(p):
    return p.lump_offsets[:, [1, 0, 2]]  # the lump's axis vertical: it lands end on


@pytest.mark.parametrize("rings", [10, 20])
@pytest.mark.parametrize("body,speed", [("sphere", 1.2), ("sphere", 1.4), ("sphere", 3.0), ("lump", 1.4), ("lump", 3.0)])
def test_an_impact_is_the_damped_stiff_spring_until_its_deepest(rings, body, speed):
    """At 10 times an impact step's sub-steps the law itself, within 1 % of the hand-worked peak; at
    the model's own, within 6 %."""
    for fine, tolerance in ((10, 0.01), (1, 0.06)):
        world, p, config = model_world(rings)
        if fine > 1:
            world, p, config = model_world(rings, substeps=fine * p.impact_substeps)
        offsets = np.zeros((1, 3)) if body == "sphere" else end_on(p)
        deepest, through = deepest_overlap(world, p, offsets, speed, steps=40 // fine + 1)
        mass = len(offsets) * world.params.particle_mass
        assert not through
        assert deepest == pytest.approx(damped_peak(speed, p.k_n + p.k_impact, mass, p.eta), rel=tolerance)


@pytest.mark.parametrize("rings", [10, 20])
def test_nothing_passes_through_at_3_m_s_and_a_lump_landing_at_1_4_m_s_sinks_under_half_a_radius(rings):
    world, p, config = model_world(rings)
    r = p.particle_radius
    deepest, through = deepest_overlap(world, p, np.zeros((1, 3)), 3.0)
    assert not through and deepest < r  # main: through at 3 m/s
    world, p, config = model_world(rings)
    deepest, through = deepest_overlap(world, p, end_on(p), 1.4)
    assert not through and deepest < 0.5 * r  # main: 1.57 r (n = 10), through (n = 20)
    world, p, config = model_world(rings)
    deepest, through = deepest_overlap(world, p, end_on(p), 3.0)
    # the rule: a whole lump end on at particles.impact_speed within particles.impact_overlap radii, undamped
    mass = len(end_on(p)) * world.params.particle_mass
    assert not through
    assert deepest <= 3.0 * math.sqrt(mass / (p.k_n + p.k_impact)) <= config.particles.impact_overlap * r * (1 + 1e-12)


def test_a_contact_that_begins_slowly_is_the_soft_spring_to_the_bit():
    """Below the trigger, and in a step taken at the resting sub-steps (where impacts do not latch),
    a run is bitwise the one without impacts: resting and rolling rice is main's."""
    world, p, config = model_world(10)

    def run(substeps, k_impact, speed):
        w = World(radius=p.particle_radius, k_n=p.k_n, k_s=p.k_s, eta=p.eta, mu_s=0.5, mu_k=0.4,
                  density=config.rice.density, gravity=(0.0, -9.81, 0.0), dt=p.dt / substeps, skin=0.0,
                  impact_speed=p.impact_speed, k_impact=k_impact)
        deepest_overlap(w, p, end_on(p), speed)
        return w.particle_positions(), w.particle_velocities()

    slow = 0.95 * p.impact_speed
    for on, off in ((run(p.impact_substeps, p.k_impact, slow), run(p.impact_substeps, 0.0, slow)),
                    (run(p.substeps, p.k_impact, 1.4), run(p.substeps, 0.0, 1.4))):
        assert np.array_equal(on[0], off[0]) and np.array_equal(on[1], off[1])
    fast_on, fast_off = run(p.impact_substeps, p.k_impact, 1.4), run(p.impact_substeps, 0.0, 1.4)
    assert not np.array_equal(fast_on[0], fast_off[0])  # the check can fail: an impact does differ


def test_the_impact_look_ahead_sees_a_fast_approach_and_not_a_slow_one():
    """kernels.impact_ahead against the motion worked out by hand: a sphere 10 mm above a still
    particle at 3 m/s reaches it in 3.3 ms, within a 1/60 s step; at the trigger less a little it
    does not count; moving away it does not either; and the answer is the same with the roles of
    the bodies swapped."""
    r, dt, trigger = 0.006, 1.0 / 60.0, 0.8
    position = np.array([[0.0, 2 * r + 0.01, 0.0], [0.05, 0.0, 0.0]])
    body = np.array([0, 1])
    statics = np.array([[0.0, 0.0, 0.0]])
    still = np.zeros((1, 3))
    active = np.array([True])

    def ahead(velocity, kick=0.0):
        return K.impact_ahead(position, np.array(velocity, dtype=float), body, 2, statics, still, active, 1, r, dt,
                              trigger, kick)

    assert ahead([[0.0, -3.0, 0.0], [0.0, 0.0, 0.0]])
    assert not ahead([[0.0, -0.79, 0.0], [0.0, 0.0, 0.0]])
    assert ahead([[0.0, -0.79, 0.0], [0.0, 0.0, 0.0]], kick=0.02)  # gravity's |g| dt may add the rest
    assert not ahead([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    # two bodies closing at 2 x 1 m/s, 4 cm apart: they touch after 14 ms, within the step; apart, not
    position[:] = [[0.0, 0.5, 0.0], [0.04, 0.5, 0.0]]
    assert ahead([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert not ahead([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    position[:] = position[::-1]
    assert ahead([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])


def test_set_time_step_refuses_an_unstable_step():
    world, p, config = model_world(10)
    with pytest.raises(ValueError, match="unstable"):
        world.set_time_step(10.0 * p.dt / p.substeps)
