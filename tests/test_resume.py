"""Resume: a run saved at step k, loaded and stepped to N is the run stepped straight to N, bit
for bit, for every model, with lumps, ingredients and spilled rice alive; bad files get one line."""

import numpy as np
import pytest

from chahan import Simulation, UserError, load_config
from chahan.traces import scenario

SAVE_AT, END = 960, 1020  # the demo: lumps in the pan, spilled ones in flight and at rest


def controls():
    return list(scenario("demo").controls(1 / 60))[:END]


def started(model):
    sim = Simulation(load_config(), model=model)
    sim.add_ingredients("egg:2,shrimp:2,pea:3,carrot:2")
    return sim


def _fresh(sim):
    """At their real size (issue 21 point 8) the demo spills every ingredient of the
    conventional model by the save: one more dropped in just before it, so the save holds
    ingredients in the pan and out of it."""
    sim.add_ingredient("egg", (0.0, 0.0))


@pytest.mark.parametrize("model", ["conventional", "proposed", "proposed+noise"])
def test_saved_loaded_and_run_on_is_bitwise_the_straight_run(model, tmp_path):
    inputs = controls()
    straight = started(model)
    straight.run(inputs[:SAVE_AT])
    _fresh(straight)
    straight.run(inputs[SAVE_AT:])
    first = started(model)
    first.run(inputs[:SAVE_AT])
    _fresh(first)
    if model != "conventional":
        alive = {lump["state"] for lump in first.lumps()}
        assert alive & {"spilled", "flying"} and alive <= {"in_pan", "flying", "spilled"}, \
            "lumps in the air at the save"
        assert len(first.landed_rice()), "spilled rice at rest"
    assert {i["state"] for i in first.ingredients()} == {"in_pan", "spilled"}, "ingredients in and out"
    first.save_state(tmp_path / "k.npz")
    resumed = Simulation.load_state(tmp_path / "k.npz")
    assert resumed.model == model and resumed.step_count == SAVE_AT
    resumed.run(inputs[SAVE_AT:])
    want, got = straight.state_arrays(), resumed.state_arrays()
    assert set(want) == set(got)
    for key in want:
        assert np.asarray(want[key]).dtype == np.asarray(got[key]).dtype, key
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    for a, b in zip(straight.lumps() + straight.ingredients(), resumed.lumps() + resumed.ingredients()):
        np.testing.assert_array_equal(a["positions"], b["positions"])


def test_switching_after_a_resume_is_the_same_as_without(tmp_path):
    inputs = controls()
    straight, first = started("proposed"), started("proposed")
    for sim in (straight, first):
        sim.run(inputs[:SAVE_AT])
    first.save_state(tmp_path / "k.npz")
    resumed = Simulation.load_state(tmp_path / "k.npz")
    for sim in (straight, resumed):
        sim.set_model("conventional")
        sim.run(inputs[SAVE_AT:SAVE_AT + 20])
        sim.set_model("proposed+noise")
        sim.run(inputs[SAVE_AT + 20:])
    for key, value in straight.state_arrays().items():
        np.testing.assert_array_equal(resumed.state_arrays()[key], value, err_msg=key)


def test_a_truncated_or_foreign_file_is_one_line(tmp_path):
    sim = started("proposed")
    sim.run(controls()[:30])
    good = tmp_path / "good.npz"
    sim.save_state(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, heights=np.zeros(3))
    text = tmp_path / "text.npz"
    text.write_text("not a state\n")
    for path, words in ((truncated, "not a readable"), (foreign, "not a chahan state file"),
                        (text, "not a readable"), (tmp_path / "missing.npz", "no such state file")):
        with pytest.raises(UserError) as err:
            Simulation.load_state(path)
        message = str(err.value)
        assert "\n" not in message and str(path) in message and words in message


def test_a_state_file_from_before_the_engines_overflow_counters_resumes_bit_for_bit(tmp_path):
    """Files saved before issue 18's engine split hold six engine counters, not ten, and no
    engine_overflows in the totals: they load (the four new slots start at 0) and run on as the
    straight run does; the engine's kernels never see a short counter array."""
    import json

    inputs = controls()
    straight, first = started("proposed"), started("proposed")
    straight.run(inputs)
    first.run(inputs[:SAVE_AT])
    first.save_state(tmp_path / "new.npz")
    arrays = dict(np.load(tmp_path / "new.npz"))
    arrays["world.own._counters"] = arrays["world.own._counters"][:6]
    counters = json.loads(str(arrays["hybrid.counters"]))
    del counters["totals"]["engine_overflows"]
    arrays["hybrid.counters"] = np.array(json.dumps(counters))
    np.savez(tmp_path / "old.npz", **arrays)
    resumed = Simulation.load_state(tmp_path / "old.npz")
    assert resumed.engine.bodies.state.world._counters.shape == (10,)
    resumed.run(inputs[SAVE_AT:])
    want, got = straight.state_arrays(), resumed.state_arrays()
    for key in want:
        if key == "hybrid.counters":  # the overflows counted from the load on, not from step 0
            continue
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
