"""The lab's deformation surfaces (issue 21): the half-ellipsoid and the negative surface, against
hand computation, and the thesis's half elliptic cylinder still the default."""

import math

import numpy as np
import pytest

from chahan import Control, Simulation, load_config
from chahan.geometry import RingGrid
from chahan.heightfield import kernels as K

R = 0.12


@pytest.fixture(scope="module")
def fine():
    return RingGrid.build(R, 100)


def test_half_ellipsoid_adds_its_analytic_volume(fine):
    # a half-ellipsoid well inside the pan, axes turned 30 deg off the grid's: V = (2/3) pi a b c
    a, c, b = 0.04, 0.025, 0.006
    sx, sz = math.cos(math.radians(30)), math.sin(math.radians(30))
    h = np.zeros(fine.vertex_count)
    added = K.add_half_ellipsoid(h, fine.positions, fine.areas, 0.01, -0.02, sx, sz, a, c, b)
    exact = 2.0 / 3.0 * math.pi * a * b * c
    # the sqrt edge is resolved to O(h^1.5) by the linear elements: at h = 1.2 mm, within 0.3 %
    assert added == pytest.approx(exact, rel=3e-3)
    assert float(h @ fine.areas) == pytest.approx(added, rel=1e-12, abs=0.0)


def test_half_ellipsoid_clipped_by_the_wall_adds_the_part_inside(fine):
    # centred on the rim: the part inside the pan's disc is close to half the half-ellipsoid
    # (the wall is curved: a disc of radius R cuts off a lens; integrated here by a 2000^2 midpoint rule)
    a, c, b = 0.03, 0.02, 0.005
    h = np.zeros(fine.vertex_count)
    added = K.add_half_ellipsoid(h, fine.positions, fine.areas, R, 0.0, 1.0, 0.0, a, c, b)
    m = 2000
    u = (np.arange(m) + 0.5) / m * 2 - 1
    x, z = np.meshgrid(R + a * u, c * u, indexing="ij")
    q2 = ((x - R) / a) ** 2 + (z / c) ** 2
    y = np.where((q2 < 1) & (x * x + z * z <= R * R), b * np.sqrt(np.clip(1 - q2, 0, None)), 0.0)
    inside = float(y.sum()) * (2 * a / m) * (2 * c / m)
    assert added == pytest.approx(inside, rel=1e-2)


def test_half_ellipsoid_lies_where_it_should(fine):
    # peak b at D; zero from a along S and from c across S on; symmetric about both axes
    a, c, b = 0.04, 0.02, 0.006
    sx, sz = 0.0, 1.0
    d = (0.03, -0.01)
    h = np.zeros(fine.vertex_count)
    K.add_half_ellipsoid(h, fine.positions, fine.areas, d[0], d[1], sx, sz, a, c, b)
    p = fine.positions - np.array(d)
    along, across = p @ np.array([sx, sz]), p @ np.array([-sz, sx])
    expected = b * np.sqrt(np.clip(1 - (along / a) ** 2 - (across / c) ** 2, 0, None))
    np.testing.assert_allclose(h, expected, rtol=1e-13, atol=1e-18)
    top = fine.nearest_vertices(np.array([d]))[0]
    assert h.argmax() == top
    assert np.all(h[np.abs(along) >= a] == 0) and np.all(h[np.abs(across) >= c] == 0)


def _run(overrides, steps, beta_deg=25.0, alpha=0.0):
    cfg = load_config(overrides={"noise.enabled": False, **overrides})
    sim = Simulation(cfg, model="conventional")
    control = Control.from_tilt(math.radians(beta_deg), alpha)
    state = sim.engine.rice.base
    for _ in range(steps):
        sim.step(control)
    return sim, state


def test_the_ellipsoids_semi_axis_across_s_follows_the_pile():
    sim, state = _run({"conventional.surface": "half-ellipsoid"}, 1)
    h, grid = sim.base_heights, sim.grid
    # one step has moved the pile little: c is ellipsoid_width standard deviations of it across S (here z)
    w = h * grid.areas
    gz = float(w @ grid.positions[:, 1]) / w.sum()
    sigma = math.sqrt(float(w @ (grid.positions[:, 1] - gz) ** 2) / w.sum())
    assert state.diag[K.D_SURFACE_WIDTH] == pytest.approx(2.0 * sigma, rel=0.05)


def test_negative_surface_is_cut_uphill_and_keeps_the_volume():
    bare = {"conventional.collapse": False, "conventional.min_height": 0.0}
    sim, state = _run({"conventional.negative": True, **bare}, 1)
    cfg = sim.config
    grid = sim.grid
    before = Simulation(load_config(overrides={"noise.enabled": False, **bare}), model="conventional").base_heights
    # by hand: the cylinder cut centred on the rice's uphill edge along S (the first step: the
    # mound's, which reaches the wall at x = -R or ring 9 by the rounding of its rim), then (2) scales every height by v / (v - taken)
    d = state.diag
    a, b = d[K.D_TRAVEL], d[K.D_BUMP]
    assert a > 0 and b > 0 and d[K.D_SURFACE_SIGN] == -1.0
    s = np.array([d[K.D_SX], d[K.D_SZ]])
    wet = before > 0
    edge = float(((grid.positions[wet] - [d[K.D_GX], d[K.D_GZ]]) @ s).min())
    centre = np.array([d[K.D_GX], d[K.D_GZ]]) + edge * s
    assert (d[K.D_CUT_X], d[K.D_CUT_Z]) == pytest.approx(tuple(centre), abs=1e-15)
    assert -R - 1e-12 <= centre[0] <= -0.9 * R + 1e-12
    ell = np.abs((grid.positions - centre) @ np.array([d[K.D_SX], d[K.D_SZ]]))
    cut = np.minimum(np.where(ell < a, b * np.sqrt(np.clip(1 - (ell / a) ** 2, 0, None)), 0.0), before)
    taken = before - cut
    v = cfg.rice.volume
    expected = taken * (v / float(taken @ grid.areas))
    assert float(state.heights @ grid.areas) == pytest.approx(v, rel=1e-14, abs=0.0)
    np.testing.assert_allclose(state.heights, expected, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("surface", ["elliptic-cylinder", "half-ellipsoid"])
def test_negative_surface_conserves_volume_over_a_shaken_run(surface):
    sim, state = _run({"conventional.surface": surface, "conventional.negative": True}, 0)
    grid = sim.grid
    v = sim.config.rice.volume
    for k in range(600):
        beta = math.radians(40 * math.sin(2 * math.pi * k / 200))
        sim.step(Control.from_tilt(abs(beta), 0.0 if beta >= 0 else math.pi))
        h = state.heights
        assert np.all(np.isfinite(h)) and np.all(h >= 0.0)
        assert abs(float(h @ grid.areas) - v) <= 1e-12 * v


@pytest.mark.parametrize("negative", [False, True])
def test_both_surfaces_move_the_rice_downhill(negative):
    for surface in ("elliptic-cylinder", "half-ellipsoid"):
        sim, state = _run({"conventional.surface": surface, "conventional.negative": negative}, 60)
        grid = sim.grid
        w = sim.base_heights * grid.areas
        assert float(w @ grid.positions[:, 0]) / w.sum() > 0.03, (surface, negative)


def test_the_default_is_the_thesis_cylinder_bit_for_bit():
    # the explicit keys give the same bits as the default, and the default is the cylinder of (10) by hand
    default, _ = _run({}, 30)
    explicit, _ = _run({"conventional.surface": "elliptic-cylinder", "conventional.negative": False}, 30)
    assert np.array_equal(default.base_heights, explicit.base_heights)
    cfg = load_config()
    assert cfg.conventional.surface == "elliptic-cylinder" and cfg.conventional.negative is False
