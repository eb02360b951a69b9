"""Heat, water and browning of every grain (issue 23, point 1) against hand-computed curves:
a grain on the pan follows the lumped-capacitance curve, one in the air its own, the water
holds it at 100 C for as long as its latent heat says, browning runs at its stated rate, and
the energy books close."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.grains.heat import LATENT_HEAT, HeatParams, HeatState, heat_step
from chahan.simulation import Simulation

ONE_GRAIN = 2.8e-8  # [m^3] rice.volume of one grain at packing 0.6 (16.36 mm^3 / 0.6 = 2.73e-8)


def one_grain(**heat):
    overrides = {"rice.volume": ONE_GRAIN, **{f"heat.{k}": v for k, v in heat.items()}}
    sim = Simulation(load_config(None, overrides), model="grains")  # settled 0.5 s: lying on the bottom
    assert sim.counts()["grains"] == 1
    return sim


def capacity(config):
    """m c [J/K] of one grain, by hand: the bulk it stands for times the bulk density."""
    return config.rice.density * config.rice.volume * config.heat.specific_heat


def spheroid_surface(length, width):
    a, b = length / 2, width / 2
    e = math.sqrt(1 - (b / a) ** 2)
    return 2 * math.pi * b * b * (1 + a / (b * e) * math.asin(e))


def test_a_grain_on_the_pan_heats_along_the_lumped_capacitance_curve():
    sim = one_grain(air_coefficient=0.0, bound_moisture=0.6, initial_temperature=20.0)
    cfg = sim.config
    sim.engine.heat.temperature[:] = 20.0  # the settle heated it a little: start the curve here
    tau = capacity(cfg) / (cfg.heat.pan_coefficient * cfg.grains.length * cfg.grains.width)
    rest = sim.engine.solver.params.dt
    temps = []
    for _ in range(int(round(20.0 / rest))):
        sim.step(sim.control)
        temps.append(sim.temperatures()[0])
    t = rest * np.arange(1, len(temps) + 1)
    expected = 220.0 - 200.0 * np.exp(-t / tau)
    assert np.abs(np.array(temps) - expected).max() < 0.02 * 200.0  # within 2 % of the rise


def test_a_grain_in_the_air_cools_along_its_own_curve():
    sim = one_grain(initial_temperature=90.0, bound_moisture=0.6)
    cfg = sim.config
    sim.engine.solver.hold([0])  # out of play, in the air, touching nothing
    sim.engine.heat.temperature[:] = 90.0
    tau = capacity(cfg) / (cfg.heat.air_coefficient * spheroid_surface(cfg.grains.length, cfg.grains.width))
    for _ in range(600):
        sim.step(sim.control)
    assert sim.temperatures()[0] == pytest.approx(25.0 + 65.0 * math.exp(-10.0 / tau), rel=0.005)


def test_the_free_water_holds_a_grain_at_100_c_for_its_latent_heat():
    sim = one_grain(air_coefficient=0.0, initial_temperature=99.0, initial_moisture=0.6, bound_moisture=0.55)
    cfg = sim.config
    h = sim.engine.heat
    h.temperature[:] = 99.0
    grain_mass = cfg.rice.density * cfg.rice.volume
    power = cfg.heat.pan_coefficient * cfg.grains.length * cfg.grains.width * (220.0 - 100.0)
    plateau = 0.05 * grain_mass * LATENT_HEAT / power  # [s] to boil the free water off at 100 C
    dt = sim.engine.solver.params.dt
    at_100 = 0
    for _ in range(int(1.5 * plateau / dt)):
        sim.step(sim.control)
        at_100 += int(abs(h.temperature[0] - 100.0) < 1e-9)
    assert at_100 * dt == pytest.approx(plateau, rel=0.03)
    assert h.moisture[0] == pytest.approx(0.55, abs=1e-12) and h.temperature[0] > 100.5


def test_browning_runs_at_its_stated_rate_and_a_grain_burns_after_its_time():
    config = load_config()
    p = HeatParams(config, 1)
    p.air_coefficient = 0.0  # nothing in or out: the grain stays at its temperature
    state = HeatState(p, 1)
    far = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0, 0.0, -5.0, 0.0])  # the pan 5 m below
    pos = np.zeros((2, 3))

    def step():  # one grain alone, far from the pan: it stays at its temperature
        heat_step(p.as_array(), config_pan(config), far, pos, np.zeros(1, dtype=np.int64),
                  np.zeros(32, dtype=np.int32), np.zeros(3, dtype=np.int64), np.zeros(2, dtype=np.int32),
                  np.ones(2, dtype=np.uint8),
                  state.temperature, state.moisture, state.browning, state.burn, state.energy, state.power,
                  state.contacts, 1 / 60, *no_bodies(state))

    for temperature, expected_rate in ((170.0, 2.0 / 60.0), (150.0, 0.5 / 60.0), (130.0, 0.0)):
        state.temperature[:] = temperature
        state.browning[:] = 0.0
        state.burn[:] = 0.0
        for _ in range(120):
            step()
        assert state.browning[0] == pytest.approx(2.0 * expected_rate, rel=1e-9, abs=1e-15)
        assert state.burn[0] == 0.0
    state.temperature[:] = 200.0
    for _ in range(360):
        step()
    assert state.burn[0] == pytest.approx(6.0, rel=1e-9, abs=0.0) and state.burn[0] > config.heat.burn_time


def no_bodies(state):
    """heat_step's ingredient arguments for none."""
    return (np.zeros(0, dtype=np.int64), state.body_temperature, state.body_water, state.body_capacity,
            state.body_patch, state.body_power, state.sphere_touch)


def config_pan(config):
    from chahan.grains.pan import pan_from_config

    return pan_from_config(config).params


def test_the_energy_books_close_for_a_tossed_portion():
    from chahan.traces import scenario

    config = load_config(None, {"rice.volume": 3e-6, "toss.count": 4, "heat.initial_temperature": 95.0,
                                "heat.bound_moisture": 0.59})
    sim = Simulation(config, model="grains", settle=False)
    h = sim.engine.heat
    start = h.temperature.copy()
    for control in scenario("toss", config).controls(config.sim.dt):
        sim.step(control)
    stored = capacity(config) / sim.counts()["grains"] * (h.temperature - start).sum()
    pan_in, air_out, water = h.energy
    assert pan_in > 0 and air_out > 0 and water > 0  # every path was used
    assert stored == pytest.approx(pan_in - air_out - water, rel=1e-9, abs=0.0)


def test_ingredients_heat_in_the_rice_and_stay_finite():
    config = load_config(None, {"rice.volume": 2e-5})
    sim = Simulation(config, model="grains")
    for kind in ("egg", "pea", "shrimp"):
        sim.add_ingredient(kind)
    grains = sim.counts()["grains"]
    for _ in range(60):
        sim.step(sim.control)
    t = sim.temperatures()
    assert t.shape == (grains,) and np.all(np.isfinite(t)) and t.min() >= 20.0 - 1e-9 and t.max() <= 220.0
    assert sim.doneness().shape == (grains,)
    body = np.array([i["temperature"] for i in sim.ingredients()])
    assert np.all(body > 20.0) and np.all(body <= 100.0 + 1e-9)  # warming (an egg dropped on cold rice: slowly)


def lone_body(kind, pan_temperature, **heat):
    """One ingredient of ``kind`` alone, its lowest spheres resting on a level pan (pan frame =
    world), no rice: the state, its shape, the step and the arguments."""
    from chahan.grains.ingredients import body_shape
    from chahan.hybrid.ingredients import catalogue

    config = load_config(None, {"heat.pan_temperature": pan_temperature, **{f"heat.{k}": v for k, v in heat.items()}})
    p = HeatParams(config, 1)  # (a grain's mass: unused, no grains)
    state = HeatState(p, 0)
    spec = catalogue()[kind]
    shape = body_shape(spec.shape, spec.size[0], p.radius)
    q = len(shape.rest)
    mass = spec.density * shape.volume
    state.add_body(config.heat.initial_temperature, mass * spec.specific_heat, mass * spec.water,
                   shape.surface / q, q)
    pos = shape.rest - [0.0, shape.rest[:, 1].min() - p.radius, 0.0]  # the bottom layer touching the metal
    level = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0, 0.0, 0.0, 0.0])
    slots = q // 2
    args = (p.as_array(), config_pan(config), level, pos, np.arange(slots, dtype=np.int64),
            np.zeros(q, dtype=np.int32), np.zeros(q + 1, dtype=np.int64), np.zeros(q, dtype=np.int32),
            np.ones(q, dtype=np.uint8),
            state.temperature, state.moisture, state.browning, state.burn, state.energy, state.power,
            state.contacts, 1 / 60, np.zeros(q, dtype=np.int64), state.body_temperature, state.body_water,
            state.body_capacity, state.body_patch, state.body_power, state.sphere_touch)
    return config, state, shape, mass, spec, args


def p_radius(config):
    return config.grains.width / 2  # the spheres' radius


def test_an_ingredient_on_the_pan_heats_along_its_lumped_curve():
    # below 100 C so its water stays; by hand: the spheres on the metal take h_pan * (2r)^2 each,
    # the others lose h_air * patch each: T -> T_inf with tau = C / (h_pan A_pan + h_air A_air)
    config, state, shape, mass, spec, args = lone_body("egg", 90.0)
    h = config.heat
    patch = shape.surface / len(shape.rest)
    on_metal = int(np.sum(shape.rest[:, 1] - shape.rest[:, 1].min() < 1e-12))
    assert 4 <= on_metal < len(shape.rest)  # a bottom face of several spheres
    a_pan, a_air = on_metal * min(patch, 4 * p_radius(config) ** 2), (len(shape.rest) - on_metal) * patch
    c = mass * (4190.0 * spec.water + 840.0 * (1.0 - spec.water))
    t_inf = (h.pan_coefficient * a_pan * h.pan_temperature + h.air_coefficient * a_air * h.air_temperature) / (
        h.pan_coefficient * a_pan + h.air_coefficient * a_air)
    tau = c / (h.pan_coefficient * a_pan + h.air_coefficient * a_air)
    dt, steps = 1 / 60, 1800
    for _ in range(steps):
        heat_step(*args)
    expected = t_inf - (t_inf - h.initial_temperature) * math.exp(-steps * dt / tau)
    rise = expected - h.initial_temperature
    assert rise > 20.0  # it has warmed a good part of the way
    assert state.body_temperature[0] == pytest.approx(expected, abs=0.02 * rise)
    stored = c * (state.body_temperature[0] - h.initial_temperature)
    pan_in, air_out, water = state.energy
    assert water == 0.0 and stored == pytest.approx(pan_in - air_out, rel=1e-9, abs=0.0)


def test_an_ingredient_on_a_hot_pan_holds_at_100_c_while_its_water_boils():
    config, state, shape, mass, spec, args = lone_body("pea", 300.0, initial_temperature=99.0)
    water0 = state.body_water[0]
    for _ in range(600):
        heat_step(*args)
        assert state.body_temperature[0] <= 100.0 + 1e-9
    boiled = water0 - state.body_water[0]
    assert boiled > 0.0 and state.energy[2] == pytest.approx(boiled * LATENT_HEAT, rel=1e-9, abs=0.0)
    c = mass * spec.specific_heat
    stored = c * (state.body_temperature[0] - 99.0)
    pan_in, air_out, water = state.energy
    assert stored == pytest.approx(pan_in - air_out - water, rel=1e-9, abs=0.0)


def test_the_energy_books_close_with_ingredients_in_the_rice():
    from chahan.traces import scenario

    config = load_config(None, {"rice.volume": 3e-6, "toss.count": 4, "heat.initial_temperature": 95.0,
                                "heat.bound_moisture": 0.59})
    sim = Simulation(config, model="grains", settle=False)
    for kind in ("egg", "carrot"):
        sim.add_ingredient(kind)
    h = sim.engine.heat
    start, body_start = h.temperature.copy(), h.body_temperature.copy()
    for control in scenario("toss", config).controls(config.sim.dt):
        sim.step(control)
    stored = (capacity(config) / sim.counts()["grains"] * (h.temperature - start).sum()
              + h.body_capacity @ (h.body_temperature - body_start))
    pan_in, air_out, water = h.energy
    assert pan_in > 0 and air_out > 0 and water > 0
    assert stored == pytest.approx(pan_in - air_out - water, rel=1e-9, abs=0.0)
    assert np.all(np.abs(h.body_temperature - body_start) > 0.1)  # they took part: warmed or cooled


def test_the_cooks_heat_carries_across_a_switch_both_ways():
    # a conventional pan whose +x half is hot: the grains laid from it keep the heat where it was
    # and its volume-weighted mean; back on the heightfield, the columns take the grains' means
    config = load_config(None, {"rice.volume": 6e-5})
    sim = Simulation(config, model="conventional")
    col, grid = sim.engine.rice.heat, sim.engine.rice.grid
    x = grid.positions[:, 0]
    col.temperature[:] = np.where(x > 0.0, 120.0, 20.0)
    col.browning[:] = np.where(x > 0.0, 0.4, 0.0)
    w = sim.heights * grid.areas
    mean_before = float(w @ col.temperature / w.sum())
    sim.set_model("grains")
    h = sim.engine.heat
    assert h.temperature.mean() == pytest.approx(mean_before, rel=0.03)
    q = sim.engine.solver.to_pan(sim.grain_positions())
    hot, cold = q[:, 0] > 0.015, q[:, 0] < -0.015
    assert np.all(h.temperature[hot] == 120.0) and np.all(h.temperature[cold] == 20.0)
    assert np.all(h.browning[hot] == 0.4)
    mean_grains = float(h.temperature.mean())
    sim.set_model("conventional")
    col = sim.engine.rice.heat
    w = sim.heights * grid.areas
    assert float(w @ col.temperature / w.sum()) == pytest.approx(mean_grains, rel=0.03)
    assert np.all(col.temperature[(x > 0.02) & (w > 0)] > 100.0) and np.all(col.temperature[(x < -0.02) & (w > 0)] < 40.0)
    sim.step(sim.control)  # and the columns' next step moves no state between them
    assert np.all(np.isfinite(col.temperature))
