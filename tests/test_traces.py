import math

import numpy as np
import pytest

from chahan.errors import TraceError
from chahan.traces import parse_trace, read_trace, scenario, scenario_names


def test_builtin_scenarios_are_listed_and_valid():
    names = scenario_names()
    assert {"rest", "tilt-left-right", "tilt-reverse", "shake"} <= set(names)
    for name in names:
        trace = scenario(name)
        assert trace.kind == "pose" and trace.duration > 0 and trace.header.get("description")


def test_pose_trace_resamples_linearly_and_holds_the_end():
    trace = parse_trace("t,roll,pitch,ax,ay,az\n0,0,0,0,0,0\n1,1,0,0,0,2\n", "x.csv")
    values = trace.sample(0.25, seconds=1.5)
    np.testing.assert_allclose(values[:, 0], [0.25, 0.5, 0.75, 1, 1, 1])
    np.testing.assert_allclose(values[:, 4], [0.5, 1.0, 1.5, 2, 2, 2])


def test_samples_on_recorded_times_are_bit_exact():
    dt = 1.0 / 60.0
    t = 0.0 + dt * np.arange(0, 50)
    values = np.random.default_rng(1).uniform(-0.5, 0.5, size=(50, 5))
    text = "t,roll,pitch,ax,ay,az\n" + "\n".join(",".join(repr(float(v)) for v in (ti, *row))
                                                  for ti, row in zip(t, values))
    got = parse_trace(text, "rec.csv").sample(dt, seconds=49 * dt)
    assert np.array_equal(got, values[1:])


def test_accelerometer_trace_gives_controls():
    trace = parse_trace("# device: wiimote\nt,mx,my,mz\n0,0,0,1\n0.1,0,0,1\n", "w.csv")
    assert trace.kind == "accelerometer" and trace.header["device"] == "wiimote"
    controls = list(trace.controls(0.05))
    assert len(controls) == 2
    assert controls[0].tilt()[0] == pytest.approx(0.0)


def test_equal_times_keep_the_last_row():
    trace = parse_trace("t,mx,my,mz\n0,0,0,1\n0,0.1,0,1\n1,0,0,1\n", "w.csv")
    assert len(trace.times) == 2 and trace.values[0, 0] == 0.1


@pytest.mark.parametrize("text,fragment", [
    ("", "is empty"),
    ("# only a comment\n", "is empty"),
    ("t,mx,my,mz\n", "no samples"),
    ("t,mx,my\n0,0,0\n", "missing column(s) mz"),
    ("t,roll,pitch,ax,ay\n0,0,0,0,0\n", "missing column(s) az"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,abc,1\n", "line 3: field 'my' is 'abc', not a number"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,nan,1\n", "line 3: field 'my'"),
    ("t,mx,my,mz\n0,0,0,inf\n", "line 2: field 'mz'"),
    ("t,mx,my,mz\n0,0,0,1\n0.2,0,0,1\n0.1,0,0,1\n", "line 4: time goes backwards"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,9,1\n", "line 3: field 'my' = 9 g is beyond"),
    ("# device: wiimote\nt,mx,my,mz\n0,0,0,1\n0.1,0,5.5,1\n", "wiimote range"),
    ("t,roll,pitch,ax,ay,az\n0,2,0,0,0,0\n", "line 2: field 'roll'"),
    ("t,roll,pitch,ax,ay,az\n0,0,0,500,0,0\n", "line 2: field 'ax'"),
    ("t,mx,my,mz\n0,0,0\n", "line 2: has 3 fields, expected 4"),
])
def test_bad_traces_name_file_and_line(text, fragment):
    with pytest.raises(TraceError) as err:
        parse_trace(text, "bad.csv")
    assert "trace 'bad.csv'" in str(err.value) and fragment in str(err.value)


@pytest.mark.parametrize("text,fragment", [
    ("", "is empty"),
    ("t,mx,my\n0,0,0\n", "missing column"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,abc,1\n", "line 3"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,nan,1\n", "line 3"),
    ("t,mx,my,mz\n0,0,0,1\n0.2,0,0,1\n0.1,0,0,1\n", "backwards"),
    ("t,mx,my,mz\n0,0,0,1\n0.1,0,20,1\n", "beyond"),
])
def test_cli_bad_trace_exits_2(run_cli, tmp_path, text, fragment):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, out, err = run_cli("simulate", "--trace", path)
    assert code == 2
    assert str(path) in err and fragment in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_missing_trace_and_bad_values(run_cli, tmp_path):
    code, _, err = run_cli("simulate", "--trace", tmp_path / "nope.csv")
    assert code == 2 and "does not exist" in err
    code, _, err = run_cli("simulate", "--scenario", "rest", "--seconds", "-1")
    assert code == 2 and "--seconds" in err
    code, _, err = run_cli("simulate")
    assert code == 2 and "--scenario" in err
    code, _, err = run_cli("simulate", "--scenario", "rest", "--model", "soup")
    assert code == 2 and "--model" in err
    code, _, err = run_cli("simulate", "--scenario", "rest", "--json", tmp_path / "no" / "such" / "r.json")
    assert code == 2 and "does not exist" in err


def test_read_trace_file(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("t,roll,pitch,ax,ay,az\n0,0,0,0,0,0\n1,%r,0,0,0,0\n" % (math.pi / 4))
    assert read_trace(path).values[-1, 0] == pytest.approx(math.pi / 4)
