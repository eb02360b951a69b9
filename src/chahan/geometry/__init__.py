"""Geometry that does not change in time: the ring grid of heights."""

from chahan.geometry.ring_grid import RingGrid, vertex_count

__all__ = ["RingGrid", "vertex_count"]
