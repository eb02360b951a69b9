"""Issue 22 in the drawing commands: an interrupted render is a playable video ending where it
stopped; ``play --frames N`` draws N; a missing controller is said on the terminal."""

import json
import shutil
import subprocess
import sys

import pytest


class StopAfter:
    """A stand-in for runner.StopSignals that is requested after ``checks`` looks."""

    def __init__(self, checks: int):
        self.checks, self.signal = checks, "SIGINT"

    @property
    def requested(self) -> bool:
        self.checks -= 1
        return self.checks < 0


def test_an_interrupted_render_is_a_playable_video_and_a_state_of_the_steps_done(tmp_path, needs_gl):
    from chahan import load_config
    from chahan.app.video import render_trace
    from chahan.render.settings import RenderSettings
    from chahan.traces import scenario
    import imageio.v2 as imageio
    import numpy as np

    out, state = tmp_path / "v.mp4", tmp_path / "s.npz"
    config = load_config(None, {"grid.rings": 6})
    summary = render_trace(config, scenario("slosh"), str(out), model="conventional", seconds=1e7, fps=10,
                           settings=RenderSettings(width=160, height=90, samples=0, hud=False),
                           save_state=state, stop=StopAfter(40))
    assert summary["interrupted"] and 0 < summary["frames"] < 10
    frames = imageio.mimread(str(out))
    assert len(frames) == summary["frames"] and frames[0].shape[:2] == (90, 160)
    assert int(np.load(state)["step_count"]) == summary["steps"]


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (apt-get install xvfb xauth)")
def test_play_frames_n_draws_n_and_a_missing_controller_is_said(tmp_path, process_env):
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 640x360x24", sys.executable, "-m", "chahan", "play", "--model",
           "conventional", "--set", "grid.rings=6", "--size", "320x180", "--device", "wiimote", "--frames", "5",
           "--json", str(tmp_path / "p.json")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=process_env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "5 frames" in done.stdout, done.stdout
    assert json.loads((tmp_path / "p.json").read_text())["frames"] == 5
    said = [line for line in done.stderr.splitlines() if line.startswith("chahan play:")]
    assert len(said) == 1 and "Wii Remote" in said[0] and "keyboard" in said[0], done.stderr


def test_the_side_by_side_video_is_the_size_it_asks_for(tmp_path, needs_gl, run_cli):
    import imageio.v2 as imageio

    out = tmp_path / "sbs.mp4"
    code, _, err = run_cli("render", "--scenario", "rest", "--side-by-side", "--seconds", "0.1", "--fps", "10",
                           "--samples", "0", "--set", "grid.rings=4", "--out", out)
    assert code == 0 and err == "", err  # no padding warning from ffmpeg
    assert imageio.mimread(str(out))[0].shape == (540, 1920, 3)
