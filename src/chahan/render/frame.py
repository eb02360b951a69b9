"""One frame's worth of what the simulation shows: a snapshot the renderer draws.

The renderer reads only a :class:`FrameView`, never the simulation itself, so tests can
draw known states (a hand-made heightfield, fake lumps) without running a model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["FrameView", "DEFAULT_PARTICLE_RADIUS"]

DEFAULT_PARTICLE_RADIUS = 0.006  # [m] until Simulation.particle_radius exists


@dataclass
class FrameView:
    """What to draw.

    heights: (N,) display heights [m] on the grid the renderer was built for.
    orientation: (3, 3) pan-local -> world rotation.
    pan_origin: (3,) world position of the pan-bottom centre [m].
    lumps: dicts with ``pan_positions`` (P, 3) pan frame, ``positions`` (P, 3) world [m],
        ``state`` ("in_pan" or "spilled") and optionally ``id``, ``tag``, ``volume``.
    particle_radius: [m] of a lump particle.
    overlay: :meth:`Simulation.overlay` (pan frame), or None.
    """

    heights: np.ndarray
    orientation: np.ndarray = field(default_factory=lambda: np.eye(3))
    pan_origin: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.15, 0.0]))
    lumps: list[dict[str, Any]] = field(default_factory=list)
    particle_radius: float = DEFAULT_PARTICLE_RADIUS
    overlay: dict[str, Any] | None = None
    landed: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (L, 3) world [m] rice at rest below

    @classmethod
    def from_simulation(cls, sim, pan_offset=None, overlay: bool = False) -> "FrameView":
        """Snapshot ``sim``; ``pan_offset`` (3,) [m] shifts the drawn pan (a device's push)."""
        origin = np.asarray(sim.pan_origin, dtype=float)
        if pan_offset is not None:
            origin = origin + np.asarray(pan_offset, dtype=float)
        lumps = sim.lumps()
        # The proposed models report the particle radius and the rice that landed below the
        # pan in their overlay (until Simulation has accessors for them).
        ov = sim.overlay() if (overlay or lumps or sim.model != "conventional") else {}
        radius = getattr(sim, "particle_radius", None) or ov.get("particle_radius") or DEFAULT_PARTICLE_RADIUS
        landed = getattr(sim, "landed_rice", None)
        landed = landed() if callable(landed) else ov.get("landed_rice", landed)
        return cls(
            heights=np.asarray(sim.heights, dtype=float),
            orientation=np.asarray(sim.control.orientation, dtype=float),
            pan_origin=origin,
            lumps=lumps,
            particle_radius=float(radius),
            overlay=ov if overlay else None,
            landed=np.zeros((0, 3)) if landed is None else np.asarray(landed, dtype=float).reshape(-1, 3),
        )

    def model_matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = self.orientation
        m[:3, 3] = self.pan_origin
        return m

    def pan_to_world(self, points) -> np.ndarray:
        """Pan-frame points (K, 3) [m] to world (K, 3)."""
        return np.asarray(points, dtype=float).reshape(-1, 3) @ self.orientation.T + self.pan_origin

    def lump_particles(self) -> tuple[np.ndarray, np.ndarray]:
        """World centres (P, 3) of every lump particle and whether each is spilled (P,) bool.

        Lumps in the pan are placed from their pan-frame positions, so they move with the
        drawn pan; spilled lumps use their world positions, kept above the counter (y >= r).
        """
        centres, spilled = [], []
        for lump in self.lumps:
            if lump.get("state") == "spilled":
                p = np.array(lump["positions"], dtype=float).reshape(-1, 3)
                p[:, 1] = np.maximum(p[:, 1], self.particle_radius)
                centres.append(p)
                spilled.append(np.ones(len(p), dtype=bool))
            else:
                p = self.pan_to_world(lump["pan_positions"])
                centres.append(p)
                spilled.append(np.zeros(len(p), dtype=bool))
        if len(self.landed):
            p = self.landed.copy()
            p[:, 1] = np.maximum(p[:, 1], self.particle_radius)
            centres.append(p)
            spilled.append(np.ones(len(p), dtype=bool))
        if not centres:
            return np.zeros((0, 3)), np.zeros(0, dtype=bool)
        return np.concatenate(centres), np.concatenate(spilled)
