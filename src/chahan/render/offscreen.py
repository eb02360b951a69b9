"""Headless rendering: a standalone EGL context, an MSAA framebuffer, frames as arrays.

    with Offscreen(1280, 720) as off:
        r = Renderer(off.ctx, sim.grid, R, Y_S)
        off.begin(); r.draw(view, camera, off.viewport); image = off.read()   # (720, 1280, 3) uint8
"""

from __future__ import annotations

import numpy as np

from chahan.errors import UserError

__all__ = ["Offscreen", "create_headless_context"]


def create_headless_context():
    """A standalone OpenGL 3.3 context: EGL (no display needed), else the platform default."""
    import moderngl

    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_standalone_context(require=330, **kwargs)
        except Exception as err:  # noqa: BLE001 - every backend failure is reported together
            errors.append(f"{kwargs.get('backend', 'default')}: {err}")
    raise UserError("cannot create a headless OpenGL 3.3 context (install Mesa's EGL, e.g. "
                    "apt-get install libegl1 libgl1-mesa-dri): " + "; ".join(errors))


class Offscreen:
    """An offscreen framebuffer of ``width`` x ``height`` with ``samples``-fold MSAA."""

    def __init__(self, width: int, height: int, samples: int = 4, ctx=None, dtype: str = "f1"):
        self.ctx = ctx or create_headless_context()
        self.dtype = dtype  # "f1": 8-bit frames; "f4": float frames (tests look for NaN)
        self.width, self.height = int(width), int(height)
        self.samples = samples if samples and samples > 1 else 0
        self._buffer: bytearray | None = None
        ctx = self.ctx
        self.resolve = ctx.framebuffer(color_attachments=[ctx.renderbuffer((self.width, self.height), 4,
                                                                            dtype=dtype)],
                                       depth_attachment=ctx.depth_renderbuffer((self.width, self.height)))
        if self.samples:
            self.fbo = ctx.framebuffer(
                color_attachments=[ctx.renderbuffer((self.width, self.height), 4, samples=self.samples, dtype=dtype)],
                depth_attachment=ctx.depth_renderbuffer((self.width, self.height), samples=self.samples))
        else:
            self.fbo = self.resolve

    @property
    def viewport(self) -> tuple[int, int, int, int]:
        return (0, 0, self.width, self.height)

    def begin(self) -> None:
        self.fbo.use()

    def read(self) -> np.ndarray:
        """The frame as (height, width, 3), row 0 at the top: uint8, or float32 for dtype 'f4'."""
        if self.fbo is not self.resolve:
            self.ctx.copy_framebuffer(self.resolve, self.fbo)
        kind = np.uint8 if self.dtype == "f1" else np.float32
        size = self.width * self.height * 3 * np.dtype(kind).itemsize
        if self._buffer is None or len(self._buffer) != size:
            self._buffer = bytearray(size)
        # Into a buffer kept from frame to frame: a fresh one each read costs ~1 ms at 1280x720.
        self.resolve.read_into(self._buffer, components=3, alignment=1, dtype=self.dtype)
        return np.frombuffer(self._buffer, dtype=kind).reshape(self.height, self.width, 3)[::-1].copy()

    def release(self) -> None:
        for fb in {self.fbo, self.resolve}:
            fb.release()
        self.ctx.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
        return False
