"""Proposed-model steps/s with ingredients (issue 8's benchmark).

    python benchmarks/bench_ingredients.py [--rings 10 20] [--counts 0 20 100] [--repeats 3] [--threads N] [--quick]
    python benchmarks/bench_ingredients.py --profile [--rings 20] [--counts 0 100]   # the engine's stages
    python benchmarks/bench_ingredients.py --stages [--rings 20] [--counts 0 100]    # ... in the running model

``--threads`` (default: every core, as ``chahan`` runs) sets numba's threads; the proposed
model's particle engine uses them from a few dozen body particles on, the heightfield stages
are serial. ``--threads 1`` gives the single-thread figures.

Each case: a fresh Simulation with ``count`` ingredients (the four kinds in turn), the `bench`
scenario (a shaken tilt that keeps 90-100 lumps alive, so "no ingredients" is the proposed
model at full work, not an idle particle world), one untimed second, then the timed rest;
median and spread of the repeats; ``engine``: the share of the timed steps spent in the
particle engine (``World.step``).

``--profile`` times the engine's stages one by one on a saved state, each call repeated (warm
caches and branch predictors: here they run ~20 % faster than in the model), and within the
contact stage the ingredients' box gathers and their spheres' tests, with what they read and
keep. ``--stages`` times them where they run: a copy of ``kernels.step_kernel`` with the CPU's
cycle counter read around each stage's call (the stage names must still appear in its source),
microseconds a step, and the rest of the step outside it.
"""

import argparse
import inspect
import platform
import re
import statistics
import time

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from chahan import Simulation, load_config
from chahan.bench import workloads
from chahan.particles import kernels
from chahan.traces import scenario

KINDS = ("egg", "shrimp", "pea", "carrot")
SCENARIO = "bench"  # lumps alive all along: the proposed model at work, with or without ingredients
UNTIMED = 60  # steps (one second) run before the timing starts


def _controls(dt: float, seconds: float) -> list:
    """A run's controls: the untimed second, then ``seconds`` timed."""
    return list(scenario(SCENARIO).controls(dt, seconds + 1.0))


def measure(rings: int, count: int, seconds: float, warmed=None) -> tuple[float, int, float]:
    """(steps/s, particles in contact tests at the end, share of the step in the particle engine);
    ``warmed()``, if given, is called when the untimed second is over."""
    sim = Simulation(load_config(overrides={"grid.rings": rings}), model="proposed")
    for k in range(count):
        sim.add_ingredient(KINDS[k % len(KINDS)])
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
    contact, integrate = workloads.stage_calls(w, st.body_grid_size[0], coarse)
    sizes = np.diff(st.body_particle_start[: st.body_count + 1])
    boxed = int((sizes >= kernels.BOX_MIN_SPHERES).sum())
    body_body, body_static, _ = contact(False, p.radius)
    print(f"profile n = {rings}, {count} ingredients, after {seconds:g} s: {P} body particles in {st.body_count} "
          f"bodies ({boxed} of {kernels.BOX_MIN_SPHERES} spheres or more), {w.grid_particle_count() - P} statics "
          f"in contact tests, {body_body // 2} body-body and {body_static} body-static contacts; "
          f"{sim.engine.bodies.params.substeps} sub-steps a step; us per sub-step:")
    reach = 2.0 * p.radius
    boxes = (st.body_count, st.body_particle_start, st.particle_position, st.body_sorted_position,
             st.body_sorted_body, st.body_cell_start, st.body_grid_shape, st.body_grid_origin,
             1.0 / st.body_grid_size[0], st.static_sorted_position, st.static_cell_start,
             st.static_grid_shape, st.static_grid_origin, 1.0 / st.static_grid_size[0],
             max(0.0, 0.5 * st.static_grid_size[0] - reach), reach, st.box_buffer[0])
    for name, fn in (("contact stage", lambda: contact(False, p.radius)),
                     ("the same, every sphere searching cells", lambda: contact(False, p.radius, 1 << 30)),
                     ("of the first: the boxes' gathers", lambda: _box_census(0, *boxes)),
                     ("... and their spheres' tests", lambda: _box_census(1, *boxes)),
                     ("integration", integrate)):
        fn()
        t = time.perf_counter()
        for _ in range(200):
            fn()
        us = (time.perf_counter() - t) / 200 * 1e6
        print(f"  {name:>39} {us:8.1f} us  {us * 1e3 / P:6.0f} ns/body particle")
    scanned, rows, kept, tests, near = _box_census(2, *boxes)
    print(f"  the boxes a sub-step: {rows} x-rows of cells, {scanned} items read, {kept} kept; "
          f"{tests} sphere-candidate tests, {near} within 2r")


@numba.njit
def _box_census(mode, body_count, body_particle_start, position, body_sorted_position,
                body_sorted_body, body_cell_start, body_grid_shape, body_grid_origin, body_inv_cell,
                static_sorted_position, static_cell_start, static_grid_shape, static_grid_origin,
                static_inv_cell, static_margin, reach, buffers):
    """The contact stage's box gathers (``kernels._box_items``, both grids, each body of
    ``BOX_MIN_SPHERES`` or more) as it does them: ``mode`` 0 the gathers alone, 1 with each
    sphere's tests of what they kept (``kernels._near_items``), 2 counted. Returns (items read,
    x-rows of cells, items kept, tests, candidates within 2r): in mode 1 only the last, in mode 0
    none. A box that overflows its buffer is left out, as the stage's spheres then search cells."""
    scanned = rows = kept = tests = near = 0
    for b in range(body_count):
        p0, p1 = body_particle_start[b], body_particle_start[b + 1]
        if p1 - p0 < kernels.BOX_MIN_SPHERES:
            continue
        lo0 = lo1 = lo2 = np.inf
        hi0 = hi1 = hi2 = -np.inf
        for q in range(p0, p1):
            lo0, hi0 = min(lo0, position[q, 0]), max(hi0, position[q, 0])
            lo1, hi1 = min(lo1, position[q, 1]), max(hi1, position[q, 1])
            lo2, hi2 = min(lo2, position[q, 2]), max(hi2, position[q, 2])
        lo0, lo1, lo2, hi0, hi1, hi2 = lo0 - reach, lo1 - reach, lo2 - reach, hi0 + reach, hi1 + reach, hi2 + reach
        # the two gathers as the stage writes them (skip_body a constant in each)
        nb = kernels._box_items(lo0, lo1, lo2, hi0, hi1, hi2, 0.0, body_sorted_position, True,
                                body_sorted_body, b, body_cell_start, body_grid_shape, body_grid_origin,
                                body_inv_cell, buffers[0])
        ns = kernels._box_items(lo0, lo1, lo2, hi0, hi1, hi2, static_margin, static_sorted_position, False,
                                body_sorted_body, b, static_cell_start, static_grid_shape, static_grid_origin,
                                static_inv_cell, buffers[1])
        if mode == 0 or nb >= buffers.shape[1] or ns >= buffers.shape[1]:
            continue
        for q in range(p0, p1):
            near += kernels._near_items(buffers[0], nb, body_sorted_position, position[q, 0], position[q, 1],
                                        position[q, 2], reach * reach, buffers[2])
            near += kernels._near_items(buffers[1], ns, static_sorted_position, position[q, 0], position[q, 1],
                                        position[q, 2], reach * reach, buffers[3])
        if mode == 1:
            continue
        kept += nb + ns
        tests += (nb + ns) * (p1 - p0)
        for cell_start, shape, origin, inv_cell, margin in (
                (body_cell_start, body_grid_shape, body_grid_origin, body_inv_cell, 0.0),
                (static_cell_start, static_grid_shape, static_grid_origin, static_inv_cell, static_margin)):
            x0, x1, _ = kernels._axis_span(lo0 - margin, hi0 + margin, origin[0], inv_cell, shape[0])
            y0, y1, _ = kernels._axis_span(lo1 - margin, hi1 + margin, origin[1], inv_cell, shape[1])
            z0, z1, _ = kernels._axis_span(lo2 - margin, hi2 + margin, origin[2], inv_cell, shape[2])
            for cz in range(z0, z1 + 1):
                for cy in range(y0, y1 + 1):
                    rows += 1
                    for cx in range(x0, x1 + 1):
                        c = (cx % shape[0]) + shape[0] * ((cy % shape[1]) + shape[1] * (cz % shape[2]))
                        scanned += cell_start[c + 1] - cell_start[c]
    return scanned, rows, kept, tests, near


@intrinsic
def _cycles(typingctx):
    """The CPU's cycle counter (llvm.readcyclecounter), int64."""
    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(fn, [])
    return types.int64(), codegen


# the step kernel's stages, as the calls it makes, and their columns
STAGES = ("build_grid", "gather_static_items", "gather_body_items", "contact_stage_parallel",
          "integrate_stage_parallel", "advance_statics")
STAGE_LABELS = ("grids", "statics in", "bodies in", "contact", "integrate", "statics +v")


def _timed_step_kernel():
    """``kernels.step_kernel`` compiled again from its source with ``totals[k] += cycles`` around
    every call of ``STAGES[k]`` and one more argument, ``totals`` (len(STAGES),) int64."""
    src = inspect.getsource(kernels.step_kernel.py_func)
    src = "\n".join(line for line in src.splitlines() if not line.startswith("@")) + "\n"
    for k, name in enumerate(STAGES):
        calls = list(re.finditer(r"\n(\s+)(?:[\w, \[\]]+ \+?= )?" + name + r"\(", src))
        if not calls:
            raise SystemExit(f"--stages: kernels.step_kernel no longer calls {name}; update STAGES")
        for m in reversed(calls):
            end, depth = m.end(), 1
            while depth:
                depth += {"(": 1, ")": -1}.get(src[end], 0)
                end += 1
            pad = m.group(1)
            src = (src[:m.start() + 1] + f"{pad}_t0 = _cycles()\n" + src[m.start() + 1:end]
                   + f"\n{pad}totals[{k}] += _cycles() - _t0" + src[end:])
    head = re.search(r"def step_kernel\((.*?)\):", src, re.S)
    src = src[:head.end() - 2] + ", totals):" + src[head.end():]
    namespace = dict(vars(kernels), _cycles=_cycles)
    exec(compile(src, "<timed step_kernel>", "exec"), namespace)
    return numba.njit(namespace["step_kernel"])


def stages(rings: int, counts, seconds: float, repeats: int) -> None:
    """Microseconds a step in each stage of the engine's step kernel, in the running model (the
    ``measure`` run, with the timed kernel in place of the shipped one), then the whole step and
    what lies outside the kernel."""
    timed = _timed_step_kernel()
    totals = np.zeros(len(STAGES), dtype=np.int64)
    inside = np.zeros(1, dtype=np.int64)

    @numba.njit
    def cycles():
        return _cycles()

    cycles()
    t, c = time.perf_counter(), cycles()
    while time.perf_counter() - t < 0.3:
        pass
    per_us = (cycles() - c) / (time.perf_counter() - t) / 1e6
    if per_us <= 0.0:
        raise SystemExit("--stages: llvm.readcyclecounter reads 0 on this CPU; use --profile")

    def step_kernel(*args):
        c = cycles()
        out = timed(*args, totals)
        inside[0] += cycles() - c
        return out

    def reset():
        totals[:] = 0
        inside[0] = 0

    shipped = kernels.step_kernel
    kernels.step_kernel = step_kernel  # World.step looks it up on the module at each call
    try:
        measure(rings, 4, 0.1)  # compiles the timed kernel (a run with bodies from its first step)
        print(f"stages, n = {rings}, numba threads {numba.get_num_threads()}: us a step (median of {repeats})")
        print(f"{'ingredients':>11} {'step':>7} {'outside':>8} " + " ".join(f"{s:>10}" for s in STAGE_LABELS))
        for count in counts:
            rows = []
            for _ in range(repeats):
                rows.append((measure(rings, count, seconds, warmed=reset)[0], inside[0], totals.copy()))
            steps = len(_controls(load_config().sim.dt, seconds)) - UNTIMED  # the steps measure times
            step_us = [1e6 / r for r, _, _ in rows]
            kernel_us = [i / per_us / steps for _, i, _ in rows]
            stage_us = np.median([t / per_us / steps for _, _, t in rows], axis=0)
            print(f"{count:11d} {statistics.median(step_us):7.0f} "
                  f"{statistics.median(s - k for s, k in zip(step_us, kernel_us)):8.0f} "
                  + " ".join(f"{u:10.0f}" for u in stage_us))
    finally:
        kernels.step_kernel = shipped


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
        # same code differ by 10 % and more here) falls on every count alike; "vs none" is the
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
