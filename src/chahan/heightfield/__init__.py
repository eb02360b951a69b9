"""The conventional model: the rice as a heightfield on the ring grid (SPEC 2, thesis 2.1)."""

from chahan.heightfield.model import ConventionalParams, Diagnostics, Heightfield, initial_heights, step

__all__ = ["ConventionalParams", "Diagnostics", "Heightfield", "initial_heights", "step"]
