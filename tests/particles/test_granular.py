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


TETRA = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * R / math.sqrt(2)


def collapsed_heap(mu_s, half=12, layers=8, zeta=0.7, seed=0):
    """A column of 200 tetrahedral clumps settled in a box on a rough floor (statics 2r
    apart); the walls are then switched off (set_static_active) and the column
    slumps into a heap. A clump cannot roll, so the heap's slope reflects friction
    (a pile of spheres or dimers, with no rolling resistance, spreads nearly flat)."""
    k = 1000.0
    w = World(radius=R, k_n=k, k_s=500.0, eta=2 * zeta * math.sqrt(k * M), mu_s=mu_s,
              mu_k=0.8 * mu_s, density=RHO, dt=5e-5)
    g = np.arange(-50 * R, 50 * R + 1e-9, 2 * R)
    A, B = np.meshgrid(g, g, indexing="ij")
    w.add_static(np.stack([A.ravel(), np.full(A.size, -R), B.ravel()], 1))
    gw = np.arange(-half * R, half * R + 1e-9, R)
    h = np.arange(0.0, (layers * 4.5 + 4) * R, R)
    walls = []
    for c in (-half * R - R, half * R + R):
        A, H = np.meshgrid(gw, h, indexing="ij")
        walls.append(np.stack([np.full(A.size, c), H.ravel(), A.ravel()], 1))
        walls.append(np.stack([A.ravel(), H.ravel(), np.full(A.size, c)], 1))
    wall_ids = w.add_static(np.concatenate(walls))
    rng = np.random.default_rng(seed)
    lattice = np.arange(-(half - 2.5), half - 2.5 + 1e-9, 4.5) * R
    for y in np.arange(layers) * 4.5 * R + 3 * R:
        for x in lattice:
            for z in lattice:
                w.add_body(TETRA, [x, y, z], orientation=rng.normal(size=4))
    w.step(8000)  # 0.4 s: settle in the box
    w.set_static_active(wall_ids, False)
    w.step(16000)  # 0.8 s: slump
    return w


def repose_angle(w):
    """Slope [deg] of the heap's upper surface (highest sphere per 2r ring) over
    30-90% of its radius."""
    pos = w.particle_positions()
    pos = pos[pos[:, 1] > -R]
    c = pos[:, [0, 2]].mean(axis=0)
    rr = np.hypot(pos[:, 0] - c[0], pos[:, 2] - c[1])
    radius = np.percentile(rr, 99)
    edges = np.arange(0.0, radius + 1e-9, 2 * R)
    ring = np.digitize(rr, edges) - 1
    mid, top = [], []
    for i in range(len(edges) - 1):
        if np.any(ring == i):
            mid.append(0.5 * (edges[i] + edges[i + 1]))
            top.append(pos[ring == i, 1].max())
    mid, top = np.array(mid), np.array(top)
    fit = (mid > 0.3 * radius) & (mid < 0.9 * radius)
    return math.degrees(math.atan(-np.polyfit(mid[fit], top[fit], 1)[0]))


def test_heap_stands():
    """The slumped column comes to rest as a heap of 10-40 degrees at low and high
    friction. NOT asserted: that the angle grows with mu_s. Over three seeds the
    means are 21.7, 22.9, 20.8 deg for mu_s = 0.2, 0.5, 0.8, spread +-3 deg: with
    no rolling resistance the angle does not follow mu_s here (see
    docs/particles.md, open items)."""
    for mu in (0.2, 0.8):
        w = collapsed_heap(mu)
        assert w.kinetic_energy() < 1e-3 and np.isfinite(w.particle_positions()).all()
        assert 10.0 < repose_angle(w) < 40.0


def poured_heap(mu_s, mu_r=0.5, seed=0, n=600, zeta=0.3):
    """``n`` spheres poured onto a rough floor (statics 2r apart, 120r wide): batches
    of 12 every 0.02 s, each sphere dropped at 0.2 m/s from 3r above the heap's
    top, from random spots of a 2.2r lattice in a disk of radius 5r; then settled
    until at rest (at most 1 s). Rolling resistance mu_r (Ai et al. 2011), mu_k =
    0.8 mu_s."""
    k = 1000.0
    w = World(radius=R, k_n=k, k_s=0.5 * k, eta=2 * zeta * math.sqrt(k * M), mu_s=mu_s,
              mu_k=0.8 * mu_s, density=RHO, dt=1.5e-4, mu_r=mu_r)
    g = np.arange(-60 * R, 60 * R + 1e-9, 2 * R)
    A, B = np.meshgrid(g, g, indexing="ij")
    w.add_static(np.stack([A.ravel(), np.full(A.size, -R), B.ravel()], 1))
    rng = np.random.default_rng(seed)
    lattice = np.arange(-4, 5) * 2.2 * R
    X, Z = np.meshgrid(lattice, lattice, indexing="ij")
    spots = np.stack([X.ravel(), Z.ravel()], 1)
    spots = spots[np.hypot(spots[:, 0], spots[:, 1]) <= 5.01 * R]
    added = 0
    while added < n:
        top = 0.0
        if w.particle_count:
            p = w.particle_positions()
            near = np.hypot(p[:, 0], p[:, 2]) < 6 * R
            top = p[near, 1].max() if near.any() else 0.0
        for xz in spots[rng.choice(len(spots), size=min(12, n - added), replace=False)]:
            xz = xz + rng.uniform(-0.1, 0.1, 2) * R
            w.add_body([[0.0, 0.0, 0.0]], [xz[0], top + 3 * R, xz[1]], velocity=(0, -0.2, 0))
            added += 1
        w.step(133)  # 0.02 s
    for _ in range(40):  # settle until at rest; a sphere that rolled off the floor falls
        w.step(167)
        on = w.body_positions()[:, 1] > -R
        v2 = (w.body_velocities()[on] ** 2).sum(axis=1)
        if 0.5 * (w.body_masses()[on] * v2).sum() < 1e-9 * w.body_count:
            break
    return w


def test_poured_angle_of_repose_grows_with_mu_s():
    """Issue 3: the angle of repose of a poured pile grows with mu_s. Spheres with
    rolling resistance mu_r = 0.5, seeds 0-2: every seed at mu_s = 0.8 stands steeper
    than every seed at mu_s = 0.2, and the means differ by more than twice the larger
    seed-to-seed standard deviation. (Measured: see docs/particles.md.)"""
    low = [repose_angle(poured_heap(0.2, seed=s)) for s in range(3)]
    high = [repose_angle(poured_heap(0.8, seed=s)) for s in range(3)]
    assert min(high) > max(low), (low, high)
    assert np.mean(high) - np.mean(low) > 2 * max(np.std(low), np.std(high)), (low, high)
