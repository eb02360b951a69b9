"""`chahan simulate` end to end: the JSON report, the saved state, the library's heights, `python -m chahan`."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from chahan import Simulation, load_config
from chahan.runner import SCHEMA, simulate_report
from chahan.traces import scenario


def test_simulate_writes_report_and_state(run_cli, tmp_path):
    out, state = tmp_path / "r.json", tmp_path / "s.npz"
    code, text, err = run_cli("simulate", "--model", "conventional", "--scenario", "tilt-reverse",
                              "--seconds", "3", "--json", out, "--save-state", state, "--set", "grid.rings=12")
    assert code == 0, err
    assert "steps/s" in text and "volume error" in text
    report = json.loads(out.read_text())
    assert report["schema"] == SCHEMA and report["model"] == "conventional"
    assert report["input"] == {"scenario": "tilt-reverse", "kind": "pose"}
    assert report["config"]["grid"]["rings"] == 12
    samples = report["samples"]
    assert len(samples) == 31  # t = 0, 0.1, ..., 3.0
    assert [round(s["t"], 6) for s in samples[:3]] == [0.0, 0.1, 0.2]
    for s in samples:
        assert set(s) >= {"t", "centroid", "volumes", "rim_fraction", "noise_condition"}
        assert set(s["volumes"]) >= {"base", "display", "lumps", "spilled", "initial"}
        assert abs(s["volumes"]["display"] - s["volumes"]["initial"]) < 1e-9 * s["volumes"]["initial"]
        assert 0.0 <= s["rim_fraction"] <= 1.0
    assert report["totals"]["steps"] == 180 and report["totals"]["volume_error_max"] < 1e-12
    assert report["timing"]["steps_per_s"] > 0
    arrays = np.load(state)
    assert arrays["base_heights"].shape == (469,) and str(arrays["model"]) == "conventional"


def test_same_run_through_the_library_gives_the_same_heights(run_cli, tmp_path):
    state = tmp_path / "s.npz"
    assert run_cli("simulate", "--scenario", "shake", "--save-state", state)[0] == 0
    sim = Simulation(load_config(), model="conventional")
    sim.run(scenario("shake").controls(sim.config.sim.dt))
    assert np.array_equal(np.load(state)["base_heights"], sim.heights)


def test_python_dash_m_and_console_script():
    done = subprocess.run([sys.executable, "-m", "chahan", "scenarios"], capture_output=True, text=True)
    assert done.returncode == 0 and "tilt-reverse" in done.stdout
    done = subprocess.run([sys.executable, "-m", "chahan", "simulate", "--scenario", "nope"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.startswith("chahan: error: scenario 'nope'")
    assert "Traceback" not in done.stderr


def test_docs_report_md_names_every_key_of_a_report():
    sim = Simulation(load_config(overrides={"grid.rings": 10}), model="proposed")
    sim.add_ingredient("egg")
    report = simulate_report(sim, scenario("spill"), 0.2, {"scenario": "spill"})
    grains = Simulation(load_config(overrides={"grid.rings": 10, "rice.volume": 2e-5}), model="grains")
    grains_report = simulate_report(grains, scenario("spill"), 0.1, {"scenario": "spill"})

    def keys(d):
        for k, v in d.items():
            yield k
            if isinstance(v, dict) and k not in ("config", "ingredients"):  # their keys are data
                yield from keys(v)

    doc = (Path(__file__).resolve().parents[2] / "docs" / "report.md").read_text()
    named = [*keys(report), *keys(report["samples"][-1]), *keys(grains_report), *keys(grains_report["samples"][-1])]
    missing = sorted({k for k in named if f"`{k}`" not in doc})
    assert not missing, f"docs/report.md does not name {missing}"


def test_simulate_resumed_from_a_state_file_ends_as_the_straight_run(run_cli, tmp_path):
    common = ["--scenario", "spill"]
    first = ["simulate", "--model", "proposed", "--ingredients", "egg:2,pea:2", *common]
    assert run_cli(*first, "--seconds", "2", "--save-state", tmp_path / "half.npz")[0] == 0
    assert run_cli(*first, "--seconds", "4", "--save-state", tmp_path / "straight.npz")[0] == 0
    code, out, _ = run_cli("simulate", *common, "--seconds", "4", "--load-state", tmp_path / "half.npz",
                           "--save-state", tmp_path / "resumed.npz", "--json", tmp_path / "r.json")
    assert code == 0 and out.startswith("proposed: 240 steps")
    straight, resumed = np.load(tmp_path / "straight.npz"), np.load(tmp_path / "resumed.npz")
    assert sorted(straight.files) == sorted(resumed.files)
    for key in straight.files:
        np.testing.assert_array_equal(resumed[key], straight[key], err_msg=key)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["samples"][0]["t"] == 2.0 and report["samples"][-1]["t"] == 4.0


def test_simulate_load_state_refuses_what_the_file_carries_and_bad_files(run_cli, tmp_path):
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 truncated")
    for args, words in ((["--load-state", tmp_path / "missing.npz"], "no such state file"),
                        (["--load-state", tmp_path / "bad.npz"], "not a readable"),
                        (["--load-state", tmp_path / "bad.npz", "--model", "proposed"], "drop --model"),
                        (["--load-state", tmp_path / "bad.npz", "--set", "grid.rings=12"], "drop --set")):
        code, out, err = run_cli("simulate", "--scenario", "spill", *args)
        assert code == 2 and len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err
