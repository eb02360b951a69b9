"""``chahan bench``: the files' structure (never the speed: benchmarks are not timed assertions)."""

import csv
import json

import pytest

from chahan.bench import output, thesis


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_table1_quick_writes_its_files(run_cli, tmp_path):
    code, out, err = run_cli("bench", "table1", "--quick", "--out", tmp_path)
    assert code == 0, err
    assert "machine:" in out and "goal:" in out
    with open(tmp_path / "chahan-table1.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == output.TABLE1_COLUMNS
    assert [int(r["rings"]) for r in rows] == list(thesis.TABLE1_RINGS)
    # The vertex counts equal the thesis's exactly.
    assert [int(r["vertices"]) for r in rows] == [t.vertices for t in thesis.TABLE1]
    assert all(r["vertices"] == r["thesis_vertices"] for r in rows)
    for r in rows:
        assert float(r["steps_per_s_median"]) > 0 and float(r["fps_median"]) > 0
        assert float(r["steps_per_s_min"]) <= float(r["steps_per_s_median"]) <= float(r["steps_per_s_max"])
        assert int(r["surface_particles"]) > 0
        assert 0 <= float(r["surface_particles_in_contact_tests_mean"]) <= int(r["surface_particles"])

    report = json.loads((tmp_path / "chahan-table1.json").read_text())
    assert report["schema"] == "chahan.bench.table1/1"
    assert report["command"] == "chahan bench table1 --quick"
    for key in ("cpu", "logical_cpus", "threads", "python", "numpy", "numba", "date", "gl_renderer"):
        assert key in report["machine"]
    assert report["machine"]["threads"] == 1
    plan = report["plan"]
    assert plan["overrides"] == {"proposed.contact_cos": 0.5, "proposed.lump_particles": 2,
                                 "proposed.max_lumps": 100, "proposed.overflow": False}
    assert plan["frame"] == {"width": 1280, "height": 720, "samples": 0}
    assert plan["repeats"] >= 2
    row = report["rows"][0]
    assert len(row["steps_per_s"]["runs"]) == plan["repeats"]
    assert len(row["fps"]["runs"]) == plan["draw_repeats"]
    assert row["thesis"] == {"vertices": 331, "surface_particles": 1795, "in_contact_test": 670, "fps": 20}
    assert [g["vertices"] for g in report["goals"]] == [331, 1261]

    assert _png_size(tmp_path / "chahan-table1.png") == (1500, 460)
    md = (tmp_path / "chahan-table1.md").read_text()
    assert "`chahan bench table1 --quick`" in md and md.count("\n| ") == 1 + len(thesis.TABLE1)


def test_scale_quick_writes_its_files(run_cli, tmp_path):
    code, out, err = run_cli("bench", "scale", "--quick", "--out", tmp_path / "new")
    assert code == 0, err
    with open(tmp_path / "new" / "chahan-scale.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == output.SCALE_COLUMNS
    models = [r for r in rows if r["part"] == "model"]
    assert {r["model"] for r in models} == {"conventional", "proposed", "proposed+noise"}
    assert sorted({int(r["vertices"]) for r in models}) == [331, 1261, 2791]
    assert {r["threads"] for r in rows if r["part"] == "engine"} == {"1"}
    report = json.loads((tmp_path / "new" / "chahan-scale.json").read_text())
    assert report["schema"] == "chahan.bench.scale/1"
    assert set(report["fits"]["models"]) == {"conventional", "proposed", "proposed+noise"}
    assert isinstance(report["fits"]["models"]["conventional"]["all"]["exponent"], float)
    assert report["fits"]["engine"]["1"]["sizes"] == [r["spheres"] for r in report["engine"]]
    assert _png_size(tmp_path / "new" / "chahan-scale.png") == (1200, 480)


@pytest.mark.parametrize("args, message", [
    (("--threads", "0"), "--threads '0': give an integer from 1 to"),
    (("--threads", "many"), "--threads 'many'"),
    (("--repeats", "0"), "--repeats '0'"),
    (("--out", "missing/deeper"), "folder 'missing' does not exist"),
    (("--out", "afile"), "--out 'afile' is a file"),
    (("--scenario", "nope"), "scenario 'nope' is not known"),
])
def test_bad_options_are_one_line_errors(run_cli, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    code, out, err = run_cli("bench", "table1", *args)
    assert code == 2
    assert err.startswith("chahan: error: ") and message in err and err.count("\n") == 1
