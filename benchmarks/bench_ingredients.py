"""Proposed-model steps/s with ingredients (issue 8's benchmark).

    python benchmarks/bench_ingredients.py [--rings 10 20] [--counts 0 20 100] [--repeats 3] [--threads N] [--quick]
    python benchmarks/bench_ingredients.py --profile [--rings 20] [--counts 0 100]   # the engine's stages
    python benchmarks/bench_ingredients.py --stages [--rings 20] [--counts 0 100]    # ... in the running model
    python benchmarks/bench_ingredients.py --ab [--rings 20] [--counts 100] [--spheres 0.25 0.125 ...]

``--ab`` (issue 21 point 8): the CPU time of the same run with the ingredients as the thesis's
models built them before (their kind's ``cells``, spheres of the lumps' radius: a diced egg a
24 mm cube at n = 10) and at their real size and shape (spheres of ``--spheres`` times its size,
``particles.ingredient_sphere_fraction``), alternating in one process; old/new > 1: the new is
faster.

``--threads`` (default: every core, as ``chahan`` runs) sets numba's threads; the proposed
model's particle engine uses them from a few dozen body particles on, the heightfield stages
are serial. ``--threads 1`` gives the single-thread figures.

Each case: a fresh Simulation with ``count`` ingredients (the four kinds in turn), the `bench`
scenario (a shaken tilt that keeps 90-100 lumps alive, so "no ingredients" is the proposed
model at full work, not an idle particle world), one untimed second, then the timed rest;
median and spread of the repeats; ``engine``: the share of the timed steps spent in the
particle engine (``World.step``).

``--profile`` times the engine's stages one by one on a saved state, each call repeated (warm
caches and branch predictors: here they run faster than in the model), and within the
contact stage the ingredients' box gathers and their spheres' tests, with what they read and
keep. ``--stages`` times them where they run: the engine's step kernel with the CPU's cycle
counter read around each stage's call (``chahan.particles.profile.stage_timing``),
microseconds a step, and the rest of the step outside it.
"""

import argparse
import platform
import statistics
import time

import numba
import numpy as np

from chahan import Simulation, load_config
from chahan.particles import profile as engine_profile
from chahan.traces import scenario

KINDS = ("egg", "shrimp", "pea", "carrot")
SCENARIO = "bench"  # lumps alive all along: the proposed model at work, with or without ingredients
UNTIMED = 60  # steps (one second) run before the timing starts


def _controls(dt: float, seconds: float) -> list:
    """A run's controls: the untimed second, then ``seconds`` timed."""
    return list(scenario(SCENARIO).controls(dt, seconds + 1.0))


def _as_cells(p, s, kind, ident):
    """chahan.hybrid.bodies.ingredient_body as the thesis's models built ingredients before issue
    21 point 8: its kind's ``cells`` at the lumps' radius (size 0: the heat takes its middle size)."""
    return 0.0, p.particle_radius, None, np.array([1.0, 0.0, 0.0, 0.0]), s.kinds[kind].density


def measure(rings: int, count: int, seconds: float, warmed=None, cells: bool = False,
            sphere: float | None = None) -> tuple[float, int, float]:
    """(steps/s, particles in contact tests at the end, share of the step in the particle engine);
    ``warmed()``, if given, is called when the untimed second is over. ``cells``: the ingredients
    as their kind's cells (the old bodies); ``sphere``: their spheres' radius over their size."""
    overrides = {"grid.rings": rings}
    if sphere is not None:
        overrides["particles.ingredient_sphere_fraction"] = sphere
    sim = Simulation(load_config(overrides=overrides), model="proposed")
    from chahan.hybrid import bodies

    real = bodies.ingredient_body
    bodies.ingredient_body = _as_cells if cells else real
    try:
        for k in range(count):
            sim.add_ingredient(KINDS[k % len(KINDS)])
    finally:
        bodies.ingredient_body = real
    controls = _controls(sim.config.sim.dt, seconds)
    sim.run(controls[:UNTIMED])
    if warmed is not None:
        warmed()
    world = sim.engine.bodies.state.world  # the proposed model's particle engine
    engine = [0.0]
    step = world.step

    def timed(substeps):
        t = time.perf_counter()
        step(substeps)
        engine[0] += time.perf_counter() - t

    world.step = timed
    t0 = time.perf_counter()
    sim.run(controls[UNTIMED:])
    wall = time.perf_counter() - t0
    return (len(controls) - UNTIMED) / wall, sim.counts()["particles_in_contact_tests"], engine[0] / wall


def profile(rings: int, count: int, seconds: float) -> None:
    """After a run of ``seconds``, time the engine's stages on the state it ends in (1 thread,
    each call repeated): the contact stage as it runs, and with every sphere searching its own
    cells (no body gathering its candidates from its box); of the first, the boxes' gathers
    alone and with their spheres' tests (:func:`_box_census`); and the integration."""
    numba.set_num_threads(1)
    sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
    for k in range(count):
        sim.add_ingredient(KINDS[k % len(KINDS)])
    sim.run(scenario(SCENARIO).controls(sim.config.sim.dt, seconds))
    w = sim.engine.bodies.state.world
    st, p = w.state, w.params
    P = st.particle_count
    coarse = st.body_grid_size[0] > 1.5 * 2.0 * p.radius  # the grid the last sub-step searched
    contact, integrate = engine_profile.stage_calls(w, st.body_grid_size[0], coarse)
    sizes = np.diff(st.body_particle_start[: st.body_count + 1])
    boxed = int((sizes >= engine_profile.BOX_MIN_SPHERES).sum())
    body_body, body_static, _ = contact(False, p.radius)
    print(f"profile n = {rings}, {count} ingredients, after {seconds:g} s: {P} body particles in {st.body_count} "
          f"bodies ({boxed} of {engine_profile.BOX_MIN_SPHERES} spheres or more), {w.grid_particle_count() - P} statics "
          f"in contact tests, {body_body // 2} body-body and {body_static} body-static contacts; "
          f"{sim.engine.bodies.params.substeps} sub-steps a step; us per sub-step:")
    for name, fn in (("contact stage", lambda: contact(False, p.radius)),
                     ("the same, every sphere searching cells", lambda: contact(False, p.radius, 1 << 30)),
                     ("of the first: the boxes' gathers", lambda: engine_profile.box_census(w, 0)),
                     ("... and their spheres' tests", lambda: engine_profile.box_census(w, 1)),
                     ("integration", integrate)):
        fn()
        t = time.perf_counter()
        for _ in range(200):
            fn()
        us = (time.perf_counter() - t) / 200 * 1e6
        print(f"  {name:>39} {us:8.1f} us  {us * 1e3 / P:6.0f} ns/body particle")
    scanned, rows, kept, tests, near = engine_profile.box_census(w, 2)
    print(f"  the boxes a sub-step: {rows} x-rows of cells, {scanned} items read, {kept} kept; "
          f"{tests} sphere-candidate tests, {near} within 2r")


def stages(rings: int, counts, seconds: float, repeats: int) -> None:
    """Microseconds a step in each stage of the engine's step kernel, in the running model (the
    ``measure`` run, with the timed kernel in place of the shipped one), then the whole step and
    what lies outside the kernel."""
    try:
        with engine_profile.stage_timing() as timing:
            _stage_table(rings, counts, seconds, repeats, timing)
    except engine_profile.NoCycleCounter as e:
        raise SystemExit(f"--stages: {e}; use --profile") from None


def _stage_table(rings: int, counts, seconds: float, repeats: int, timing) -> None:
    measure(rings, 4, 0.1)  # compiles the timed kernel (a run with bodies from its first step)
    print(f"stages, n = {rings}, numba threads {numba.get_num_threads()}: us a step (median of {repeats})")
    print(f"{'ingredients':>11} {'step':>7} {'outside':>8} "
          + " ".join(f"{s:>12}" for s in engine_profile.STAGE_LABELS))
    for count in counts:
        rows = []
        for _ in range(repeats):
            rows.append((measure(rings, count, seconds, warmed=timing.reset)[0], timing.inside[0],
                         timing.totals.copy()))
        steps = len(_controls(load_config().sim.dt, seconds)) - UNTIMED  # the steps measure times
        step_us = [1e6 / r for r, _, _ in rows]
        kernel_us = [i / timing.per_us / steps for _, i, _ in rows]
        stage_us = np.median([t / timing.per_us / steps for _, _, t in rows], axis=0)
        print(f"{count:11d} {statistics.median(step_us):7.0f} "
              f"{statistics.median(s - k for s, k in zip(step_us, kernel_us)):8.0f} "
              + " ".join(f"{u:12.0f}" for u in stage_us))


def _cpu(rings, count, seconds, cells, sphere) -> float:
    """CPU seconds a timed step of one :func:`measure` run."""
    t = [0.0]

    def warmed():
        t[0] = time.process_time()

    measure(rings, count, seconds, warmed=warmed, cells=cells, sphere=sphere)
    cpu = time.process_time() - t[0]
    return cpu / (len(_controls(load_config().sim.dt, seconds)) - UNTIMED)


def ab(rings, counts, spheres, seconds: float, repeats: int) -> None:
    """Issue 21 point 8: ms of CPU a step with the ingredients as cells (old) and at their real
    size (new, for each sphere radius), alternating old, new, old, new ... in this process."""
    import os

    measure(rings[0], 4, 0.1)
    measure(rings[0], 4, 0.1, cells=True)
    print(f"# CPU time a step, numba threads {numba.get_num_threads()}, load {os.getloadavg()[0]:.2f}")
    print(f"{'rings':>5} {'ingredients':>11} {'r_i/size':>9} {'old ms':>8} {'new ms':>8} {'old/new':>8} "
          f"{'ratios':>24} {'sub-steps':>10}")
    for n in rings:
        for count in counts:
            for sphere in spheres:
                old, new, ratios = [], [], []
                for _ in range(repeats):
                    o = _cpu(n, count, seconds, True, sphere)
                    w = _cpu(n, count, seconds, False, sphere)
                    old.append(o)
                    new.append(w)
                    ratios.append(o / w)
                sim = Simulation(load_config(overrides={"grid.rings": n} | (
                    {} if sphere is None else {"particles.ingredient_sphere_fraction": sphere})), model="proposed")
                for k in range(count):
                    sim.add_ingredient(KINDS[k % len(KINDS)])
                sub = f"{sim.engine.bodies.params.substeps}->{sim.engine.bodies.state.substeps}"
                radius = sim.engine.bodies.params.ingredient_sphere
                print(f"{n:5d} {count:11d} {radius:9.3f} {statistics.median(old) * 1e3:8.2f} "
                      f"{statistics.median(new) * 1e3:8.2f} {statistics.median(ratios):8.2f} "
                      f"{' '.join(f'{r:.2f}' for r in ratios):>24} {sub:>10}", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rings", type=int, nargs="+", default=[10, 20])
    p.add_argument("--counts", type=int, nargs="+", default=[0, 20, 100])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS,
                   help=f"numba threads, 1..{numba.config.NUMBA_NUM_THREADS} (default: all)")
    p.add_argument("--quick", action="store_true", help="1 repeat of 2 s")
    p.add_argument("--profile", action="store_true",
                   help="instead: the engine's stages after 4 s, for each of --rings and --counts (1 thread)")
    p.add_argument("--stages", action="store_true",
                   help="instead: us a step in each stage of the engine's step kernel, in the running model")
    p.add_argument("--ab", action="store_true",
                   help="instead: CPU time of the ingredients as cells (old) against their real size (new), "
                        "alternating in one process, for each of --spheres")
    p.add_argument("--spheres", type=float, nargs="+", default=[None],
                   help="--ab: the real-size bodies' sphere radius over their size (default: the config's)")
    a = p.parse_args()
    if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
        p.error(f"--threads {a.threads}: allowed 1..{numba.config.NUMBA_NUM_THREADS} (numba's NUMBA_NUM_THREADS)")
    numba.set_num_threads(a.threads)
    if a.profile:
        for n in a.rings:
            for count in a.counts:
                profile(n, count, 4.0)
        return
    repeats, seconds = (1, 2.0) if a.quick else (a.repeats, 6.0)
    if a.ab:
        ab(a.rings, a.counts, a.spheres, seconds, repeats)
        return
    if a.stages:
        for n in a.rings:
            stages(n, a.counts, seconds, repeats)
        return
    measure(a.rings[0], 4, 0.1)  # loads the engine's kernels: a run without bodies calls them late
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numba threads {a.threads}")
    print(f"{'rings':>5} {'ingredients':>11} {'steps/s median':>15} {'min':>8} {'max':>8} {'in contact tests':>17} "
          f"{'engine':>7} {'vs none':>8}")
    for n in a.rings:
        # the counts in turn within each repeat, so a drift of the machine's speed (runs of the
        # same code differ a good deal here) falls on every count alike; "vs none" is the
        # median over repeats of each repeat's own ratio
        runs = {count: [] for count in a.counts}
        for _ in range(repeats):
            for count in a.counts:
                runs[count].append(measure(n, count, seconds))
        base = runs[a.counts[0]]
        for count in a.counts:
            rates = [r for r, _, _ in runs[count]]
            ratio = statistics.median(r / b[0] for r, b in zip(rates, base))
            share = statistics.median(e for _, _, e in runs[count])
            print(f"{n:5d} {count:11d} {statistics.median(rates):15.0f} {min(rates):8.0f} {max(rates):8.0f} "
                  f"{runs[count][-1][1]:17d} {share:7.0%} {ratio:8.2f}")


if __name__ == "__main__":
    main()
