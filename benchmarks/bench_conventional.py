"""Conventional-model steps/s against grid size (issue 2's benchmark; single thread).

    python benchmarks/bench_conventional.py [--rings 10 20 50 100] [--repeats 5] [--quick]

Each size: the `slosh` scenario (the tilt circles the pan, so the rice never rests), one
warm-up pass, then repeated timed passes of sim.step only; prints median and spread.
"""

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from chahan import Simulation, load_config  # noqa: E402
from chahan.traces import scenario  # noqa: E402


def measure(rings: int, repeats: int, seconds: float) -> list[float]:
    sim = Simulation(load_config(overrides={"grid.rings": rings}), model="conventional")
    controls = list(scenario("slosh").controls(sim.config.sim.dt, seconds))
    sim.run(controls[:60])  # warm-up (JIT is cached; this also gets the rice moving)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for c in controls:
            sim.step(c)
        rates.append(len(controls) / (time.perf_counter() - t0))
    assert np.all(np.isfinite(sim.heights))
    return rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rings", type=int, nargs="+", default=[10, 20, 50, 100])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="2 repeats of 2 s")
    a = p.parse_args()
    repeats, seconds = (2, 2.0) if a.quick else (a.repeats, 8.0)
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")
    print(f"{'rings':>5} {'vertices':>8} {'steps/s median':>15} {'min':>9} {'max':>9}")
    for n in a.rings:
        r = measure(n, repeats, seconds)
        print(f"{n:5d} {3 * n * (n + 1) + 1:8d} {statistics.median(r):15.0f} {min(r):9.0f} {max(r):9.0f}")


if __name__ == "__main__":
    main()
