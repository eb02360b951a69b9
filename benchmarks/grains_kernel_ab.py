"""One contact pass (and the pre-stabilisation, stack weights, drift marks and list reach) of
two versions of the grains kernels in one process, alternating, on the same state: CPU time
of each, the ratio, and whether they stayed bitwise the same.

    python benchmarks/grains_kernel_ab.py OLD_CHECKOUT NEW_CHECKOUT [--grains 11001] [--threads 1]

The old version is imported as grains_ab.py does (a renamed copy in ``--scratch``), the new one
as ``chahan`` from its checkout's src. The state: a portion filled into the frying pan, settled
0.3 s, sloshed 10 steps (``grains_ab.slosh``) by the old version and loaded into the new.
"""

from __future__ import annotations

import importlib
import os
import statistics
import time

import numpy as np

from grains_ab import checkout_args, sloshed, solver_of, versions


def stages(s, kernels, poses_through_step):
    p, st, sc = s.params, s.state, s._scratch
    n = 2 * s.slot_count
    h = p.dt / p.substeps
    r = p.radius
    poses = poses_through_step(st.pan_pose, st.pan_velocity, st.pan_pose, np.zeros(3), p.dt, p.substeps)
    block = kernels._block_size(n, st.neighbour, st.neighbour_start, st.neighbour_count)
    shift = np.zeros(3)
    g = s._gravity
    return {
        "contact pass": lambda: kernels.contact_pass(
            False, False, block, n, 2 * r, p.mu_s, p.mu_k, 0.5 * r, sc.particle_weight, st.neighbour, h, g,
            p.speed_limit, r, p.rest_length, p.pan_mu_s, p.pan_mu_k, p.counter_height, s._pan, poses[1],
            poses[2], st.grain_state, st.particle_active, st.particle_position, st.particle_velocity,
            sc.particle_predicted, sc.particle_pan_start, sc.particle_contact, st.neighbour_start,
            st.neighbour_count, st._contact_slots, st.pan_load, st.pan_push, sc.particle_pan_ref,
            st.contact_anchor, st.pan_anchor, False, s.bodies.particle_mu),
        "pre-stabilisation": lambda: kernels.grain_contacts_gs(
            True, block, n, 2 * r, p.mu_s, p.mu_k, 0.5 * r, sc.particle_weight, st.particle_active,
            st.particle_position, sc.particle_predicted, st.neighbour, st.neighbour_start,
            st.neighbour_count, st._contact_slots, st.contact_anchor),
        "stack weights": lambda: kernels.stack_weights(
            n, p.stack_scale, p.rest_speed, h, g, 0.0, 1.0, 0.0, poses, 0, st.particle_active,
            st.particle_position, st.particle_velocity, sc.particle_predicted, sc.particle_weight,
            s.bodies.particle_inv_mass, s.bodies.particle_body),
        "drift marks": lambda: kernels.mark_fast(
            n, 0.5 * p.skin, st.particle_active, sc.particle_predicted, st.list_position, poses[1],
            sc.particle_fast, shift),
        "list reach": lambda: kernels._block_size(n, st.neighbour, st.neighbour_start, st.neighbour_count),
    }


def main() -> None:
    ap = checkout_args(__doc__)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--calls", type=int, default=10)
    args = ap.parse_args()
    packages = versions(args)
    solvers = [solver_of(name, args) for name in packages]
    tables = [(importlib.import_module(f"{name}.grains.kernels"),
               importlib.import_module(f"{name}.grains.solver").poses_through_step) for name in packages]
    old = solvers[0]
    sloshed(old, solvers[1])
    for a in ("particle_predicted", "particle_weight", "particle_pan_ref", "particle_pan_start",
              "particle_fast", "particle_contact"):  # the scratch the passes read, as the old one left it
        getattr(solvers[1]._scratch, a)[...] = getattr(old._scratch, a)
    runs = [stages(s, km, pts) for s, (km, pts) in zip(solvers, tables)]
    names = list(runs[0])
    for run in runs:
        for fn in run.values():
            fn()
    times = {name: ([], []) for name in names}
    for r in range(args.rounds):
        for name in names:
            for which in ((0, 1) if r % 2 == 0 else (1, 0)):
                fn = runs[which][name]
                c = time.process_time()
                for _ in range(args.calls):
                    fn()
                times[name][which].append((time.process_time() - c) / args.calls * 1e3)
    st0, st1 = solvers[0].state, solvers[1].state
    same = all(np.array_equal(getattr(st0, a), getattr(st1, a), equal_nan=True)
               for a in ("particle_position", "contact_anchor", "pan_anchor"))
    same &= all(np.array_equal(getattr(solvers[0]._scratch, a), getattr(solvers[1]._scratch, a))
                for a in ("particle_predicted", "particle_weight", "particle_fast"))
    print(f"load average {os.getloadavg()[0]:.2f}; {args.grains} grains, {args.threads} thread(s), "
          f"{args.rounds} rounds of {args.calls} calls; bitwise the same after: {same}")
    for name in names:
        a, b = statistics.median(times[name][0]), statistics.median(times[name][1])
        print(f"  {name:18s} old {a:7.3f} ms  new {b:7.3f} ms  new/old {b / a:.3f}")


if __name__ == "__main__":
    main()
