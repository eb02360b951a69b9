import os
from pathlib import Path

import pytest
from hypothesis import settings

# Tests never open a window unless they ask for one, and never use a real audio device.
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

# Fixed seeds: hypothesis draws the same examples on every run and every machine (unseeded, one
# draw in many once failed a run that all the others had passed), and no example database replays
# what another run found; a failure it finds is kept as an explicit @example of its test.
settings.register_profile("chahan", derandomize=True, database=None)
settings.load_profile("chahan")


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


@pytest.fixture
def process_env():
    """The environment for ``python -m chahan`` in a child process: the same chahan this process
    imported (CI installs the package, not editable; a child reading src/ would compile numba's
    kernels again into another cache, minutes on a cold machine)."""
    import chahan

    return dict(os.environ, SDL_AUDIODRIVER="dummy", PYTHONPATH=str(Path(chahan.__file__).resolve().parents[1]))


@pytest.fixture
def needs_gl():
    """Skip where this machine has no headless OpenGL (Mesa's EGL)."""
    from chahan.errors import UserError
    from chahan.render.offscreen import create_headless_context

    try:
        create_headless_context().release()
    except UserError as err:
        pytest.skip(f"no headless OpenGL here: {err}")
