"""The grains model behind the Simulation: the ledger, switching, resume, the pan's motion.

Small portions (rice.volume 40-60 cm^3: 1 500-2 200 grains) keep each test to seconds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from chahan import Control, Simulation
from chahan.config import load_config
from chahan.grains.model import PanMotion, sample_heights
from chahan.grains.pan import frying_pan
from chahan.geometry import RingGrid
from chahan.metrics import sector_depths
from chahan.runner import ledger_error

SMALL = {"rice.volume": 5e-5}


def _sim(model="grains", **overrides):
    return Simulation(load_config(overrides={**SMALL, **overrides}), model=model)


def _ramp(beta_deg: float, steps: int, alpha: float = 0.0):
    """The pan tilted to beta over ``steps`` steps (no snap: a snap is a flick, and throws rice)."""
    return [Control.from_tilt(math.radians(beta_deg) * min(1.0, (k + 1) / steps), alpha) for k in range(steps)]


def test_the_portion_is_all_there_in_the_ledger_and_the_heights():
    sim = _sim()
    n = sim.counts()["grains"]
    bulk = sim.config.rice.volume / n
    assert n == round(5e-5 * 0.6 / (math.pi / 6 * 0.005 * 0.0025 ** 2))
    for control in _ramp(40.0, 20) + [Control.from_tilt(math.radians(40.0), 0.0)] * 20:
        sim.step(control)
        c, v = sim.counts(), sim.volumes()
        assert c["grains_in_pan"] + c["grains_in_flight"] + c["grains_landed"] == n
        # the binned heights hold exactly the grains counted in the pan
        assert float(sim.heights @ sim.grid.areas) == pytest.approx(c["grains_in_pan"] * bulk, rel=1e-12, abs=0.0)
        assert v["spilled"] == pytest.approx(c["grains_landed"] * bulk, rel=1e-12, abs=0.0)
        assert ledger_error(v) < 1e-12
    assert sim.grain_positions().shape == (n, 3)
    assert np.isfinite(sim.grain_positions()).all()


def test_sampled_grains_take_the_heightfields_shape():
    """Rice heaped on one side of the grid gives grains on that side, the heap's centroid."""
    grid = RingGrid.build(0.12, 10)
    x, z = grid.positions[:, 0], grid.positions[:, 1]
    heights = np.where((x > 0.03) & (np.hypot(x, z) < 0.075), 0.02, 0.0)  # on the flat bottom
    pan = frying_pan(0.003)
    centres, axes = sample_heights(grid, heights, 1500, pan, 0.00125, 0.0025, seed=0)
    assert centres.shape == (1500, 3) and np.allclose(np.linalg.norm(axes, axis=1), 1.0)
    # each grain has rice over its place: a vertex with rice nearer than any without (brute force)
    d = np.hypot(centres[:, None, 0] - x[None, :], centres[:, None, 2] - z[None, :])
    assert (d[:, heights > 0].min(axis=1) <= d[:, heights == 0].min(axis=1) + 1e-12).all()
    w = heights * grid.areas
    expected = (w @ grid.positions[:, 0]) / w.sum()
    assert centres[:, 0].mean() == pytest.approx(expected, abs=0.002)
    # no two grains share a place: centres at least a grain's width apart (the layers' spacing)
    d2 = ((centres[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    np.fill_diagonal(d2, np.inf)
    assert d2.min() >= (2 * 0.00125) ** 2


def test_switching_keeps_the_volume_exact_both_ways():
    sim = _sim("conventional")
    for control in _ramp(30.0, 30):
        sim.step(control)
    before = sim.volumes()
    sim.set_model("grains")
    v = sim.volumes()
    c = sim.counts()
    assert v["base"] + v["spilled"] + v["in_flight"] == pytest.approx(before["initial"], rel=1e-12, abs=0.0)
    assert v["spilled"] == pytest.approx(before["spilled"], abs=sim.config.rice.volume / c["grains"])
    for control in [Control.from_tilt(math.radians(30.0), 0.0)] * 10:
        sim.step(control)
    grains_v = sim.volumes()
    sim.set_model("proposed")
    after = sim.volumes()
    # what was in or over the pan is the heightfield's now, exactly; the rest is spilled
    assert after["base"] + after["spilled"] == pytest.approx(after["initial"], rel=1e-12, abs=0.0)
    assert after["base"] == pytest.approx(grains_v["base"] + grains_v["in_flight"],
                                          abs=grains_v["in_flight"] + 1e-15)
    assert ledger_error(after) < 1e-12
    sim.step(Control.from_tilt(math.radians(30.0), 0.0))
    assert ledger_error(sim.volumes()) < 1e-9


def test_a_saved_run_resumes_bit_for_bit(tmp_path):
    """Saved after some rice has spilled and landed (grains out of play: the soak found their
    partner-list rows resumed differently), stepped on together, the two stay the same."""
    sim = _sim()
    controls = _ramp(100.0, 30) + [Control.from_tilt(math.radians(25.0), 0.5)] * 12
    for c in controls[:30]:
        sim.step(c)
    assert sim.counts()["grains_landed"] > 0
    path = tmp_path / "grains.npz"
    sim.save_state(path)
    again = Simulation.load_state(path)
    for c in controls[30:]:
        sim.step(c)
        again.step(c)
    assert again.model == "grains"
    x, y = sim.state_arrays(), again.state_arrays()
    # NaN marks a contact slot with no anchor: the same NaN in both is the same state
    assert [k for k in x if not np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind == "f")] == []


@pytest.mark.xfail(strict=True, reason="not met yet: at 25 deg the portion slides 12.6 mm and jams "
                   "(shock propagation: the lower, downhill grain of every pair too heavy to be pushed); "
                   "GrainParams.rest_speed 0.02 passes this but breaks the toss (docs/grains.md)")
def test_after_two_seconds_at_25_degrees_the_deepest_rice_is_downhill():
    """The issue's pile shape: deepest at the downhill point of the wall, not at the sides.
    Coulomb's reference: tan 25 deg = 0.47 > the oiled pan's mu_s = 0.3, so the rice slides to
    the downhill wall and piles there (the heightfield models: the same), and none goes over
    the rim (2.5 cm above the low corner at this tilt)."""
    sim = _sim(**{"rice.volume": 1.5e-4})
    n = sim.counts()["grains"]
    for control in _ramp(25.0, 30) + [Control.from_tilt(math.radians(25.0), 0.0)] * 90:
        sim.step(control)
    depth = sector_depths(sim.grid, sim.heights)
    assert int(np.argmax(depth)) == 0  # downhill is +x (alpha = 0)
    assert depth[0] > 1.5 * max(depth[3], depth[9])  # and well above the side walls'
    assert sim.counts()["grains_in_pan"] >= 0.99 * n


def test_the_pan_moves_by_the_controls_acceleration_within_reach():
    """Semi-implicit Euler of a constant acceleration: x_n = a dt^2 n (n + 1) / 2, exactly,
    while the pan is within its free reach; beyond it a spring brings it back, bounded."""
    dt, a = 1.0 / 60.0, np.array([2.0, 0.0, 0.0])
    m = PanMotion((0.0, 0.15, 0.0), free=0.10)
    for n in range(1, 13):
        m.advance(a, dt)
        assert m.offset[0] == pytest.approx(a[0] * dt * dt * n * (n + 1) / 2, rel=1e-12, abs=0.0)
    far = PanMotion((0.0, 0.15, 0.0), free=0.10)
    reach = []
    for _ in range(600):
        far.advance(a * 5, dt)  # 10 m/s^2 for 10 s: unbounded without the spring
        reach.append(np.linalg.norm(far.offset))
    assert max(reach) < 0.5 and abs(reach[-1] - reach[-60]) < 1e-3


def test_a_pan_accelerated_down_faster_than_g_throws_the_rice_up():
    """Through the Control's acceleration alone (no pose change), as a cook's drop of the pan."""
    sim = _sim()
    n = sim.counts()["grains"]
    down = [Control(np.eye(3), (0.0, -1.5 * 9.81, 0.0))] * 6 + [Control(np.eye(3), (0.0, 1.5 * 9.81, 0.0))] * 6
    clear = []
    for control in down + [Control.rest()] * 48:
        sim.step(control)
        q = sim.engine.solver.to_pan(sim.grain_positions())
        clear.append(np.median(q[:, 1]))
        c = sim.counts()
        assert c["grains_in_pan"] + c["grains_in_flight"] + c["grains_landed"] == n
    assert max(clear) > clear[0] + 0.004  # the rice left the pan's surface
    assert sim.counts()["grains_in_pan"] >= 0.99 * n  # and came back down into it
    assert (sim.engine.solver.metal_clearance() > -1e-4).all()


def test_one_description_of_the_pan_for_every_model():
    """The renderer draws, and the grains' collider uses, the same PanShape; the thesis's
    models' is their cylinder of pan.radius and pan.wall_height, and the grains model can be
    put in it (pan.shape = "thesis") to be compared with them in the same pan."""
    config = load_config(overrides={**SMALL, "pan.radius": 0.11, "pan.wall_height": 0.04})
    thesis = Simulation(config, "conventional").pan_shape
    assert (thesis.name, thesis.rim_radius, thesis.depth) == ("thesis", pytest.approx(0.11), pytest.approx(0.04))
    sim = Simulation(load_config(overrides={**SMALL, "pan.radius": 0.11, "pan.wall_height": 0.04,
                                            "pan.shape": "thesis"}), "grains")
    assert sim.pan_shape == thesis
    q = sim.engine.solver.to_pan(sim.grain_positions())
    assert np.hypot(q[:, 0], q[:, 2]).max() < 0.11 - 0.00125  # inside the wall, every grain
    assert (sim.engine.solver.metal_clearance() > -1e-6).all()


@pytest.mark.parametrize("shape", ["frying", "wok"])
def test_the_pan_stops_on_the_hob_however_it_is_pulled_down_or_tilted(shape):
    """Its lowest point, by a brute-force search over its metal (the mid-curve at 720 azimuths,
    less half the thickness), never below the hob, and the rice is never crushed into it."""
    from chahan.grains.model import HOB_CLEARANCE
    from chahan.grains.pan import pan_from_config

    config = load_config(overrides={"pan.shape": shape})
    pan = pan_from_config(config)
    m = PanMotion((0.0, 0.15, 0.0), shape=pan, floor=HOB_CLEARANCE)
    curve = pan.mid_curve(400)
    phi = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    ring = np.stack([np.outer(curve[:, 0], np.cos(phi)), np.repeat(curve[:, 1:], 720, axis=1),
                     np.outer(curve[:, 0], np.sin(phi))], axis=-1).reshape(-1, 3)
    lows = []
    for k in range(240):
        tilt = Control.from_tilt(math.radians(min(95.0, 2.0 * k)), 0.3)
        m.advance((0.0, -8 * 9.81, 0.0), 1.0 / 60.0, tilt.orientation)  # 8 g down, every step
        lows.append(float((ring @ tilt.orientation.T + m.position)[:, 1].min()) - 0.5 * pan.thickness)
    assert min(lows) >= HOB_CLEARANCE - 2e-4  # the outline of 64 points a piece against 400 x 720
    assert lows[-1] == pytest.approx(HOB_CLEARANCE, abs=2e-4)  # and it rests on the hob


def test_a_grain_torn_across_the_metal_is_put_back_together():
    """One sphere inside the pan, the other 5 cm away below its bottom (as a fast pan tears a
    grain over its rim): after a step the grain is whole again and out of the metal."""
    sim = _sim()
    s = sim.engine.solver
    st = s.state
    g = 7
    st.particle_position[2 * g + 1] = st.particle_position[2 * g] + [0.0, -0.05, 0.01]
    sim.step(Control.rest())
    a, b = st.particle_position[2 * g], st.particle_position[2 * g + 1]
    assert np.linalg.norm(a - b) == pytest.approx(s.params.rest_length, abs=2e-4)  # one step's solve after
    assert (s.metal_clearance()[[2 * g, 2 * g + 1]] > -1e-6).all()
