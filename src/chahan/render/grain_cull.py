"""Which grains a frame need not draw: those buried under nearer grains on every side.

On llvmpipe a grain hidden by the ones in front costs as much as one seen (its quad is set up,
binned and depth-tested pixel by pixel: ~1.3 us a grain at 1280x720, nearly all of the grain
pass's time), and in a settled portion six grains in ten are hidden. The test, on the CPU:
the screen is cut into square cells of about a grain's width; a grain is buried when each of
the 3 x 3 cells about its centre's holds at least ``depth`` grains whose centres are nearer the
eye than it by more than ``margin``. Its footprint (at most a grain's length, about two cells)
lies within those cells, and ``depth`` layers of grains in front of it on every side leave no
gap to see it through (the frames drawn with and without the cull are compared in
tests/render/test_grain_cull.py).
"""

from __future__ import annotations

import numpy as np

__all__ = ["buried_grains", "buried_grains_reference"]


def buried_grains(pixels: np.ndarray, distance: np.ndarray, cell: float, depth: int = 2,
                  margin: float = 0.0) -> np.ndarray:
    """(G,) bool: the grains buried under ``depth`` nearer grains in each of the 3 x 3 cells
    about their own. ``pixels`` (G, 2) their centres on the screen [px]; ``distance`` (G,)
    from the eye [m]; ``cell`` the cells' side [px]; ``margin`` [m] how much nearer an
    occluder's centre must be."""
    count = len(distance)
    if count == 0:
        return np.zeros(0, dtype=bool)
    ij = np.floor(pixels / cell).astype(np.int64)
    lo = ij.min(axis=0) - 1
    ij -= lo                                   # from 1: every grain's 3 x 3 cells lie on the map
    nx, ny = ij.max(axis=0) + 2
    key = ij[:, 1] * nx + ij[:, 0]
    order = np.lexsort((distance, key))        # by cell, nearest first within one
    sorted_key = key[order]
    starts = np.searchsorted(sorted_key, np.arange(nx * ny))
    held = np.bincount(key, minlength=nx * ny)
    # the distance of each cell's depth-th nearest grain (infinite where it holds fewer)
    kth = np.full(nx * ny, np.inf)
    full = held >= depth
    kth[full] = distance[order][starts[full] + depth - 1]
    grid = kth.reshape(ny, nx)
    # the farthest of them over each cell's 3 x 3: a grain beyond it is behind depth on every side
    cover = np.full_like(grid, -np.inf)
    cover[1:-1, 1:-1] = np.max([grid[1 + dy:ny - 1 + dy, 1 + dx:nx - 1 + dx]
                                for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    return distance - margin > cover.reshape(-1)[key]


def buried_grains_reference(pixels: np.ndarray, distance: np.ndarray, cell: float, depth: int = 2,
                            margin: float = 0.0) -> np.ndarray:
    """:func:`buried_grains` grain by grain, every pair (the test oracle)."""
    ij = np.floor(np.asarray(pixels) / cell).astype(np.int64)
    out = np.zeros(len(distance), dtype=bool)
    for g in range(len(distance)):
        nearer = distance < distance[g] - margin
        out[g] = all(np.count_nonzero(nearer & (ij[:, 0] == ij[g, 0] + dx) & (ij[:, 1] == ij[g, 1] + dy)) >= depth
                     for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    return out
