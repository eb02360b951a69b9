"""Brute-force numpy versions of the grid queries in ``kernels.py``: the tests' oracles."""

import numpy as np


def nearest_vertices(points, positions):
    """The vertex nearest each of ``points`` (K, 2), testing every vertex (ties: the lowest index)."""
    d = np.linalg.norm(np.asarray(points)[:, None, :] - positions[None, :, :], axis=2)
    return np.argmin(d, axis=1)


def warped_volume(previous, current, areas, positions, occupied_height, distance):
    """The warp metric: volume that appeared far from every vertex that held rice, testing every pair."""
    total = 0.0
    held = np.nonzero(previous > occupied_height)[0]
    for i in np.nonzero((current - previous > 0) & (current > occupied_height))[0]:
        d = np.hypot(*(positions[held] - positions[i]).T) if len(held) else np.array([np.inf])
        if not np.any(d <= distance):
            total += (current[i] - previous[i]) * areas[i]
    return total
