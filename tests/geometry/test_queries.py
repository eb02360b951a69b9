"""The grid queries the models, the metrics and the renderer share, against brute force."""

import numpy as np
import pytest

from chahan.geometry import RingGrid
from chahan.geometry import reference as ref
from chahan.geometry.kernels import warped_volume


@pytest.fixture(scope="module")
def grid():
    return RingGrid.build(0.12, 10)


@pytest.mark.parametrize("seed", range(4))
def test_warped_volume(grid, seed):
    rng = np.random.default_rng(seed)
    prev = np.zeros(grid.vertex_count)
    prev[rng.random(grid.vertex_count) < 0.1] = 0.01
    cur = prev + np.where(rng.random(grid.vertex_count) < 0.2, 0.002, 0.0)
    got = warped_volume(prev, cur, grid.areas, 0.00025, 0.025, grid.query_buffers(), np.empty(grid.vertex_count, dtype=np.int64))
    expected = ref.warped_volume(prev, cur, grid.areas, grid.positions, 0.00025, 0.025)
    assert got == pytest.approx(expected, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("rings", [1, 4, 10])
def test_nearest_vertices_of_many_points_as_testing_every_vertex(rings):
    grid = RingGrid.build(0.12, rings)
    rng = np.random.default_rng(rings)
    points = rng.uniform(-0.15, 0.15, (400, 2))  # in the pan and beyond the rim
    got = grid.nearest_vertices(points)
    want = ref.nearest_vertices(points, grid.positions)
    d_got = np.linalg.norm(grid.positions[got] - points, axis=1)
    d_want = np.linalg.norm(grid.positions[want] - points, axis=1)
    np.testing.assert_array_equal(d_got, d_want)  # the nearest distance; a tie may pick either vertex
    assert got.dtype == np.int64 and got.shape == (400,)
