"""Numba's threads while frames are drawn.

Headless, the proposed model's particle engine runs on all of numba's threads. While a frame
is drawn every step (``chahan play``, ``render``, ``demo``, the drawn benchmark) the models run
on one: Mesa's llvmpipe rasterises on every core, and numba's OpenMP workers spin-wait a while
after each parallel call, so they take the cores from the drawing; letting them sleep instead
(OMP_WAIT_POLICY=passive) slows the engine far more. The figures: docs/bench.md, "Drawing".
"""

from __future__ import annotations

import functools
from contextlib import contextmanager

__all__ = ["one_thread", "on_one_thread"]


@contextmanager
def one_thread():
    """Numba's kernels run on one thread inside the block (this thread's setting, restored)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def on_one_thread(fn):
    """Decorator: ``fn`` runs inside :func:`one_thread`."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_thread():
            return fn(*args, **kwargs)
    return wrapper
