"""Spheres of more than one radius (issue 21 point 8): contacts at r_i + r_j, mass and inertia
per sphere, the dt rule from the lightest sphere; against the linear spring's analytic collision
and the brute-force reference."""

import math

import numpy as np
import pytest

from chahan.particles import World, reference
from chahan.particles.world import safe_dt


def _pair_world(k_n=2000.0, dt=2e-6, eta=0.0):
    return World(radius=0.004, k_n=k_n, k_s=0.0, eta=eta, mu_s=0.0, mu_k=0.0, density=1000.0,
                 gravity=(0.0, 0.0, 0.0), dt=dt, parallel=False, skin=0.0)


@pytest.mark.parametrize("scaled", [False, True])
def test_unequal_spheres_collide_as_the_linear_spring(scaled):
    """A 4 mm sphere meets a 1.5 mm one head on at v = 0.8 m/s, no damping: they touch at
    d = r_1 + r_2, the largest overlap is v sqrt(m_eff / k) (m_eff = m_1 m_2/(m_1 + m_2)), the
    contact lasts pi sqrt(m_eff / k), they part at v (e = 1), and momentum is kept. k = k_n, or
    with the small one's contacts scaled by s (``contact_scale``) 2 s/(s + 1) k_n."""
    k_n, v = 2000.0, 0.8
    w = _pair_world(k_n)
    r1, r2 = 0.004, 0.0015
    gap = 0.0005
    s = (r2 / r1) ** 3 if scaled else None
    a = w.add_body([[0.0, 0.0, 0.0]], (0.0, 0.0, 0.0), velocity=(v, 0.0, 0.0))
    b = w.add_body([[0.0, 0.0, 0.0]], (r1 + r2 + gap, 0.0, 0.0), radii=[r2], contact_scale=s)
    if scaled:
        k_n = k_n * 2.0 * s / (s + 1.0)
    m1, m2 = w.body_mass(a), w.body_mass(b)
    assert m1 == pytest.approx(1000.0 * 4.0 / 3.0 * math.pi * r1 ** 3, rel=1e-12, abs=0.0)
    assert m2 == pytest.approx(1000.0 * 4.0 / 3.0 * math.pi * r2 ** 3, rel=1e-12, abs=0.0)
    m_eff = m1 * m2 / (m1 + m2)
    p0 = w.body_momentum(a) + w.body_momentum(b)
    dt = w.time_step
    first = None
    overlap = 0.0
    steps = int(2.0 * (gap / v + math.pi * math.sqrt(m_eff / k_n)) / dt)
    for k in range(steps):
        d = w.body_position(b)[0] - w.body_position(a)[0]  # what this step's contacts see
        w.step(1)
        if w.contact_count() and first is None:
            first = (k, d)
        if w.contact_count():
            last = k
        overlap = max(overlap, r1 + r2 - d)
    # contact begins at r_1 + r_2 (within one step's travel)
    assert first is not None and r1 + r2 - v * dt <= first[1] <= r1 + r2
    assert overlap == pytest.approx(v * math.sqrt(m_eff / k_n), rel=2e-3)
    assert (last - first[0] + 1) * dt == pytest.approx(math.pi * math.sqrt(m_eff / k_n), rel=3e-3)
    p1 = w.body_momentum(a) + w.body_momentum(b)
    assert np.abs(p1 - p0).max() <= 1e-12 * m1 * v  # the two sums rounded apart over the steps
    rel = w.body_velocity(b)[0] - w.body_velocity(a)[0]
    assert rel == pytest.approx(v, rel=2e-3)
    # as equal spheres of the world's radius would not: they are still apart at r1 + r2 + gap/2
    assert r1 + r2 < 2.0 * r1


def test_off_centre_contact_turns_each_sphere_about_its_own_lever():
    """A small sphere grazing a big one: the contact point lies r_i/(r_i + r_j) of the way from
    i to j, so the tangential force's torque about each centre is r_i and r_j times it."""
    w = World(radius=0.004, k_n=2000.0, k_s=1500.0, eta=0.0, mu_s=10.0, mu_k=10.0,
              density=1000.0, gravity=(0.0, 0.0, 0.0), dt=2e-6, parallel=False, skin=0.0)
    r1, r2 = 0.004, 0.001
    w.add_body([[0.0, 0.0, 0.0]], (0.0, 0.0, 0.0))
    w.add_body([[0.0, 0.0, 0.0]], (r1 + r2 - 1e-4, 0.0, 0.0), velocity=(0.0, 0.05, 0.0), radii=[r2])
    d = w.body_position(1)[0] - w.body_position(0)[0]  # along x: torque_z = lever_x F_y
    w.step(1)
    f, t = w.particle_forces()
    assert abs(f[0, 1]) > 0.0
    lever_1 = t[0, 2] / f[0, 1]
    lever_2 = t[1, 2] / f[1, 1]
    assert lever_1 == pytest.approx(d * r1 / (r1 + r2), rel=1e-9, abs=0.0)
    assert lever_2 == pytest.approx(-d * r2 / (r1 + r2), rel=1e-9, abs=0.0)
    assert np.abs(f[0] + f[1]).max() <= 1e-15 * np.abs(f).max()


def test_mass_centre_and_inertia_per_sphere():
    """A 3 mm and a 1 mm sphere 6 mm apart: the centre of mass and the inertia by hand."""
    w = _pair_world()
    r = np.array([0.003, 0.001])
    off = np.array([[0.0, 0.0, 0.0], [0.006, 0.0, 0.0]])
    b = w.add_body(off, (0.0, 0.0, 0.0), radii=r)
    m = 1000.0 * 4.0 / 3.0 * math.pi * r ** 3
    x = (m @ off[:, 0]) / m.sum()
    assert w.body_position(b)[0] == pytest.approx(x, rel=1e-12, abs=0.0)
    assert w.body_mass(b) == pytest.approx(m.sum(), rel=1e-12, abs=0.0)
    own = 0.4 * float(np.sum(m * r ** 2))
    arm = float(np.sum(m * (off[:, 0] - x) ** 2))
    np.testing.assert_allclose(np.diag(w.body_inertia(b)), [own, own + arm, own + arm], rtol=1e-12)
    # the spheres land where they were put
    np.testing.assert_allclose(w.body_particles(b), off, atol=1e-15)


def test_dt_rule_from_the_lightest_sphere():
    """Small spheres need a shorter step: add_body refuses them at the world's, set_time_step
    takes the step safe_dt gives for them, and refuses a longer one while they are there."""
    w = World(radius=0.005, k_n=2000.0, k_s=1500.0, eta=0.05, mu_s=0.5, mu_k=0.4, density=1000.0,
              dt=5e-5, parallel=False)
    small = 1000.0 * 4.0 / 3.0 * math.pi * 0.0015 ** 3
    with pytest.raises(ValueError, match="unstable"):
        w.add_body([[0.0, 0.0, 0.0]], (0.0, 0.0, 0.0), radii=[0.0015])
    with pytest.raises(ValueError, match="radii"):
        w.add_body([[0.0, 0.0, 0.0]], (0.0, 0.0, 0.0), radii=[0.006])
    limit = safe_dt(small, 2000.0, 1500.0, 0.05)
    w.set_time_step(limit)
    w.add_body([[0.0, 0.0, 0.0]], (0.0, 0.0, 0.0), radii=[0.0015])
    assert w.lightest_sphere_mass() == pytest.approx(small, rel=1e-12, abs=0.0)
    with pytest.raises(ValueError, match="unstable"):
        w.set_time_step(1.01 * limit)


@pytest.mark.parametrize("seed", [3, 4])
def test_mixed_radii_match_reference(seed):
    """A random tangle of bodies of 1-4 spheres of radii 0.4 r to r (and statics of r), a third
    with their contacts scaled (0.3-1), with friction and rolling resistance: forces, torques,
    shear springs, rolling moments and
    sliding flags of the grid step against the brute-force reference, over several steps."""
    rng = np.random.default_rng(seed)
    radius = 0.005
    w = World(radius=radius, k_n=2000.0, k_s=1500.0, eta=0.05, mu_s=0.5, mu_k=0.3,
              density=1000.0, gravity=(0.3, -9.81, 0.2), dt=1e-5, contact_capacity=24,
              parallel=False, mu_r=0.3, skin=0.0)
    for b in range(70):
        k = int(rng.integers(1, 5))
        w.add_body(rng.normal(size=(k, 3)) * radius, rng.uniform(0, 0.05, 3),
                   velocity=rng.normal(size=3) * 0.3, angular_velocity=rng.normal(size=3) * 20.0,
                   orientation=rng.normal(size=4), radii=rng.uniform(0.4, 1.0, k) * radius,
                   contact_scale=None if b % 3 else float(rng.uniform(0.3, 1.0)))
    w.add_static(rng.uniform(0, 0.05, (80, 3)), velocities=rng.normal(size=(80, 3)) * 0.1)
    assert len(np.unique(w.state.particle_radius[: w.particle_count])) == w.particle_count
    checked = 0
    for _ in range(6):
        f_ref, t_ref, shear_ref, slide_ref, contact_ref, roll_ref = reference.world_contact_forces(w)
        w.step(1)
        f, t = w.particle_forces()
        assert np.abs(f - f_ref).max() <= 1e-10 * np.abs(f_ref).max()
        assert np.abs(t - t_ref).max() <= 1e-10 * np.abs(t_ref).max()
        shear, sliding, roll = reference.dense_history(w)
        assert np.array_equal(sliding, slide_ref)
        assert np.abs(shear - shear_ref).max() <= 1e-10 * np.abs(shear_ref).max()
        assert np.abs(roll - roll_ref).max() <= 1e-10 * np.abs(roll_ref).max()
        checked += int(contact_ref.sum())
    assert checked > 200
    # with equal radii the contact test is at 2r: pairs between r_i + r_j and 2r do not touch
    X = w.particle_positions()
    d = np.linalg.norm(X[:, None] - X[None], axis=2)
    rr = w.state.particle_radius[: w.particle_count]
    between = (d > rr[:, None] + rr[None, :]) & (d < 2.0 * radius)
    assert between.sum() > 0
