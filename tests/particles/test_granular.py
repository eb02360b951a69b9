"""Many spheres: 1 000 poured into a box of static particles settle and stay in."""

import math

import numpy as np

from chahan.particles import World

R = 0.005
RHO = 1000.0
M = RHO * 4.0 / 3.0 * math.pi * R ** 3


def box_of_statics(w, half_width, height, spacing):
    """Floor at y = -r and four walls of statics, ``spacing`` apart (< 2.8 r: no gaps)."""
    g = np.arange(-half_width, half_width + 1e-9, spacing)
    h = np.arange(0.0, height, spacing)
    A, B = np.meshgrid(g, g, indexing="ij")
    parts = [np.stack([A.ravel(), np.full(A.size, -R), B.ravel()], 1)]
    for c in (-half_width - R, half_width + R):
        A, H = np.meshgrid(g, h, indexing="ij")
        parts.append(np.stack([np.full(A.size, c), H.ravel(), A.ravel()], 1))
        parts.append(np.stack([A.ravel(), H.ravel(), np.full(A.size, c)], 1))
    return w.add_static(np.concatenate(parts))


def poured_box(n_side=10, seed=0):
    w = World(radius=R, k_n=1000.0, k_s=500.0, eta=2 * 0.3 * math.sqrt(1000.0 * M), mu_s=0.5,
              mu_k=0.4, density=RHO, dt=1e-4)
    half = 12 * R
    box_of_statics(w, half, 40 * R, R)
    rng = np.random.default_rng(seed)
    k = np.arange(n_side) * 2.2 * R
    k = k - k.mean()
    X, Y, Z = np.meshgrid(k, k + n_side * 1.1 * R + 2 * R, k, indexing="ij")
    for p in np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1):
        w.add_body([[0.0, 0.0, 0.0]], p + rng.uniform(-0.05, 0.05, 3) * R,
                   velocity=rng.normal(size=3) * 0.05)
    return w, half


def test_thousand_spheres_settle_in_a_box():
    w, half = poured_box()
    assert w.body_count == 1000
    peak = 0.0
    for _ in range(100):  # 1 s
        w.step(100)
        peak = max(peak, w.kinetic_energy())
    pos = w.particle_positions()
    assert np.isfinite(pos).all() and np.isfinite(w.body_velocities()).all()
    assert w.kinetic_energy() <= 1e-6 * peak
    # none escaped: all inside the walls and above the floor
    assert np.all(np.abs(pos[:, [0, 2]]) < half) and np.all(pos[:, 1] > -R)
    assert w.contact_overflow_count() == 0


if __name__ == "__main__":
    w, half = poured_box()
    ke = []
    for _ in range(100):
        w.step(100)
        ke.append(w.kinetic_energy())
    print(f"1000 spheres, 1 s: KE peak/final = {max(ke) / ke[-1]:.3g}, "
          f"contacts {w.contact_count()}, grid particles {w.grid_particle_count()}")
