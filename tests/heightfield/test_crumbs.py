"""Rice on the bare pan slides to the bulk (issue 21 point 9: the demo at 6 s left a regular grid
of rice squares on the bare bottom): the stage against hand computation, and the frame record."""

import math

import numpy as np
import pytest

from chahan import Simulation, load_config
from chahan.geometry import RingGrid
from chahan.heightfield import ConventionalParams
from chahan.heightfield import kernels as K
from chahan.render.frame import FrameView
from chahan.render.settings import RenderSettings
from chahan.runner import trace_controls
from chahan.traces import scenario


def patches(grid, heights, least):
    """The connected sets of vertices holding at least ``least`` [m], largest volume first."""
    wet = heights >= least
    seen = np.zeros(len(heights), bool)
    found = []
    for seed in np.flatnonzero(wet):
        if seen[seed]:
            continue
        seen[seed] = True
        stack, members = [seed], []
        while stack:
            i = stack.pop()
            members.append(i)
            for j in grid.neighbour_index[grid.neighbour_start[i]:grid.neighbour_start[i + 1]]:
                if wet[j] and not seen[j]:
                    seen[j] = True
                    stack.append(j)
        found.append(np.array(members))
    return sorted(found, key=lambda m: -float((heights[m] * grid.areas[m]).sum()))


@pytest.fixture(scope="module")
def setup():
    cfg = load_config(overrides={"grid.rings": 10})
    grid = RingGrid.build(cfg.pan.radius, cfg.grid.rings)
    return cfg, grid, ConventionalParams.from_config(cfg, grid)


def _slide(grid, params, heights, s):
    n = grid.vertex_count
    h = heights.copy()
    moved = K.slide_crumbs(h, grid.positions, grid.areas, grid.neighbour_start, grid.neighbour_index, s[0], s[1],
                           params.packed[K.P_CRUMB_VOLUME], params.packed[K.P_LOOSE_HEIGHT],
                           np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n))
    return h, moved


def _bulk(grid):
    """A 20 mm layer over the downhill third (x > 0.05 m)."""
    h = np.zeros(grid.vertex_count)
    h[grid.positions[:, 0] > 0.05] = 0.02
    return h


def test_a_crumb_moves_whole_to_its_most_downhill_neighbour(setup):
    cfg, grid, params = setup
    h = _bulk(grid)
    h[0] = 0.004  # a lone 4 mm column at the centre, 0.6 cm^3: a crumb (at least a grain deep)
    after, moved = _slide(grid, params, h, (1.0, 0.0))
    target = grid.nearest_vertices(np.array([[grid.spacing, 0.0]]))[0]
    expected = h.copy()
    expected[0] = 0.0
    expected[target] += 0.004 * grid.areas[0] / grid.areas[target]
    np.testing.assert_allclose(after, expected, rtol=0, atol=1e-15)
    assert moved == pytest.approx(0.004 * grid.areas[0], rel=1e-12, abs=0.0)
    assert float(after @ grid.areas) == pytest.approx(float(h @ grid.areas), rel=1e-14, abs=0.0)


def test_a_crumb_between_two_downhill_neighbours_splits_evenly(setup):
    cfg, grid, params = setup
    h = _bulk(grid)
    h[0] = 0.004
    s = (math.cos(math.radians(30.0)), math.sin(math.radians(30.0)))  # between the +x and the 60 deg neighbour
    after, _ = _slide(grid, params, h, s)
    a, b = grid.nearest_vertices(np.array([[grid.spacing, 0.0], [grid.spacing * 0.5, grid.spacing * math.sqrt(0.75)]]))
    assert after[0] == 0.0
    assert after[a] * grid.areas[a] == pytest.approx(0.5 * 0.004 * grid.areas[0], rel=1e-12, abs=0.0)
    assert after[b] * grid.areas[b] == pytest.approx(0.5 * 0.004 * grid.areas[0], rel=1e-12, abs=0.0)


def test_the_bulk_and_its_foot_stay_and_loose_grains_slide(setup):
    cfg, grid, params = setup
    h = _bulk(grid)
    touching = {int(j) for i in np.flatnonzero(h > 0)
                for j in grid.neighbour_index[grid.neighbour_start[i]:grid.neighbour_start[i + 1]]}
    foot = np.array(sorted(j for j in touching if h[j] == 0.0))
    h[foot] = 0.001  # thinner than a grain, touching the bulk: its foot
    h[0] = 0.001     # thinner than a grain, alone: loose grains
    after, _ = _slide(grid, params, h, (1.0, 0.0))
    np.testing.assert_array_equal(after[foot], h[foot])
    np.testing.assert_array_equal(after[h >= 0.02], h[h >= 0.02])
    assert after[0] == 0.0 and after.sum() > h.sum() - 1e-3
    big = h.copy()
    big[grid.positions[:, 0] < -0.06] = 0.01  # a second patch, more than a crumb: it stays
    after, _ = _slide(grid, params, big, (1.0, 0.0))
    np.testing.assert_array_equal(after[grid.positions[:, 0] < -0.07], big[grid.positions[:, 0] < -0.07])


@pytest.mark.parametrize("model", ["conventional", "proposed", "proposed+noise"])
def test_the_demo_leaves_no_crumbs_on_the_bare_bottom(model):
    """Issue 21 point 9, on the frame record: at 6 s of the demo (22 deg held, then levelled) the
    drawn rice is one patch. Before, 19 crumbs of 0.2-0.4 cm^3 (0.8-2.8 mm high) stood apart from
    the bulk on the bare bottom in a regular grid (3.2 cm^3 in all, conventional, n = 10)."""
    config = load_config()
    sim = Simulation(config, model=model)
    for control in trace_controls(scenario("demo", config), config.sim.dt, 6.0, config):
        sim.step(control)
    frame = FrameView.from_simulation(sim)
    heights = np.asarray(frame.heights)
    found = patches(sim.grid, heights, RenderSettings().rice_min_height)
    apart = [float((heights[m] * sim.grid.areas[m]).sum()) * 1e6 for m in found[1:]]
    assert not apart, f"{len(apart)} patches apart from the bulk: {np.round(apart, 2)} cm^3"
