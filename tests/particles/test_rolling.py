"""Rolling resistance (Ai, Chen, Rotter & Ooi 2011, model C): a sphere on a plane.

A sphere on a plane of statics (r/16 apart, as in test_friction) with high sliding
friction rolls. With rolling resistance mu_r its contacts carry a moment of at most
mu_r R_r |F_n|, R_r = r/2, so about the contact point the slope's moment
m g sin(theta) r meets at most mu_r (r/2) m g cos(theta): the sphere holds for
tan(theta) <= mu_r / 2 and above it rolls at a = (5/7) g (sin - (mu_r/2) cos).
"""

import math

import numpy as np
import pytest

from chahan.particles import World

R = 0.005
RHO = 1000.0
K = 1000.0
G = 9.81
M = RHO * 4.0 / 3.0 * math.pi * R ** 3
SPACING = R / 16


def sphere_on_plane(mu_r, length=0.04):
    eta = 2.0 * 0.05 * math.sqrt(K * M)
    w = World(radius=R, k_n=K, k_s=K, eta=eta, mu_s=0.9, mu_k=0.8, density=RHO,
              gravity=(0.0, -G, 0.0), dt=1e-4, contact_capacity=32, mu_r=mu_r)
    xs = np.arange(-3 * R, length, SPACING)
    zs = np.arange(-2 * R, 2 * R + 1e-9, SPACING)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    w.add_static(np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1))
    b = w.add_body([[0.0, 0.0, 0.0]], [SPACING / 2, 2 * R - M * G / K, SPACING / 2])
    return w, b


def roll(mu_r, tan_theta):
    """Settle, tilt over 0.1 s, hold 0.2 s: (acceleration in the hold [m/s^2], how far
    the sphere moved in the hold [m])."""
    theta = math.atan(tan_theta)
    w, b = sphere_on_plane(mu_r)
    w.step(1000)
    for i in range(100):
        w.set_gravity((G * math.sin(theta * (i + 1) / 100), -G * math.cos(theta * (i + 1) / 100), 0))
        w.step(10)
    x0 = w.body_position(b)
    t, x = [], []
    for i in range(200):
        w.step(10)
        t.append((i + 1) * 10 * w.time_step)
        x.append(w.body_position(b)[0])
    assert w.contact_count() >= 1
    return 2.0 * np.polyfit(t, x, 2)[0], float(np.linalg.norm(w.body_position(b) - x0))


def test_sphere_holds_below_the_rolling_threshold():
    """mu_r = 0.4: tan(theta) = 0.15 < mu_r/2 = 0.2 holds; without mu_r it rolls."""
    _, moved = roll(0.4, 0.15)
    assert moved < 0.01 * R
    a, _ = roll(0.0, 0.15)
    a_an = 5.0 / 7.0 * G * math.sin(math.atan(0.15))
    assert abs(a - a_an) <= 0.05 * a_an, (a, a_an)


@pytest.mark.parametrize("tan_theta", [0.25, 0.35])
def test_sphere_rolls_above_the_threshold_at_the_analytic_rate(tan_theta):
    a, _ = roll(0.4, tan_theta)
    th = math.atan(tan_theta)
    a_an = 5.0 / 7.0 * G * (math.sin(th) - 0.2 * math.cos(th))
    assert abs(a - a_an) <= 0.05 * a_an, (a, a_an)
