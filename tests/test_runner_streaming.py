"""Runs of any length (issue 22): the input resampled in chunks, reports written as the run goes,
and Ctrl-C / SIGTERM ending a run with a valid report marked interrupted and a loadable state."""

from __future__ import annotations

import io
import json
import re
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from chahan.runner import JsonObjectStream, ReportStream
from chahan.traces import parse_trace, scenario

def test_chunked_controls_equal_the_whole_resampling():
    """Across chunk boundaries the Controls are the rows of np.interp over all the steps at once."""
    from chahan import traces

    trace = scenario("reversals")
    dt = 1 / 60
    steps = 2 * traces._CHUNK_STEPS + 17
    t = trace.times[0] + dt * np.arange(1, steps + 1)
    whole = np.column_stack([np.interp(t, trace.times, trace.values[:, c]) for c in range(trace.values.shape[1])])
    got = list(trace.controls(dt, steps * dt))
    assert len(got) == steps
    from chahan.control import Control

    for k in (0, traces._CHUNK_STEPS - 1, traces._CHUNK_STEPS, steps - 1):
        want = Control.from_roll_pitch(whole[k, 0], whole[k, 1], whole[k, 2:5])
        assert np.allclose(got[k].orientation, want.orientation, rtol=0, atol=1e-15)
        assert np.array_equal(got[k].acceleration, want.acceleration)


def test_a_run_of_1e9_seconds_allocates_nothing_in_proportion_before_its_first_step():
    trace = parse_trace("t,roll,pitch,ax,ay,az\n0,0,0,0,0,0\n1,0.3,0,0,0,0\n", "two-rows.csv")
    tracemalloc.start()
    controls = trace.controls(1 / 60, 1e9)  # 6e10 steps: 2.4 TB if resampled at once
    first = [next(controls) for _ in range(10)]
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(first) == 10 and peak < 16 * 2**20, f"peak {peak / 2**20:.1f} MiB"


def test_a_stream_closed_midway_is_valid_json():
    buffer = io.StringIO()
    out = JsonObjectStream(buffer)
    out.put("a", 1)
    inner = out.object("reports")
    stream = ReportStream(inner.object("m"), {"schema": "s", "model": "m"})
    stream.samples.append({"t": 0.0})
    stream.samples.append({"t": 0.1})
    stream.abandon("KeyboardInterrupt")
    out.close()
    data = json.loads(buffer.getvalue())
    report = data["reports"]["m"]
    assert report["samples"] == [{"t": 0.0}, {"t": 0.1}] and report["interrupted"] is True
    assert report["interrupted_by"] == "KeyboardInterrupt"


def _report(run_cli, tmp_path, command, seconds):
    """``chahan COMMAND`` on slosh at n = 6 for ``seconds``; its --json report, read back."""
    out = tmp_path / "r.json"
    code, _, err = run_cli(command, "--scenario", "slosh", "--seconds", seconds, "--set", "grid.rings=6",
                           "--json", out)
    assert code == 0, err
    return json.loads(out.read_text())


def test_the_streamed_report_holds_what_the_library_report_holds(run_cli, tmp_path):
    from chahan import Simulation, load_config
    from chahan.runner import simulate_report

    streamed = _report(run_cli, tmp_path, "simulate", 1)
    sim = Simulation(load_config(None, {"grid.rings": 6}), "conventional")
    library = simulate_report(sim, scenario("slosh"), 1.0, {"scenario": "slosh", "kind": "pose"})
    assert streamed["interrupted"] is False and library["interrupted"] is False
    assert streamed["samples"] == json.loads(json.dumps(library["samples"]))
    assert streamed["totals"] == json.loads(json.dumps(library["totals"]))
    assert set(streamed) == set(library)


def test_compare_streams_its_four_reports(run_cli, tmp_path):
    data = _report(run_cli, tmp_path, "compare", 0.3)
    assert [r["model"] for r in data["rows"]] == list(data["reports"]) == ["conventional", "proposed",
                                                                            "proposed+noise", "grains"]
    assert all(len(r["samples"]) == 4 and r["interrupted"] is False for r in data["reports"].values())
    assert data["interrupted"] is False


def _wait_for_time(path: Path, t: float, process, limit: float = 900.0) -> None:
    """Until the report being written holds a sample at time ``t`` or later. The proposed model
    cuts its first lumps near 1 s, where a cold numba cache compiles for minutes; a signal sent
    before then would be waiting on the compiler, not on a step."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        times = re.findall(r'\{"t": ([0-9.e+-]+)', path.read_text()) if path.exists() else []
        if times and float(times[-1]) >= t:
            return
        if process.poll() is not None:
            raise AssertionError(f"the run ended early: {process.communicate()}")
        time.sleep(0.2)
    process.kill()
    raise AssertionError(f"no sample at {t} s came")


@pytest.mark.parametrize("which, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_ends_a_1e7_second_run_with_a_valid_interrupted_report(tmp_path, which, status, process_env):
    report, state = tmp_path / "r.json", tmp_path / "s.npz"
    process = subprocess.Popen([sys.executable, "-m", "chahan", "simulate", "--model", "proposed", "--scenario",
                                "bench", "--seconds", "1e7", "--json", str(report), "--save-state", str(state)],
                               env=process_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_time(report, 3, process)
    process.send_signal(which)
    out, err = process.communicate(timeout=120)  # a step takes milliseconds; generous for a loaded machine
    assert process.returncode == status, (out, err)
    assert "Traceback" not in err and f"interrupted ({which.name})" in out
    data = json.loads(report.read_text())
    assert data["interrupted"] is True and data["interrupted_by"] == which.name
    assert data["seconds"] == 1e7 and data["totals"]["steps"] >= 1
    assert data["samples"][-1]["t"] == pytest.approx(data["totals"]["simulated_seconds"])
    arrays = np.load(state)
    assert int(arrays["step_count"]) == data["totals"]["steps"], "the state is the one reported"


def test_a_signal_ends_compare_with_the_models_done_and_the_one_interrupted(tmp_path, process_env):
    report = tmp_path / "c.json"
    process = subprocess.Popen([sys.executable, "-m", "chahan", "compare", "--scenario", "bench", "--seconds", "1e7",
                                "--set", "grid.rings=6", "--json", str(report)],
                               env=process_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_time(report, 3, process)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130 and "Traceback" not in err, (out, err)
    data = json.loads(report.read_text())
    assert data["interrupted"] is True
    models = [r["model"] for r in data["rows"]]
    assert models == list(data["reports"]) == ["conventional"], "the models not started are left out"
    assert data["rows"][0]["interrupted"] is True and data["reports"]["conventional"]["interrupted_by"] == "SIGINT"
