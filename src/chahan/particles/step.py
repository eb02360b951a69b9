"""The particle engine's sub-step loop (SPEC §3): contact grids, contacts, integration.

:func:`step_kernel` reads like the list of stages; each stage is a kernel of its own module
(:mod:`~chahan.particles.grids`, :mod:`~chahan.particles.contacts`,
:mod:`~chahan.particles.integrate`), taking the state as :mod:`~chahan.particles.structs`
tuples. Also the World's small bulk kernels on that state.
"""

from __future__ import annotations

import math

from numba import njit

from . import structs as S
from .contacts import BOX_MIN_SPHERES, contact_stage
from .grids import build_grid, build_neighbour_lists, gather_body_items, gather_static_items, \
    list_drift
from .integrate import advance_statics, integrate_stage


@njit(cache=True, inline="always")
def _static_rebuilds(substeps, rebuild_static, dt, radius, statics):
    """How often to rebuild the statics' grid: (sub-steps between rebuilds, 0: reuse it;
    the farthest an active static moves in a sub-step [m]). Its cells are 2r plus the
    statics' travel until the next rebuild: rebuilt often enough that this margin stays under
    half a radius (fast surface particles would otherwise blow the cells up and every body
    particle would test dozens of statics), and once per call if they move slowly."""
    if not rebuild_static:
        return 0, 0.0
    vmax2 = 0.0
    for s in range(statics.count):
        if statics.active[s]:
            v2 = (statics.velocity[s, 0] ** 2 + statics.velocity[s, 1] ** 2
                  + statics.velocity[s, 2] ** 2)
            vmax2 = max(vmax2, v2)
    travel = math.sqrt(vmax2) * dt
    every = substeps
    if travel * substeps > 0.5 * radius:
        every = max(1, int(0.5 * radius / travel))
    return every, travel


@njit(cache=True, inline="always")
def _rebuild_static_grid(reach, margin, radius, use_lists, statics, static_grid):
    """The statics' grid, cells of ``reach`` plus ``margin`` [m] (their travel until it is
    rebuilt), so it stays exact while they move. Returns (its items, 1 if its cells were
    capped)."""
    # rounded up so the kinematic updates' rounding cannot beat it
    size = reach + margin * (1.0 + 1e-9) + 1e-12 * radius
    if not use_lists:
        # searched every sub-step: cells of twice that, 8 of them around each particle (4
        # item ranges, not 9; statics lie in sheets, so a cell holds few)
        size *= 2.0
    items, capped = build_grid(statics.count, statics.position, statics.active, True, size,
                               static_grid)
    gather_static_items(items, statics, static_grid)
    return items, capped


@njit(cache=True, inline="always")
def _rebuild_body_grid(reach, use_lists, particles, statics, body_grid):
    """The body particles' grid: in grid order from here until it is rebuilt. Searched
    every sub-step, a sparse one (under one particle in 8 cells of the reach, by the last
    grid) is cheaper as cells of twice the reach: 4 item ranges to visit, not 9. Returns
    (coarse, 1 if its cells were capped)."""
    coarse = False
    if not use_lists:
        shape = body_grid.shape
        cells = shape[0] * shape[1] * shape[2] * (body_grid.size[0] / reach) ** 3
        coarse = 8 * particles.count < cells
    _, capped = build_grid(particles.count, particles.position, statics.active, False,
                           2.0 * reach if coarse else reach, body_grid)
    return coarse, capped


@njit(cache=True)
def step_kernel(substeps, rebuild_static, statics_move, keep_lists, cur, params, bodies,
                particles, statics, body_grid, static_grid, history, buffers, counters):
    """``substeps`` steps of dt. Returns the live history buffer index.

    The statics' grid is built with cells 2r plus the farthest any active static moves
    until it is built again, so it stays exact while they move: once per call, or every
    few sub-steps when they move fast; it is reused across calls while ``rebuild_static``
    is False (statics unchanged and at rest); ``statics_move`` False skips moving them (all
    velocities zero). The body particles' grid is rebuilt every sub-step, unless
    ``params.skin`` > 0 [m]: then the contact stage walks Verlet lists of the partners
    within 2r + skin, and both grids and the lists are rebuilt only when some pair may have
    closed the skin (and at the start of a call unless ``keep_lists`` (nothing moved them
    since the last call), and whenever the statics' grid is rebuilt).
    ``counters``: slots named in :mod:`~chahan.particles.structs`.
    """
    dt = params.dt
    radius = params.radius
    skin = params.skin
    gravity = (params.gravity[0], params.gravity[1], params.gravity[2])
    static_items = counters[S.STATIC_ITEMS]
    every, travel = _static_rebuilds(substeps, rebuild_static, dt, radius, statics)
    for k in (S.HISTORY_OVERFLOW, S.BODY_LIST_OVERFLOW, S.STATIC_LIST_OVERFLOW,
              S.BOX_OVERFLOW, S.GRID_OVERFLOW):
        counters[k] = 0
    bb = bs = bad = 0
    use_lists = skin > 0.0
    reach = 2.0 * radius + skin  # the lists' cutoff, and the least cell of both grids
    coarse = False               # the body particles' grid has cells of twice the reach
    fresh = True                 # the Verlet lists must be built before this sub-step
    if use_lists and keep_lists:  # (statics at rest: only the bodies' drift counts)
        fresh = 2.0 * list_drift(particles.count, body_grid.source, particles.position,
                                 buffers.list_position) >= skin
    since = 0                    # sub-steps since they were
    # The stages are prange kernels; World.step runs the serial step on one thread
    # (numba.set_num_threads; inside a kernel it would stop caching): a one-thread prange
    # avoids the reference counting of a plain loop calling per-item functions.
    for sub in range(substeps):
        if every and sub % every == 0:
            static_items, capped = _rebuild_static_grid(
                reach, travel * min(every, substeps - sub), radius, use_lists, statics,
                static_grid)
            counters[S.STATIC_ITEMS] = static_items
            counters[S.GRID_OVERFLOW] += capped
            fresh = True  # the statics' list entries are positions in this grid
        if fresh or not use_lists:
            coarse, capped = _rebuild_body_grid(reach, use_lists, particles, statics,
                                                body_grid)
            counters[S.GRID_OVERFLOW] += capped
        gather_body_items(particles, bodies, body_grid)
        if use_lists and fresh:
            over_body, over_static = build_neighbour_lists(particles.count, body_grid,
                                                           static_grid, reach, buffers)
            counters[S.BODY_LIST_OVERFLOW] += over_body
            counters[S.STATIC_LIST_OVERFLOW] += over_static
            fresh = False
            since = 0
            counters[S.LIST_BUILDS] += 1
        bb, bs, ov, box_over = contact_stage(cur, coarse, use_lists, BOX_MIN_SPHERES, params,
                                             bodies, particles, body_grid, static_grid,
                                             buffers, history)
        counters[S.HISTORY_OVERFLOW] += ov
        counters[S.BOX_OVERFLOW] += box_over
        cur = 1 - cur
        bad += integrate_stage(dt, gravity, bodies, particles)
        if statics_move:
            advance_statics(static_items, dt, statics, static_grid)
        if bad:
            break
        if use_lists:
            # a pair missing from the lists was farther than 2r + skin apart when they
            # were built; it can touch once the two have closed the skin between them
            since += 1
            drift = list_drift(particles.count, body_grid.source, particles.position,
                               buffers.list_position)
            if drift + max(drift, travel * since) >= skin:
                fresh = True
    counters[S.GRID_ITEMS] = particles.count + static_items
    counters[S.CONTACTS] = bb // 2 + bs  # body-body pairs are seen from both sides
    counters[S.NON_FINITE] = bad
    return cur


@njit(cache=True)
def step_entry(substeps, rebuild_static, statics_move, keep_lists, cur, state, counters):
    """:func:`step_kernel` on ``state``, the World's :func:`structs.plain` tuples (World.step's
    call: a plain tuple crosses into numba cheaper than a namedtuple)."""
    return step_kernel(substeps, rebuild_static, statics_move, keep_lists, cur,
                       *S.named(state), counters)


@njit(cache=True)
def renumber_partners(hist_count, hist_partner, new_of_old):
    """Body-particle partners p >= 0 of one history buffer (rows (P,), (P, C)) become
    ``new_of_old[p]``; statics (< 0) and unused slots are left as they are."""
    for row in range(new_of_old.shape[0]):
        for h in range(hist_count[row]):
            q = hist_partner[row, h]
            if q >= 0:
                hist_partner[row, h] = new_of_old[q]


@njit(cache=True)
def set_statics(ids, points, velocities, has_velocities, active, has_active,
                static_position, static_velocity, static_active):
    """Bulk write of statics ``ids`` (n,): points (n, 3) [m], velocities (n, 3) [m/s]
    (zero unless ``has_velocities``), active (n,) (kept unless ``has_active``).

    Validates in the same pass and writes nothing if anything is bad. Returns 0
    (written), 1 (a point is not finite), 2 (a velocity is not finite), 3 (an id is
    out of range).
    """
    n = ids.shape[0]
    count = static_position.shape[0]
    for i in range(n):
        s = ids[i]
        if s < 0 or s >= count:
            return 3
        for d in range(3):
            if not math.isfinite(points[i, d]):
                return 1
            if has_velocities and not math.isfinite(velocities[i, d]):
                return 2
    for i in range(n):
        s = ids[i]
        for d in range(3):
            static_position[s, d] = points[i, d]
            static_velocity[s, d] = velocities[i, d] if has_velocities else 0.0
        if has_active:
            static_active[s] = active[i]
    return 0


@njit(cache=True)
def any_static_moving(static_count, static_velocity):
    """True if some static has a non-zero velocity."""
    for s in range(static_count):
        if static_velocity[s, 0] != 0.0 or static_velocity[s, 1] != 0.0 \
                or static_velocity[s, 2] != 0.0:
            return True
    return False
