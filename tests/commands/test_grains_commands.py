"""The grains model through the commands: simulate's report, compare's fourth row, its
ingredients at their real size, the demo's choice of model."""

import json
import math

import numpy as np

import pytest

from chahan.commands import demo
from chahan.config import load_config

SMALL = ("--set", "rice.volume=3e-5", "--set", "grid.rings=8")


def test_simulate_grains_reports_where_every_grain_is(run_cli, tmp_path):
    out = tmp_path / "r.json"
    code, text, err = run_cli("simulate", "--model", "grains", "--scenario", "tilt-reverse", "--seconds", "0.5",
                              "--json", out, *SMALL)
    assert code == 0, err
    assert "grains: " in text and "in the pan" in text
    report = json.loads(out.read_text())
    assert report["model"] == "grains"
    n = report["totals"]["grains"]
    for s in report["samples"]:
        g = s["grains"]
        assert g["grains_in_pan"] + g["grains_in_flight"] + g["grains_landed"] == g["grains"] == n
        v = s["volumes"]
        assert v["base"] + v["in_flight"] + v["spilled"] == pytest.approx(v["initial"], rel=1e-12, abs=0.0)
    assert report["totals"]["volume_error_max"] < 1e-12


def test_compare_runs_the_grains_model_too_with_ingredients(run_cli, tmp_path):
    code, text, err = run_cli("compare", "--scenario", "rest", "--seconds", "0.2", *SMALL)
    assert code == 0, err
    assert [line.split()[0] for line in text.splitlines()[1:5]] == ["conventional", "proposed",
                                                                   "proposed+noise", "grains"]
    code, text, err = run_cli("compare", "--scenario", "rest", "--seconds", "0.1", "--ingredients", "pea:2", *SMALL)
    assert code == 0, err
    grains = [line for line in text.splitlines() if line.startswith("grains ")]
    assert grains and "skipped" not in grains[0] and "ingredients 2 in the pan, 0 spilled" in grains[0]


def test_simulate_grains_with_ingredients_reports_them(run_cli, tmp_path):
    out = tmp_path / "r.json"
    code, text, err = run_cli("simulate", "--model", "grains", "--scenario", "tilt-reverse", "--seconds", "0.3",
                              "--ingredients", "egg:2,pea:3,onion:1", "--json", out, *SMALL)
    assert code == 0, err
    assert "ingredients in the pan: egg 2, pea 3, onion 1" in text or "ingredients in the pan:" in text
    report = json.loads(out.read_text())
    for s in report["samples"]:
        c = s["ingredients"]
        assert sum(c["in_pan"].values()) + sum(c["spilled"].values()) == 6
    code, _, err = run_cli("simulate", "--model", "grains", "--scenario", "rest", "--seconds", "0.1",
                           "--ingredients", "tofu:2", *SMALL)
    assert code == 2 and err.count("\n") == 1 and "unknown kind 'tofu'" in err and "Traceback" not in err


def test_the_demo_shows_the_grains_model_only_where_it_keeps_real_time(monkeypatch):
    config = load_config()
    monkeypatch.setattr(demo, "grains_steps_per_s", lambda config: 75.0)
    assert demo.pick_model(config, None) == ("grains", "model: grains (every grain: 75 steps/s here)")
    assert demo.pick_model(config, None, ingredients=True)[0] == "grains"
    monkeypatch.setattr(demo, "grains_steps_per_s", lambda config: 18.4)
    model, note = demo.pick_model(config, None)
    assert model == "proposed+noise" and "18 steps/s here, below real time, 60" in note
    assert demo.pick_model(config, "conventional") == ("conventional", "model: conventional")


def test_the_demos_probe_measures_a_rate():
    config = load_config(overrides={"rice.volume": 1e-5})
    assert 0.0 < demo.grains_steps_per_s(config, steps=2) < 1e6


class _Still:
    """A stand-in for a Simulation: heights and a grid of three vertices."""

    class grid:
        vertex_count = 3

    def __init__(self):
        self.heights = np.zeros(3)


def test_the_distance_from_the_reference_is_the_rms_and_the_mean_abs_by_hand():
    from chahan.commands.compare import _Track, distance_from

    a, b = _Still(), _Still()
    ta, tb = _Track([], a), _Track([], b)
    areas = np.array([1.0, 2.0, 1.0])
    for k, (ca, cb, ha, hb) in enumerate([((0.0, 0.0), (0.003, 0.004), [1e-3, 0, 0], [0, 0, 0]),
                                          ((0.01, 0.0), (0.01, 0.0), [0, 2e-3, 0], [0, 0, 2e-3])]):
        a.heights, b.heights = np.array(ha), np.array(hb)
        ta.append({"centroid": ca})
        tb.append({"centroid": cb})
    d = distance_from(ta, tb, areas)
    # centroid offsets 5 mm and 0 mm: RMS sqrt(25 / 2); |dh| area means: 1e-3 / 4 and (4e-3 + 2e-3) / 4
    assert d["samples"] == 2
    assert d["centroid_rms_mm"] == pytest.approx(math.sqrt(12.5))
    assert d["height_mae_mm"] == pytest.approx((0.25 + 1.5) / 2)


def test_compare_scores_the_thesis_models_against_every_grain(run_cli, tmp_path):
    out = tmp_path / "c.json"
    code, text, err = run_cli("compare", "--reference", "grains", "--scenario", "tilt-reverse", "--seconds", "0.3",
                              "--json", out, *SMALL)
    assert code == 0, err
    rows = json.loads(out.read_text())["rows"]
    assert [r["model"] for r in rows] == ["grains", "conventional", "proposed", "proposed+noise"]
    for r in rows[1:]:
        d = r["reference"]
        assert d["samples"] == 4 and d["centroid_rms_mm"] >= 0.0 and d["height_mae_mm"] > 0.0
        assert d["spilled_cm3"] == pytest.approx(r["spilled_cm3"] - rows[0]["spilled_cm3"])
    assert "distance from the grains model (in the thesis's pan)" in text
    code, _, err = run_cli("compare", "--reference", "grains", "--scenario", "rest", "--seconds", "0.1",
                           "--ingredients", "pea:1", *SMALL)
    assert code == 0, err
