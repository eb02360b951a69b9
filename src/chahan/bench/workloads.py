"""The timed loops: model steps without drawing, steps with a frame drawn each, the engine alone.

A *model run* is one fresh Simulation on the scenario: ``warmup_steps`` untimed steps (the rice
gets moving and lumps appear), then ``window_steps`` timed ones, whose counts are averaged.
Repeats start afresh, so every repeat computes the same states (the models are deterministic)
and the spread is the machine's alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from itertools import islice

import numpy as np

from chahan.app.threads import one_thread
from chahan.simulation import Simulation
from chahan.traces import scenario

__all__ = ["scenario_controls", "WindowCounts", "step_window", "drawn_window", "settled_box",
           "engine_steps_per_s", "Drawing", "stage_calls"]

COUNT_KEYS = ("surface_particles", "surface_particles_in_contact_tests", "particles_in_contact_tests", "lumps")


def scenario_controls(name: str, dt: float, steps: int) -> list:
    """``steps`` Controls of scenario ``name`` at ``dt``, looped from its start when it is shorter."""
    one = list(scenario(name).controls(dt))
    out = []
    while len(out) < steps:
        out.extend(islice(one, steps - len(out)))
    return out


@dataclass
class WindowCounts:
    """Counts of each timed step (SPEC 4 via Simulation.counts()), summarised."""

    values: dict[str, list[int]] = field(default_factory=lambda: {k: [] for k in COUNT_KEYS})

    def add(self, counts: dict) -> None:
        for k in COUNT_KEYS:
            self.values[k].append(int(counts.get(k, 0)))

    def summary(self) -> dict:
        v = {k: np.asarray(x, dtype=float) for k, x in self.values.items()}
        lumps = v["lumps"]
        alive = lumps > 0
        out = {f"{k}_mean": float(x.mean()) if x.size else 0.0 for k, x in v.items()}
        out["surface_particles_max"] = int(v["surface_particles"].max()) if lumps.size else 0
        out["lumps_min"] = int(lumps.min()) if lumps.size else 0
        out["lumps_max"] = int(lumps.max()) if lumps.size else 0
        out["lumps_zero_fraction"] = float(1.0 - alive.mean()) if lumps.size else 1.0
        # Over the steps with lumps alive only: what the contact tests cost while there is work.
        for k in ("surface_particles_in_contact_tests", "particles_in_contact_tests"):
            out[f"{k}_mean_with_lumps"] = float(v[k][alive].mean()) if alive.any() else 0.0
        return out


def step_window(config, model: str, controls: list, warmup_steps: int) -> tuple[float, dict]:
    """One model run without drawing: (timed steps per wall second, counts summary).

    Only ``Simulation.step`` is inside the clock; counts are read between steps."""
    sim = Simulation(config, model)
    for c in controls[:warmup_steps]:
        sim.step(c)
    counts = WindowCounts()
    clock = time.perf_counter
    spent = 0.0
    for c in controls[warmup_steps:]:
        t = clock()
        sim.step(c)
        spent += clock() - t
        counts.add(sim.counts())
    timed = len(controls) - warmup_steps
    return timed / spent, counts.summary()


class Drawing:
    """A headless EGL context with a ``width`` x ``height`` framebuffer, and the renderer of one
    grid at a time. A frame: FrameView.from_simulation, Renderer.draw, pixels read back (which
    waits for the GPU, so a frame's time is all of its work)."""

    def __init__(self, width: int = 1280, height: int = 720, samples: int = 0):
        from chahan.render.camera import OrbitCamera
        from chahan.render.offscreen import Offscreen

        self.off = Offscreen(width, height, samples)
        self.camera = OrbitCamera()
        self.size = (width, height)
        self.samples = samples
        self._renderers: dict = {}

    @property
    def gl_renderer(self) -> str:
        return str(self.off.ctx.info.get("GL_RENDERER", "unknown"))

    def renderer(self, sim):
        from chahan.render.renderer import Renderer
        from chahan.render.settings import RenderSettings

        key = sim.grid.vertex_count
        if key not in self._renderers:
            settings = RenderSettings(width=self.size[0], height=self.size[1], samples=self.samples)
            self._renderers[key] = Renderer(self.off.ctx, sim.grid, sim.config.pan.radius,
                                            sim.config.pan.wall_height, settings)
        return self._renderers[key]

    def frame(self, sim, renderer) -> None:
        from chahan.render.frame import FrameView

        self.draw(FrameView.from_simulation(sim), renderer)

    def draw(self, view, renderer) -> None:
        """One frame of ``view`` drawn and read back."""
        self.off.begin()
        self.off.ctx.clear(0.0, 0.0, 0.0, 1.0)
        renderer.draw(view, self.camera, self.off.viewport)
        self.off.read()

    def close(self) -> None:
        self._renderers.clear()
        self.off.release()


def drawn_window(config, model: str, controls: list, warmup_steps: int, drawing: Drawing,
                 warmup_frames: int = 10, overlap: bool = True, sim=None) -> tuple[float, float]:
    """One model run with drawing: each timed frame is one model step (dt) and one frame drawn
    and read back, the models on one thread as ``chahan play`` runs them (app/threads.py).
    ``overlap``: the step runs on a worker while the state before it is drawn
    (app/pipeline.py: a frame costs the longer of the two); False: one after the other.
    ``sim``: go on from this Simulation (already past ``warmup_steps``) instead of a fresh one.
    Returns (frames per wall second, median frame time [ms])."""
    with one_thread():
        return _drawn_window(config, model, controls, warmup_steps, drawing, warmup_frames, overlap, sim)


def _drawn_window(config, model, controls, warmup_steps, drawing, warmup_frames, overlap, sim):
    from concurrent.futures import ThreadPoolExecutor

    from chahan.render.frame import FrameView

    if sim is None:
        sim = Simulation(config, model)
        for c in controls[:warmup_steps]:
            sim.step(c)
    renderer = drawing.renderer(sim)
    for _ in range(warmup_frames):  # shaders, buffers and the baked background
        drawing.frame(sim, renderer)

    def step(control):
        with one_thread():  # numba's thread count is the calling thread's own
            sim.step(control)

    clock = time.perf_counter
    frame_times = []
    with ThreadPoolExecutor(max_workers=1) as pool:
        start = clock()
        for c in controls[warmup_steps:]:
            t = clock()
            if overlap:
                view = FrameView.from_simulation(sim).detached()
                pending = pool.submit(step, c)
                drawing.draw(view, renderer)
                pending.result()
            else:
                sim.step(c)
                drawing.frame(sim, renderer)
            frame_times.append(clock() - t)
        wall = clock() - start
    return len(frame_times) / wall, float(np.median(frame_times) * 1e3)


# --- the particle engine alone ------------------------------------------------------------
# A settled box of equal spheres, as in benchmarks/bench_particles.py (the engine's own
# benchmark): 5 mm spheres of water density, k_n = 1000 N/m, zeta = 0.3, dt = 1e-4 s.
ENGINE_RADIUS = 0.005
ENGINE_DENSITY = 1000.0
ENGINE_K_N = 1000.0
ENGINE_DT = 1e-4


def settled_box(count: int, parallel: bool | None):
    """About ``count`` spheres on a cubic lattice with 0.5 % overlap (6 contacts each) in a box
    of statics r apart: a pack that settles under gravity. Returns a World (not yet relaxed)."""
    from chahan.particles import World

    r = ENGINE_RADIUS
    mass = ENGINE_DENSITY * 4.0 / 3.0 * math.pi * r ** 3
    eta = 2 * 0.3 * math.sqrt(ENGINE_K_N * mass)
    side = round(count ** (1 / 3))
    ny = max(1, round(count / side ** 2))
    w = World(radius=r, k_n=ENGINE_K_N, k_s=0.5 * ENGINE_K_N, eta=eta, mu_s=0.5, mu_k=0.4,
              density=ENGINE_DENSITY, dt=ENGINE_DT, contact_capacity=16, parallel=parallel)
    a = 1.99 * r
    xs = (np.arange(side) - (side - 1) / 2) * a
    ys = np.arange(ny) * a
    X, Y, Z = np.meshgrid(xs, ys, xs, indexing="ij")
    for c in np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1):
        w.add_body([[0.0, 0.0, 0.0]], c)
    half = xs[-1] + a
    g = np.arange(-half, half + 1e-12, r)
    h = np.arange(0.0, ys[-1] + 2 * a, r)
    A, B = np.meshgrid(g, g, indexing="ij")
    walls = [np.stack([A.ravel(), np.full(A.size, -a), B.ravel()], 1)]
    for c in (-half, half):
        A, H = np.meshgrid(g, h, indexing="ij")
        walls.append(np.stack([np.full(A.size, c), H.ravel(), A.ravel()], 1))
        walls.append(np.stack([A.ravel(), H.ravel(), np.full(A.size, c)], 1))
    w.add_static(np.concatenate(walls))
    return w


def engine_steps_per_s(world, steps: int) -> float:
    """``steps`` integration steps in one World.step call, per wall second."""
    t = time.perf_counter()
    world.step(steps)
    return steps / (time.perf_counter() - t)


def stage_calls(world, body_cell_size: float, coarse: bool):
    """Two stages of ``world``'s sub-step as calls on its state as it is, for timing them one by
    one: :func:`chahan.particles.profile.stage_calls`."""
    from chahan.particles import profile

    return profile.stage_calls(world, body_cell_size, coarse)
