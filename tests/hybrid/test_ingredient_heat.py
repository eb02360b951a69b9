"""The ingredients' heat in the thesis's models (issue 23, chahan.hybrid.heat) against
hand-computed curves: an ingredient alone on the bare pan relaxes to its conductances' weighted
temperature; in the rice the joules it takes are the columns'; the books close."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.hybrid.heat import IngredientHeat
from chahan.hybrid.ingredients import catalogue
from chahan.models import Rice
from chahan.simulation import Simulation


def _lying(pan_height_of_low_sphere, r, count=8):
    """Sphere centres (count, 3) [m] of a body whose lowest sphere's centre is at that height."""
    p = np.zeros((count, 3))
    p[:, 0] = np.linspace(-0.004, 0.004, count)
    p[:, 1] = pan_height_of_low_sphere + np.linspace(0.0, 0.004, count)
    return p


def _places(*bodies):
    """ingredient_places' arrays for (kind index, sphere centres or None) by id 0, 1, ..."""
    low, high, centre = [], [], []
    for _, pan in bodies:
        low.append(np.nan if pan is None else pan[:, 1].min())
        high.append(np.nan if pan is None else pan[:, 1].max())
        centre.append(np.full(3, np.nan) if pan is None else pan.mean(axis=0))
    return (np.arange(len(bodies)), np.array([k for k, _ in bodies]), np.array(low), np.array(high),
            np.array(centre))


def test_an_ingredient_alone_on_the_bare_pan_follows_its_curve_by_hand():
    config = load_config(None, {"heat.pan_temperature": 90.0, "rice.volume": 1e-6})
    rice = Rice.serve(config)
    rice.base.heights[:] = 0.0  # bare metal: nothing to exchange with but the pan and the air
    heat = IngredientHeat(config)
    egg = catalogue()["egg"]
    mass, c, surface, foot = heat.kind_heat(egg)
    r = 0.003
    pan = _lying(r, r)  # touching the bottom
    h = config.heat
    k_pan, k_air = h.pan_coefficient * foot, h.air_coefficient * (surface - foot)
    t_inf = (k_pan * h.pan_temperature + k_air * h.air_temperature) / (k_pan + k_air)
    tau = c / (k_pan + k_air)
    assert c == pytest.approx(mass * (4190 * egg.water + 840 * (1 - egg.water)), rel=1e-12, abs=0.0)
    steps, dt = 1800, 1 / 60
    for _ in range(steps):
        heat.cook([egg], rice, _places((0, pan)), r, dt)
    expected = t_inf - (t_inf - h.initial_temperature) * math.exp(-steps * dt / tau)
    assert expected - h.initial_temperature > 20.0
    assert heat.temperature[0] == pytest.approx(expected, rel=1e-9, abs=0.0)
    pan_in, air_out, water, to_rice = heat.energy
    assert water == 0.0 and to_rice == 0.0
    assert c * (heat.temperature[0] - h.initial_temperature) == pytest.approx(pan_in - air_out, rel=1e-9, abs=0.0)


def test_in_the_rice_it_takes_its_heat_from_the_column_and_the_books_close():
    # the air at the ingredients' starting 20 C, so what warms them is the rice alone
    config = load_config(None, {"heat.pan_temperature": 300.0, "heat.air_temperature": 20.0})
    rice = Rice.serve(config)
    heat = IngredientHeat(config)
    r = 0.003
    col = rice.heat
    col.temperature[:] = 95.0  # warm rice, the ingredient above the bottom, inside it
    areas, heights = rice.grid.areas, rice.base.heights
    cap = config.rice.density * config.heat.specific_heat * heights * areas
    pan = _lying(r + 0.002, r)
    specs = [catalogue()["pea"], catalogue()["carrot"]]
    places = _places((0, pan), (1, None))  # the carrot has left the pan: the air only
    before = float(cap @ col.temperature)
    for _ in range(300):
        heat.cook(specs, rice, places, r, 1 / 60)
    v = int(rice.grid.nearest_vertices(pan.mean(axis=0)[None, [0, 2]])[0])
    assert col.temperature[v] < 95.0 and np.all(np.delete(col.temperature, v) == 95.0)  # only its column gave
    # warmed by the rice, no pan under it: tau = m c / (h_rice A) ~ 110 s for a pea in a bed
    # of k 0.1 W/mK, so ~3 K in 5 s
    assert heat.temperature[0] > 21.0
    assert heat.temperature[1] == 20.0  # in the air at its own temperature
    caps = np.array([heat.kind_heat(catalogue()[k])[1] for k in ("pea", "carrot")])
    stored = caps @ (heat.temperature - config.heat.initial_temperature)
    pan_in, air_out, water, to_rice = heat.energy
    assert pan_in == 0.0 and to_rice < 0.0
    assert stored == pytest.approx(pan_in - air_out - water - to_rice, rel=1e-9, abs=0.0)
    assert before - float(cap @ col.temperature) == pytest.approx(-to_rice, rel=1e-9, abs=0.0)


def test_ingredients_in_the_proposed_model_heat_and_resume():
    config = load_config(None, {"heat.pan_temperature": 300.0})
    sim = Simulation(config, model="proposed")
    sim.add_ingredients("egg:3,pea:3")
    for _ in range(120):
        sim.step(sim.control)
    t = np.array([i["temperature"] for i in sim.ingredients()])
    assert np.all(t > config.heat.initial_temperature) and np.all(t <= 100.0 + 1e-9) and np.all(np.isfinite(t))
