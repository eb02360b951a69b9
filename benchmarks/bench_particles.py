"""Benchmark of chahan.particles: steps/s of settled spheres in a box of statics.

For each size the engine (friction history on) is timed as shipped (Verlet lists,
World's default skin), then with skin 0 (its grids searched every sub-step), beside a
plain frictionless spring-dashpot step written here as the reference: point spheres,
grids of cells 2r (its own of the statics, the body particles' rebuilt every step),
searched as the engine searches a dense grid (27 cells, no integer division),
normal force -(k_n delta + eta d(delta)/dt) only, no history, no rotation, on the
engine's (sorted) particles. 1 thread runs the kernels on one thread, more threads
the ``prange`` ones in parallel (numba.set_num_threads).

    python benchmarks/bench_particles.py                 # 1k, 10k, 100k; 1 and 2 threads
    python benchmarks/bench_particles.py --quick         # 1k and 10k, fewer repeats
    python benchmarks/bench_particles.py --threads 2 --sizes 100000
    python benchmarks/bench_particles.py --small         # the proposed model's use
    python benchmarks/bench_particles.py --profile 10000 # time the stages of one step

``--small``: two-sphere lumps resting on a square lattice of statics 2r apart (300 and
800 particles in contact tests, a third of them body particles), driven as the
proposed model drives them: ``set_static`` (the surface, moving) then ``step(20)``,
1 thread; microseconds per sub-step.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba
import numpy as np
from numba import njit, prange

from chahan.bench import workloads
from chahan.particles import World
from chahan.particles import profile as engine_profile
from chahan.particles.grids import cell_coordinate, wrap_neighbour

R = workloads.ENGINE_RADIUS
RHO = workloads.ENGINE_DENSITY
K_N = workloads.ENGINE_K_N
M = RHO * 4.0 / 3.0 * math.pi * R ** 3
ETA = 2 * 0.3 * math.sqrt(K_N * M)
DT = workloads.ENGINE_DT


@njit(cache=True, parallel=True)
def _frictionless_forces(n, source, sorted_position, sorted_velocity, cell_start, shape, origin,
                         s_position, s_velocity, s_cell_start, s_shape, s_origin, s_cell,
                         radius, k_n, eta, force):
    diam2 = 4.0 * radius * radius
    for a in prange(n):
        p = source[a]
        xi = sorted_position[a, 0]
        yi = sorted_position[a, 1]
        zi = sorted_position[a, 2]
        vix = sorted_velocity[a, 0]
        viy = sorted_velocity[a, 1]
        viz = sorted_velocity[a, 2]
        fx = fy = fz = 0.0
        for g in range(2):
            if g == 0:
                cs, sh, org, inv, pos, vel = (cell_start, shape, origin, 0.5 / radius,
                                              sorted_position, sorted_velocity)
            else:
                cs, sh, org, inv, pos, vel = (s_cell_start, s_shape, s_origin, 1.0 / s_cell,
                                              s_position, s_velocity)
            nx, ny, nz = sh[0], sh[1], sh[2]
            # the engine's search: no integer division in the usual case, and an x-row
            # of three cells as one range of items unless it wraps
            cx = cell_coordinate(xi, org[0], inv, nx)
            cy = cell_coordinate(yi, org[1], inv, ny)
            cz = cell_coordinate(zi, org[2], inv, nz)
            nseg = 1 if (cx >= 1 and cx <= nx - 2) else 3
            for dz in range(-1, 2):
                wz = wrap_neighbour(cz + dz, nz)
                for dy in range(-1, 2):
                    base = nx * (wrap_neighbour(cy + dy, ny) + ny * wz)
                    for seg in range(nseg):
                        if nseg == 1:
                            c0 = base + cx - 1
                            c1 = base + cx + 2
                        else:
                            c0 = base + wrap_neighbour(cx + seg - 1, nx)
                            c1 = c0 + 1
                        for j in range(cs[c0], cs[c1]):
                            if g == 0 and j == a:
                                continue
                            ddx = pos[j, 0] - xi
                            ddy = pos[j, 1] - yi
                            ddz = pos[j, 2] - zi
                            d2 = ddx * ddx + ddy * ddy + ddz * ddz
                            if d2 > diam2 or d2 == 0.0:
                                continue
                            d = math.sqrt(d2)
                            inv_d = 1.0 / d
                            nxv, nyv, nzv = ddx * inv_d, ddy * inv_d, ddz * inv_d
                            vn = ((vix - vel[j, 0]) * nxv + (viy - vel[j, 1]) * nyv
                                  + (viz - vel[j, 2]) * nzv)
                            f = k_n * (2.0 * radius - d) + eta * vn
                            fx -= f * nxv
                            fy -= f * nyv
                            fz -= f * nzv
        force[p, 0] = fx
        force[p, 1] = fy
        force[p, 2] = fz


@njit(cache=True, parallel=True)
def _frictionless_integrate(n, dt, g, m, force, position, velocity):
    for p in prange(n):
        for d in range(3):
            velocity[p, d] += (force[p, d] / m + g[d]) * dt
            position[p, d] += velocity[p, d] * dt


def static_grid(w: World):
    """The reference's own grid of w's (resting) statics, cells 2r: (sorted positions,
    sorted velocities, cell starts, shape, origin, cell size)."""
    g = engine_profile.static_grid_of(w, 2 * R)
    return g.sorted_position, g.sorted_velocity, g.cell_start, g.shape, g.origin, 2 * R


def frictionless_steps(w: World, statics, steps: int, position, velocity, force):
    """The reference: ``steps`` frictionless spring-dashpot steps on w's spheres, the
    statics' grid ``statics`` (:func:`static_grid`), the body particles' rebuilt every step
    (in the engine's arrays: time the engine before this)."""
    st = w.state
    n = st.particle_count
    for _ in range(steps):
        engine_profile.body_grid_of(w, position, 2 * R)
        _gather(n, st.body_source, position, velocity, st.body_sorted_position,
                st.body_sorted_velocity)
        _frictionless_forces(n, st.body_source, st.body_sorted_position,
                             st.body_sorted_velocity, st.body_cell_start, st.body_grid_shape,
                             st.body_grid_origin, *statics, R, K_N, ETA, force)
        _frictionless_integrate(n, DT, w.gravity, M, force, position, velocity)


@njit(cache=True, parallel=True)
def _gather(n, source, position, velocity, sorted_position, sorted_velocity):
    for j in prange(n):
        p = source[j]
        for d in range(3):
            sorted_position[j, d] = position[p, d]
            sorted_velocity[j, d] = velocity[p, d]


def settled_box(n: int, parallel: bool) -> World:
    """About ``n`` spheres on a cubic lattice with 0.5% overlap (6 contacts each) in a
    box of statics r apart (the builder `chahan bench scale` uses too: one of them)."""
    return workloads.settled_box(n, parallel)


def small_world(total: int, world=World) -> tuple:
    """Lumps of 2 spheres on a lattice of statics 2r apart: ``total`` particles in
    contact tests, a third of them body particles. Returns (world, static ids,
    static points)."""
    bodies = total // 6
    statics = total - 2 * bodies
    side = int(math.ceil(math.sqrt(statics)))
    g = (np.arange(side) - (side - 1) / 2) * 2 * R
    A, B = np.meshgrid(g, g, indexing="ij")
    pts = np.stack([A.ravel(), np.full(A.size, -R), B.ravel()], 1)[:statics]
    w = world(radius=R, k_n=K_N, k_s=0.5 * K_N, eta=ETA, mu_s=0.5, mu_k=0.4, density=RHO,
              dt=DT, parallel=False)
    ids = w.add_static(pts)
    k = int(math.ceil(math.sqrt(bodies)))
    for i in range(bodies):
        x, z = (i % k - (k - 1) / 2) * 4.2 * R, (i // k - (k - 1) / 2) * 2.2 * R
        w.add_body([[-R, 0, 0], [R, 0, 0]], [x, 1.0 * R, z])
    w.step(2000)  # settle
    return w, ids, pts


def small_rate(total: int, world=World, calls: int = 300, repeats: int = 5) -> list[float]:
    """Microseconds per sub-step of ``set_static`` + ``step(20)`` (1 thread)."""
    numba.set_num_threads(1)
    w, ids, pts = small_world(total, world)
    vel = np.zeros_like(pts)
    vel[:, 1] = 1e-3
    out = []
    for _ in range(repeats + 1):
        t = time.perf_counter()
        for _ in range(calls):
            w.set_static(ids, pts, vel)
            w.step(20)
        out.append((time.perf_counter() - t) / (20 * calls) * 1e6)
    return out[1:]


def profile(n: int) -> None:
    """Time the stages of one sub-step (1 thread) on the settled box: with the grids
    searched (skin 0) and with Verlet lists (the engine's default skin)."""
    numba.set_num_threads(1)
    w = settled_box(n, parallel=False)
    w.step(200 if n <= 10000 else 20)
    st, p = w.state, w.params
    P = st.particle_count
    reps = max(5, int(2e5 / n))
    reach = 2 * R + w.skin

    grid, gather, lists = engine_profile.grid_calls(w, reach)
    stage_contact, integrate = engine_profile.stage_calls(w, reach, False)

    def contact(use_lists):
        stage_contact(use_lists, p.radius)

    print(f"profile: {P} spheres, {w.contact_count()} contacts, skin {w.skin / R:.2f} r, "
          f"1 thread, ms per call")
    builds = w.neighbour_list_builds()
    for name, fn in (("grid (cells 2r + skin)", grid), ("gather", gather),
                     ("Verlet lists", lists), ("contacts, lists", lambda: contact(True)),
                     ("contacts, cells", lambda: contact(False)), ("integrate", integrate),
                     ("step(1)", lambda: w.step(1)), ("step(20) / 20", lambda: w.step(20))):
        fn()
        t = time.perf_counter()
        for _ in range(reps):
            fn()
        ms = (time.perf_counter() - t) / reps * 1e3 / (20 if "20" in name else 1)
        print(f"  {name:>28} {ms:8.3f} ms  {ms * 1e3 / P:6.3f} us/particle", flush=True)
    print(f"  list builds in those {(reps + 1) * 21} steps: {w.neighbour_list_builds() - builds}")


def timed(fn, steps: int, repeats: int) -> list[float]:
    fn(max(1, steps // 4))  # warm-up (compilation is cached separately)
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(steps)
        rates.append(steps / (time.perf_counter() - t))
    return rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=None)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="1k and 10k, 3 repeats")
    ap.add_argument("--small", action="store_true", help="300 and 800 particles, us/sub-step")
    ap.add_argument("--profile", type=int, default=0, help="stage times at this size")
    args = ap.parse_args()
    if args.profile:
        profile(args.profile)
        return
    if args.small:
        for total in (300, 800):
            r = small_rate(total)
            print(f"{total} particles in contact tests: {statistics.median(r):.2f} us per "
                  f"sub-step ({min(r):.2f}-{max(r):.2f}), set_static + step(20), 1 thread",
                  flush=True)
        return
    sizes = args.sizes or ([1000, 10000] if args.quick else [1000, 10000, 100000])
    repeats = 3 if args.quick else args.repeats
    print(f"numba {numba.__version__}, threading layer {numba.config.THREADING_LAYER}, "
          f"{numba.config.NUMBA_NUM_THREADS} threads available, dt={DT} s")
    print(f"{'spheres':>8} {'threads':>7} {'contacts':>9} {'engine steps/s':>22} "
          f"{'frictionless steps/s':>22} {'ratio':>6} {'engine, skin 0':>22} {'ratio':>6}")
    for n in sizes:
        steps = max(5, int(2e6 / n))
        for threads in args.threads:
            numba.set_num_threads(threads)
            w = settled_box(n, parallel=threads > 1)
            w.step(200 if n <= 10000 else 20)  # relax and build the history
            eng = timed(lambda k: w.step(k), steps, repeats)
            w.set_skin(0.0)  # the same step searching the grids every sub-step
            grid = timed(lambda k: w.step(k), steps, repeats)
            w.set_skin(World.default_skin * R)
            st = w.state
            P = st.particle_count
            pos = st.particle_position[:P].copy()
            vel = st.particle_velocity[:P].copy()
            force = np.zeros_like(pos)
            statics = static_grid(w)
            ref = timed(lambda k: frictionless_steps(w, statics, k, pos, vel, force), steps,
                        repeats)
            e, g, r = (statistics.median(x) for x in (eng, grid, ref))
            print(f"{P:>8} {threads:>7} {w.contact_count():>9} "
                  f"{e:>12.1f} ({min(eng):.0f}-{max(eng):.0f}) "
                  f"{r:>12.1f} ({min(ref):.0f}-{max(ref):.0f}) {e / r:>6.2f} "
                  f"{g:>12.1f} ({min(grid):.0f}-{max(grid):.0f}) {g / r:>6.2f}", flush=True)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


if __name__ == "__main__":
    main()
