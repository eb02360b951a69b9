"""The heads-up display: lines of text drawn with Pillow into a texture, blended over the view.

Rasterising text costs about a millisecond, so the texture is redrawn only when the text
changes; callers update numbers a few times a second, not every frame.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from chahan.render import shaders

__all__ = ["Hud", "text_image"]

_FONTS: dict[int, tuple[object, bool]] = {}
# Pillow's built-in font lacks these; DejaVu Sans (on most Linux systems) has them.
_PLAIN = str.maketrans({"³": "3", "■": "#", "●": "*", "·": "|", "°": " deg"})


def _font(size: int):
    """(font, has_symbols): DejaVu Sans where installed, else Pillow's own font."""
    if size not in _FONTS:
        try:
            _FONTS[size] = (ImageFont.truetype("DejaVuSans.ttf", size), True)
        except OSError:
            try:
                _FONTS[size] = (ImageFont.load_default(size=size), False)
            except TypeError:  # Pillow < 10.1 has one bitmap size
                _FONTS[size] = (ImageFont.load_default(), False)
    return _FONTS[size]


def text_image(lines: list[tuple[str, tuple[int, int, int]]], size: int, panel: bool = True) -> Image.Image:
    """RGBA image of coloured lines on a translucent dark panel."""
    font, symbols = _font(size)
    if not symbols:
        lines = [(text.translate(_PLAIN), rgb) for text, rgb in lines]
    pad, gap = 8, max(2, size // 5)
    widths = [int(font.getlength(t)) for t, _ in lines] or [0]
    line_h = size + gap
    w = max(widths) + 2 * pad
    h = line_h * len(lines) + 2 * pad - gap
    img = Image.new("RGBA", (max(w, 1), max(h, 1)), (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    if panel:
        draw.rounded_rectangle((0, 0, w - 1, h - 1), radius=6, fill=(12, 10, 8, 150))
    for k, (text, rgb) in enumerate(lines):
        draw.text((pad, pad + k * line_h), text, font=font, fill=(*rgb, 255))
    return img


class Hud:
    """Text blocks anchored to a corner of a viewport."""

    def __init__(self, ctx, font_size: int = 15):
        self.ctx = ctx
        self.font_size = font_size
        self.prog = ctx.program(vertex_shader=shaders.HUD_VS, fragment_shader=shaders.HUD_FS)
        quad = np.array([0, 0, 1, 0, 0, 1, 1, 1], dtype="f4")
        self.vbo = ctx.buffer(quad.tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.vbo, "2f", "in_position")])
        self._blocks: dict[str, tuple[tuple, object, tuple[int, int]]] = {}
        self._pending: dict[str, Image.Image] = {}

    def set(self, key: str, lines: list[tuple[str, tuple[int, int, int]]], panel: bool = True) -> None:
        """Set block ``key``'s lines [(text, (r, g, b))]; re-rasterised only if they changed.

        Only Pillow's work happens here (no GL call): the texture is updated by the next
        :meth:`draw`, so a window may call this while the GL is still drawing the frame.
        """
        signature = (tuple(lines), panel)
        old = self._blocks.get(key)
        if old is not None and old[0] == signature:
            return
        img = text_image(lines, self.font_size, panel)
        tex = old[1] if old is not None else None
        size = old[2] if old is not None else None
        self._blocks[key] = (signature, tex, size)
        self._pending[key] = img

    def _upload(self, key: str) -> None:
        img = self._pending.pop(key, None)
        if img is None:
            return
        signature, tex, size = self._blocks[key]
        if tex is not None and size == img.size:
            tex.write(img.tobytes())
        else:
            if tex is not None:
                tex.release()
            tex = self.ctx.texture(img.size, 4, img.tobytes())
            tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        self._blocks[key] = (signature, tex, img.size)

    def draw(self, key: str, viewport: tuple[int, int, int, int], corner: str = "top-left", margin: int = 10) -> None:
        if key in self._pending:
            self._upload(key)
        block = self._blocks.get(key)
        if block is None or block[1] is None:
            return
        _, tex, (w, h) = block
        vx, vy, vw, vh = viewport
        x = margin if "left" in corner else vw - w - margin
        y = margin if "top" in corner else vh - h - margin
        if "centre" in corner:
            x = (vw - w) // 2
        # NDC of the block: y measured from the viewport's top.
        rect = (2.0 * x / vw - 1.0, 1.0 - 2.0 * (y + h) / vh, 2.0 * w / vw, 2.0 * h / vh)
        self.prog["rect"].value = rect
        tex.use(0)
        self.ctx.enable(self.ctx.BLEND)
        self.ctx.blend_func = self.ctx.SRC_ALPHA, self.ctx.ONE_MINUS_SRC_ALPHA
        self.vao.render(self.ctx.TRIANGLE_STRIP)
        self.ctx.disable(self.ctx.BLEND)
