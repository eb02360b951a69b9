"""chahan lesson (issue 23, point 3): the card's parts against hand computations, a chef's toss
scores better than a pan held still on the burner, and the same lesson scores the same bit for bit."""

import json

import numpy as np
import pytest

from chahan.lesson import CHEF_RATE, WEIGHTS, part_scores
from chahan.metrics import lacey_index


def test_lacey_index_is_zero_apart_about_one_at_random_and_as_defined_between():
    rng = np.random.default_rng(4)
    cell = rng.integers(0, 40, 4000)
    assert lacey_index(cell < 20, cell) == 0.0  # each cell one kind
    assert lacey_index(rng.random(4000) < 0.3, cell) == pytest.approx(1.0, abs=0.05)
    # half mixed: in each cell of the first kind, a quarter of the grains swapped, by hand
    label = cell < 20
    swap = rng.random(4000) < 0.25
    label = label ^ swap
    counts = np.bincount(cell)
    frac = np.bincount(cell, weights=label) / counts
    p = label.mean()
    s2 = (counts * (frac - p) ** 2).sum() / counts.sum()
    s0, sr = p * (1 - p), p * (1 - p) / counts.mean()
    assert lacey_index(label, cell) == pytest.approx((s0 - s2) / (s0 - sr), rel=1e-12, abs=0.0)
    assert lacey_index(np.ones(10, bool), np.zeros(10, int)) == 0.0  # one kind only: not a NaN


def test_the_parts_of_a_card_by_hand():
    card = {"evenness": 0.8, "burnt_fraction": 0.01, "spilled_fraction": 0.06, "toss_rate_hz": 3.5,
            "mixing_index": 0.4}
    parts = part_scores(card)
    rate, spread = CHEF_RATE
    assert parts == pytest.approx({"evenness": 0.8, "burnt": 0.8, "spilled": 0.0,
                                   "rhythm": 1 - (3.5 - rate - spread) / (rate - spread), "mixing": 0.4})
    assert part_scores({**card, "toss_rate_hz": 2.5})["rhythm"] == 1.0  # within the chefs' spread
    assert part_scores({**card, "toss_rate_hz": 0.0})["rhythm"] == 0.0
    assert sum(WEIGHTS.values()) == 100.0


# A hot pan and little free water so a still pan burns its bottom grains within the lesson
# (at the defaults that takes about a minute); a portion deep enough to lie in layers.
HOT = ["--set", "rice.volume=1e-4", "--set", "heat.pan_temperature=340", "--set", "heat.bound_moisture=0.57",
       "--set", "heat.burn_time=2", "--set", "toss.count=60"]


@pytest.fixture(scope="module")
def cards(tmp_path_factory):
    from chahan.cli import main

    out = {}
    for name in ("toss", "rest"):
        folder = tmp_path_factory.mktemp(name)
        assert main(["lesson", "--scenario", name, "--seconds", "20", "--out", str(folder), *HOT]) == 0
        out[name] = json.loads((folder / "lesson.json").read_text())
        assert (folder / "lesson.png").stat().st_size > 10_000
    return out


def test_a_chefs_toss_scores_better_than_a_still_pan_on_every_part(cards):
    # measured 2026-12-18: evenness 0.70 / 0.13, burnt 0.2 % / 48 %, mixing 0.99 / 0.06, score 89 / 20
    chef, still = cards["toss"], cards["rest"]
    assert chef["evenness"] > still["evenness"] + 0.4
    assert chef["burnt_fraction"] < still["burnt_fraction"] - 0.2
    assert chef["spilled_fraction"] <= still["spilled_fraction"] + 0.005  # a still pan spills nothing
    assert chef["toss_rate_hz"] == pytest.approx(2.7, abs=0.1) and still["toss_rate_hz"] == 0.0
    assert chef["mixing_index"] > still["mixing_index"] + 0.5
    assert chef["score"] > still["score"] + 50


def test_the_same_lesson_scores_the_same_bit_for_bit(tmp_path):
    from chahan.cli import main

    runs = []
    for k in range(2):
        folder = tmp_path / f"run{k}"
        assert main(["lesson", "--scenario", "toss", "--seconds", "1.5", "--out", str(folder),
                     "--set", "rice.volume=1e-5"]) == 0
        runs.append((folder / "lesson.json").read_text())
    assert runs[0] == runs[1]


@pytest.mark.parametrize("argv,fragment", [
    (["lesson", "--scenario", "toss"], "--out DIR is needed"),
    (["lesson", "--scenario", "toss", "--out", "x", "--set", "heat.pan_temperature=900"], "heat.pan_temperature"),
])
def test_bad_lesson_input_is_one_line_and_status_2(run_cli, argv, fragment):
    code, out, err = run_cli(*argv)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1


def test_the_window_lesson_without_a_display_says_how_to_take_it(run_cli, monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, out, err = run_cli("lesson", "--out", tmp_path / "x")
    assert code == 2 and "needs a display" in err and "--scenario" in err and len(err.strip().splitlines()) == 1


def test_following_a_teacher_by_hand():
    from chahan.lesson import follow_score

    period = 1 / 2.7
    teacher = [1.0, 1.37, 1.74, 2.11]
    assert follow_score(teacher, teacher, period) == {"hits": 1.0, "timing": 1.0, "follow": 1.0}
    late = [t + 0.05 for t in teacher]
    s = follow_score(late, teacher, period)
    assert s["hits"] == 1.0 and s["timing"] == pytest.approx(1 - 0.05 / (0.5 * period))
    s = follow_score([1.0, 1.74], teacher, period)  # half the tosses, on time
    assert s["hits"] == 0.5 and s["follow"] == 0.5
    assert follow_score([], teacher, period)["follow"] == 0.0 and follow_score(teacher, [], period)["follow"] == 0.0


def write_trace(path, trace):
    from chahan.traces import POSE_MOTION

    rows = np.column_stack([trace.times, trace.values])
    path.write_text(",".join(POSE_MOTION) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")


def test_a_learner_on_the_teachers_beat_follows_it_and_one_off_it_does_not(tmp_path):
    from chahan.cli import main
    from chahan.config import load_config
    from chahan.traces import scenario

    teacher = tmp_path / "chef.csv"
    write_trace(teacher, scenario("toss", load_config(None, {"toss.count": 10})))
    follows = {}
    for frequency in (2.7, 1.9):
        folder = tmp_path / f"f{frequency}"
        assert main(["lesson", "--scenario", "toss", "--seconds", "3", "--teacher", str(teacher), "--out", str(folder),
                     "--set", "rice.volume=1e-5", "--set", f"toss.frequency={frequency}", "--set", "toss.count=10"]) == 0
        follows[frequency] = json.loads((folder / "lesson.json").read_text())["teacher"]["follow"]
    assert follows[2.7] > 0.95 and follows[1.9] < 0.6


@pytest.mark.skipif(__import__("shutil").which("xvfb-run") is None, reason="xvfb-run is not installed")
def test_the_lesson_in_a_real_window_ends_with_its_card_and_the_teachers_pan(tmp_path):
    import os
    import subprocess
    import sys

    from chahan.config import load_config
    from chahan.traces import scenario

    teacher = tmp_path / "chef.csv"
    write_trace(teacher, scenario("toss", load_config(None, {"toss.count": 4})))
    env = dict(os.environ, SDL_AUDIODRIVER="dummy", XDG_DATA_HOME=str(tmp_path / "data"))
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x720x24", sys.executable, "-m", "chahan", "lesson",
           "--device", "keyboard", "--seconds", "0.25", "--frames", "60", "--teacher", str(teacher),
           "--set", "rice.volume=1e-5"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "score" in done.stdout and "following the teacher" in done.stdout, done.stdout
    cards = list((tmp_path / "data").rglob("lesson.json"))
    assert len(cards) == 1 and (cards[0].parent / "lesson.png").exists()
    card = json.loads(cards[0].read_text())
    assert card["seconds"] >= 0.25 and "teacher" in card
