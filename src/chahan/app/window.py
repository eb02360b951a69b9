"""The window: pyglet opens it and delivers events; moderngl draws into it.

Why pyglet (README's dependencies, docs/render.md): it is already a dependency of chahan, pure Python (no
SDL binary), gives an OpenGL 3.3 core context on X11 (and Xvfb) that moderngl adopts with
``moderngl.create_context()``, and lets us run our own loop (``dispatch_events`` / ``flip``)
so the fixed-step accumulator, not a library timer, decides when the model steps.
"""

from __future__ import annotations

import os
import time

from chahan.app.pipeline import FramePipeline
from chahan.app.session import Session
from chahan.app.threads import on_one_thread
from chahan.errors import UserError
from chahan.render.hud import Hud
from chahan.render.renderer import Renderer
from chahan.render.settings import RenderSettings

__all__ = ["has_display", "run_window"]

_DEVICE_KEYS = {"left", "right", "up", "down", "w", "a", "s", "d"}


def has_display() -> bool:
    """Whether a window can be opened here (an X display; pyglet uses X11 on Linux)."""
    if os.name == "nt" or os.uname().sysname == "Darwin":
        return True
    return bool(os.environ.get("DISPLAY"))


def _key_name(symbol: int) -> str:
    from pyglet.window import key

    name = key.symbol_string(symbol).lower()
    if name.startswith("_") and name[1:].isdigit():
        return name[1:]
    if name.startswith("num_") and name[4:].isdigit():
        return name[4:]
    return name


def _open(settings: RenderSettings, caption: str):
    if not has_display():
        raise UserError("no display to open a window on (DISPLAY is not set); use `chahan render` or "
                        "run under xvfb-run")
    import pyglet

    pyglet.options["shadow_window"] = False
    try:
        config = pyglet.gl.Config(major_version=3, minor_version=3, forward_compatible=True, double_buffer=True,
                                  depth_size=24, sample_buffers=1 if settings.samples > 1 else 0,
                                  samples=settings.samples if settings.samples > 1 else 0)
        try:
            window = pyglet.window.Window(settings.width, settings.height, caption=caption, resizable=True,
                                          vsync=True, config=config)
        except pyglet.window.NoSuchConfigException:
            config = pyglet.gl.Config(major_version=3, minor_version=3, forward_compatible=True,
                                      double_buffer=True, depth_size=24)
            window = pyglet.window.Window(settings.width, settings.height, caption=caption, resizable=True,
                                          vsync=True, config=config)
    except Exception as err:  # noqa: BLE001 - any failure to open is the user's display
        raise UserError(f"cannot open a window on display {os.environ.get('DISPLAY', '?')}: {err}") from None
    return window


def refresh_rate(window, default: float = 60.0) -> float:
    try:
        rate = float(window.screen.get_mode().rate)
        return rate if 20.0 <= rate <= 500.0 else default
    except Exception:  # noqa: BLE001 - not every platform reports the mode
        return default


@on_one_thread  # the models share the cores with the drawing (app/threads.py)
def run_window(session: Session, settings: RenderSettings | None = None, frames: int | None = None,
               fps: float | None = None, caption: str = "chahan", overlap: bool = True) -> Session:
    """Open the window and run until it is closed, Escape, or ``frames`` frames.

    ``fps``: frame-rate cap (None: the display's refresh rate; 0: uncapped). Vsync caps it
    too where the display has one (Xvfb has none, so the cap keeps the CPU for the model).
    ``overlap``: the model steps while the frame is drawn (app/pipeline.py); False: one
    after the other (as before it; for comparison).
    """
    import moderngl
    import pyglet

    settings = settings or RenderSettings()
    window = _open(settings, caption)
    ctx = moderngl.create_context()
    sim = session.sim
    renderer = Renderer(ctx, sim.grid, sim.config.pan.radius, sim.config.pan.wall_height, settings)
    hud = Hud(ctx, settings.hud_font_size)
    state = session.input
    orbiting = {"on": False}

    @window.event
    def on_key_press(symbol, modifiers):
        name = _key_name(symbol)
        state.events += 1
        if name in _DEVICE_KEYS or name == "t":
            state.press(name)  # T is held to keep tossing, and pressed to toss once
        if name not in _DEVICE_KEYS:
            session.on_key(name)
        return pyglet.event.EVENT_HANDLED

    @window.event
    def on_key_release(symbol, modifiers):
        state.release(_key_name(symbol))

    @window.event
    def on_mouse_press(x, y, button, modifiers):
        state.events += 1
        if button == pyglet.window.mouse.LEFT and not modifiers & (pyglet.window.key.MOD_SHIFT |
                                                                   pyglet.window.key.MOD_CTRL):
            state.button_down()
        else:
            orbiting["on"] = True

    @window.event
    def on_mouse_release(x, y, button, modifiers):
        state.button_up()
        orbiting["on"] = False

    @window.event
    def on_mouse_drag(x, y, dx, dy, buttons, modifiers):
        if orbiting["on"]:
            session.camera.orbit(dx, -dy)
        else:
            state.drag(dx, dy)

    @window.event
    def on_mouse_scroll(x, y, scroll_x, scroll_y):
        state.events += 1
        session.camera.zoom(scroll_y)

    @window.event
    def on_deactivate():
        state.clear()  # no tilt sticks when the window loses the keyboard

    @window.event
    def on_close():
        session.quit = True

    cap = refresh_rate(window) if fps is None else float(fps)
    period = 1.0 / cap if cap > 0 else 0.0
    last = time.perf_counter()
    next_deadline = last
    hud_due = 0.0
    count = 0
    # The steps the wall clock owes for the next frame run on a worker while this frame is
    # drawn from a snapshot (app/pipeline.py): the picture is one frame behind the model, and a
    # frame costs the longer of the two instead of their sum (2 cores).
    pipeline = FramePipeline(session, overlap=overlap)
    try:
        while not session.quit and (frames is None or count < frames):
            window.dispatch_events()
            if session.quit:
                break
            now = time.perf_counter()
            if renderer.grid is not session.sim.grid:  # a reset with another grid (not today)
                renderer = Renderer(ctx, session.sim.grid, sim.config.pan.radius, sim.config.pan.wall_height,
                                    settings)
            fw, fh = window.get_framebuffer_size()
            viewport = (0, 0, fw, fh)

            def draw(view):
                ctx.screen.use()
                renderer.draw(view, session.camera, viewport, overlay=session.overlay)
                if settings.hud:
                    hud.draw("hud", viewport, "top-left")
                    if session.overlay:
                        hud.draw("legend", viewport, "bottom-right")  # the HUD's lines reach the top right
                # llvmpipe rasterises on its own threads from the flush on.
                pyglet.gl.glFlush()

            pipeline.frame(now - last, draw)
            last = now
            # Meanwhile this thread lays out the HUD text (a few times a second, ~5 ms each),
            # shown from the next frame.
            if now >= hud_due or count == 0:
                hud.set("hud", session.hud_lines())
                if session.overlay:
                    hud.set("legend", session.legend_lines())
                hud_due = now + 0.25
            window.flip()
            count += 1
            if period:
                next_deadline = max(next_deadline + period, time.perf_counter() - period)
                pause = next_deadline - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
    finally:
        pipeline.close()
        session.update(time.perf_counter() - last, drawn=False)  # the last frame's time, for the summary
        window.close()
        if session.recorder is not None:
            session.toggle_recording()
        try:
            session.device.close()
        except Exception:  # noqa: BLE001 - closing a device must not hide the summary
            pass
    return session
