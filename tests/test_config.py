import pytest

from chahan.config import FIELDS, default_config, load_config, max_rings_for_memory, parse_override
from chahan.errors import ConfigError


def test_every_key_has_a_unit_doc_and_valid_default():
    for f in FIELDS:
        assert f.doc, f.key
        assert f.coerce(f.default) == f.default, f.key


def test_printed_config_reads_back_identical(tmp_path):
    cfg = load_config(overrides={"grid.rings": 14, "pan.radius": 0.14, "conventional.collapse": False})
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    assert load_config(path) == cfg
    assert load_config(path).grid.rings == 14 and cfg["pan.radius"] == 0.14


def test_layers_defaults_then_file_then_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[grid]\nrings = 12\n[rice]\nvolume = 2e-4\n")
    cfg = load_config(path, {"grid.rings": 16})
    assert cfg.grid.rings == 16                      # override beats file
    assert cfg.rice.volume == 2e-4                   # file beats default
    assert cfg.pan.radius == default_config().pan.radius
    assert cfg.vertex_count == 817


def test_override_values_are_read_as_toml():
    assert parse_override("grid.rings=20") == ("grid.rings", 20)
    assert parse_override("conventional.collapse=false") == ("conventional.collapse", False)
    assert parse_override("sim.dt = 0.01") == ("sim.dt", 0.01)


@pytest.mark.parametrize("overrides,key,fragment", [
    ({"grid.ringz": 3}, "grid.ringz", "unknown config key"),
    ({"grid.rings": 0}, "grid.rings", ">= 1"),
    ({"grid.rings": 2.5}, "grid.rings", "an integer"),
    ({"grid.rings": True}, "grid.rings", "an integer"),
    ({"pan.radius": 0.0}, "pan.radius", "> 0"),
    ({"pan.radius": -1}, "pan.radius", "> 0"),
    ({"pan.radius": "big"}, "pan.radius", "a number"),
    ({"sim.dt": 0}, "sim.dt", "> 0"),
    ({"rice.mu_kinetic": 0.5, "rice.mu_static": 0.4}, "rice.mu_kinetic", "<= rice.mu_static"),
    ({"conventional.collapse": 1}, "conventional.collapse", "true or false"),
    ({"grid.rings": 10**6}, "grid.rings", "more memory than this machine has"),
])
def test_bad_values_name_key_value_and_what_is_allowed(overrides, key, fragment):
    with pytest.raises(ConfigError) as err:
        load_config(overrides=overrides)
    message = str(err.value)
    assert key in message and fragment in message and "\n" not in message


def test_memory_limit_is_generous_but_finite():
    assert 100 <= max_rings_for_memory() < 10**6


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\nrings=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    bad.write_text("[kitchen]\nsalt = 1\n")
    with pytest.raises(ConfigError, match="unknown config section"):
        load_config(bad)


@pytest.mark.parametrize("args,fragment", [
    (["--set", "grid.rings=0"], "grid.rings"),
    (["--set", "pan.radius=-0.1"], "pan.radius"),
    (["--set", "rice.mu_kinetic=0.9"], "rice.mu_kinetic"),
    (["--set", "sim.dt=0"], "sim.dt"),
    (["--set", "nonsense"], "KEY=VALUE"),
    (["--set", "grid.rings=99999999"], "memory"),
])
def test_cli_bad_config_exits_2_with_one_line(run_cli, args, fragment):
    code, out, err = run_cli("config", *args)
    assert code == 2
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_config_round_trip(run_cli, tmp_path):
    code, out, _ = run_cli("config", "--set", "grid.rings=13")
    assert code == 0
    path = tmp_path / "c.toml"
    path.write_text(out)
    assert load_config(path).grid.rings == 13
    code2, out2, _ = run_cli("config", "--config", path)
    assert code2 == 0 and out2 == out


@pytest.mark.parametrize("overrides,key,fragment", [
    ({"grains.length": 0.0}, "grains.length", ">= 0.001"),
    ({"grains.width": 0.006}, "grains.width", "<= grains.length"),
    ({"grains.packing": 0.9}, "grains.packing", "<= 0.74"),
    ({"grains.mu_kinetic": 0.6}, "grains.mu_kinetic", "<= grains.mu_static"),
    ({"grains.substeps": 0}, "grains.substeps", ">= 1"),
    ({"grains.iterations": 1.5}, "grains.iterations", "an integer"),
    ({"pan.shape": "skillet"}, "pan.shape", "one of 'frying', 'wok'"),
    ({"pan.thickness": 0.1}, "pan.thickness", "<= 0.02"),
])
def test_bad_grains_values_name_the_key(overrides, key, fragment):
    with pytest.raises(ConfigError) as err:
        load_config(overrides=overrides)
    message = str(err.value)
    assert key in message and fragment in message and "\n" not in message


def test_grains_defaults_and_the_pan_shape():
    cfg = load_config()
    assert (cfg.grains.length, cfg.grains.width, cfg.grains.packing) == (0.005, 0.0025, 0.6)
    assert cfg.pan.shape == "frying"
    cfg = load_config(overrides={"pan.shape": "wok"})
    assert cfg.pan.shape == "wok"
