"""The model's steps and the drawing of a frame at the same time, on two threads.

Drawn one after the other a frame costs the steps plus the drawing; here the steps the wall
clock owes for the next frame run on a worker thread while this frame is drawn, from a
snapshot of the state before them (:meth:`FrameView.detached`), so a frame costs the longer
of the two. The grains model's kernels release the GIL (``nogil``), so the drawing's Python
runs beside them; llvmpipe's threads rasterise on the cores either leaves.

The simulation is the one a sequential loop makes: the same steps in the same order, each
with the Control its device gives (polled on the worker, while the window's events wait for the
next frame), and every frame shows the state after all the steps of the frames before it, in
order: frame k is drawn from the state after the steps frames 0..k-1 took.

When the model is slower than real time, a frame takes at most as many steps as fit in the
longer of its drawing's time and :data:`FRAME_BUDGET` (1/30 s), and at least one: steps hidden
behind the drawing cost nothing, and up to 30 FPS the frames may stretch for the model's sake;
beyond that more steps a frame would only make the frames longer without simulating faster
(they run one after another). The time owed beyond is dropped (the HUD says the machine cannot
keep up), instead of each frame taking the clock's six steps.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

from chahan.app.threads import one_thread

__all__ = ["FramePipeline"]

_SMOOTH = 0.2  # weight of the newest sample in the running step and draw times
FRAME_BUDGET = 1.0 / 30.0  # [s] a frame may stretch to this for the steps owed (>= 30 FPS)


class FramePipeline:
    """Draws frame k while the steps owed for frame k + 1 run: ``frame(elapsed, draw)``.

    ``session``: a :class:`chahan.app.session.Session` (its ``frame_view``, ``update`` and the
    step times it keeps). ``overlap`` False: the same calls, one after the other on this
    thread (the step-then-draw loop, for comparison). The worker runs the models on one of
    numba's threads (app/threads.py)."""

    def __init__(self, session, overlap: bool = True):
        self.session = session
        self.overlap = overlap
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="chahan-model") if overlap else None
        self.draw_s = 0.0        # [s] running time of drawing a frame (this thread)
        self.step_s = 0.0        # [s] running CPU time of one model step (the worker's thread)
        self.drawn_steps: list[int] = []   # the step count of the state each frame showed

    def step_limit(self) -> int | None:
        """Most steps the next frame takes: those that fit in the longer of the drawing's time
        and FRAME_BUDGET, at least one; None (the clock's own cap) before both times are known."""
        if self.draw_s <= 0.0 or self.step_s <= 0.0:
            return None
        return max(1, int(max(self.draw_s, FRAME_BUDGET) / self.step_s))

    def _update(self, elapsed: float, limit: int | None) -> tuple[int, float]:
        with one_thread():
            # The steps' CPU time (this thread's, where numba runs them on one thread), not their
            # wall time: on a loaded machine a step drawn beside stretches, and the frames would
            # take ever fewer steps than the machine can do in a drawing's time.
            t = time.thread_time()
            steps = self.session.update(elapsed, limit=limit)
            return steps, time.thread_time() - t

    def frame(self, elapsed: float, draw) -> int:
        """One frame: ``draw(view)`` the state now while the steps ``elapsed`` [s] of wall time
        owe run; returns the steps taken. ``draw`` must not touch the session's simulation."""
        view = self.session.frame_view().detached()
        self.drawn_steps.append(self.session.sim.step_count)
        limit = self.step_limit() if self.overlap else None
        if self.overlap:
            pending = self._pool.submit(self._update, elapsed, limit)
        t = time.perf_counter()
        draw(view)
        drawn = time.perf_counter() - t
        steps, stepping = pending.result() if self.overlap else self._update(elapsed, limit)
        self.draw_s = drawn if self.draw_s == 0.0 else (1 - _SMOOTH) * self.draw_s + _SMOOTH * drawn
        if steps:
            per = stepping / steps
            self.step_s = per if self.step_s == 0.0 else (1 - _SMOOTH) * self.step_s + _SMOOTH * per
        return steps

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
