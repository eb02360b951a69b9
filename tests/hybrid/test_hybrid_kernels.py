"""hybrid.kernels against the brute-force numpy reference."""

import numpy as np
import pytest

from chahan.geometry import RingGrid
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
    taken = K.extract_lump(got, grid.areas, p[0], p[1], 0.018, grid.spacing, 6e-6, floor, *grid.query_buffers(),
                           scratch(grid))
    expected, expected_taken = ref.extract_lump(c, grid.areas, grid.positions, p, 0.018, grid.spacing, 6e-6, floor)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-18)
    assert taken == pytest.approx(expected_taken, rel=1e-12, abs=1e-20)
    assert (c - got) @ grid.areas == pytest.approx(taken, rel=1e-12, abs=1e-20)
    assert np.all(got >= np.minimum(c, floor) - 1e-15)
    back = got.copy()
    K.deposit_lump(back, grid.areas, p[0], p[1], 0.018, taken, *grid.query_buffers(), scratch(grid))
    np.testing.assert_allclose(back, ref.deposit_lump(got, grid.areas, grid.positions, p, 0.018, taken), rtol=1e-13)
    assert back @ grid.areas == pytest.approx(c @ grid.areas, rel=1e-12)


def test_deposit_beyond_the_rim_goes_to_the_nearest_vertex(grid):
    c = np.zeros(grid.vertex_count)
    K.deposit_lump(c, grid.areas, 0.5, 0.0, 0.018, 1e-6, *grid.query_buffers(), scratch(grid))
    nearest = np.argmin(np.hypot(grid.positions[:, 0] - 0.5, grid.positions[:, 1]))
    assert np.count_nonzero(c) == 1 and c[nearest] * grid.areas[nearest] == pytest.approx(1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_display_adds_exactly_each_lumps_volume(grid, seed):
    rng = np.random.default_rng(seed)
    c = heights(grid, seed)
    xz = rng.uniform(-0.14, 0.14, (12, 2))
    volume = rng.choice([1e-8, 2e-7, 3e-6, 1e-5], 12)  # some below the bump's own volume (scaled)
    got = c.copy()
    K.add_lump_display(got, grid.areas, xz, volume, 0.018, grid.spacing, *grid.query_buffers(), scratch(grid))
    expected = ref.add_lump_display(c, grid.areas, grid.positions, xz, volume, 0.018, grid.spacing)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-18)
    assert got @ grid.areas == pytest.approx(c @ grid.areas + volume.sum(), rel=1e-12)
    assert np.all(got >= c)


def test_display_bump_by_hand(grid):
    # A lump on the centre vertex: H_1 there is h / sqrt(2 pi) (peak 0.4 h, SPEC 4.9).
    c = np.zeros(grid.vertex_count)
    K.add_lump_display(c, grid.areas, np.zeros((1, 2)), np.array([1.0]), 0.5 * grid.spacing, grid.spacing,
                       *grid.query_buffers(), scratch(grid))
    # Only the centre is within h/2; its H_1 is h/sqrt(2 pi) and H_2 the rest of the volume.
    assert np.count_nonzero(c) == 1
    assert c[0] == pytest.approx(1.0 / grid.areas[0])


@pytest.mark.parametrize("seed", range(4))
def test_warped_volume(grid, seed):
    rng = np.random.default_rng(seed)
    prev = np.zeros(grid.vertex_count)
    prev[rng.random(grid.vertex_count) < 0.1] = 0.01
    cur = prev + np.where(rng.random(grid.vertex_count) < 0.2, 0.002, 0.0)
    got = K.warped_volume(prev, cur, grid.areas, 0.00025, 0.025, *grid.query_buffers(), scratch(grid))
    assert got == pytest.approx(ref.warped_volume(prev, cur, grid.areas, grid.positions, 0.00025, 0.025), rel=1e-12)
