"""The render, demo and play commands end to end (headless EGL; play under Xvfb)."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from chahan.cli import main


@pytest.fixture(autouse=True)
def _gl(needs_gl):
    """Every test here draws."""


def test_render_png_frames(tmp_path, capsys):
    out = tmp_path / "frames"
    rc = main(["render", "--scenario", "tilt-left-right", "--model", "conventional", "--seconds", "0.4",
               "--fps", "10", "--size", "320x180", "--samples", "0", "--out", str(out)])
    assert rc == 0
    files = sorted(out.glob("frame-*.png"))
    assert len(files) == 4
    image = np.asarray(Image.open(files[-1]))
    assert image.shape == (180, 320, 3) and image.std() > 10
    assert "rendered 4 frames" in capsys.readouterr().out


def test_render_side_by_side_mp4(tmp_path):
    out = tmp_path / "compare.mp4"
    rc = main(["render", "--scenario", "slosh", "--side-by-side", "--seconds", "0.2", "--fps", "10",
               "--size", "480x160", "--samples", "0", "--out", str(out)])
    assert rc == 0 and out.stat().st_size > 1000
    import imageio.v2 as imageio

    frames = imageio.mimread(str(out))
    assert len(frames) == 2 and frames[0].shape[:2] == (160, 480)


@pytest.mark.skipif(__import__("numba").config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_frames_are_drawn_with_the_models_on_one_thread(tmp_path):
    # llvmpipe draws on every core; the engine's parallel kernels would take them (app/threads.py)
    import numba

    from chahan import load_config
    from chahan.app.video import render_trace
    from chahan.traces import scenario

    seen = []
    before = numba.get_num_threads()
    render_trace(load_config(), scenario("slosh"), str(tmp_path / "frames"), model="proposed", seconds=0.2,
                 fps=10, setup=lambda sim: seen.append(numba.get_num_threads()))
    assert seen == [1], "the model stepped on one thread while frames were drawn"
    assert numba.get_num_threads() == before >= 2, "and numba's threads are back afterwards"


@pytest.mark.parametrize("out", ["x.gif", "missing-folder/x.mp4"])
def test_render_refuses_a_bad_out(tmp_path, capsys, out):
    rc = main(["render", "--scenario", "rest", "--out", str(tmp_path / out)])
    assert rc == 2
    assert "--out" in capsys.readouterr().err


def test_play_without_a_display_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["play", "--frames", "3"]) == 2
    assert "needs a display" in capsys.readouterr().err


def test_demo_without_a_display_renders_the_video_and_pngs(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--seconds", "2.5", "--set", "grid.rings=8"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "chahan-demo.mp4").stat().st_size > 1000
    assert (tmp_path / "chahan-demo-1.png").exists()
    assert "chahan-demo.mp4" in out


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (apt-get install xvfb xauth)")
def test_play_opens_a_real_window_under_xvfb(tmp_path):
    env = dict(os.environ, SDL_AUDIODRIVER="dummy")
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x720x24", sys.executable, "-m", "chahan", "play",
           "--model", "conventional", "--frames", "300", "--json", str(tmp_path / "play.json")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "300 frames" in done.stdout or "301 frames" in done.stdout, done.stdout
    assert "frame time mean" in done.stdout
    import json

    summary = json.loads((tmp_path / "play.json").read_text())
    assert summary["frames"] >= 300 and summary["mean_ms"] > 0
