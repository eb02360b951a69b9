"""Free rigid bodies: conservation of L and kinetic energy; the Dzhanibekov effect; symmetric
tops solved in closed form."""

import math

import numpy as np
import pytest

from chahan.particles import World, integrate

R = 0.005


def free_world(dt=1e-3):
    # soft springs only so the dt rule accepts a large step; nothing touches here
    return World(radius=R, k_n=1.0, k_s=0.0, eta=0.0, mu_s=0.0, mu_k=0.0, density=1000.0,
                 gravity=(0.0, 0.0, 0.0), dt=dt)


# principal moments I_x < I_y < I_z: spheres at (+-4r, 0, 0), (0, +-2r, 0) and the centre
SHAPE = np.array([[4, 0, 0], [-4, 0, 0], [0, 2, 0], [0, -2, 0], [0, 0, 0]], float) * R


def body_frame_omega(w, b):
    return w.body_rotation(b).T @ w.body_angular_velocity(b)


def test_inertia_is_eq27_plus_sphere_terms():
    w = free_world()
    b = w.add_body(SHAPE, [0, 0, 0])
    m = w.body_mass(b) / 5
    I = w.body_inertia(b)
    own = 5 * 0.4 * m * R ** 2
    assert np.allclose(np.diag(I), [2 * m * (2 * R) ** 2 + own, 2 * m * (4 * R) ** 2 + own,
                                    2 * m * ((4 * R) ** 2 + (2 * R) ** 2) + own], rtol=1e-12)
    assert I[0, 1] == I[0, 2] == I[1, 2] == 0.0


def test_free_spin_conserves_L_and_energy():
    w = free_world()
    rng = np.random.default_rng(1)
    b = w.add_body(SHAPE + rng.normal(size=SHAPE.shape) * 0.3 * R, [0, 0, 0],
                   angular_velocity=(3.0, -7.0, 5.0), orientation=rng.normal(size=4))
    L0 = w.body_angular_momentum(b)
    E0 = w.kinetic_energy()
    L_err = E_err = 0.0
    for _ in range(100):
        w.step(100)
        L_err = max(L_err, np.linalg.norm(w.body_angular_momentum(b) - L0) / np.linalg.norm(L0))
        E_err = max(E_err, abs(w.kinetic_energy() - E0) / E0)
    assert L_err <= 1e-9
    assert E_err <= 1e-6
    assert abs(np.linalg.norm(w.body_orientation(b)) - 1.0) < 1e-14


@pytest.mark.parametrize("axis, flips", [(1, True), (0, False), (2, False)])
def test_dzhanibekov(axis, flips):
    """Spun about the intermediate axis (y) with a 1e-3 perturbation, the body turns
    over; about the smallest (x) or largest (z) axis it keeps spinning the same way."""
    w = free_world()
    omega = np.full(3, 1e-3 * 10.0)
    omega[axis] = 10.0
    b = w.add_body(SHAPE, [0, 0, 0], angular_velocity=omega)
    lowest = 1.0
    for _ in range(100):
        w.step(100)  # 10 s in all
        lowest = min(lowest, body_frame_omega(w, b)[axis] / 10.0)
    if flips:
        assert lowest < -0.9
    else:
        assert lowest > 0.9


def test_single_sphere_fast_path_spins_and_falls_exactly():
    """One-sphere bodies skip the rotation of offsets and the midpoint iteration:
    L and omega stay put, the orientation turns by 2 atan(|omega| dt / 2) per step
    about omega, and the fall is symplectic Euler's x_n = x_0 + g dt^2 n(n+1)/2."""
    w = World(radius=R, k_n=1.0, k_s=0.0, eta=0.0, mu_s=0.0, mu_k=0.0, density=1000.0,
              gravity=(0.0, -9.81, 0.0), dt=1e-3)
    omega = np.array([3.0, -7.0, 5.0])
    b = w.add_body([[0.0, 0.0, 0.0]], [0, 0, 0], angular_velocity=omega)
    L0 = w.body_angular_momentum(b)
    n = 1000
    w.step(n)
    assert np.array_equal(w.body_angular_momentum(b), L0)
    assert np.allclose(w.body_angular_velocity(b), omega, rtol=1e-14)
    angle = n * 2.0 * math.atan(np.linalg.norm(omega) * 1e-3 / 2.0)
    axis = omega / np.linalg.norm(omega)
    q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
    assert np.abs(w.body_orientation(b) - q).max() < 1e-11
    assert w.body_position(b)[1] == pytest.approx(-9.81 * 1e-6 * n * (n + 1) / 2, rel=1e-12, abs=0.0)
    assert np.array_equal(w.particle_positions()[0], w.body_position(b))


def _midpoint_reference(a, Ii, dt):
    """The implicit midpoint step of the body-frame angular momentum, L' = L - dt w_m x L_m,
    by fixed-point sweeps run to convergence (numpy): the equation the engine solves."""
    e = a.copy()
    for _ in range(200):
        m = 0.5 * (a + e)
        new = a - dt * np.cross(Ii @ m, m)
        if np.array_equal(new, e):
            break
        e = new
    return e


@pytest.mark.parametrize("cells", [
    [[-1, 0, 0], [0, 0, 0], [1, 0, 0]],                       # a row along x (a lump of 3)
    [[0, -1, 0], [0, 1, 0]],                                  # along y
    [[0, 0, -1], [0, 0, 1]],                                  # along z
    [[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1]],             # flat 2 x 2 (diced carrot)
    [[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)],  # cube (diced egg)
])
def test_symmetric_tops_rotate_as_the_midpoint_equation_says(cells):
    """Rows of spheres, flat 2 x 2s and cubes are symmetric tops: the engine solves their
    midpoint step in closed form; the body-frame L must follow the fixed-point solution."""
    dt = 1e-3
    w = free_world(dt)
    b = w.add_body(np.array(cells, float) * 2 * R, [0, 0, 0], angular_velocity=(9.0, -14.0, 6.0),
                   orientation=(0.9, 0.1, -0.3, 0.2))
    Ii = w.state.body_inertia_inv[0]
    assert integrate._symmetric_axis(Ii) >= 0, "taken as a symmetric top"
    a = a0 = w.body_rotation(b).T @ w.body_angular_momentum(b)
    worst = 0.0
    for _ in range(300):
        w.step(1)
        a = _midpoint_reference(a, Ii, dt)
        got = w.body_rotation(b).T @ w.body_angular_momentum(b)
        worst = max(worst, np.linalg.norm(got - a) / np.linalg.norm(a))
    assert worst < 1e-12
    # L turns in the body frame (precession), except a cube's (isotropic: it stays)
    turned = math.acos(min(1.0, a @ a0 / (np.linalg.norm(a) * np.linalg.norm(a0))))
    assert turned > 0.1 if len(cells) < 8 else turned < 1e-7


def test_an_asymmetric_body_is_not_taken_for_a_top():
    w = free_world()
    w.add_body(SHAPE, [0, 0, 0])
    assert integrate._symmetric_axis(w.state.body_inertia_inv[0]) == -1
