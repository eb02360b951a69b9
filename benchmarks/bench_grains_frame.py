"""Benchmark (not a test): a drawn frame of the grains model, the old way and the new, alternating
in one process so the machine's load falls on both.

    PYTHONPATH=src python benchmarks/bench_grains_frame.py [--rounds 4] [--frames 20]

A settled default portion (11 001 grains) after 60 steps of the ``bench`` scenario, 1280x720,
no MSAA, default camera, the model on one thread as ``chahan play`` runs it.

- draw only: ``FrameView.from_simulation`` + draw + read back; before: every grain drawn and
  the heights binned (as main drew them up to 2026-12-18), after: the buried grains left out
  (``RenderSettings.grain_cull``) and no heights. CPU time of a frame (this process, llvmpipe's
  threads included) and wall time, medians.
- a frame: one model step and one frame; before: step, then draw (and the old drawing); after:
  the step on a worker while the state before it is drawn (``bench.workloads.drawn_window``,
  ``overlap=True``). Frames per wall second and the CPU time of a frame.

On a machine whose cores other jobs hold, only the CPU times compare; the overlap saves wall
time only where a core is free for the step while the frame is drawn.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--state", metavar="FILE.npz", help="start from this saved grains state instead of a fresh one")
    args = p.parse_args()

    from chahan.app.threads import one_thread
    from chahan.bench.workloads import Drawing, drawn_window, scenario_controls
    from chahan.config import default_config
    from chahan.render.frame import FrameView
    from chahan.render.renderer import Renderer
    from chahan.render.settings import RenderSettings
    from chahan.simulation import Simulation

    print(f"load average at the start {os.getloadavg()[0]:.1f}", flush=True)
    with one_thread():
        if args.state:
            sim = Simulation.load_state(args.state)
            ctl = scenario_controls("bench", sim.config.sim.dt, 60 + 2 * args.rounds * (args.frames + 4))
        else:
            sim = Simulation(default_config(), "grains")
            ctl = scenario_controls("bench", sim.config.sim.dt, 60 + 2 * args.rounds * (args.frames + 4))
            for c in ctl[:60]:
                sim.step(c)
        drawing = Drawing()
        key = sim.grid.vertex_count
        renderers = {cull: Renderer(drawing.off.ctx, sim.grid, sim.config.pan.radius, sim.config.pan.wall_height,
                                    RenderSettings(samples=0, grain_cull=cull)) for cull in (False, True)}

        plain = FrameView.from_simulation.__func__

        def view(before: bool):
            v = plain(FrameView, sim)
            if before:  # main binned the heights every frame (a fresh step each time in a window)
                sim.engine._heights_step = -1
                v.heights = np.asarray(sim.heights, dtype=float)
            return v

        draw = {"before": ([], []), "after": ([], [])}
        for _ in range(args.rounds):
            for name in draw:
                renderer = renderers[name == "after"]
                for k in range(args.frames + 3):
                    t, c = time.perf_counter(), time.process_time()
                    drawing.draw(view(name == "before"), renderer)
                    if k >= 3:
                        draw[name][0].append(time.process_time() - c)
                        draw[name][1].append(time.perf_counter() - t)
        for name, (cpu, wall) in draw.items():
            print(f"draw only, {name:6s}: CPU {np.median(cpu) * 1e3:5.1f} ms a frame, wall {np.median(wall) * 1e3:5.1f} ms",
                  flush=True)
        print(f"draw only, after / before CPU: {np.median(draw['after'][0]) / np.median(draw['before'][0]):.2f}")

        frames = {"before": ([], [], []), "after": ([], [], [])}
        k = 60
        for _ in range(args.rounds):
            for name in frames:
                before = name == "before"
                drawing._renderers[key] = renderers[not before]
                if before:
                    FrameView.from_simulation = classmethod(lambda cls, s, *a, **kw: view(True))
                c = time.process_time()
                fps, median_ms = drawn_window(sim.config, "grains", ctl[k - 1:k + args.frames], 1, drawing,
                                              warmup_frames=3, overlap=not before, sim=sim)
                FrameView.from_simulation = classmethod(plain)
                frames[name][0].append(fps)
                frames[name][1].append(median_ms)
                frames[name][2].append((time.process_time() - c) / (args.frames + 3) * 1e3)
                k += args.frames + 3
        for name, (fps, ms, cpu) in frames.items():
            print(f"step + frame, {name:6s}: {np.median(fps):5.1f} FPS (median frame {np.median(ms):6.1f} ms), "
                  f"CPU {np.median(cpu):5.1f} ms a frame", flush=True)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
