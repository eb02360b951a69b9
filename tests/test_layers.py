"""Imports point one way (HOUSE.md): the simulation and its runner never import a device, the
renderer, the app or the CLI."""

import subprocess
import sys


def test_the_simulation_layer_imports_no_device_viewer_or_cli():
    code = ("import sys, chahan, chahan.runner, chahan.report, chahan.metrics; "
            "print(' '.join(m for m in sys.modules if m.startswith('chahan.') and m.split('.')[1] in "
            "('devices', 'render', 'app', 'commands', 'cli')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "", f"imported: {out.strip()}"
