import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from chahan.geometry import RingGrid, vertex_count

THESIS_TABLE1 = {10: 331, 11: 397, 12: 469, 13: 547, 14: 631, 16: 817, 18: 1027, 20: 1261}


@pytest.mark.parametrize("rings,count", sorted(THESIS_TABLE1.items()))
def test_vertex_counts_are_the_thesis_table1(rings, count):
    grid = RingGrid.build(0.12, rings)
    assert grid.vertex_count == count == vertex_count(rings)


@pytest.mark.parametrize("rings", [1, 2, 3, 10, 20, 37])
def test_mesh_is_a_triangulated_disc(rings):
    grid = RingGrid.build(0.12, rings)
    n = rings
    assert len(grid.triangles) == 6 * n * n
    # Euler characteristic of a disc.
    assert grid.vertex_count - len(grid.edges) + len(grid.triangles) == 1
    # Every triangle counter-clockwise seen from +y (normal up), none degenerate.
    p = grid.positions
    a, b, c = (p[grid.triangles[:, i]] for i in range(3))
    up = (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) - (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
    assert np.all(up > 0)
    # Ring k has 6k vertices at radius kR/n.
    for k in range(n + 1):
        on_ring = grid.ring_of == k
        assert on_ring.sum() == max(1, 6 * k)
        np.testing.assert_allclose(grid.radii[on_ring], k * 0.12 / n, atol=1e-15)
    # Boundary edges (in one triangle) are exactly the 6n rim edges.
    pairs = np.sort(np.concatenate([grid.triangles[:, [0, 1]], grid.triangles[:, [1, 2]], grid.triangles[:, [2, 0]]]),
                    axis=1)
    _, uses = np.unique(pairs, axis=0, return_counts=True)
    assert set(uses) <= {1, 2} and (uses == 1).sum() == 6 * n


@pytest.mark.parametrize("rings", [1, 10, 20, 100])
def test_dual_areas_sum_to_the_inscribed_polygon(rings):
    grid = RingGrid.build(0.12, rings)
    polygon = 3 * rings * 0.12**2 * math.sin(math.pi / (3 * rings))  # inscribed 6n-gon
    assert grid.areas.sum() == pytest.approx(polygon, rel=1e-12, abs=0.0)
    assert grid.area_deficit == pytest.approx(1 - polygon / (math.pi * 0.12**2), rel=1e-9, abs=0.0)
    assert np.all(grid.areas > 0)


def test_neighbour_lists_are_symmetric_and_match_edges():
    grid = RingGrid.build(0.1, 7)
    for i in range(grid.vertex_count):
        for j in grid.neighbours(i):
            assert i in grid.neighbours(j)
    assert sum(len(grid.neighbours(i)) for i in range(grid.vertex_count)) == 2 * len(grid.edges)
    np.testing.assert_array_equal(grid.edge_vectors,
                                  grid.positions[grid.edges[:, 1]] - grid.positions[grid.edges[:, 0]])


@settings(max_examples=200, deadline=None)
@given(rings=st.integers(1, 30), x=st.floats(-0.2, 0.2), z=st.floats(-0.2, 0.2), r=st.floats(0.0, 0.15))
def test_radius_query_matches_brute_force(rings, x, z, r):
    grid = RingGrid.build(0.12, rings)
    found = np.sort(grid.within((x, z), r))
    brute = np.nonzero((grid.positions[:, 0] - x) ** 2 + (grid.positions[:, 1] - z) ** 2 <= r * r)[0]
    np.testing.assert_array_equal(found, brute)


@settings(max_examples=200, deadline=None)
@given(rings=st.integers(1, 30), x=st.floats(-0.3, 0.3), z=st.floats(-0.3, 0.3))
def test_nearest_vertex_matches_brute_force(rings, x, z):
    from chahan.geometry.kernels import nearest_vertex

    grid = RingGrid.build(0.12, rings)
    scratch = np.empty(grid.max_in_disc(grid.spacing), dtype=np.int64)
    found = nearest_vertex(x, z, grid.query_buffers(), scratch)
    d = np.hypot(grid.positions[:, 0] - x, grid.positions[:, 1] - z)
    assert d[found] <= d.min() * (1 + 1e-12)  # ties between mirror-image vertices may go either way


@pytest.mark.parametrize("rings", [1, 2, 5, 10, 13])
@pytest.mark.parametrize("turns,mirrored", [(1, False), (3, False), (0, True), (1, True), (3, True)])
def test_the_mesh_has_the_hexagons_twelve_symmetries(rings, turns, mirrored):
    # issue 21: a symmetry of the hexagon maps vertices onto vertices, triangles onto triangles and
    # dual areas onto equal ones, so no tilt direction is favoured over its images
    grid = RingGrid.build(0.12, rings)
    image = grid.symmetry_map(turns, mirrored)
    angle = math.pi / 3 * turns
    p = grid.positions * ([1.0, -1.0] if mirrored else [1.0, 1.0])
    turned = np.column_stack([p[:, 0] * math.cos(angle) - p[:, 1] * math.sin(angle),
                              p[:, 0] * math.sin(angle) + p[:, 1] * math.cos(angle)])
    np.testing.assert_allclose(grid.positions[image], turned, atol=1e-15)
    assert {tuple(sorted(t)) for t in image[grid.triangles]} == {tuple(sorted(t)) for t in grid.triangles}
    np.testing.assert_allclose(grid.areas[image], grid.areas, rtol=1e-13)


def test_the_mirrors_in_the_axes_are_bitwise():
    # the x and z axes' mirrors and the half turn are exact in floating point
    grid = RingGrid.build(0.12, 10)
    p = grid.positions
    np.testing.assert_array_equal(p[grid.symmetry_map(0, True)], p * [1.0, -1.0])
    np.testing.assert_array_equal(p[grid.symmetry_map(3, True)], p * [-1.0, 1.0])
    np.testing.assert_array_equal(p[grid.symmetry_map(3, False)], -p)


def test_dual_areas_are_equal_within_a_ring_but_the_rims_corners():
    # ring 5's ranged 126-176 mm^2 on the chiral mesh; the rim's six corners have two triangles, not three
    grid = RingGrid.build(0.12, 10)
    for k in range(1, 10):
        a = grid.areas[grid.ring_of == k]
        assert a.max() - a.min() <= 0.013 * a.mean(), k
