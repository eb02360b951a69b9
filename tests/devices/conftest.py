"""Fixtures of the device tests (helpers: synthetic_devices.py)."""

import pytest

from synthetic_devices import FakeKeyboard


@pytest.fixture(autouse=True)
def _own_config_dir(tmp_path, monkeypatch):
    """Never read or write the real user's config or data folder."""
    monkeypatch.setenv("CHAHAN_CONFIG_DIR", str(tmp_path / "config"))
    monkeypatch.setenv("CHAHAN_DATA_DIR", str(tmp_path / "data"))


@pytest.fixture
def keyboard():
    return FakeKeyboard()
