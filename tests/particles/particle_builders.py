"""Shared builders for the particle-engine tests."""

import numpy as np
from chahan.particles import World


def random_world(seed, n_bodies=60, n_static=80, box=0.06, radius=0.005, parallel=False,
                 far=0, capacity=24, mu_s=0.5, mu_k=0.3, mixed_friction=False, mu_r=0.0,
                 skin=None, impact=(0.0, 0.0)):
    """A dense random tangle of bodies of 1-4 spheres and statics, many contacts.
    ``mixed_friction``: about two bodies in three get their own (mu_s, mu_k), some
    below and some above the world's, the rest keep the world's."""
    rng = np.random.default_rng(seed)
    w = World(radius=radius, k_n=2000.0, k_s=1500.0, eta=0.05, mu_s=mu_s, mu_k=mu_k,
              density=1000.0, gravity=(0.3, -9.81, 0.2), dt=5e-5,
              contact_capacity=capacity, parallel=parallel, mu_r=mu_r, skin=skin,
              impact_speed=impact[0], k_impact=impact[1])
    for _ in range(n_bodies):
        k = rng.integers(1, 5)
        offsets = rng.normal(size=(k, 3)) * radius
        q = rng.normal(size=4)
        friction = None
        if mixed_friction and rng.random() < 0.67:
            s = rng.uniform(0.0, 1.0)
            friction = (s, s * rng.uniform(0.0, 1.0))
        w.add_body(offsets, rng.uniform(0, box, 3), velocity=rng.normal(size=3) * 0.3,
                   angular_velocity=rng.normal(size=3) * 20.0, orientation=q,
                   friction=friction)
    for _ in range(far):
        w.add_body([[0.0, 0.0, 0.0]], rng.uniform(-1, 1, 3) * 1e4,
                   velocity=(0.0, -50.0, 0.0))
    pts = rng.uniform(0, box, (n_static, 3))
    w.add_static(pts, velocities=rng.normal(size=(n_static, 3)) * 0.1,
                 active=rng.random(n_static) < 0.8)
    return w
