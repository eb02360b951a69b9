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


def test_block_slides_above_mu_s():
    """tan(theta) = 0.6 > mu_s: a = g (sin theta - mu_k cos theta) within 5%."""
    theta = math.atan(0.6)
    w, b = block_on_plane(0.05, 0.5, 0.4, 0.1)
    tilt(w, theta)
    t, x = [], []
    for i in range(300):
        w.step(10)
        t.append((i + 1) * 10 * w.time_step)
        x.append(w.body_position(b)[0])
    t, x = np.array(t), np.array(x)
    late = t > 0.05
    a = 2.0 * np.polyfit(t[late], x[late], 2)[0]
    a_an = G * (math.sin(theta) - 0.4 * math.cos(theta))
    assert abs(a - a_an) <= 0.05 * a_an, (a, a_an)
    assert w.contact_count() >= 4  # still on the plane


if __name__ == "__main__":
    theta = math.atan(0.6)
    w, b = block_on_plane(0.05, 0.5, 0.4, 0.1)
    tilt(w, theta)
    ts, xs = [], []
    for i in range(300):
        w.step(10)
        ts.append((i + 1) * 1e-3)
        xs.append(w.body_position(b)[0])
    ts, xs = np.array(ts), np.array(xs)
    a = 2 * np.polyfit(ts[ts > 0.05], xs[ts > 0.05], 2)[0]
    a_an = G * (math.sin(theta) - 0.4 * math.cos(theta))
    print(f"slide: a={a:.5f} m/s^2, analytic {a_an:.5f}, error {100 * (a / a_an - 1):+.2f}%")
