"""Measures for comparing the models without a survey (the thesis's 4.4 asked people).

The *warp* (thesis 2.1.4, Fig. 5) is rice appearing far from where any rice was, without
passing in between. :class:`WarpMeter`, fed the displayed heights after every step, counts

- the warped volume: volume that appeared at vertices farther than ``metrics.warp_distance``
  from every vertex that held rice (height > ``metrics.occupied_height``) the step before;
- the centroid jump: how far the displayed rice's centroid moved in one step.

:func:`sector_depths` tells where along the wall a tilted pan's rice lies (a pile downhill, or
a crescent with horns at the sides).
"""

from __future__ import annotations

import math

import numpy as np

from chahan.geometry.kernels import warped_volume


class WarpMeter:
    def __init__(self, sim):
        self.grid = sim.grid
        self.occupied = sim.config.metrics.occupied_height
        self.distance = sim.config.metrics.warp_distance
        self._query = self.grid.query_buffers()
        self._scratch = np.empty(max(self.grid.max_in_disc(self.distance), 16), dtype=np.int64)
        self.previous = np.array(sim.heights, copy=True)
        self.previous_centroid = sim.centroid()
        self.total_volume = 0.0
        self.max_step_volume = 0.0
        self.max_jump = 0.0
        self.window_volume = 0.0
        self.window_jump = 0.0

    def update(self, sim) -> None:
        current = sim.heights
        warped = warped_volume(self.previous, current, self.grid.areas, self.occupied, self.distance, self._query,
                               self._scratch)
        centroid = sim.centroid()
        jump = math.dist(centroid, self.previous_centroid)
        np.copyto(self.previous, current)
        self.previous_centroid = centroid
        self.total_volume += warped
        self.window_volume += warped
        self.max_step_volume = max(self.max_step_volume, warped)
        self.max_jump = max(self.max_jump, jump)
        self.window_jump = max(self.window_jump, jump)

    def take_window(self) -> dict[str, float]:
        """Warp since the last call (for one report sample)."""
        out = {"volume": self.window_volume, "centroid_jump_max": self.window_jump}
        self.window_volume = 0.0
        self.window_jump = 0.0
        return out

    def totals(self) -> dict[str, float]:
        return {"volume": self.total_volume, "max_step_volume": self.max_step_volume,
                "centroid_jump_max": self.max_jump}


def sector_depths(grid, heights, inner: float = 0.05) -> np.ndarray:
    """Mean depth [m] of the rice outside radius ``inner`` [m] in 12 sectors of 30 deg centred on
    0, 30, ..., 330 deg from +x toward +z (pan frame): (12,)."""
    angle = np.degrees(np.arctan2(grid.positions[:, 1], grid.positions[:, 0])) % 360.0
    sector = np.round(angle / 30.0).astype(int) % 12
    band = np.hypot(grid.positions[:, 0], grid.positions[:, 1]) > inner
    volume = np.bincount(sector[band], weights=(np.asarray(heights) * grid.areas)[band], minlength=12)
    return volume / np.bincount(sector[band], weights=grid.areas[band], minlength=12)
