import os

import pytest

# Tests never open a window unless they ask for one, and never use a real audio device.
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


@pytest.fixture
def run_cli(capsys):
    """Run ``chahan ARGS`` in-process; returns (exit status, stdout, stderr)."""
    from chahan.cli import main

    def run(*args):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse exits for usage errors and --help
            code = exc.code
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
