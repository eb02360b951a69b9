"""F5 recording replays bit for bit (chahan simulate --trace, play --device trace); raw
accelerometer recordings replay through the live filter; the calibration walk-through."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.control import G_STANDARD
from chahan.devices import open_device
from chahan.devices.evdev_imu import ImuDevice
from chahan.imu import PROFILES, TiltFilter, controls_from_accelerometer
from chahan.devices.recording import AccelerometerRecorder, Recorder
from chahan.devices.settings import Calibration, load_calibration
from chahan.devices.trace_device import TraceDevice
from chahan.simulation import Simulation
from chahan.traces import read_trace

from synthetic_devices import FakeSource, raw_counts, report, specific_force


def live_controls(steps, dt, seed=3):
    """A lively session: a Wii Remote filter tilting, sloshing and shaken (realistic floats)."""
    rng = np.random.default_rng(seed)
    flt = TiltFilter()
    for k in range(steps):
        t = k * dt
        roll = math.radians(25.0) * math.sin(2 * math.pi * 0.4 * t)
        pitch = math.radians(15.0) * math.sin(2 * math.pi * 0.25 * t + 0.5)
        shake = (0.8 * G_STANDARD * math.sin(2 * math.pi * 4 * t), 0.0, 0.0) if 1.0 < t < 1.5 else (0.0, 0.0, 0.0)
        m = specific_force(roll, pitch, shake) + rng.normal(0.0, 0.01, 3)
        flt.update(m, None, dt)
        yield flt.control()


def record_session(path, model, seconds=2.5, seed=7):
    config = load_config(None, {"noise.seed": seed})
    dt = config.sim.dt
    sim = Simulation(config, model=model)
    rec = Recorder(path, model=model, seed=seed, dt=dt, device="wiimote", config=config)
    for control in live_controls(int(round(seconds / dt)), dt):
        sim.step(rec.record(control))
    assert rec.close() == path
    return sim, config


def _same_state(a: dict, b: Simulation):
    """Bit-identical: heights, and every array of the state (lumps included for the hybrid model)."""
    assert a["base_heights"].tobytes() == np.asarray(b.base_heights).tobytes()
    assert a["display_heights"].tobytes() == np.asarray(b.heights).tobytes()
    live = b.state_arrays()
    for key, value in a.items():
        if key == "config_toml":
            continue
        assert np.asarray(value).tobytes() == np.asarray(live[key]).tobytes(), key


@pytest.mark.parametrize("model", ["conventional", "proposed"])
def test_recorded_session_replays_bit_identically(model, tmp_path, run_cli):
    if model != "conventional":
        pytest.importorskip("chahan.hybrid")
    trace_path = tmp_path / "session.csv"
    live, config = record_session(trace_path, model)
    trace = read_trace(trace_path)
    assert trace.kind == "pose" and trace.header["model"] == model and trace.header["seed"] == "7"
    assert float(trace.header["dt"]) == config.sim.dt
    # 1. chahan simulate --trace (the replay line the header gives)
    state = tmp_path / "replay.npz"
    code, out, err = run_cli("simulate", "--model", model, "--config", trace_path.with_suffix(".toml"),
                             "--set", "noise.seed=7", "--trace", trace_path, "--save-state", state)
    assert code == 0, err
    replay = dict(np.load(state))
    assert int(replay["step_count"]) == live.step_count
    _same_state(replay, live)
    if model != "conventional":
        for key in replay:
            if key.startswith("lump"):
                assert np.array_equal(replay[key], live.state_arrays()[key]), key
    # 2. chahan play --device trace FILE: the app steps with what the device polls
    device = open_device(f"trace {trace_path}", keyboard=None)
    sim = Simulation(config, model=model)
    for _ in range(live.step_count):
        sim.step(device.poll(config.sim.dt))
    assert device.ended
    _same_state(sim.state_arrays(), live)
    assert len(sim.lumps()) == len(live.lumps())


def test_recorder_returns_the_control_rebuilt_from_the_row(tmp_path):
    rec = Recorder(tmp_path / "r.csv", model="conventional", seed=0, dt=1 / 60)
    controls = list(live_controls(30, 1 / 60))
    stepped = [rec.record(c) for c in controls]
    rec.close()
    rows = read_trace(tmp_path / "r.csv").sample(1 / 60)
    assert len(rows) == 30
    for c, s, row in zip(controls, stepped, rows):
        assert np.allclose(c.orientation, s.orientation, atol=1e-12)   # the same pose...
        assert s.roll_pitch() == pytest.approx(tuple(row[:2]), abs=1e-15)
        assert np.array_equal(s.acceleration, row[2:5])                # ...exactly as written


def test_recorder_default_path_is_in_the_data_folder(tmp_path):
    rec = Recorder(None, model="conventional", seed=0, dt=1 / 60)
    path = rec.close()
    assert str(path).startswith(str(tmp_path / "data" / "recordings"))
    assert read_trace(path).kind == "pose"


def test_raw_wiimote_recording_replays_through_the_live_mapping(tmp_path):
    """`chahan record wiimote` writes t,mx,my,mz; replay gives the same tilt as live."""
    source = FakeSource("Nintendo Wii Remote Accelerometer")
    cal = Calibration((3.0, -2.0, 5.0), (101.0, 98.0, 100.0), "test")
    path = tmp_path / "raw.csv"
    rec = AccelerometerRecorder(path, "wiimote", PROFILES["wiimote"].range_g, source=source.name,
                                calibration=cal.describe())
    device = ImuDevice(source, PROFILES["wiimote"], cal, on_sample=rec.sample)
    counts = raw_counts(PROFILES["wiimote"], specific_force(math.radians(30), 0.0), cal.zero, cal.counts_per_g)
    for k in range(200):
        source.push(report(500 + k * 0.01, dict(zip(PROFILES["wiimote"].accel_codes, counts))))
        live = device.poll(0.01)
    rec.close()
    trace = read_trace(path)
    assert trace.kind == "accelerometer" and trace.header["device"] == "wiimote"
    assert "counts_per_g" in trace.header["calibration"]
    replayed = list(controls_from_accelerometer(trace, 1 / 60))
    assert abs(math.degrees(replayed[-1].roll_pitch()[0]) - 30.0) < 1.0
    assert np.allclose(replayed[-1].orientation, live.orientation, atol=1e-3)
    device2 = TraceDevice(str(path))
    for _ in range(150):
        c = device2.poll(1 / 60)
    assert abs(math.degrees(c.roll_pitch()[0]) - 30.0) < 1.0


def test_calibration_walkthrough_recovers_zero_and_scale(tmp_path, monkeypatch, run_cli):
    """`chahan calibrate wiimote` with a fake remote that the 'user' turns at each prompt."""
    from chahan.commands import calibrate as cmd

    true = Calibration((6.0, -9.0, 12.0), (96.0, 104.0, -99.0), "truth")
    source = FakeSource("Nintendo Wii Remote Accelerometer", uniq="00:1F:32:12:34:56")
    poses = iter(up for _, up, _ in cmd.POSES)
    state = {"t": 100.0, "up": None}

    def ask(prompt):
        state["up"] = np.array(next(poses))

    def read():
        state["t"] += 0.01
        counts = raw_counts(PROFILES["wiimote"], state["up"], true.zero, true.counts_per_g)
        return report(state["t"], dict(zip(PROFILES["wiimote"].accel_codes, counts)))

    source.read = read
    monkeypatch.setattr("chahan.devices.evdev_imu.open_evdev",
                        lambda kind, calibration=None, **kw: ImuDevice(source, PROFILES[kind], calibration))
    args = type("A", (), {"kind": "wiimote", "seconds": 0.2, "file": None})()
    assert cmd.run(args, ask=ask, sleep=lambda s: None) == 0
    stored = load_calibration("wiimote", "00:1F:32:12:34:56")
    assert np.allclose(stored.zero, true.zero, atol=0.6)
    assert np.allclose(stored.counts_per_g, true.counts_per_g, atol=0.6)


def test_recorded_session_replays_through_render_and_the_play_window(tmp_path, run_cli):
    """The same recording, through `chahan render --trace` and a real `chahan play --device trace`
    window (under Xvfb), ends in the bit-identical state the live session ended in."""
    import os
    import shutil
    import subprocess
    import sys

    pytest.importorskip("chahan.hybrid")
    trace_path = tmp_path / "session.csv"
    live, config = record_session(trace_path, "proposed", seconds=1.5)
    toml = trace_path.with_suffix(".toml")
    state = tmp_path / "render.npz"
    code, out, err = run_cli("render", "--trace", trace_path, "--config", toml, "--out", tmp_path / "frames",
                             "--fps", "10", "--size", "160x90", "--samples", "0", "--no-hud", "--save-state", state)
    assert code == 0, err
    _same_state(dict(np.load(state)), live)
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed (apt-get install xvfb xauth): the window half is not checked")
    state = tmp_path / "play.npz"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 640x360x24", sys.executable, "-m", "chahan", "play",
           "--device", "trace", str(trace_path), "--exit-at-end", "--fps", "0", "--size", "320x180",
           "--config", str(toml), "--save-state", str(state)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, SDL_AUDIODRIVER="dummy"))
    assert done.returncode == 0, done.stderr[-2000:]
    _same_state(dict(np.load(state)), live)
