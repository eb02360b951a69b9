"""hybrid.kernels against the brute-force numpy reference."""

import numpy as np
import pytest

from chahan.geometry import RingGrid
from chahan.geometry.kernels import nearest_vertex
from chahan.hybrid import kernels as K
from chahan.hybrid import reference as ref


@pytest.fixture(scope="module")
def grid():
    return RingGrid.build(0.12, 11)


def heights(grid, seed):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0, 0.02, grid.vertex_count)
    h[rng.random(grid.vertex_count) < 0.3] = 0.0
    return h


def scratch(grid):
    return np.empty(grid.max_in_disc(0.05), dtype=np.int64)


@pytest.mark.parametrize("seed", range(6))
def test_extract_and_deposit(grid, seed):
    rng = np.random.default_rng(seed)
    c = heights(grid, seed)
    p = rng.uniform(-0.13, 0.13, 2)
    floor = [0.0, 0.01][seed % 2]
    got = c.copy()
    taken = K.extract_lump(got, grid.areas, p[0], p[1], 0.018, grid.spacing, 6e-6, floor, grid.query_buffers(),
                           scratch(grid))
    expected, expected_taken = ref.extract_lump(c, grid.areas, grid.positions, p, 0.018, grid.spacing, 6e-6, floor)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-18)
    assert taken == pytest.approx(expected_taken, rel=1e-12, abs=1e-20)
    assert (c - got) @ grid.areas == pytest.approx(taken, rel=1e-12, abs=1e-20)
    assert np.all(got >= np.minimum(c, floor) - 1e-15)
    back = got.copy()
    K.deposit_lump(back, grid.areas, p[0], p[1], 0.018, taken, grid.query_buffers(), scratch(grid))
    np.testing.assert_allclose(back, ref.deposit_lump(got, grid.areas, grid.positions, p, 0.018, taken), rtol=1e-13)
    assert back @ grid.areas == pytest.approx(c @ grid.areas, rel=1e-12, abs=0.0)


def test_deposit_beyond_the_rim_goes_to_the_nearest_vertex(grid):
    c = np.zeros(grid.vertex_count)
    K.deposit_lump(c, grid.areas, 0.5, 0.0, 0.018, 1e-6, grid.query_buffers(), scratch(grid))
    nearest = np.argmin(np.hypot(grid.positions[:, 0] - 0.5, grid.positions[:, 1]))
    assert np.count_nonzero(c) == 1 and c[nearest] * grid.areas[nearest] == pytest.approx(1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_display_adds_exactly_each_lumps_volume(grid, seed):
    rng = np.random.default_rng(seed)
    c = heights(grid, seed)
    xz = rng.uniform(-0.14, 0.14, (12, 2))
    volume = rng.choice([1e-8, 2e-7, 3e-6, 1e-5], 12)  # some below the bump's own volume (scaled)
    got = c.copy()
    K.add_lump_display(got, grid.areas, xz, volume, 0.018, grid.spacing, grid.query_buffers(), scratch(grid))
    expected = ref.add_lump_display(c, grid.areas, grid.positions, xz, volume, 0.018, grid.spacing)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-18)
    assert got @ grid.areas == pytest.approx(c @ grid.areas + volume.sum(), rel=1e-12, abs=0.0)
    assert np.all(got >= c)


def test_display_bump_by_hand(grid):
    # A lump on the centre vertex: H_1 there is h / sqrt(2 pi) (peak 0.4 h, SPEC 4.9).
    c = np.zeros(grid.vertex_count)
    K.add_lump_display(c, grid.areas, np.zeros((1, 2)), np.array([1.0]), 0.5 * grid.spacing, grid.spacing,
                       grid.query_buffers(), scratch(grid))
    # Only the centre is within h/2; its H_1 is h/sqrt(2 pi) and H_2 the rest of the volume.
    assert np.count_nonzero(c) == 1
    assert c[0] == pytest.approx(1.0 / grid.areas[0])


def test_activate_near_sets_what_testing_every_particle_sets():
    # The model's own surface particles: the vertices' and the wall's rows (searched by arc).
    from chahan import Simulation, load_config

    bodies = Simulation(load_config(overrides={"grid.rings": 12}), model="proposed").engine.bodies
    h = bodies.state
    grid, r, n = h.grid, bodies.params.particle_radius, h.grid.vertex_count
    wall = h.surface.points[n:]
    rng = np.random.default_rng(3)
    rho = np.concatenate([rng.uniform(0.0, grid.radius, 300), grid.radius + rng.uniform(-4 * r, 2 * r, 300)])
    phi = rng.uniform(-np.pi, np.pi, len(rho))
    # on every bearing, the rows' seams included (phi = +-pi), at the wall's heights and between
    phi[:8] = [np.pi, -np.pi, 0.0, np.pi / 2, -np.pi / 2, np.nextafter(np.pi, 0), 1e-17, -1e-17]
    rho[:8] = grid.radius
    particles = np.column_stack([rho * np.cos(phi), rng.uniform(-r, bodies.params.wall_height + 2 * r, len(rho)),
                                 rho * np.sin(phi)])
    # bodies of 1 to 8 of them (chains wider than an egg, so the per-body disc matters), every
    # other one a target
    sizes = np.resize([1, 3, 8, 2, 6, 1, 4, 5], len(particles))
    start = np.concatenate([[0], np.cumsum(sizes)])
    start = start[start <= len(particles)]
    start[-1] = len(particles)
    for b in range(len(start) - 1):  # a body's spheres within a few radii of its first
        first, end = start[b], start[b + 1]
        particles[first + 1:end] = particles[first] + rng.uniform(-3 * r, 3 * r, (end - first - 1, 3))
    targets = np.arange(0, len(start) - 1, 2)
    chosen = np.concatenate([np.arange(start[b], start[b + 1]) for b in targets])
    # each body's centre: its spheres' mean, or a point a few radii off it, or anywhere (beyond the rim too)
    centres = np.array([particles[start[b]:start[b + 1]].mean(axis=0) for b in range(len(start) - 1)])
    centres[::3, [0, 2]] += rng.uniform(-4 * r, 4 * r, (len(centres[::3]), 2))
    centres[1::3, [0, 2]] = rng.uniform(-1.2 * grid.radius, 1.2 * grid.radius, (len(centres[1::3]), 2))
    want_nearest = np.array([nearest_vertex(centres[b, 0], centres[b, 2], grid.query_buffers(), scratch(grid))
                             for b in targets])
    gap = np.linalg.norm(grid.positions[None, :, :] - centres[targets][:, None, [0, 2]], axis=2).min(axis=1)
    bucket = grid.query_buffers()[4]
    assert (gap > bucket).any()  # some farther than a bucket from every vertex: the full search
    # sphere velocities: each sphere reaches what lies near its path in `lead`; a third of the
    # bodies at rest, the rest up to ~1 m/s (6 r in a step of 1/60 s at n = 12), some upwards
    velocities = rng.normal(0.0, 0.5, particles.shape)
    for b in range(0, len(start) - 1, 3):
        velocities[start[b]:start[b + 1]] = 0.0
    for q in (0, 4):  # first spheres of two targets on the rim, going along the wall
        velocities[q] = 1.5 * np.array([-np.sin(phi[q]), 0.0, np.cos(phi[q])])
    # (paths of 0.1 s: longer than a bucket, and along the wall over several of its particles)
    for reach, lead in ((3.0 * r, 0.0), (3.0 * r, 1 / 60), (0.5 * r, 1 / 60), (3.0 * r, 0.1), (0.5 * r, 0.1),
                        (2.5 * grid.radius, 0.0)):
        got = rng.random(n + len(wall)) < 0.1
        expected = ref.activate_near(particles[chosen], lead * velocities[chosen], reach, wall, grid.positions,
                                     got.copy())
        nearest = np.full(len(targets), -1)
        K.activate_near(particles, velocities, start, targets, centres, reach, lead, (wall, h.surface.wall_per_row),
                        grid.radius, grid.query_buffers(), scratch(grid), got, nearest)
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(nearest, want_nearest)
        assert got[n:].any() or reach < r
    # the speed counts: moving, the same bodies reach all they reach at rest, and more
    reached = {}
    for name, v in (("rest", np.zeros_like(velocities)), ("moving", velocities)):
        reached[name] = np.zeros(n + len(wall), dtype=bool)
        K.activate_near(particles, v, start, targets, centres, 3.0 * r, 1 / 60, (wall, h.surface.wall_per_row),
                        grid.radius, grid.query_buffers(), scratch(grid), reached[name], nearest)
    assert not (reached["rest"] & ~reached["moving"]).any()
    assert reached["moving"].sum() > reached["rest"].sum()


def flight_pan(substeps=3):
    """A thesis pan tilted 20 degrees about z, its bottom centre 0.15 m above the counter,
    moving and turning: its pose at the end of each of ``substeps`` sub-steps."""
    from chahan.control import rotation_about
    from chahan.grains.pan import thesis_pan

    params = thesis_pan(0.12, 0.05).params
    t = (np.arange(substeps) + 1.0) / substeps
    rotations = np.stack([rotation_about((0.0, 0.0, 1.0), np.radians(20.0) + 0.05 * k) for k in t])
    origins = np.array([[0.0, 0.15, 0.0]]) + t[:, None] * np.array([[0.0, 0.01, 0.005]])
    velocities = np.tile([0.0, 0.6, 0.3], (substeps, 1))
    return params, rotations, origins, velocities, np.array([0.0, 0.0, 3.0]), 0.25


def test_what_left_the_pan_flies_and_lands_as_the_numpy_step():
    """Lumps (removed once rested or gone) and ingredients (kept wherever they land, the floor
    beyond the counter) of 1 to 8 spheres in one table, some of them hitting a moving pan,
    against a body-at-a-time numpy step."""
    rng = np.random.default_rng(3)
    f = 60
    counts = rng.integers(1, 9, f)
    start = np.r_[0, np.cumsum(counts)]
    particles = rng.uniform(-0.5, 0.5, (start[-1], 3))
    near = np.repeat(rng.random(f) < 0.5, counts)
    particles[near, 1] = rng.uniform(-0.01, 0.02, near.sum())  # near the counter: some land
    far = np.repeat(rng.random(f) < 0.2, counts)
    particles[far, 0] += 0.9  # beyond the counter: lumps fall on, ingredients land on the floor
    particles[far, 1] -= 0.9
    particles[start[-4]:, 0] += 3.2  # some leave the simulated space
    on_pan = np.repeat(np.arange(f) % 7 == 3, counts)  # over the pan's bottom and wall
    particles[on_pan] = rng.uniform([-0.13, 0.148, -0.13], [0.13, 0.2, 0.13], (on_pan.sum(), 3))
    velocity = rng.normal(0.0, 1.0, (f, 3))
    landed = np.where(rng.random(f) < 0.3, rng.uniform(0.0, 3.0, f), -1.0)
    landed[np.arange(f) % 7 == 3] = -1.0
    keeps = rng.random(f) < 0.4
    gravity = np.tile([0.0, -9.81, 0.0], (f, 1))
    gravity[::5] += [1.0, 4.0, -2.0]  # some in the frame that moves with a pan
    pan, counter = flight_pan(), (0.3, 2.0, -0.9)
    want = [a.copy() for a in (particles, velocity, landed)]
    radii = np.where(rng.random(f) < 0.5, 0.003, rng.uniform(0.001, 0.003, f))  # lumps' and ingredients' spheres
    gone_want = ref.fly(want[0], start, want[1], want[2], keeps, gravity, 1 / 60, radii, counter, pan)
    gone = np.zeros(f, dtype=np.bool_)
    count = K.fly(particles, start, velocity, landed, keeps, gravity, 1 / 60, radii, counter, pan, gone)
    for got, expected in zip((particles, velocity), want[:2]):
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(landed, want[2])
    np.testing.assert_array_equal(gone, gone_want)
    assert count == gone.sum() and 0 < count < f and not gone[keeps].any()
    landed_now = (landed == 0.0)
    assert landed_now[keeps].any() and landed_now[~keeps].any()


def test_a_body_flying_at_the_pan_never_ends_a_step_inside_its_metal():
    """Spheres thrown at a moving, turning pan from every side at up to 3 m/s (sub-steps of at
    most half a radius relative to it): after every step each is at least a radius from the
    metal, to 1e-9 m, by the exact distance."""
    from chahan.grains.pan import distance

    rng = np.random.default_rng(11)
    f, r, dt = 400, 0.003, 1 / 60
    start = np.arange(f + 1)
    params, rotations, origins, velocities, omega, mu = flight_pan(substeps=1)
    particles = rng.uniform([-0.16, 0.10, -0.16], [0.16, 0.22, 0.16], (f, 3))
    rest = rotations[0]
    keep_out = np.array([distance(params, *((p - origins[0]) @ rest))[0] >= r for p in particles])
    particles, start = particles[keep_out], np.arange(keep_out.sum() + 1)
    f = len(particles)
    velocity = rng.normal(0.0, 1.7, (f, 3))
    substeps = int(np.ceil((np.abs(velocity).max() * 1.8 + 0.7 + 0.6) * dt / (0.5 * r)))
    pan = (params, np.repeat(rest[None], substeps, 0), np.repeat(origins[:1], substeps, 0),
           np.zeros((substeps, 3)), np.zeros(3), mu)
    landed, keeps, gone = -np.ones(f), np.zeros(f, dtype=bool), np.zeros(f, dtype=np.bool_)
    gravity = np.tile([0.0, -9.81, 0.0], (f, 1))
    for _ in range(6):
        K.fly(particles, start, velocity, landed, keeps, gravity, dt, np.full(f, r), (0.6, 2.0, -0.9), pan, gone)
        d = np.array([distance(params, *((p - origins[0]) @ rest))[0] for p in particles])
        assert d.min() >= r - 1e-9


def test_drift_is_added_as_the_numpy_step():
    rng = np.random.default_rng(5)
    b = 30
    positions = rng.uniform(-0.12, 0.12, (b, 3))
    velocities, drift = rng.normal(0.0, 0.1, (b, 3)), np.where(rng.random((b, 1)) < 0.5, 0.01, 0.0) * np.ones(3)
    rows, on_rice = np.array([2, 5, 11]), np.array([True, False, True])
    moved = np.array([0.02, 0.0, -0.01])
    want_v, want_d = ref.add_drift(positions, velocities, drift, moved, 0.1, rows, on_rice)
    K.add_drift(positions, velocities, drift, moved, 0.1, rows, on_rice)
    np.testing.assert_array_equal(velocities, want_v)
    np.testing.assert_array_equal(drift, want_d)


def test_min_distance():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(20, 3)), rng.normal(size=(4, 3))
    assert K.min_distance(a, b) == np.min(np.linalg.norm(a[None] - b[:, None], axis=2))
    assert K.min_distance(a[:0], b) == np.inf


def random_bodies(rng, bodies, r, spread):
    """(particles (P, 3), particle_slot (P,), centres (B, 3)): bodies of 1-8 spheres within
    ``spread`` of their centres, the particles in shuffled order as the world may hold them."""
    sizes = rng.integers(1, 9, bodies)
    slot = rng.permutation(np.repeat(np.arange(bodies), sizes))
    centres = np.column_stack([rng.uniform(-0.13, 0.13, bodies), rng.uniform(-0.01, 0.08, bodies),
                               rng.uniform(-0.13, 0.13, bodies)])
    particles = centres[slot] + rng.uniform(-spread, spread, (len(slot), 3))
    return particles, slot, centres


@pytest.mark.parametrize("seed", range(4))
def test_confine_bodies_as_the_numpy_passes(seed):
    rng = np.random.default_rng(seed)
    r, pan_radius, wall_height, mu, g_normal, dt = 0.006, 0.12, 0.05, 0.25, 9.81, 1 / 60
    particles, slot, positions = random_bodies(rng, 60, r, [r, 3.0 * r][seed % 2])  # wide ones need passes
    velocities = rng.normal(0.0, 0.3, (60, 3))
    velocities[:5, [0, 2]] = 0.0  # not sliding: no friction to apply
    # equal spheres (lumps), or some bodies of smaller ones (ingredients at their real size)
    radius = np.full(len(slot), r) if seed < 2 else np.where(slot % 3 == 0, rng.uniform(0.2, 1.0, 60)[slot] * r, r)
    want = ref.confine_bodies(particles, slot, positions, velocities, radius, pan_radius, wall_height, mu, g_normal,
                              dt)
    fixed = np.zeros(60, dtype=np.bool_)
    before = positions.copy()
    count = K.confine_bodies(particles, slot, positions, velocities, radius, pan_radius, wall_height, mu, g_normal,
                             dt, fixed)
    for got, expected in zip((particles, positions, velocities, fixed), want):
        np.testing.assert_array_equal(got, expected)  # the same arithmetic: bit for bit
    assert count == fixed.sum() and 0 < count < 60
    np.testing.assert_array_equal(positions[~fixed], before[~fixed])
    # what it is for: every particle on the bottom, and inside the wall below its top
    assert (particles[:, 1] - radius).min() >= -1e-15
    low = particles[:, 1] < wall_height
    assert (np.hypot(particles[low, 0], particles[low, 2]) + radius[low]).max() <= pan_radius
    moved_up = positions[:, 1] > before[:, 1]
    assert moved_up.any() and (velocities[moved_up, 1] >= 0.0).all()


def test_confine_bodies_slides_with_kinetic_friction_and_stops_at_the_wall():
    r, mu, g_normal, dt = 0.006, 0.25, 9.81, 1 / 60
    # body 0: one sphere sunk 1 mm into the bottom, sliding at 0.2 m/s along x;
    # body 1: one sphere 2 mm through the wall at +z, moving outward and falling
    particles = np.array([[0.0, r - 0.001, 0.0], [0.0, 0.02, 0.12 - r + 0.002]])
    positions = particles.copy()
    velocities = np.array([[0.2, -0.1, 0.0], [0.05, -0.3, 0.4]])
    fixed = np.zeros(2, dtype=np.bool_)
    assert K.confine_bodies(particles, np.arange(2), positions, velocities, np.full(2, r), 0.12, 0.05, mu, g_normal,
                            dt, fixed) == 2
    assert positions[0, 1] == pytest.approx(r) and velocities[0, 1] == 0.0
    assert velocities[0, 0] == pytest.approx(0.2 - mu * g_normal * dt, rel=1e-12, abs=0.0)
    assert positions[1, 2] == pytest.approx(0.12 - r, abs=1e-11)
    np.testing.assert_allclose(velocities[1], [0.05, -0.3, 0.0])  # the outward part only is taken off
    np.testing.assert_array_equal(particles, positions)


@pytest.mark.parametrize("seed", range(4))
def test_ingredients_on_rice_as_numpy(seed):
    rng = np.random.default_rng(seed)
    grid = RingGrid.build(0.12, 11)
    r = 0.5 * grid.spacing
    composite = rng.uniform(0.0, 0.03, grid.vertex_count)
    composite[rng.random(grid.vertex_count) < 0.3] = rng.uniform(0.0, 0.5 * r)  # bare or nearly: no rice
    sizes = rng.integers(1, 9, 40)
    start = np.concatenate([[0], np.cumsum(sizes)])
    nearest = rng.integers(0, grid.vertex_count, 25)
    bodies = rng.choice(40, 25, replace=False)  # ingredient slots among lumps' slots
    particles = rng.uniform(-0.1, 0.1, (start[-1], 3))
    for i, b in enumerate(bodies):  # lowest spheres about the rice there, some within 2r, some above
        particles[start[b]:start[b + 1], 1] = composite[nearest[i]] + rng.uniform(-r, 5.0 * r, sizes[b])
    out = np.empty(25, dtype=np.bool_)
    spheres = np.full(start[-1], r) if seed < 2 else rng.uniform(0.2 * r, r, start[-1])
    K.ingredients_on_rice(particles, start, bodies, nearest, composite, r, spheres, out)
    expected = ref.ingredients_on_rice(particles, start, bodies, nearest, composite, r, spheres)
    np.testing.assert_array_equal(out, expected)
    assert out.any() and not out.all()


def test_ingredients_on_rice_by_hand():
    r = 0.006
    composite = np.array([0.01, 0.5 * r, 0.0])
    # one sphere each: just within a diameter above rice, just beyond, on bare-ish rice, on bare pan
    particles = np.array([[0.0, 0.01 + 3.0 * r - 1e-6, 0.0], [0.0, 0.01 + 3.0 * r + 1e-6, 0.0],
                          [0.0, r, 0.0], [0.0, r, 0.0]])
    out = np.empty(4, dtype=np.bool_)
    K.ingredients_on_rice(particles, np.arange(5), np.arange(4), np.array([0, 0, 1, 2]), composite, r, np.full(4, r),
                          out)
    np.testing.assert_array_equal(out, [True, False, False, False])


def test_a_lump_lying_across_the_rims_lip_is_put_clear_of_the_metal():
    """Issue 21's soak: a flying two-sphere lump across the rim's lip (one sphere over the inside,
    one over the outside) was left up to 0.9 mm in the metal by 4 push-out passes, each moving the
    body along its deepest sphere's normal; now every sphere ends a radius clear."""
    from chahan import Simulation, load_config
    from chahan.grains.pan import distances
    from chahan.hybrid.kernels import _touch_pan

    sim = Simulation(load_config(overrides={"grid.rings": 10}), model="proposed")
    params, r = sim.pan_shape.params, sim.particle_radius
    worst = np.inf
    for y in np.linspace(0.0535, 0.0560, 11):  # resting on the lip, a little in (the soak's: 54.8 mm)
        for inner in np.linspace(0.112, 0.118, 13):
            direction = np.array([-0.948, 0.0, -0.319]) / np.hypot(0.948, 0.319)
            spheres = np.array([direction * inner, direction * (inner + 2 * r)])
            spheres[:, 1] = y
            velocity = np.zeros((1, 3))
            _touch_pan(spheres, 0, 2, velocity, 0, params, np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.25, r)
            worst = min(worst, float(distances(params, spheres).min()))
    assert worst >= r - 1e-9, f"a sphere {(r - worst) * 1e3:.3f} mm into the metal"
