"""Issue 21, point 5: the amount spilled converges as the grid is refined.

The proposed model held at 60 deg for 4 s spills the same at n = 10, 20 and 40 to 15 %
(main: 57.9, 66.0 and 36.1 cm^3, through overflow lumps cut three a step at a size that shrinks
as 1/n^2, a rim band 18, 15 and 13.5 mm wide, a slope collapse that settled one edge a step, and
landed lumps holding the 100-lump cap), with the ledger exact at every step. ``tools/spill_convergence.py``
prints the figures.
"""

import math

import numpy as np
import pytest

from chahan import Control, Simulation, load_config
from chahan.heightfield import Diagnostics
from chahan.hybrid import stages

BETA = math.radians(60.0)


def held(rings, seconds=4.0, beta=BETA):
    """The proposed model at n = rings, tilted by beta toward +x and held; returns the
    simulation and the spilled volume [m^3] after each step, the ledger checked at each."""
    sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
    control = Control.from_tilt(beta, 0.0)
    spilled = []
    for _ in range(int(round(seconds / sim.config.sim.dt))):
        sim.step(control)
        v = sim.volumes()
        # in the pan (F holds the lumps in it too) + in the air + spilled = the portion
        assert abs(v["base"] + v["in_flight"] + v["spilled"] - v["initial"]) <= 1e-9 * v["initial"]
        assert abs(v["display"] - v["base"]) <= 1e-9 * v["initial"]
        spilled.append(v["spilled"])
    return sim, np.array(spilled)


@pytest.fixture(scope="module")
def runs():
    return {n: held(n) for n in (10, 20, 40)}


def test_the_spill_at_60_degrees_for_4_s_agrees_within_15_percent_at_n_10_20_40(runs):
    final = {n: spilled[-1] for n, (_, spilled) in runs.items()}
    assert min(final.values()) > 10e-6, final  # it spills: over 10 cm^3 of the 300
    assert max(final.values()) <= 1.15 * min(final.values()), {n: v * 1e6 for n, v in final.items()}


def test_the_spill_never_stalls_while_rice_stands_above_the_wall(runs):
    # main: 1.2 to 2.4 s without a cm^3, 100 landed lumps holding the cap (point 9's stall)
    sim, spilled = runs[10]
    steps = int(round(0.5 / sim.config.sim.dt))
    start = int(np.argmax(spilled > 0.0))
    windows = spilled[start + steps::steps] - spilled[start:-steps:steps][:len(spilled[start + steps::steps])]
    assert np.all(windows > 0.1e-6), windows * 1e6


def test_the_overflow_is_the_weir_flux_over_the_lip_by_hand():
    # q = c_w sqrt(g_y) H^1.5 per unit length of rim, H the rice above the wall at the lip (the
    # rim ring), summed over the downhill rim's length; taken from the rice above the wall in the
    # rim band, each vertex in proportion to what it holds there
    for rings in (10, 20):
        sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
        p, s = sim.engine.bodies.params, sim.engine.bodies.state
        grid, wall, dt = sim.grid, sim.config.pan.wall_height, sim.config.sim.dt
        band, weight = p.rim_band, p.rim_weight
        heights = s.base.heights
        heights[:] = 0.01
        x = grid.positions[band, 0] / grid.radius
        head = 0.002 + 0.02 * np.clip(x, 0.0, None)  # 2 to 22 mm above the wall
        heights[band] = wall + head
        s.base.target_volume = float(heights @ grid.areas)
        before = s.base.target_volume
        gravity = np.array([9.81 * math.sin(BETA), -9.81 * math.cos(BETA), 0.0])
        d = Diagnostics(volume=before, centroid=(0.05, 0.0), travel=0.0, bump=0.0, surface_centre=(0.08, 0.0),
                        downhill=(1.0, 0.0), tilt=BETA, gravity=9.81, noise_condition=False, noise_applied=False,
                        rim_fraction=0.0, scan_mass=0.0)
        stages.overflow(p, s, d, gravity)
        radii = grid.radii[band]
        downhill = grid.positions[band, 0] / radii >= sim.config.proposed.contact_cos - 1e-9  # (47)'s arc
        lip = downhill & (radii >= grid.radius * (1 - 1e-12))
        c_w = sim.config.proposed.overflow_coefficient
        edge = 2 * grid.radius * math.sin(math.pi / (6 * rings))  # the rim's length a rim vertex stands for
        rate = c_w * math.sqrt(9.81 * math.cos(BETA)) * float((head[lip] ** 1.5).sum()) * edge
        excess = np.where(downhill, head * grid.areas[band] * weight, 0.0)
        want = min(rate * dt, excess.sum())
        assert want < excess.sum()  # the flux, not what is there, sets it here
        assert before - s.base.target_volume == pytest.approx(want, rel=1e-12, abs=0.0)
        np.testing.assert_allclose((wall + head - heights[band]) * grid.areas[band], excess * want / excess.sum(),
                                   rtol=1e-9, atol=1e-18)
        assert float(heights @ grid.areas) == pytest.approx(s.base.target_volume, rel=1e-12, abs=0.0)
        f = s.flight
        assert float(f.flight_volume.sum()) == pytest.approx(want, rel=1e-12, abs=0.0)
        assert 1 <= f.count <= sim.config.proposed.overflow_lumps_per_step
        # they leave from outside the lip, on the downhill side, moving outward
        rho = np.hypot(f.flight_exit[:, 0], f.flight_exit[:, 1])
        assert np.all(rho > grid.radius) and np.all(f.flight_exit[:, 0] > 0.5 * rho)


def test_the_rim_band_holds_its_width_at_every_n():
    # the band's weighted area is the annulus [R - w, R]'s (99.6 % of it at n = 10 for w = 18 mm,
    # the hexagonal rim's corners), where main counted the vertices within w whole: 18, 15 and
    # 13.5 mm at n = 10, 20, 40 for its w = 12 mm
    for rings in (10, 20, 40):
        sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
        p, grid = sim.engine.bodies.params, sim.grid
        w, radius = sim.config.conventional.rim_band_width, grid.radius
        annulus = math.pi * (radius**2 - (radius - w) ** 2)
        assert float(grid.areas[p.rim_band] @ p.rim_weight) == pytest.approx(annulus, rel=0.01)
