"""Linear momentum of a free cluster of colliding bodies (no gravity, no statics)."""

import numpy as np

from chahan.particles import World

R = 0.005


def test_cluster_conserves_momentum():
    rng = np.random.default_rng(4)
    w = World(radius=R, k_n=2000.0, k_s=1500.0, eta=0.05, mu_s=0.5, mu_k=0.3, density=1000.0,
              gravity=(0.0, 0.0, 0.0), dt=5e-5)
    for _ in range(40):
        k = int(rng.integers(1, 4))
        x = rng.uniform(-0.025, 0.025, 3)
        w.add_body(rng.normal(size=(k, 3)) * R, x, velocity=-10.0 * x + rng.normal(size=3) * 0.1,
                   angular_velocity=rng.normal(size=3) * 10, orientation=rng.normal(size=4))
    P0 = (w.body_masses()[:, None] * w.body_velocities()).sum(axis=0)
    scale = np.abs(w.body_masses()[:, None] * w.body_velocities()).sum()
    contacts = 0
    for _ in range(4000):  # 0.2 s: the cluster falls together and rebounds
        w.step(1)
        contacts += w.contact_count()
    P = np.array([w.body_momentum(b) for b in w.body_ids()]).sum(axis=0)
    assert contacts > 1000  # the bodies did collide
    assert np.abs(P - P0).max() <= 1e-12 * scale
