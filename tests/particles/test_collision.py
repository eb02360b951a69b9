"""Head-on collision of two equal frictionless spheres vs the linear spring-dashpot.

The normal force -(k_n delta + eta d(delta)/dt) is not clipped at zero (the dashpot
may pull for the last instants of a contact), which is exactly the linear
oscillator m_eff x'' = -k x - eta x', m_eff = m/2, whose contact lasts half a
damped period and whose restitution is e = exp(-pi zeta / sqrt(1 - zeta^2)).
"""

import math

import numpy as np
import pytest

from chahan.particles import World

R = 0.005
RHO = 1000.0
K_N = 2000.0


def collide(zeta, steps_per_contact=2000, v0=0.1):
    """Measured (e, t_c) and analytic (e, t_c) for damping ratio ``zeta``."""
    m = RHO * 4.0 / 3.0 * math.pi * R ** 3
    m_eff = m / 2.0
    eta = 2.0 * zeta * math.sqrt(K_N * m_eff)
    t_c = math.pi / (math.sqrt(K_N / m_eff) * math.sqrt(1.0 - zeta ** 2))
    e = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta ** 2))
    dt = t_c / steps_per_contact
    w = World(radius=R, k_n=K_N, k_s=0.0, eta=eta, mu_s=0.0, mu_k=0.0, density=RHO,
              gravity=(0.0, 0.0, 0.0), dt=dt)
    gap = 1e-5
    a = w.add_body([[0.0, 0.0, 0.0]], [-R - gap, 0.0, 0.0], velocity=(v0 / 2, 0.0, 0.0))
    b = w.add_body([[0.0, 0.0, 0.0]], [R + gap, 0.0, 0.0], velocity=(-v0 / 2, 0.0, 0.0))
    n = int(2 * t_c / dt) + int(4 * gap / v0 / dt) + 10
    d = np.empty(n)
    for i in range(n):
        d[i] = w.body_position(b)[0] - w.body_position(a)[0]
        w.step(1)
    inside = np.nonzero(d < 2 * R)[0]
    i0, i1 = inside[0], inside[-1] + 1

    def crossing(i):  # linear interpolation of d = 2r between samples i-1 and i
        return (i - 1 + (2 * R - d[i - 1]) / (d[i] - d[i - 1])) * dt

    duration = crossing(i1) - crossing(i0)
    restitution = (w.body_velocity(b)[0] - w.body_velocity(a)[0]) / v0
    return restitution, duration, e, t_c


@pytest.mark.parametrize("zeta", [0.05, 0.1, 0.2, 0.3, 0.4, 0.5])
def test_restitution_and_duration_match_spring_dashpot(zeta):
    e, t, e_an, t_an = collide(zeta)
    assert abs(e - e_an) <= 0.01 * e_an
    assert abs(t - t_an) <= 0.01 * t_an
