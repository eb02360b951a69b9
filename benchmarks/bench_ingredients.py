"""Proposed-model steps/s with ingredients (issue 8's benchmark; single thread).

    python benchmarks/bench_ingredients.py [--rings 10 20] [--counts 0 20 100] [--repeats 3] [--quick]

Each case: a fresh Simulation with ``count`` ingredients (the four kinds in turn), the `bench`
scenario (a shaken tilt that keeps 90-100 lumps alive, so "no ingredients" is the proposed
model at full work, not an idle particle world), one untimed second, then the timed rest;
median and spread of the repeats.
"""

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from chahan import Simulation, load_config  # noqa: E402
from chahan.traces import scenario  # noqa: E402

KINDS = ("egg", "shrimp", "pea", "carrot")
SCENARIO = "bench"  # lumps alive all along: the proposed model at work, with or without ingredients


def measure(rings: int, count: int, seconds: float) -> tuple[float, int]:
    sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
    for k in range(count):
        sim.add_ingredient(KINDS[k % len(KINDS)])
    controls = list(scenario(SCENARIO).controls(sim.config.sim.dt, seconds + 1.0))
    sim.run(controls[:60])
    t0 = time.perf_counter()
    sim.run(controls[60:])
    rate = (len(controls) - 60) / (time.perf_counter() - t0)
    return rate, sim.counts()["particles_in_contact_tests"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rings", type=int, nargs="+", default=[10, 20])
    p.add_argument("--counts", type=int, nargs="+", default=[0, 20, 100])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="1 repeat of 2 s")
    a = p.parse_args()
    repeats, seconds = (1, 2.0) if a.quick else (a.repeats, 6.0)
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")
    print(f"{'rings':>5} {'ingredients':>11} {'steps/s median':>15} {'min':>8} {'max':>8} {'in contact tests':>17} "
          f"{'vs none':>8}")
    for n in a.rings:
        base = None
        for count in a.counts:
            runs = [measure(n, count, seconds) for _ in range(repeats)]
            rates = [r for r, _ in runs]
            med = statistics.median(rates)
            base = med if base is None else base
            print(f"{n:5d} {count:11d} {med:15.0f} {min(rates):8.0f} {max(rates):8.0f} {runs[-1][1]:17d} "
                  f"{med / base:8.2f}")


if __name__ == "__main__":
    main()
