"""The fixed-step accumulator: the simulation advances by ``dt`` of wall-clock time, never
by the render rate (SPEC 1, Decision: fixed step).

Each frame adds the wall time since the last one; whole steps of ``dt`` are taken from it.
When the machine cannot keep up (more than ``max_steps`` due in one frame), the excess is
dropped, so the app slows the simulation down instead of spiralling, and says so.
"""

from __future__ import annotations

from collections import deque

__all__ = ["StepClock"]


class StepClock:
    """Turns elapsed wall time [s] into a number of fixed steps of ``dt`` [s]."""

    def __init__(self, dt: float, max_steps: int = 6, window: float = 1.0):
        if dt <= 0 or max_steps < 1:
            raise ValueError("StepClock needs dt > 0 and max_steps >= 1")
        self.dt = float(dt)
        self.max_steps = int(max_steps)
        self.accumulator = 0.0
        self.dropped = 0.0          # [s] of wall time the simulation did not follow, in total
        self._window = window
        self._recent: deque[tuple[float, float, float]] = deque()  # (wall, simulated, dropped)

    def advance(self, elapsed: float, limit: int | None = None) -> int:
        """Add ``elapsed`` [s] of wall time; return how many steps to take now: at most
        ``max_steps``, or ``limit`` (>= 1) where that is fewer (chahan.app.pipeline: the steps
        that fit in a frame's drawing)."""
        elapsed = max(0.0, float(elapsed))
        self.accumulator += elapsed
        steps = int(self.accumulator / self.dt + 1e-9)
        dropped = 0.0
        most = self.max_steps if limit is None else max(1, min(self.max_steps, int(limit)))
        if steps > most:
            dropped = (steps - most) * self.dt
            steps = most
        self.accumulator -= steps * self.dt + dropped
        self.dropped += dropped
        self._recent.append((elapsed, steps * self.dt, dropped))
        total = sum(w for w, _, _ in self._recent)
        while len(self._recent) > 1 and total - self._recent[0][0] >= self._window:
            total -= self._recent.popleft()[0]
        return steps

    def pause(self) -> None:
        """Forget the time owed (on pause, so resuming does not fast-forward)."""
        self.accumulator = 0.0

    @property
    def real_time_fraction(self) -> float:
        """Simulated / wall time over the last ``window`` seconds (1.0: keeping up)."""
        wall = sum(w for w, _, _ in self._recent)
        sim = sum(s for _, s, _ in self._recent)
        dropped = sum(d for _, _, d in self._recent)
        if wall <= 0.0:
            return 1.0
        return 1.0 if dropped == 0.0 else min(1.0, sim / wall)

    @property
    def behind(self) -> bool:
        """True when time was dropped in the last ``window`` seconds."""
        return any(d > 0.0 for _, _, d in self._recent)
