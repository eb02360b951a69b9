"""A rigid block on a plane of static particles: Coulomb stick and slide.

The plane is horizontal and gravity is tilted, which is the same thing. The
statics are r/16 apart so the plane is smooth at the scale of the overlap
(bumps of r/4096 under an overlap of about r/1000).
"""

import math

import numpy as np

from chahan.particles import World

R = 0.005
RHO = 1000.0
K = 1000.0
G = 9.81
M = RHO * 4.0 / 3.0 * math.pi * R ** 3
SPACING = R / 16


def block_on_plane(zeta, mu_s, mu_k, length):
    eta = 2.0 * zeta * math.sqrt(K * M)
    w = World(radius=R, k_n=K, k_s=K, eta=eta, mu_s=mu_s, mu_k=mu_k, density=RHO,
              gravity=(0.0, -G, 0.0), dt=1e-4, contact_capacity=32)
    xs = np.arange(-3 * R, length, SPACING)
    zs = np.arange(-3 * R, 3 * R + 1e-9, SPACING)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    w.add_static(np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1))
    # a 2 x 2 block, each sphere in a pocket of the statics
    offsets = np.array([[i * 2 * R, 0.0, k * 2 * R] for i in range(2) for k in range(2)])
    b = w.add_body(offsets, [SPACING / 2, 2 * R - M * G / K, -R + SPACING / 2])
    return w, b


def tilt(w, theta):
    w.set_gravity((G * math.sin(theta), -G * math.cos(theta), 0.0))


def test_block_sticks_below_mu_s():
    """tan(theta) = 0.45 lies between mu_k = 0.4 and mu_s = 0.5: only static friction
    holds it. The plane is tilted slowly (a sudden tilt overshoots the static
    load, as a real block would)."""
    theta = math.atan(0.45)
    w, b = block_on_plane(0.3, 0.5, 0.4, 0.03)
    w.step(1000)
    for i in range(300):  # tilt over 0.3 s
        tilt(w, theta * (i + 1) / 300)
        w.step(10)
    x0 = w.body_position(b)
    moved = 0.0
    for _ in range(100):  # hold 1 s
        w.step(100)
        moved = max(moved, float(np.linalg.norm(w.body_position(b) - x0)))
    assert moved < 0.01 * R
    assert w.contact_count() >= 4


def slide(theta):
    """A block (mu_s 0.5, mu_k 0.4) on the plane tilted by ``theta`` for 0.3 s: (its
    acceleration fitted after 0.05 s, g (sin theta - mu_k cos theta), the world)."""
    w, b = block_on_plane(0.05, 0.5, 0.4, 0.1)
    tilt(w, theta)
    t, x = [], []
    for i in range(300):
        w.step(10)
        t.append((i + 1) * 10 * w.time_step)
        x.append(w.body_position(b)[0])
    t, x = np.array(t), np.array(x)
    late = t > 0.05
    return 2.0 * np.polyfit(t[late], x[late], 2)[0], G * (math.sin(theta) - 0.4 * math.cos(theta)), w


def test_block_slides_above_mu_s():
    """tan(theta) = 0.6 > mu_s: a = g (sin theta - mu_k cos theta) within 5%."""
    a, a_an, w = slide(math.atan(0.6))
    assert abs(a - a_an) <= 0.05 * a_an, (a, a_an)
    assert w.contact_count() >= 4  # still on the plane


def two_blocks_on_plane(world_friction, low, high, length=0.05):
    """Two 2 x 2 blocks side by side (8r apart in z) on one plane, each with its own
    friction; zeta = 0.05 (a sliding sphere's normal dashpot drags on the statics' bumps
    at higher damping)."""
    eta = 2.0 * 0.05 * math.sqrt(K * M)
    w = World(radius=R, k_n=K, k_s=K, eta=eta, mu_s=world_friction[0], mu_k=world_friction[1],
              density=RHO, gravity=(0.0, -G, 0.0), dt=1e-4, contact_capacity=32)
    xs = np.arange(-3 * R, length, SPACING)
    zs = np.arange(-3 * R, 13 * R + 1e-9, SPACING)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    w.add_static(np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1))
    offsets = np.array([[i * 2 * R, 0.0, k * 2 * R] for i in range(2) for k in range(2)])
    y = 2 * R - M * G / K
    a = w.add_body(offsets, [SPACING / 2, y, -R + SPACING / 2], friction=low)
    b = w.add_body(offsets, [SPACING / 2, y, 7 * R + SPACING / 2], friction=high)
    return w, a, b


def slide_and_stick(world_friction, low, high, tan_theta):
    """Tilt slowly (0.1 s) to ``tan_theta``, then hold 0.2 s. Returns the sliding
    block's acceleration in the hold [m/s^2] and how far the other one moved [m]."""
    theta = math.atan(tan_theta)
    w, a, b = two_blocks_on_plane(world_friction, low, high)
    w.step(1000)
    for i in range(100):
        tilt(w, theta * (i + 1) / 100)
        w.step(10)
    xb = w.body_position(b)
    t, x, moved = [], [], 0.0
    for i in range(200):
        w.step(10)
        t.append((i + 1) * 10 * w.time_step)
        x.append(w.body_position(a)[0])
        moved = max(moved, float(np.linalg.norm(w.body_position(b) - xb)))
    accel = 2.0 * np.polyfit(np.array(t), np.array(x), 2)[0]
    assert w.contact_count() >= 8
    return accel, moved


def test_low_friction_block_slides_where_high_friction_block_sticks():
    """tan(theta) = 0.45 on a world of mu_s = 0.8: the block of its own mu_s = 0.3,
    mu_k = 0.25 slides at g (sin - mu_k cos), the one of mu_s = 0.6 sticks."""
    accel, moved = slide_and_stick((0.8, 0.7), (0.3, 0.25), (0.6, 0.5), 0.45)
    theta = math.atan(0.45)
    a_an = G * (math.sin(theta) - 0.25 * math.cos(theta))
    assert abs(accel - a_an) <= 0.05 * a_an, (accel, a_an)
    assert moved < 0.01 * R


def test_body_static_contacts_take_the_smaller_friction():
    """A body of mu_s = 1.0 on statics of a world of mu_s = 0.3, mu_k = 0.25 slides at
    the world's mu_k; a body of the world's own friction beside it slides too."""
    accel, moved = slide_and_stick((0.3, 0.25), (1.0, 0.9), None, 0.45)
    theta = math.atan(0.45)
    a_an = G * (math.sin(theta) - 0.25 * math.cos(theta))
    assert abs(accel - a_an) <= 0.05 * a_an, (accel, a_an)
    assert moved > 2 * R
