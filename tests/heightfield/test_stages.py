"""Each compiled stage of the conventional model against the plain-numpy reference."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.geometry import RingGrid
from chahan.heightfield import ConventionalParams
from chahan.heightfield import kernels as K
from chahan.heightfield import reference as ref
from chahan.heightfield.model import seed_state


@pytest.fixture(scope="module")
def setup():
    cfg = load_config(overrides={"grid.rings": 12})
    grid = RingGrid.build(cfg.pan.radius, cfg.grid.rings)
    return cfg, grid, ConventionalParams.from_config(cfg, grid)


def random_heights(grid, seed, empty=0.4):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0, 0.03, grid.vertex_count)
    h[rng.random(grid.vertex_count) < empty] = 0.0
    return h


@pytest.mark.parametrize("seed", range(5))
def test_centroid_travel_bump_surface_volume(setup, seed):
    cfg, grid, params = setup
    h = random_heights(grid, seed)
    rng = np.random.default_rng(100 + seed)
    g = rng.normal(size=3) * 3 + np.array([0, -9.81, 0])
    p = params.packed
    tilt = ref.apparent_tilt(g, p[K.P_MAX_TILT])
    assert K.apparent_tilt(*g, p[K.P_MAX_TILT]) == pytest.approx(tilt, rel=1e-14, abs=0.0)
    gmag, beta, sx, sz = tilt
    volume, gx, gz = ref.centroid(h, grid.positions, grid.areas)
    assert K.centroid(h, grid.positions, grid.areas) == pytest.approx((volume, gx, gz), rel=1e-12, abs=0.0)
    a, rim = ref.travel(h, grid.areas, params.rim_band, params.rim_direction, params.rim_weight, (sx, sz),
                        p[K.P_TRAVEL], p[K.P_TRAVEL_GAIN], p[K.P_DOWNHILL_COS])
    assert K.travel(h, grid.areas, params.rim_band, params.rim_direction, params.rim_weight, sx, sz,
                    p[K.P_TRAVEL], p[K.P_TRAVEL_GAIN], p[K.P_DOWNHILL_COS]) == pytest.approx((a, rim), rel=1e-12,
                                                                                              abs=1e-18)
    for b_beta in (beta, math.radians(25), math.radians(10)):
        args = (volume, p[K.P_DENSITY], gmag, b_beta, p[K.P_MU_S], p[K.P_MU_K], p[K.P_BUMP_RATE], p[K.P_DT])
        assert K.bump_height(*args) == pytest.approx(ref.bump_height(*args), rel=1e-12, abs=0.0)
    a, b = 0.04, 0.006
    d = (gx + a * sx, gz + a * sz)
    expected = ref.add_deformation_surface(h, grid.positions, d, (sx, sz), a, b)
    got = h.copy()
    added = K.add_deformation_surface(got, grid.positions, grid.areas, d[0], d[1], sx, sz, a, b)
    # sqrt(1 - q^2) by the rim of the surface magnifies a rounding of L in either's own order
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-17)
    assert added == pytest.approx((expected - h) @ grid.areas, rel=1e-12, abs=0.0)
    rescaled = got.copy()
    K.rescale(rescaled, h @ grid.areas + added, volume)
    np.testing.assert_allclose(rescaled, ref.correct_volume(got, grid.areas, volume), rtol=1e-13)
    corrected = got.copy()
    K.correct_volume(corrected, grid.areas, volume)
    np.testing.assert_allclose(corrected, ref.correct_volume(got, grid.areas, volume), rtol=1e-14)
    assert corrected @ grid.areas == pytest.approx(volume, rel=1e-14, abs=0.0)
    assert K.uphill_scan_mass(h, sx, sz, grid.ring_start, grid.rings, grid.spacing, volume) == pytest.approx(
        ref.uphill_scan_mass(h, grid.positions, (sx, sz), grid.radius, grid.spacing, volume), rel=1e-12, abs=0.0)


def test_scan_mass_of_an_even_layer_is_one_and_of_a_downhill_pile_zero():
    grid = RingGrid.build(0.12, 20)
    even = np.full(grid.vertex_count, 0.005)
    volume = even @ grid.areas
    # The inscribed polygon is 0.05 % short of pi R^2 at n = 20.
    assert K.uphill_scan_mass(even, 1.0, 0.0, grid.ring_start, grid.rings, grid.spacing, volume) == pytest.approx(
        1.0, rel=2e-3)
    downhill = np.where(grid.positions[:, 0] > 0.01, 0.01, 0.0)
    assert K.uphill_scan_mass(downhill, 1.0, 0.0, grid.ring_start, grid.rings, grid.spacing,
                              downhill @ grid.areas) == 0.0


@pytest.mark.parametrize("rings", [1, 3, 10, 17])
def test_ring_vertex_is_on_the_nearest_ring_nearest_in_angle(rings):
    grid = RingGrid.build(0.12, rings)
    rng = np.random.default_rng(rings)
    for rho, phi in zip(rng.uniform(0, 0.12, 50), rng.uniform(0, 2 * math.pi, 50)):
        v = K.ring_vertex(rho, phi, grid.ring_start, grid.rings, grid.spacing)
        k = int(rho / grid.spacing + 0.5)
        assert grid.ring_of[v] == k
        on_ring = np.nonzero(grid.ring_of == k)[0]
        gap = np.abs(np.angle(np.exp(1j * (np.arctan2(grid.positions[on_ring, 1], grid.positions[on_ring, 0]) - phi))))
        assert v == on_ring[np.argmin(gap)] or k == 0


def test_bump_is_zero_below_the_static_friction_angle():
    # eq. (7): tan(beta) < mu -> b = 0; just above it, b > 0 (Coulomb form, SPEC 2.3).
    mu = 0.3
    below = math.atan(mu) - 1e-6
    above = math.atan(mu) + 1e-6
    assert K.bump_height(3e-4, 800, 9.81, below, mu, 0.25, 40, 1 / 60) == 0.0
    assert K.bump_height(3e-4, 800, 9.81, above, mu, 0.25, 40, 1 / 60) > 0.0


def test_bump_height_by_hand():
    # m g (sin b - mu' cos b) sqrt(V) T_b dt at 25 deg, 300 cm^3, 800 kg/m^3.
    beta = math.radians(25)
    expected = 0.24 * 9.81 * (math.sin(beta) - 0.25 * math.cos(beta)) * math.sqrt(3e-4) * 40 / 60
    assert K.bump_height(3e-4, 800, 9.81, beta, 0.3, 0.25, 40, 1 / 60) == pytest.approx(expected, rel=1e-12, abs=0.0)


def test_deformation_surface_profile_by_hand():
    # One vertex at L = a/2 from the axis gets b sqrt(3)/2 (10); one at L >= a gets nothing.
    positions = np.array([[0.02, 0.0], [0.04, 0.0], [0.0, 0.05]])
    h = np.zeros(3)
    K.add_deformation_surface(h, positions, np.ones(3), 0.0, 0.0, 1.0, 0.0, 0.04, 0.01)
    assert h == pytest.approx([0.01 * math.sqrt(0.75), 0.0, 0.01])


@pytest.mark.parametrize("seed", range(3))
def test_minimum_size_matches_reference_and_keeps_volume(setup, seed):
    cfg, grid, params = setup
    h = random_heights(grid, seed) * 0.05  # many below h_min
    got = h.copy()
    K.apply_minimum_size(got, grid.areas, grid.neighbour_start, grid.neighbour_index, 5e-4,
                         np.empty(grid.vertex_count))
    expected = ref.apply_minimum_size(h, grid.areas, grid.neighbours, 5e-4)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-18)
    assert got @ grid.areas == pytest.approx(h @ grid.areas, rel=1e-13, abs=0.0)
    assert np.all(got >= 0)


def test_minimum_size_keeps_the_volume_of_a_pan_of_crumbs(setup):
    # The soak's almost empty pan (seed 25, step 35 505): nearly all the rice one lone crumb below
    # h_min, the rest two touching specks ~1e-21 m high. The lone crumb goes and (2) hands its
    # volume to the specks; taken as volume - lost, that difference cancelled to 0.4 % (the
    # ledger jumped from 4e-17 to 2.8e-10 of the portion).
    cfg, grid, params = setup
    h = np.zeros(grid.vertex_count)
    lone = grid.ring_start[6]
    a = grid.ring_start[9]
    b = int(next(j for j in grid.neighbours(a) if j > a))
    h[lone], h[a], h[b] = 2.93e-7, 4.9e-21, 1.3e-23
    assert not h[grid.neighbours(lone)].any()
    volume = h @ grid.areas
    got = h.copy()
    K.apply_minimum_size(got, grid.areas, grid.neighbour_start, grid.neighbour_index, 5e-4,
                         np.empty(grid.vertex_count))
    expected = ref.apply_minimum_size(h, grid.areas, grid.neighbours, 5e-4)
    assert got[lone] == 0.0 and got[a] > 0.0  # the crumb went to the specks
    assert got @ grid.areas == pytest.approx(volume, rel=1e-13, abs=0.0)  # approx's abs=1e-12 m^3 passes anything here
    assert expected @ grid.areas == pytest.approx(volume, rel=1e-13, abs=0.0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0.0)


def collapse_buffers(grid):
    return (np.empty(len(grid.edges), dtype=np.int64), np.empty(len(grid.edges)), np.empty((2, grid.vertex_count)))


@pytest.mark.parametrize("seed", range(3))
def test_collapse_matches_reference_and_keeps_volume(setup, seed):
    cfg, grid, params = setup
    h = random_heights(grid, seed)
    g = np.array([1.5, -9.5, -0.8])
    tan_r = math.tan(math.radians(35))
    got = h.copy()
    K.collapse_slopes(got, grid.areas, *grid.edge_arrays(), *g, tan_r, 2, *collapse_buffers(grid))
    expected = ref.collapse_slopes(h, grid.positions, grid.areas, grid.edges, g, tan_r, 2)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-15)
    assert got @ grid.areas == pytest.approx(h @ grid.areas, rel=1e-13, abs=0.0)
    assert np.all(got >= 0)


def test_collapse_relaxes_to_the_angle_of_repose(setup):
    cfg, grid, params = setup
    h = np.zeros(grid.vertex_count)
    h[0] = 0.2  # a spike in the middle of a flat pan
    g = np.array([0.0, -9.81, 0.0])
    tan_r = math.tan(math.radians(35))
    buffers = collapse_buffers(grid)
    for k in range(400):
        K.collapse_slopes(h, grid.areas, *grid.edge_arrays(), *g, tan_r, 1, *buffers)
    assert ref.steepest_slope(h, grid.positions, grid.edges, g) <= math.radians(35) + 1e-6


def test_noise_is_reproducible_and_bounded():
    a = np.zeros(1000)
    b = np.zeros(1000)
    ones = np.ones(1000)
    assert K.add_noise(a, ones, 0.001, seed_state(7)) == pytest.approx(a.sum())
    K.add_noise(b, ones, 0.001, seed_state(7))
    assert np.array_equal(a, b) and np.all((a >= 0) & (a < 0.001))
    c = np.zeros(1000)
    K.add_noise(c, ones, 0.001, seed_state(8))
    assert not np.array_equal(a, c)
    # Roughly uniform: mean 0.0005, sd 0.001/sqrt(12).
    assert abs(a.mean() - 0.0005) < 4 * 0.001 / math.sqrt(12) / math.sqrt(1000)
