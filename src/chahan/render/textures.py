"""Textures baked once on the CPU, so the per-pixel shaders stay cheap on a software rasteriser.

Procedural noise per pixel is what llvmpipe draws slowest, so the counter (stone worktop with
a gas hob under the pan) is a mipmapped texture (the figures: docs/bench.md, "Drawing").
"""

from __future__ import annotations

import numpy as np
from PIL import Image

__all__ = ["counter_albedo", "COUNTER_EXTENT"]

COUNTER_EXTENT = 1.6  # [m] side of the square the counter texture covers, centred under the pan


def _noise(rng, size: int, cells: int) -> np.ndarray:
    small = Image.fromarray((rng.random((cells, cells)) * 255).astype(np.uint8))
    return np.asarray(small.resize((size, size), Image.BICUBIC), dtype=np.float32) / 255.0


def counter_albedo(size: int = 1024, seed: int = 7) -> np.ndarray:
    """RGB (size, size, 3) uint8 of the counter seen from above; row 0 at world z = -extent/2,
    column 0 at x = -extent/2. The hob is centred at the world origin (under the pan)."""
    rng = np.random.default_rng(seed)
    n = 0.45 * _noise(rng, size, 24) + 0.35 * _noise(rng, size, 96) + 0.2 * _noise(rng, size, 384)
    base = np.array([0.50, 0.47, 0.43])[None, None, :] * (1 - n[..., None]) + \
        np.array([0.72, 0.69, 0.64])[None, None, :] * n[..., None]
    speck = rng.random((size, size)) > 0.985
    base[speck] *= 0.55
    base[rng.random((size, size)) > 0.992] *= 1.25
    half = COUNTER_EXTENT / 2
    x = np.linspace(-half, half, size)[None, :]
    z = np.linspace(-half, half, size)[:, None]
    r = np.hypot(x, z)
    plate = (np.maximum(np.abs(x), np.abs(z)) < 0.29) & np.ones_like(r, dtype=bool)
    enamel = np.array([0.07, 0.07, 0.08])
    img = np.where(plate[..., None], enamel, base)
    burner = plate & (np.abs(r - 0.07) < 0.045)
    img[burner] = (0.20, 0.19, 0.18)
    cap = plate & (r < 0.028)
    img[cap] = (0.10, 0.10, 0.10)
    flame = plate & (np.abs(r - 0.075) < 0.004)
    img[flame] = (0.30, 0.50, 1.0)
    # Cast-iron grate: a cross and a square ring.
    bar = 0.006
    grate = plate & (((np.abs(x) < bar) | (np.abs(z) < bar)) & (r > 0.11) & (r < 0.27)
                     | ((np.abs(np.maximum(np.abs(x), np.abs(z)) - 0.24) < bar)))
    img[grate] = (0.025, 0.025, 0.025)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)
