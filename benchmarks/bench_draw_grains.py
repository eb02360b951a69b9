"""Benchmark (not a test): drawing every grain (FrameView.grains) at 1280x720, headless.

    python benchmarks/bench_draw_grains.py                      # 2 500 / 11 000 / 22 000 grains
    python benchmarks/bench_draw_grains.py --styles impostor mesh --frames 30

The grains lie in loose layers in the frying pan (GrainSolver.fill_pan, each grain turned to a
random heading; not settled: the drawing's cost does not depend on it) and the frame is the
default camera's. A frame is what `chahan play` does each frame: upload the grains, draw, read
the pixels back. Printed: the median wall time of the frames after a warm-up, its FPS, and the
CPU time of a frame (this process, llvmpipe's threads included), which another job on the
machine slows less than the wall time. Numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def loose_grains(count: int, seed: int = 0) -> dict:
    from chahan.config import default_config
    from chahan.grains.solver import GrainParams, GrainSolver

    cfg = default_config()
    params = GrainParams.from_config(cfg, grain_count=count)
    solver = GrainSolver(params, position=(0.0, cfg["pan.height_above_counter"], 0.0))
    solver.fill_pan(seed)
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(0.0, 2.0 * np.pi, count)
    tilt = rng.normal(0.0, 0.3, count)
    axes = np.c_[np.cos(yaw) * np.cos(tilt), np.sin(tilt), np.sin(yaw) * np.cos(tilt)]
    return {"centres": solver.grain_positions(), "axes": axes, "length": cfg["grains.length"],
            "width": cfg["grains.width"]}, params.pan


def measure(counts, styles, frames: int, warmup: int, samples: int) -> dict:
    from chahan.config import default_config
    from chahan.geometry import RingGrid
    from chahan.render.camera import OrbitCamera
    from chahan.render.frame import FrameView
    from chahan.render.offscreen import Offscreen
    from chahan.render.renderer import Renderer
    from chahan.render.settings import RenderSettings

    cfg = default_config()
    grid = RingGrid.build(cfg.pan.radius, 10)
    cam = OrbitCamera()
    out = {}
    with Offscreen(1280, 720, samples) as off:
        renderers = {s: Renderer(off.ctx, grid, cfg.pan.radius, cfg.pan.wall_height,
                                 RenderSettings(samples=samples, grain_draw=s)) for s in styles}
        for count in counts:
            grains, shape = loose_grains(count)
            view = FrameView(pan_origin=np.array([0.0, cfg["pan.height_above_counter"], 0.0]), grains=grains,
                             pan_shape=shape)
            for style, renderer in renderers.items():
                wall, cpu = [], []
                for k in range(warmup + frames):
                    t, c = time.perf_counter(), time.process_time()
                    off.begin()
                    renderer.draw(view, cam, off.viewport)
                    off.read()
                    if k >= warmup:
                        wall.append(time.perf_counter() - t)
                        cpu.append(time.process_time() - c)
                ms = float(np.median(wall) * 1e3)
                row = {"median_ms": ms, "fps": 1e3 / ms, "p95_ms": float(np.percentile(wall, 95) * 1e3),
                       "cpu_ms": float(np.median(cpu) * 1e3), "triangles": renderer.last_triangle_count}
                out[f"{style} {count}"] = row
                print(f"{style:8s} {count:6d} grains: median {ms:6.1f} ms -> {1e3 / ms:5.1f} FPS "
                      f"(p95 {row['p95_ms']:6.1f} ms; CPU {row['cpu_ms']:6.1f} ms; {row['triangles']} triangles)",
                      flush=True)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--counts", type=int, nargs="+", default=[2500, 11000, 22000])
    p.add_argument("--styles", nargs="+", default=["impostor"], choices=["impostor", "mesh"])
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--samples", type=int, default=0, help="MSAA samples (the window's default is 0)")
    p.add_argument("--json", metavar="OUT")
    args = p.parse_args()
    out = measure(args.counts, args.styles, args.frames, args.warmup, args.samples)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
