"""The model stepping on a worker while a frame is drawn (chahan.app.pipeline): the same
simulation as one step after another, every frame the state after the frames before it."""

import time

import numpy as np
import pytest

from chahan.app.pipeline import FramePipeline
from chahan.app.session import ScriptedDevice, Session
from chahan.config import load_config
from chahan.simulation import Simulation
from chahan.traces import scenario

DT = 1.0 / 60.0
FRAMES = 24


def drawn_state(view) -> np.ndarray:
    """What a frame shows of the rice: every grain's centre, or the heightfield."""
    if view.grains is not None:
        return np.asarray(view.grains["centres"], dtype=float).copy()
    return np.asarray(view.heights, dtype=float).copy()


def sim_state(sim) -> np.ndarray:
    return sim.grain_positions().copy() if sim.model == "grains" else np.asarray(sim.heights, dtype=float).copy()


@pytest.fixture(scope="module", params=["conventional", "grains"])
def model_run(request):
    """(config, model, the state after each of the steps 0..S by plain stepping)."""
    config = load_config(None, {"rice.volume": 2.0e-5} if request.param == "grains" else {})
    sim = Simulation(config, request.param)
    device = ScriptedDevice(scenario("tilt-left-right"), DT)
    states = [sim_state(sim)]
    for _ in range(6 * FRAMES):
        sim.step(device.poll(DT))
        states.append(sim_state(sim))
    return config, request.param, states


@pytest.mark.parametrize("overlap", [False, True])
def test_each_frame_shows_the_state_after_the_frames_before_it(model_run, overlap):
    config, model, states = model_run
    session = Session(Simulation(config, model), ScriptedDevice(scenario("tilt-left-right"), DT))
    rng = np.random.default_rng(7)
    shown = []

    def draw(view):
        time.sleep(0.004)  # the worker steps meanwhile: a view sharing its arrays would change
        shown.append(drawn_state(view))

    with FramePipeline(session, overlap=overlap) as pipeline:
        pipeline.step_limit = lambda: None  # the clock's steps alone: the same whatever the timings
        taken = [pipeline.frame(float(rng.uniform(0.0, 3.5 * DT)), draw) for _ in range(FRAMES)]
    counts = pipeline.drawn_steps
    assert counts == list(np.cumsum([0] + taken[:-1]))  # frame k: after frames 0..k-1's steps
    assert sum(taken) > FRAMES  # frames of more than one step, and of none
    assert 0 in taken
    for k, state in zip(counts, shown):
        np.testing.assert_array_equal(state, states[k])  # bit for bit
    np.testing.assert_array_equal(sim_state(session.sim), states[session.sim.step_count])


def test_a_slow_model_takes_the_steps_that_fit_in_a_frames_drawing():
    session = Session(Simulation(), ScriptedDevice(scenario("tilt-left-right"), DT))
    pipeline = FramePipeline(session, overlap=False)
    assert pipeline.step_limit() is None  # not measured yet: the clock's own cap
    pipeline.draw_s, pipeline.step_s = 0.030, 0.057   # a step longer than a 30 FPS frame: one
    assert pipeline.step_limit() == 1
    pipeline.draw_s, pipeline.step_s = 0.025, 0.014   # two fit in 1/30 s: 60 steps/s at 30 FPS
    assert pipeline.step_limit() == 2
    pipeline.draw_s, pipeline.step_s = 0.050, 0.007   # those hidden behind a longer drawing
    assert pipeline.step_limit() == 7
    session.update(0.0)
    assert session.update(0.5, limit=1) == 1 and session.clock.behind
