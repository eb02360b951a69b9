"""The renderer's settings: window size, colours, quality. Not the model's constants (those
live in chahan.config); these only change how things look."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RenderSettings", "parse_size"]

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class RenderSettings:
    """How a frame is drawn. Lengths [m], sizes [px], colours linear-ish RGB in 0..1."""

    width: int = 1280
    height: int = 720
    samples: int = 4                      # MSAA samples (0 or 1: off)
    rice_min_height: float = 0.0004       # [m] thinner than this is drawn as bare pan
    rice_sparse_height: float = 0.0010    # [m] thinner than this (about a grain's thickness): loose grains
    rice_lift: float = 0.0006             # [m] rice drawn this far above the pan bottom
    grain_length: float = 0.0026          # [m] one rice grain
    rice_tint: RGB = (1.0, 1.0, 1.0)
    lump_color: RGB = (0.97, 0.86, 0.60)
    spilled_lump_color: RGB = (0.93, 0.78, 0.50)
    counter_size: float = 6.0             # [m] side of the counter plane
    pan_segments: int = 96
    sphere_subdivisions: int = 1          # icosphere level of a lump particle (80 triangles)
    grain_draw: str = "impostor"          # every grain as "impostor" (ray-cast) or "mesh" (36 triangles)
    grain_cull: bool = True               # skip the grains buried under nearer ones (render/grain_cull.py)
    grain_cull_depth: int = 2             # ... under this many in each of the 3 x 3 cells about them
    grain_cull_margin: float = 1.0        # ... each nearer by this many grain widths
    overlay_bump_scale: float = 3.0       # the deformation surface's height b drawn this many times
    hud_font_size: int = 15               # [px]
    hud: bool = True

    def __post_init__(self):
        if self.width < 16 or self.height < 16 or self.width > 8192 or self.height > 8192:
            raise ValueError(f"frame size {self.width}x{self.height} must lie within 16..8192 pixels a side")
        if self.grain_draw not in ("impostor", "mesh"):
            raise ValueError(f"grain_draw must be 'impostor' or 'mesh', got {self.grain_draw!r}")


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720); ValueError otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size {text!r} is not WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"size {text!r} must lie within 16..8192 pixels a side")
    return w, h
