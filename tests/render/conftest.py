import pytest


@pytest.fixture(scope="session")
def gl_context():
    """One headless EGL context for every render test (creating one costs ~0.3 s)."""
    from chahan.errors import UserError
    from chahan.render.offscreen import create_headless_context

    try:
        ctx = create_headless_context()
    except UserError as err:
        pytest.skip(f"no headless OpenGL here: {err}")
    yield ctx
    ctx.release()
