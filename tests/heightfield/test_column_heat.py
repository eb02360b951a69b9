"""Heat per vertex for the thesis's models (issue 23): a still column follows its lumped curve
exactly, the rice's moves carry energy, water, browning and the label without losing any, and a
lesson scores a heightfield model."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.control import Control
from chahan.simulation import Simulation


def test_a_still_column_follows_its_lumped_curve():
    cfg = load_config(None, {"heat.bound_moisture": 0.6})
    sim = Simulation(cfg, model="conventional")
    h = np.array(sim.base_heights)
    v = int(np.argmax(h))
    for _ in range(600):
        sim.step(Control.rest())
    assert np.abs(sim.base_heights[v] - h[v]) < 1e-3 * h[v]  # the rice at rest: the deepest column stays
    k = cfg.heat.pan_coefficient + cfg.heat.air_coefficient
    far = (cfg.heat.pan_coefficient * 220.0 + cfg.heat.air_coefficient * 25.0) / k
    tau = cfg.rice.density * cfg.heat.specific_heat * h[v] / k
    assert sim.temperatures()[v] == pytest.approx(far + (20.0 - far) * math.exp(-10.0 / tau), rel=1e-3)
    held = h > 0
    # the thinnest columns are nearest the pan's temperature, the deepest farthest
    order = np.argsort(h[held])
    t = sim.temperatures()[held][order]
    assert t[0] > t[-1] and np.all(t <= far + 1e-9)


@pytest.mark.parametrize("model", ["conventional", "proposed"])
def test_moving_rice_carries_its_state_and_loses_none(model):
    cfg = load_config(None, {"heat.pan_coefficient": 0.0, "heat.air_coefficient": 0.0})
    sim = Simulation(cfg, model=model)
    heat = sim.engine.rice.heat
    x = sim.grid.positions[:, 0]
    heat.temperature[:] = 20.0 + 200.0 * (x - x.min())  # a gradient to carry
    heat.moisture[:] = 0.5 + 0.2 * (x > 0)
    volume = lambda: np.asarray(sim.base_heights) * sim.grid.areas
    start = {k: float((volume() * getattr(heat, k)).sum()) for k in ("temperature", "moisture", "label")}
    for k in range(150):  # tilt one way and back, no rice over the rim
        sim.step(Control.from_tilt(math.radians(20.0), 0.0 if k < 75 else math.pi))
    assert sim.volumes()["spilled"] == pytest.approx(0.0, abs=1e-12)
    for key, total in start.items():
        assert float((volume() * getattr(heat, key)).sum()) == pytest.approx(total, rel=1e-12, abs=0.0), key
    assert heat.temperature.min() >= 20.0 - 1e-9 and heat.temperature.max() <= 20.0 + 200.0 * np.ptp(x) + 1e-9


def test_a_lesson_scores_a_heightfield_model(tmp_path):
    from chahan.cli import main
    import json

    assert main(["lesson", "--model", "conventional", "--scenario", "toss", "--seconds", "3",
                 "--out", str(tmp_path)]) == 0
    card = json.loads((tmp_path / "lesson.json").read_text())
    assert card["model"] == "conventional" and 0.0 < card["evenness"] <= 1.0
    assert card["toss_rate_hz"] == pytest.approx(2.7, abs=0.15) and 0.0 <= card["mixing_index"] <= 1.0
