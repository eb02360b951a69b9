"""Where a grains step's time goes: the step of ``kernels.step_kernel`` replayed from Python,
stage by stage, each stage timed (CPU time of this process and wall time).

The replay calls the same kernels with the same arguments in the same order as
``step_kernel`` (a copy of its control flow), so it steps the same state bit for bit: the
script checks that against a twin solver stepped by ``GrainSolver.step`` and says so. A
Python call of a kernel costs a few microseconds, not counted in any stage.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python benchmarks/profile_grains_step.py
    PYTHONPATH=src python benchmarks/profile_grains_step.py --threads 2 --grains 11001 --steps 30
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections import defaultdict

import numba
import numpy as np

from chahan.config import load_config
from chahan.grains import kernels
from chahan.grains.solver import GrainParams, GrainSolver, poses_through_step, _pose

from bench_grains import REST, _slosh


class Timer:
    def __init__(self):
        self.cpu = defaultdict(float)
        self.wall = defaultdict(float)
        self.calls = defaultdict(int)

    def __call__(self, name, fn, *args):
        c, w = time.process_time(), time.perf_counter()
        out = fn(*args)
        self.cpu[name] += time.process_time() - c
        self.wall[name] += time.perf_counter() - w
        self.calls[name] += 1
        return out


def replay_step(s: GrainSolver, rotation, position, velocity, t: Timer) -> None:
    """GrainSolver.step with step_kernel's body in Python, each stage through ``t``."""
    c0, w0 = time.process_time(), time.perf_counter()
    p, st, sc = s.params, s.state, s._scratch
    end_pose = _pose(rotation, position)
    end_velocity = np.asarray(velocity, dtype=float).reshape(3)
    poses = poses_through_step(st.pan_pose, st.pan_velocity, end_pose, end_velocity, p.dt, p.substeps)
    sc.particle_contact[:] = 0
    t.cpu["python: poses, bookkeeping"] += time.process_time() - c0
    t.wall["python: poses, bookkeeping"] += time.perf_counter() - w0
    substeps, iterations, h = p.substeps, p.iterations, p.dt / p.substeps
    gravity, radius, skin = s._gravity, p.radius, p.skin
    bodies = s.bodies
    particle_count = 2 * s.slot_count
    if not (st.counters[0] != 0 and np.array_equal(sc.pan_ref_pose, poses[0])):
        sc.particle_pan_ref[:, 3] = -np.inf
    diameter, max_move = 2.0 * radius, 0.5 * radius
    g = math.sqrt(float(gravity @ gravity))
    up = -gravity / g
    counters = st.counters
    counters[3] += t("predict + sweep (step start)", kernels.grain_pass, False, False, True, s.slot_count, h, gravity,
                     p.speed_limit, radius, p.rest_length, max_move, p.pan_mu_s, p.pan_mu_k,
                     p.counter_height, s._pan, poses[0], poses[1], st.grain_state, st.particle_active,
                     st.particle_position, st.particle_velocity, sc.particle_predicted,
                     sc.particle_pan_start, sc.particle_contact, st.neighbour_start,
                     st.neighbour_count, st._contact_slots, st.pan_load, st.pan_push,
                     sc.particle_pan_ref, st.pan_anchor)
    assert bodies.body_count == 0, "the replay covers the grains only"
    shift = np.zeros(3)
    block_size = particle_count
    if counters[0] != 0:
        block_size = t("lists: block size", kernels._block_size, particle_count, st.neighbour,
                       st.neighbour_start, st.neighbour_count)
    for sub in range(substeps):
        pose = poses[sub + 1]
        fast = 0
        if counters[0] != 0:
            fast = t("lists: mark_fast", kernels.mark_fast, particle_count, 0.5 * skin, st.particle_active,
                     sc.particle_predicted, st.list_position, pose, sc.particle_fast, shift)
        rebuild = counters[0] == 0 or fast > particle_count // kernels.PATCH_FRACTION or (
            fast > 0 and counters[4] >= kernels.PATCH_LIMIT)
        if fast > 0 and not rebuild:
            rebuild = not t("lists: mend (patch_lists)", kernels.patch_lists, particle_count, diameter + 1.5 * skin,
                            (particle_count + 7) // 8, st.particle_active, sc.particle_predicted,
                            sc.particle_fast, sc.grid_key, sc.grid_item, sc.cell_start,
                            sc.grid_shape, sc.grid_origin, sc.grid_sorted, sc.sorted_position,
                            st.neighbour, st.neighbour_start, st.neighbour_room,
                            st.neighbour_count, st.list_position, pose, shift, st.contact_load,
                            st.contact_push, st.contact_anchor, False, bodies.particle_body,
                            sc.fast_list, sc.search_neighbour, sc.missing_count)
            if not rebuild:
                counters[4] += 1
                counters[5] += 1
        if rebuild:
            reorder = p.reorder_interval > 0 and counters[1] % p.reorder_interval == 0
            c0, w0 = time.process_time(), time.perf_counter()
            used = st.neighbour_start[particle_count]
            sc.old_start[:particle_count] = st.neighbour_start[:particle_count]
            sc.old_count[:] = st.neighbour_count
            sc.old_neighbour[:used] = st.neighbour[:used]
            sc.old_load[:used] = st.contact_load[:used]
            sc.old_anchor[:used] = st.contact_anchor[:used]
            t.cpu["lists: build (copy old)"] += time.process_time() - c0
            t.wall["lists: build (copy old)"] += time.perf_counter() - w0
            counters[2] += t("lists: build (grid, reorder, search, pack)", kernels.build_lists, reorder, particle_count,
                             diameter + skin, st.grain_id, st.grain_state, st.particle_active,
                             st.particle_position, st.particle_velocity, sc.particle_predicted,
                             sc.particle_pan_start, st.pan_anchor, sc.particle_contact, sc.grid_key,
                             sc.grid_item, sc.cell_start, sc.grid_shape, sc.grid_origin,
                             sc.grid_sorted, sc.sorted_position, sc.grain_order,
                             sc.particle_buffer, sc.grain_buffer, sc.search_neighbour,
                             st.neighbour, st.neighbour_start, st.neighbour_room,
                             st.neighbour_count, st.list_position, pose, bodies)
            t("lists: build (carry loads)", kernels.carry_loads, reorder, sc.grain_order, particle_count, st.neighbour,
              st.neighbour_start, st.neighbour_count, sc.old_neighbour, sc.old_start,
              sc.old_count, sc.old_load, sc.old_anchor, st.contact_load, st.contact_push,
              st.contact_anchor)
            if reorder:
                sc.particle_pan_ref[:, 3] = -np.inf
            counters[0] = 1
            counters[1] += 1
            counters[4] = 0
            block_size = t("lists: block size", kernels._block_size, particle_count, st.neighbour,
                           st.neighbour_start, st.neighbour_count)
        t("stack weights", kernels.stack_weights, particle_count, p.stack_scale, p.rest_speed, h, gravity,
          up[0], up[1], up[2], poses, sub, st.particle_active, st.particle_position,
          st.particle_velocity, sc.particle_predicted, sc.particle_weight,
          bodies.particle_inv_mass, bodies.particle_body)
        for it in range(p.stabilise_passes):
            t("pre-stabilisation pass", kernels.grain_contacts_gs, True, block_size, particle_count, diameter, p.mu_s,
              p.mu_k, max_move, sc.particle_weight, st.particle_active, st.particle_position,
              sc.particle_predicted, st.neighbour, st.neighbour_start, st.neighbour_count,
              st._contact_slots, st.contact_anchor)
        for it in range(iterations):
            last = it == iterations - 1
            more = last and sub + 1 < substeps
            name = "contact pass (contacts, links, pan)"
            if last:
                name = ("last pass (+ finish, predict, sweep)" if more else "last pass (+ finish)")
            counters[3] += t(name, kernels.contact_pass, last, more, block_size, particle_count, diameter,
                             p.mu_s, p.mu_k, max_move, sc.particle_weight, st.neighbour, h, gravity,
                             p.speed_limit, radius, p.rest_length, p.pan_mu_s, p.pan_mu_k,
                             p.counter_height, s._pan, pose, poses[min(sub + 2, substeps)],
                             st.grain_state, st.particle_active, st.particle_position,
                             st.particle_velocity, sc.particle_predicted, sc.particle_pan_start,
                             sc.particle_contact, st.neighbour_start, st.neighbour_count,
                             st._contact_slots, st.pan_load, st.pan_push, sc.particle_pan_ref,
                             st.contact_anchor, st.pan_anchor, False, bodies.particle_mu)
    sc.pan_ref_pose[:] = poses[substeps]
    c0, w0 = time.process_time(), time.perf_counter()
    st.pan_pose[:] = end_pose
    st.pan_velocity[:] = end_velocity
    st.steps[0] += 1
    s._mend_torn()
    t.cpu["python: poses, bookkeeping"] += time.process_time() - c0
    t.wall["python: poses, bookkeeping"] += time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grains", type=int, default=11001)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    from chahan.config import parse_override
    config = load_config(overrides=dict(parse_override(o) for o in args.set))
    numba.set_num_threads(args.threads)
    s = GrainSolver(GrainParams.from_config(config, grain_count=args.grains), position=REST,
                    threads=args.threads)
    s.fill_pan(0)
    s.settle(0.3)
    for k in range(10):
        s.step(_slosh(k, s.params.dt), REST)
    # (not copy.deepcopy: the state's contact_load and contact_push are views of one array)
    twin = GrainSolver(s.params, position=REST, threads=args.threads)
    twin.load_state_arrays(s.state_arrays())
    replay_step(s, _slosh(10, s.params.dt), REST, (0.0, 0.0, 0.0), Timer())  # compiled for Python's calls
    twin.step(_slosh(10, s.params.dt), REST)
    t = Timer()
    total_cpu = total_wall = 0.0
    for k in range(args.steps):
        c0, w0 = time.process_time(), time.perf_counter()
        replay_step(s, _slosh(k + 11, s.params.dt), REST, (0.0, 0.0, 0.0), t)
        total_cpu += time.process_time() - c0
        total_wall += time.perf_counter() - w0
        twin.step(_slosh(k + 11, s.params.dt), REST)
    same = all(np.array_equal(getattr(s.state, n), getattr(twin.state, n), equal_nan=True)
               for n in ("particle_position", "particle_velocity", "neighbour", "contact_anchor"))
    p = s.params
    print(f"load average {os.getloadavg()[0]:.2f}; {args.grains} grains, {args.threads} thread(s), "
          f"{p.substeps} sub-steps x {p.iterations} passes, {args.steps} sloshing steps; "
          f"builds {s.state.counters[1]}, mends {s.state.counters[5]} since the start; "
          f"the replay {'IS' if same else 'is NOT'} bit for bit the solver's step")
    print(f"  {'stage':46s} {'calls/step':>10s} {'CPU ms/step':>11s} {'wall ms/step':>12s} {'share':>6s}")
    for name in sorted(t.wall, key=lambda n: -t.wall[n]):
        print(f"  {name:46s} {t.calls[name] / args.steps:10.2f} {t.cpu[name] / args.steps * 1e3:11.2f} "
              f"{t.wall[name] / args.steps * 1e3:12.2f} {t.wall[name] / total_wall:6.1%}")
    print(f"  {'total':46s} {'':10s} {total_cpu / args.steps * 1e3:11.2f} {total_wall / args.steps * 1e3:12.2f}")


if __name__ == "__main__":
    main()
