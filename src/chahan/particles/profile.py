"""Profiling entry points of the particle engine, for ``benchmarks/`` and ``chahan.bench``: the
engine's stages called one by one on a World's state, a census of the contact stage's box
gathers, and the step kernel with a cycle counter around each stage. Nothing here is used by
the engine itself; it drives the stage kernels through the same structured tuples
(:mod:`~chahan.particles.structs`) as :meth:`World.step <chahan.particles.world.World.step>`.
"""

from __future__ import annotations

import contextlib
import inspect
import re
import time

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from . import grids, step, structs, world as world_module
from .contacts import BOX_MIN_SPHERES, contact_stage
from .grids import _axis_span, _box_items, _near_items
from .integrate import integrate_stage

__all__ = ["BOX_MIN_SPHERES", "STAGE_LABELS", "NoCycleCounter", "StageTiming", "body_grid_of",
           "box_census", "grid_calls", "static_grid_of",
           "stage_calls", "stage_timing"]


def stage_calls(world, body_cell_size: float, coarse: bool):
    """Two stages of ``world``'s sub-step as calls on its state as it is, for timing them one by
    one: ``contact(use_lists, radius, box_min)`` -> (body-body, body-static, overflowing)
    contacts, the contact stage on the body particles' grid (cells of ``body_cell_size`` [m],
    ``coarse`` as the step searched it; built here on the particles as they are now) and the
    statics' grid, with contacts at ``radius`` [m], bodies of ``box_min`` spheres or more
    searching their boxes (the step's ``BOX_MIN_SPHERES`` unless told); ``integrate()``, the
    bodies' update with dt = 0 (nothing moves)."""
    params, bodies, particles, statics, body_grid, static_grid, history, buffers = \
        world._kernel_args()
    grids.build_grid(particles.count, particles.position, statics.active, False, body_cell_size,
                     body_grid)
    grids.gather_body_items(particles, bodies, body_grid)
    cur = world.state.current

    def contact(use_lists: bool, radius: float, box_min: int = BOX_MIN_SPHERES):
        p = params._replace(radius=radius)
        bb, bs, ov, _ = contact_stage(cur, coarse, use_lists, box_min, p, bodies, particles,
                                      body_grid, static_grid, buffers, history)
        return bb, bs, ov

    g = world.gravity

    def integrate():
        integrate_stage(0.0, (g[0], g[1], g[2]), bodies, particles)

    return contact, integrate


def box_census(world, mode: int):
    """The contact stage's box gathers on ``world``'s grids as they are (both grids, each body of
    ``BOX_MIN_SPHERES`` spheres or more), as the stage does them: ``mode`` 0 the gathers alone,
    1 with each sphere's tests of what they kept, 2 counted. Returns (items read, x-rows of
    cells, items kept, tests, candidates within 2r): in mode 1 only the last, in mode 0 none. A
    box that overflows its buffer is left out, as the stage's spheres then search cells."""
    _, bodies, particles, _, body_grid, static_grid, _, buffers = world._kernel_args()
    reach = 2.0 * world.params.radius
    return _box_census(mode, bodies, particles.position, body_grid, static_grid,
                       max(0.0, 0.5 * static_grid.size[0] - reach), reach, buffers.box[0])


@numba.njit
def _box_census(mode, bodies, position, body_grid, static_grid, static_margin, reach, rows):
    scanned = kept = tests = near = 0
    x_rows = 0
    body_inv_cell = 1.0 / body_grid.size[0]
    static_inv_cell = 1.0 / static_grid.size[0]
    start = bodies.particle_start
    for b in range(bodies.count):
        p0, p1 = start[b], start[b + 1]
        if p1 - p0 < BOX_MIN_SPHERES:
            continue
        lo0 = lo1 = lo2 = np.inf
        hi0 = hi1 = hi2 = -np.inf
        for q in range(p0, p1):
            lo0, hi0 = min(lo0, position[q, 0]), max(hi0, position[q, 0])
            lo1, hi1 = min(lo1, position[q, 1]), max(hi1, position[q, 1])
            lo2, hi2 = min(lo2, position[q, 2]), max(hi2, position[q, 2])
        lo = (lo0 - reach, lo1 - reach, lo2 - reach)
        hi = (hi0 + reach, hi1 + reach, hi2 + reach)
        nb = _box_items(lo, hi, 0.0, body_grid.sorted_position, body_grid.sorted_body,
                        body_grid.cell_start, body_grid.shape, body_grid.origin, body_inv_cell,
                        True, b, rows[0])
        ns = _box_items(lo, hi, static_margin, static_grid.sorted_position,
                        body_grid.sorted_body, static_grid.cell_start, static_grid.shape,
                        static_grid.origin, static_inv_cell, False, b, rows[1])
        if mode == 0 or nb >= rows.shape[1] or ns >= rows.shape[1]:
            continue
        for q in range(p0, p1):
            near += _near_items(rows[0], nb, body_grid.sorted_position, position[q, 0],
                                position[q, 1], position[q, 2], reach * reach, rows[2])
            near += _near_items(rows[1], ns, static_grid.sorted_position, position[q, 0],
                                position[q, 1], position[q, 2], reach * reach, rows[3])
        if mode == 1:
            continue
        kept += nb + ns
        tests += (nb + ns) * (p1 - p0)
        for g, inv_cell, margin in ((body_grid, body_inv_cell, 0.0),
                                    (static_grid, static_inv_cell, static_margin)):
            shape, origin, cell_start = g.shape, g.origin, g.cell_start
            x0, x1, _ = _axis_span(lo[0] - margin, hi[0] + margin, origin[0], inv_cell, shape[0])
            y0, y1, _ = _axis_span(lo[1] - margin, hi[1] + margin, origin[1], inv_cell, shape[1])
            z0, z1, _ = _axis_span(lo[2] - margin, hi[2] + margin, origin[2], inv_cell, shape[2])
            for cz in range(z0, z1 + 1):
                for cy in range(y0, y1 + 1):
                    x_rows += 1
                    for cx in range(x0, x1 + 1):
                        c = (cx % shape[0]) + shape[0] * ((cy % shape[1])
                                                          + shape[1] * (cz % shape[2]))
                        scanned += cell_start[c + 1] - cell_start[c]
    return scanned, x_rows, kept, tests, near


@intrinsic
def _cycles(typingctx):
    """The CPU's cycle counter (llvm.readcyclecounter), int64."""
    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter",
                                              fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(fn, [])
    return types.int64(), codegen


@numba.njit
def _read_cycles():
    return _cycles()


# the step kernel's stages, as the calls it makes, and their columns
STAGES = ("_rebuild_static_grid", "_rebuild_body_grid", "gather_body_items",
          "build_neighbour_lists", "contact_stage", "integrate_stage", "advance_statics")
STAGE_LABELS = ("statics grid", "body grid", "bodies in", "lists", "contact", "integrate",
                "statics +v")


def _timed_step_kernel():
    """``step.step_kernel`` compiled again from its source with ``totals[k] += cycles`` around
    every call of ``STAGES[k]`` and one more argument, ``totals`` (len(STAGES),) int64."""
    src = inspect.getsource(step.step_kernel.py_func)
    src = "\n".join(line for line in src.splitlines() if not line.startswith("@")) + "\n"
    for k, name in enumerate(STAGES):
        calls = list(re.finditer(r"\n(\s+)(?:[\w, \[\]]+ \+?= )?" + name + r"\(", src))
        if not calls:
            raise RuntimeError(f"step.step_kernel no longer calls {name}; update STAGES")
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
    namespace = dict(vars(step), _cycles=_cycles)
    exec(compile(src, "<timed step_kernel>", "exec"), namespace)
    return numba.njit(namespace["step_kernel"])


class NoCycleCounter(RuntimeError):
    """llvm.readcyclecounter reads 0 on this CPU."""


class StageTiming:
    """Cycles spent in each of ``STAGES`` (``totals``) and in the whole step kernel
    (``inside[0]``) since the last :meth:`reset`, and the counter's rate (``per_us``)."""

    def __init__(self, per_us: float):
        self.per_us = per_us
        self.totals = np.zeros(len(STAGES), dtype=np.int64)
        self.inside = np.zeros(1, dtype=np.int64)

    def reset(self) -> None:
        self.totals[:] = 0
        self.inside[0] = 0


@contextlib.contextmanager
def stage_timing():
    """Within it, every :class:`~chahan.particles.world.World` steps with a copy of the step
    kernel that reads the CPU's cycle counter around each stage; yields the
    :class:`StageTiming` they add into. :class:`NoCycleCounter` where the counter reads 0."""
    timed = _timed_step_kernel()
    _read_cycles()
    t, c = time.perf_counter(), _read_cycles()
    while time.perf_counter() - t < 0.3:
        pass
    per_us = (_read_cycles() - c) / (time.perf_counter() - t) / 1e6
    if per_us <= 0.0:
        raise NoCycleCounter("llvm.readcyclecounter reads 0 on this CPU")
    timing = StageTiming(per_us)

    @numba.njit
    def timed_entry(substeps, rebuild_static, statics_move, keep_lists, cur, state, counters,
                    totals):
        return timed(substeps, rebuild_static, statics_move, keep_lists, cur,
                     *structs.named(state), counters, totals)

    def step_entry(*args):
        c = _read_cycles()
        out = timed_entry(*args, timing.totals)
        timing.inside[0] += _read_cycles() - c
        return out

    shipped = world_module.step_entry
    world_module.step_entry = step_entry  # World.step looks it up on its module at each call
    try:
        yield timing
    finally:
        world_module.step_entry = shipped


def grid_calls(world, cell_size: float):
    """Three stages of ``world``'s sub-step as calls on its state as it is: ``grid()`` builds
    the body particles' grid (cells of ``cell_size`` [m]), ``gather()`` copies their state
    into its order, ``lists()`` builds the Verlet lists of cutoff ``cell_size`` from it and the
    statics' grid as it is."""
    _, bodies, particles, statics, body_grid, static_grid, _, buffers = world._kernel_args()

    def grid():
        grids.build_grid(particles.count, particles.position, statics.active, False, cell_size,
                         body_grid)

    def gather():
        grids.gather_body_items(particles, bodies, body_grid)

    def lists():
        grids.build_neighbour_lists(particles.count, body_grid, static_grid, cell_size, buffers)

    return grid, gather, lists


def body_grid_of(world, position, cell_size: float):
    """The body particles' grid of ``world`` (its arrays) built on ``position`` (P, 3) [m] in
    place of the particles' own, cells of ``cell_size`` [m]: for a reference step of its own."""
    _, _, particles, statics, body_grid, _, _, _ = world._kernel_args()
    grids.build_grid(particles.count, position, statics.active, False, cell_size, body_grid)
    return body_grid


def static_grid_of(world, cell_size: float):
    """A grid of its own of ``world``'s active statics, cells of ``cell_size`` [m] (a
    :data:`~chahan.particles.structs.Grid`, the items' state gathered into cell order)."""
    _, _, _, statics, _, _, _, _ = world._kernel_args()
    S = statics.count
    empty = np.zeros(0, dtype=np.int64)
    grid = structs.Grid(np.zeros(S, dtype=np.int64), np.zeros(S, dtype=np.int64),
                        np.zeros(max(4 * S, 1 << 15) + 1, dtype=np.int64),
                        np.full(3, 3, dtype=np.int64), np.zeros(3), np.zeros(1),
                        np.zeros(S, dtype=np.int64), np.zeros((S, 3)), np.zeros((S, 3)), empty,
                        empty, np.zeros((0, 3)))
    count, _ = grids.build_grid(S, statics.position, statics.active, True, cell_size, grid)
    grids.gather_static_items(count, statics, grid)
    return grid
