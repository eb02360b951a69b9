"""Benchmark (not a test): headless frame time at 1280x720 with 27 and 100 ingredients.

    python benchmarks/bench_draw_ingredients.py [--counts 0 27 100] [--frames 40] [--json OUT]

The ingredients are the built-in kinds in turn (egg, shrimp, pea, carrot), each a rigid body of
the catalogue's cells at a random pose on the rice of a tilted heightfield (the conventional
model, n = 10), a quarter of them spilled on the counter. A frame: draw and read the pixels back,
as ``chahan render`` does. Wall times depend on the machine's load (the load average is
printed); the CPU time of a frame (this process's threads, llvmpipe's included) is the work a
frame costs, which other jobs slow less.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

KINDS = ("egg", "shrimp", "pea", "carrot")


def fake_ingredients(count: int, radius: float, rng) -> list[dict]:
    """``count`` ingredient dicts as ``Simulation.ingredients()`` gives them, at random poses."""
    from chahan.hybrid.ingredients import catalogue

    kinds = catalogue()
    out = []
    for k in range(count):
        spec = kinds[KINDS[k % len(KINDS)]]
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        body = spec.offsets(radius) @ rot.T
        if k % 4 == 3:
            centre = np.array([0.16 + 0.1 * rng.random(), 0.0, 0.12 * rng.random() - 0.06])
            centre[1] = radius - body[:, 1].min()
            out.append({"id": k, "kind": spec.key, "positions": centre + body, "pan_positions": None,
                        "state": "spilled", "colour": spec.colour})
        else:
            rho, a = 0.09 * math.sqrt(rng.random()), rng.random() * 2 * math.pi
            centre = np.array([rho * math.cos(a), 0.02 + 0.006 * rng.random(), rho * math.sin(a)])
            out.append({"id": k, "kind": spec.key, "positions": None, "pan_positions": centre + body,
                        "state": "in_pan", "colour": spec.colour})
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--counts", type=int, nargs="+", default=[0, 27, 100])
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--json")
    args = p.parse_args()
    from chahan import Simulation
    from chahan.config import default_config
    from chahan.control import Control
    from chahan.render.camera import OrbitCamera
    from chahan.render.frame import FrameView
    from chahan.render.offscreen import Offscreen
    from chahan.render.renderer import Renderer

    sim = Simulation(default_config())
    for _ in range(30):
        sim.step(Control.from_tilt(0.2, 0.5))
    results = {"load_average": os.getloadavg()}
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}, "
          f"{os.cpu_count()} CPUs", flush=True)
    with Offscreen(1280, 720, 0) as off:
        renderer = Renderer(off.ctx, sim.grid, sim.config.pan.radius, sim.config.pan.wall_height)
        cam = OrbitCamera()
        for count in args.counts:
            view = FrameView.from_simulation(sim)
            view.ingredients = fake_ingredients(count, view.particle_radius, np.random.default_rng(1))
            times, cpu = [], []
            for k in range(args.frames + 5):
                t, c = time.perf_counter(), time.process_time()
                off.begin()
                renderer.draw(view, cam, off.viewport)
                off.read()
                if k >= 5:
                    times.append(time.perf_counter() - t)
                    cpu.append(time.process_time() - c)
            ms, cpu_ms = np.array(times) * 1e3, float(np.median(cpu) * 1e3)
            results[count] = {"mean_ms": float(ms.mean()), "median_ms": float(np.median(ms)),
                              "p95_ms": float(np.percentile(ms, 95)), "cpu_median_ms": cpu_ms,
                              "triangles": renderer.last_triangle_count}
            print(f"{count:4d} ingredients: {ms.mean():6.2f} ms mean, {np.median(ms):6.2f} median, "
                  f"{np.percentile(ms, 95):6.2f} p95, CPU {cpu_ms:6.2f} median, {renderer.last_triangle_count} triangles",
                  flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
