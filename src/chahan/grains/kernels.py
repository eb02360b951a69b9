"""Numba kernels of the grains solver: position-based granular dynamics.

Macklin, Müller, Chentanez & Kim 2014, "Unified particle physics for real-time applications"
(SIGGRAPH; NVIDIA FleX), sections 4-6: predict positions, then a few passes that move them
out of each other and out of the colliders, friction at position level (their eq. 24: the
relative tangential displacement is removed while under mu_s times the penetration, else cut
by mu_k times it), then velocities from the change of position. We sub-step it (Macklin et
al. 2019, "Small steps in physics simulation"), but few sub-steps of several Gauss-Seidel
passes each hold a heap where many sub-steps of one pass do not (docs/grains.md).

A grain is two spheres of radius r (particles 2g and 2g + 1) held at their rest distance by
a distance constraint. The pan is analytic (:mod:`chahan.grains.pan`): each sub-step sweeps
every particle's motion relative to the pan (:func:`_sweep`) so no speed tunnels through the
metal, and its contacts are solved in the pan's frame, where the pan is at rest.

Flat arrays in, outputs last; no kernel allocates. Every stage is a ``prange`` over particles
(or grains, or blocks of them: :func:`grain_contacts_gs`) in which each item is written by
one thread only, so results are the same for any thread count. A pose is a (12,) array: the pan -> world rotation R row-major, then the pan
frame's origin in the world [m]; a world point x is R q + t for the pan-frame point q.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from chahan.grains.pan import distance
from chahan.grains.rigid import quat_matrix, rotate_about, shape_match, sweep_body
from chahan.particles.grids import _home_cell, _row_items, build_grid
from chahan.particles.structs import Grid

# grain_state: in play; landed (a sphere reached the counter: it stays there, out of the
# solve); held out of play by the caller (GrainSolver.hold)
MOVING = np.uint8(0)
LANDED = np.uint8(1)
HELD = np.uint8(2)
# particle_active: 0 out of play, GRAIN a grain's sphere in play, BODY an ingredient's sphere in
# play (rigid bodies, chahan.grains.rigid): the contact passes treat both alike, the per-grain
# stages (link, pan, finish, predict) skip BODY spheres, which the body stages move instead
GRAIN = np.uint8(1)
BODY = np.uint8(2)
# the list of partners each particle keeps: pairs are kept once, in the lower index's row,
# so a row holds about half of the up to 12 touching spheres and the skin's few (at most 11
# seen, sloshing or in a heap; an overflow is counted): the search's rows (16: cache-line
# aligned). The lists themselves are packed, row after row (``neighbour_start`` (P + 1,): row
# i is slots neighbour_start[i] .. + neighbour_count[i], with room up to neighbour_start[i +
# 1]), each row ``LIST_ROOM`` slots longer than the build found, for the mends
# (:func:`patch_lists`): ~5.5 slots a particle instead of 16, so a pass reads a third of the
# memory (docs/grains.md, 2026-12-18)
NEIGHBOUR_CAPACITY = 16
LIST_ROOM = 2
LIST_SLOTS = NEIGHBOUR_CAPACITY + LIST_ROOM  # slots a particle in the packed arrays, at most
# rounding allowance [m] of the clearance bound in _pan_contact (distances here are ~1e-3 m,
# their rounding ~1e-18 m): the bound skips a contact only where distance() would find none
PAN_REF_MARGIN = 1e-9
# the partner lists are mended, not rebuilt, while at most 1 particle in PATCH_FRACTION has
# moved half the skin, up to PATCH_LIMIT sub-steps in a row (step_kernel): a sloshing bed has
# ~8 % of its particles past that every sub-step, and mending their lists (a parallel search
# of those only: patch_lists) costs a third of a build and its carry (docs/grains.md,
# 2026-12-18 speed19b; 64 before: a build every sub-step)
PATCH_FRACTION = 4
# a static anchor holds while the contact's tangential offset from it is within mu_s times
# the load and within ANCHOR_SLIP grain widths (_pair_gs): a long spring-like hold would
# throw grains when it lets go (0.05: 42-49 deg heaps, jittering; docs/grains.md)
ANCHOR_SLIP = 0.0125
PATCH_LIMIT = 16


@njit(cache=True, inline="always")
def _to_pan(pose, x, y, z):
    """World point -> pan frame: R^T (x - t)."""
    dx = x - pose[9]
    dy = y - pose[10]
    dz = z - pose[11]
    return (pose[0] * dx + pose[3] * dy + pose[6] * dz,
            pose[1] * dx + pose[4] * dy + pose[7] * dz,
            pose[2] * dx + pose[5] * dy + pose[8] * dz)


@njit(cache=True, inline="always")
def _to_world(pose, x, y, z):
    """Pan-frame point -> world: R q + t."""
    return (pose[0] * x + pose[1] * y + pose[2] * z + pose[9],
            pose[3] * x + pose[4] * y + pose[5] * z + pose[10],
            pose[6] * x + pose[7] * y + pose[8] * z + pose[11])


@njit(cache=True, inline="always")
def _sweep(pan, radius, px, py, pz, qx, qy, qz):
    """Move a sphere of ``radius`` from pan-frame p (outside the metal, or in it by less than
    half the way to its mid-surface) toward q without passing through the metal; returns
    where it stops (pan frame).

    Conservative advancement: a step as long as the clearance, at least ``step`` (a quarter
    of the way from the metal's surface to its mid-surface, grown by r), stopping once the
    sphere is in by more than ``step``: then it is in by at most two steps, half the way to
    the mid-surface, so the normal there still points back to the side it came from. It is
    put back on the surface and goes on along the surface with what is left of its motion
    (a grain sliding along the curved wall is not stopped dead), up to 4 times.
    Also returns the distance [m] to the metal (not less r) where it stops, when the march
    found it (-inf when it did not).
    """
    step = 0.25 * (pan[4] + radius)
    for _ in range(4):
        ex = qx - px
        ey = qy - py
        ez = qz - pz
        length = math.sqrt(ex * ex + ey * ey + ez * ez)
        if length <= 0.0:
            return px, py, pz, -np.inf
        ux = ex / length
        uy = ey / length
        uz = ez / length
        s = 0.0
        cx, cy, cz = px, py, pz
        hit = False
        d = 0.0
        nx = ny = nz = 0.0
        for _k in range(64):
            d, nx, ny, nz = distance(pan, cx, cy, cz)
            d -= radius
            if d < -step:
                hit = True
                break
            if s >= length:
                break
            s = min(length, s + max(d, step))
            cx = px + s * ux
            cy = py + s * uy
            cz = pz + s * uz
        if not hit:
            if s >= length:
                return qx, qy, qz, d + radius  # (d found at q, to rounding)
            return cx, cy, cz, -np.inf  # out of march steps: stay where it is known to be safe
        # back onto the surface, and the rest of the motion along it
        cx -= d * nx
        cy -= d * ny
        cz -= d * nz
        rx = qx - cx
        ry = qy - cy
        rz = qz - cz
        rn = rx * nx + ry * ny + rz * nz
        if rn > 0.0:
            rn = 0.0  # moving away from the metal: keep all of it
        px, py, pz = cx, cy, cz
        qx = cx + rx - rn * nx
        qy = cy + ry - rn * ny
        qz = cz + rz - rn * nz
    return px, py, pz, -np.inf


@njit(cache=True, parallel=True)
def _partner_lists(particle_count, cutoff, particle_active, particle_predicted, grid_sorted,
                   sorted_position, cell_start, grid_shape, grid_origin, inv_cell,
                   neighbour, neighbour_count, list_position, pose, has_bodies, particle_body):
    cut2 = cutoff * cutoff
    width = neighbour.shape[1]
    overflow = 0
    for i in prange(particle_count):
        xi = particle_predicted[i, 0]
        yi = particle_predicted[i, 1]
        zi = particle_predicted[i, 2]
        list_position[i, 0], list_position[i, 1], list_position[i, 2] = _to_pan(pose, xi, yi, zi)
        n = 0
        if particle_active[i]:
            mate = i ^ 1
            cx, cy, cz, nseg = _home_cell(xi, yi, zi, grid_origin, inv_cell, grid_shape)
            for ddz in range(-1, 2):
                for ddy in range(-1, 2):
                    for seg in range(nseg):
                        lo, hi = _row_items(cell_start, grid_shape, cx, cy, cz, ddz, ddy, seg, nseg)
                        for k in range(lo, hi):
                            j = grid_sorted[k]
                            if j <= i or j == mate:
                                continue  # each pair once, in the row of its lower index
                            if has_bodies and particle_body[i] >= 0 and particle_body[j] == particle_body[i]:
                                continue  # one body's spheres: held by its shape, not by contacts
                            dx = sorted_position[k, 0] - xi
                            dy = sorted_position[k, 1] - yi
                            dz = sorted_position[k, 2] - zi
                            if dx * dx + dy * dy + dz * dz <= cut2:
                                if n < width:
                                    neighbour[i, n] = j
                                    n += 1
                                else:
                                    overflow += 1
        neighbour_count[i] = n
    return overflow


@njit(cache=True)
def _reorder_grains(grain_count, grid_count, grid_sorted, grain_id, grain_state, particle_active,
                    particle_position, particle_velocity, particle_predicted, particle_pan_start,
                    pan_anchor, particle_contact, grain_order, particle_buffer, grain_buffer):
    """Renumber the grains in the grid's cell order (each at its first sphere's cell; landed
    grains, not in the grid, last): neighbours then lie near each other in memory, which
    made the contact pass 2x faster at 10 000 grains (docs/grains.md). ``grain_id`` (N,)
    follows, so a grain keeps its id."""
    seen = grain_buffer  # (N,) int64: 1 once a grain has its place
    for g in range(grain_count):
        seen[g] = 0
    n = 0
    for k in range(grid_count):
        g = grid_sorted[k] // 2
        if seen[g] == 0:
            seen[g] = 1
            grain_order[n] = g
            n += 1
    for g in range(grain_count):
        if seen[g] == 0:
            grain_order[n] = g
            n += 1
    for g in range(grain_count):
        seen[g] = grain_id[grain_order[g]]
    for g in range(grain_count):
        grain_id[g] = seen[g]
    for g in range(grain_count):
        seen[g] = grain_state[grain_order[g]]
    for g in range(grain_count):
        grain_state[g] = seen[g]
    for g in range(grain_count):
        seen[g] = particle_active[2 * grain_order[g]]
    for g in range(grain_count):
        particle_active[2 * g] = seen[g]
        particle_active[2 * g + 1] = seen[g]
    for g in range(grain_count):
        seen[g] = particle_contact[2 * grain_order[g]] + 2 * particle_contact[2 * grain_order[g] + 1]
    for g in range(grain_count):
        particle_contact[2 * g] = seen[g] & 1
        particle_contact[2 * g + 1] = seen[g] >> 1
    for array in (particle_position, particle_velocity, particle_predicted, particle_pan_start,
                  pan_anchor):
        width = array.shape[1]  # (particle_pan_start has 6 columns, the others 3)
        for g in range(grain_count):
            old = grain_order[g]
            for e in range(2):
                for d in range(width):
                    particle_buffer[2 * g + e, d] = array[2 * old + e, d]
        for i in range(2 * grain_count):
            for d in range(width):
                array[i, d] = particle_buffer[i, d]


@njit(cache=True)
def build_lists(reorder, particle_count, cutoff, grain_id, grain_state, particle_active,
                particle_position, particle_velocity, particle_predicted, particle_pan_start,
                pan_anchor, particle_contact, grid_key, grid_item, cell_start, grid_shape, grid_origin,
                grid_sorted, sorted_position, grain_order, particle_buffer, grain_buffer,
                search_neighbour, neighbour, neighbour_start, neighbour_room, neighbour_count,
                list_position, pose, bodies):
    """Partner lists of every active particle: the other grains' particles within
    ``cutoff`` [m] of it (2r plus a skin), found in a uniform grid of cells ``cutoff`` by
    counting sort (the particle engine's :func:`build_grid`); with ``reorder``, the grains
    are first renumbered in cell order (:func:`_reorder_grains`). Returns partners that did
    not fit in a list (0 in any pile: at most 12 equal spheres touch one). ``bodies``: the
    ingredients' tables (:class:`chahan.grains.solver.BodyTables`), their per-particle rows
    renumbered with the grains (:func:`body_particles`). The search fills rows of
    ``search_neighbour`` (P, NEIGHBOUR_CAPACITY); they are then packed into ``neighbour``
    (:func:`pack_lists`)."""
    # the particle engine's grid tuple; its fields past ``source`` are the engine's own
    grid = Grid(grid_key, grid_item, cell_start, grid_shape, grid_origin, np.empty(1),
                grid_sorted, sorted_position, sorted_position, grid_sorted, grid_sorted,
                sorted_position)
    n = build_grid(particle_count, particle_predicted, particle_active, True, cutoff, grid)[0]
    if reorder:
        _reorder_grains(particle_count // 2, n, grid_sorted, grain_id, grain_state,
                        particle_active, particle_position, particle_velocity,
                        particle_predicted, particle_pan_start, pan_anchor, particle_contact,
                        grain_order, particle_buffer, grain_buffer)
        if bodies.body_count > 0:
            body_particles(particle_count // 2, grain_id, bodies)
        n = build_grid(particle_count, particle_predicted, particle_active, True, cutoff,
                       grid)[0]
    for k in range(n):
        p = grid_sorted[k]
        for d in range(3):
            sorted_position[k, d] = particle_predicted[p, d]
    overflow = _partner_lists(particle_count, cutoff, particle_active, particle_predicted,
                              grid_sorted, sorted_position, cell_start, grid_shape, grid_origin,
                              1.0 / cutoff, search_neighbour, neighbour_count, list_position, pose,
                              bodies.body_count > 0, bodies.particle_body)
    pack_lists(particle_count, search_neighbour, neighbour_count, neighbour, neighbour_start,
               neighbour_room)
    return overflow


@njit(cache=True)
def pack_lists(particle_count, search_neighbour, neighbour_count, neighbour, neighbour_start,
               neighbour_room):
    """The rows of ``search_neighbour`` (P, K) packed one after another into ``neighbour``
    (P * LIST_SLOTS,), each with ``LIST_ROOM`` spare slots after its partners:
    ``neighbour_start`` (P + 1,) where each begins (and, last, the end of the slots in use),
    ``neighbour_room`` (P,) its slots (a mend moves a full row to the end:
    :func:`patch_lists`)."""
    s = 0
    for i in range(particle_count):
        neighbour_start[i] = s
        for k in range(neighbour_count[i]):
            neighbour[s + k] = search_neighbour[i, k]
        neighbour_room[i] = neighbour_count[i] + LIST_ROOM
        s += neighbour_count[i] + LIST_ROOM
    neighbour_start[particle_count] = s


@njit(cache=True)
def body_particles(slot_count, grain_id, bodies):
    """The ingredients' per-particle rows from the slots' ids (after a renumbering): a slot
    whose id is ``grain_count`` or more holds body spheres 2m and 2m + 1 (m = id -
    grain_count) of the bodies' sphere list, whose places go in ``body_slot``; each particle's
    body (-1: a grain's sphere), pair friction (mu_s, mu_k) and relative inverse mass."""
    n = bodies.grain_count
    for g in range(slot_count):
        gid = grain_id[g]
        for e in range(2):
            i = 2 * g + e
            if gid < n:
                bodies.particle_body[i] = -1
                bodies.particle_mu[i, 0] = bodies.grain_mu[0]
                bodies.particle_mu[i, 1] = bodies.grain_mu[1]
                bodies.particle_inv_mass[i] = 1.0
            else:
                q = 2 * (gid - n) + e
                b = bodies.sphere_body[q]
                bodies.body_slot[q] = i
                bodies.particle_body[i] = b
                bodies.particle_mu[i, 0] = bodies.body_pair_mu[b, 0]
                bodies.particle_mu[i, 1] = bodies.body_pair_mu[b, 1]
                bodies.particle_inv_mass[i] = bodies.body_inv_mass[b]


@njit(cache=True, inline="always")
def _share(i, j, particle_weight):
    """Particle i's share of a pair's correction (j takes the rest): by height (shock
    propagation) unless both are grains' spheres moving relative to the pan, then half
    each, as equal masses (``particle_weight`` (P,), negative where moving:
    :func:`stack_weights`; off by default: docs/grains.md)."""
    wi = particle_weight[i]
    wj = particle_weight[j]
    if wi < 0.0 and wj < 0.0:
        return 0.5
    wi = abs(wi)
    return wi / (wi + abs(wj))


@njit(cache=True, inline="always")
def _pair_gs(i, k, j, last, diameter, mu_s, mu_k, max_move, particle_weight,
             particle_position, particle_predicted, contact_slots, contact_anchor):
    """One contact (i, j) solved in place (Gauss-Seidel): the overlap pushed out along the
    normal and friction on the pair's relative tangential displacement (Macklin et al. 2014,
    eqs. 10 and 24), shared by height (shock propagation, their section 5.2); the pair's
    push is kept in slot k of the packed lists (row i's): ``contact_slots[k]`` its load and push.

    Static friction is anchored: a contact that ends a sub-step static (``last``: the
    sub-step's last pass) keeps the pair's relative position x_i - x_j then
    (``contact_anchor[k]``, world frame; NaN: none), and while the tangential offset
    from it stays within mu_s times the load (and ``ANCHOR_SLIP`` grain widths) the whole
    offset is removed, so a static
    contact stays where it stuck across sub-steps and steps instead of creeping by what
    each sub-step leaves unconverged. Beyond that (or with no anchor) the displacement over
    the sub-step is tested as printed; a contact that ends kinetic, or apart, lets go."""
    ex = particle_predicted[i, 0] - particle_predicted[j, 0]
    ey = particle_predicted[i, 1] - particle_predicted[j, 1]
    ez = particle_predicted[i, 2] - particle_predicted[j, 2]
    d2 = ex * ex + ey * ey + ez * ez
    if d2 >= diameter * diameter or d2 <= 0.0:
        if last:
            contact_anchor[k, 0] = np.nan
        return
    dist = math.sqrt(d2)
    pen = diameter - dist
    if pen <= 0.0:
        if last:
            contact_anchor[k, 0] = np.nan
        return
    inv = 1.0 / dist
    nx = ex * inv
    ny = ey * inv
    nz = ez * inv
    rx = (particle_predicted[i, 0] - particle_position[i, 0]) - (particle_predicted[j, 0] - particle_position[j, 0])
    ry = (particle_predicted[i, 1] - particle_position[i, 1]) - (particle_predicted[j, 1] - particle_position[j, 1])
    rz = (particle_predicted[i, 2] - particle_position[i, 2]) - (particle_predicted[j, 2] - particle_position[j, 2])
    rn = rx * nx + ry * ny + rz * nz
    tx = rx - rn * nx
    ty = ry - rn * ny
    tz = rz - rn * nz
    tl2 = tx * tx + ty * ty + tz * tz
    push = contact_slots[k, 1] + pen
    contact_slots[k, 1] = push
    f = 1.0
    hold = mu_s * max(push, contact_slots[k, 0])
    anchored = False
    ax = contact_anchor[k, 0]
    if ax == ax:  # an anchor: the tangential offset from it, if within the static cone
        gx = ex - ax
        gy = ey - contact_anchor[k, 1]
        gz = ez - contact_anchor[k, 2]
        gn = gx * nx + gy * ny + gz * nz
        ux = gx - gn * nx
        uy = gy - gn * ny
        uz = gz - gn * nz
        cap = min(hold, ANCHOR_SLIP * diameter)
        if ux * ux + uy * uy + uz * uz <= cap * cap:
            anchored = True
            tx = ux
            ty = uy
            tz = uz
    if not anchored and tl2 > hold * hold:  # static unless the slip exceeds mu_s times the load
        f = min(mu_k * pen / math.sqrt(tl2), 1.0)
    cx = pen * nx - f * tx
    cy = pen * ny - f * ty
    cz = pen * nz - f * tz
    m2 = cx * cx + cy * cy + cz * cz
    if m2 > max_move * max_move:
        s = max_move / math.sqrt(m2)
        cx *= s
        cy *= s
        cz *= s
    if last and not anchored:
        if f == 1.0:  # static this sub-step: it sticks where the correction leaves it
            contact_anchor[k, 0] = ex + cx
            contact_anchor[k, 1] = ey + cy
            contact_anchor[k, 2] = ez + cz
        else:
            contact_anchor[k, 0] = np.nan
    share = _share(i, j, particle_weight)
    particle_predicted[i, 0] += share * cx
    particle_predicted[i, 1] += share * cy
    particle_predicted[i, 2] += share * cz
    rest = 1.0 - share
    particle_predicted[j, 0] -= rest * cx
    particle_predicted[j, 1] -= rest * cy
    particle_predicted[j, 2] -= rest * cz


@njit(cache=True, inline="always")
def _pair_stabilise(i, j, diameter, max_move, particle_weight, particle_position,
                    particle_predicted):
    """Pre-stabilisation (Macklin et al. 2014, section 4.4): the overlap of the pair at the
    sub-step's start positions pushed out of both x and x*, so it makes no velocity."""
    ex = particle_position[i, 0] - particle_position[j, 0]
    ey = particle_position[i, 1] - particle_position[j, 1]
    ez = particle_position[i, 2] - particle_position[j, 2]
    d2 = ex * ex + ey * ey + ez * ez
    if d2 >= diameter * diameter or d2 <= 0.0:
        return
    dist = math.sqrt(d2)
    pen = min(diameter - dist, max_move)
    if pen <= 0.0:
        return
    share = _share(i, j, particle_weight)
    a = share * pen / dist
    b = (1.0 - share) * pen / dist
    particle_position[i, 0] += a * ex
    particle_position[i, 1] += a * ey
    particle_position[i, 2] += a * ez
    particle_predicted[i, 0] += a * ex
    particle_predicted[i, 1] += a * ey
    particle_predicted[i, 2] += a * ez
    particle_position[j, 0] -= b * ex
    particle_position[j, 1] -= b * ey
    particle_position[j, 2] -= b * ez
    particle_predicted[j, 0] -= b * ex
    particle_predicted[j, 1] -= b * ey
    particle_predicted[j, 2] -= b * ez


@njit(cache=True, parallel=True)
def grain_contacts_gs(stabilise, block_size, particle_count, diameter, mu_s, mu_k, max_move,
                      particle_weight, particle_active, particle_position, particle_predicted,
                      neighbour, neighbour_start, neighbour_count, contact_slots, contact_anchor):
    """One Gauss-Seidel pass of the grain contacts, each pair once (from its lower index):
    particles in blocks of ``block_size`` consecutive indices, the even blocks in parallel,
    then the odd ones, each block in order. A pair reaches at most ``block_size`` indices
    up (the caller checks: the grains are numbered in cell order), so two blocks of one
    colour never write the same particle, and the result is the same for any thread count."""
    block_count = (particle_count + block_size - 1) // block_size
    for colour in range(2):
        for b in prange((block_count + 1 - colour) // 2):
            lo = (2 * b + colour) * block_size
            hi = min(particle_count, lo + block_size)
            for i in range(lo, hi):
                if not particle_active[i]:
                    continue
                s0 = neighbour_start[i]
                for k in range(s0, s0 + neighbour_count[i]):
                    j = neighbour[k]
                    if j <= i or not particle_active[j]:
                        continue
                    if stabilise:
                        _pair_stabilise(i, j, diameter, max_move, particle_weight,
                                        particle_position, particle_predicted)
                    else:
                        _pair_gs(i, k, j, False, diameter, mu_s, mu_k, max_move,
                                 particle_weight, particle_position, particle_predicted,
                                 contact_slots, contact_anchor)


@njit(cache=True)
def stack_weights(particle_count, stack_scale, rest_speed, h, gravity, up_x, up_y, up_z,
                  poses, sub, particle_active, particle_position, particle_velocity,
                  particle_predicted, particle_weight, particle_inv_mass, particle_body):
    """Each particle's inverse mass for the contact solve, exp(k h) with h its height [m]
    over the pan's origin at ``poses[sub + 1]`` along up (Macklin et al. 2014 section 5.2, shock
    propagation: the lower a particle, the heavier), from x* at the sub-step's start and kept
    through its passes; in a pair the upper takes w_i / (w_i + w_j) of the correction, the
    logistic of k (h_i - h_j), at one exp a particle a sub-step instead of one a pair a pass.
    Heights are clamped to +-0.4 m (exp(640) is finite). Times ``particle_inv_mass`` (P,): 1
    for a grain's sphere, an ingredient's sphere's inverse mass relative to it.

    Negative for a grain's sphere (``particle_body`` (P,) -1) moving faster than
    ``rest_speed`` [m/s] relative to the pan: its velocity before this sub-step's gravity
    (``h`` [s]), which is its displacement over the *previous* sub-step, less the pan's
    displacement at its place over that same sub-step (``poses`` (substeps + 1, 12), this
    sub-step ``sub``: from ``poses[sub - 1]`` to ``poses[sub]``; in a step's first sub-step
    the place's path through the step's poses extrapolated back one sub-step, quadratically).
    Against the pan's displacement over *this* sub-step (before 2026-12-18, pile19b) a grain
    riding a pan that accelerates at a read a h as its speed: 12 cm/s at a toss's 15 m/s^2.
    Two such share a correction half and half (:func:`_share`), as PBD prints. Shock
    propagation holds a heap at rest; in rice that flows it makes the lower, downhill grain
    of every pair too heavy to be pushed, so a sliding bed could not pile (docs/grains.md).
    (An ingredient's pairs keep it.)"""
    pose_now = poses[sub]
    origin = poses[sub + 1][9:]
    for i in range(particle_count):
        if particle_active[i]:
            hh = ((particle_predicted[i, 0] - origin[0]) * up_x
                  + (particle_predicted[i, 1] - origin[1]) * up_y
                  + (particle_predicted[i, 2] - origin[2]) * up_z)
            w = math.exp(stack_scale * max(-0.4, min(0.4, hh))) * particle_inv_mass[i]
            if particle_body[i] < 0 and rest_speed < np.inf:
                x = particle_position[i, 0]
                y = particle_position[i, 1]
                z = particle_position[i, 2]
                # where the pan had the particle's place one sub-step before: (bx, by, bz)
                qx, qy, qz = _to_pan(pose_now, x, y, z)
                if sub > 0:
                    bx, by, bz = _to_world(poses[sub - 1], qx, qy, qz)
                elif poses.shape[0] > 2:  # back along the step's path: p(-1) = 3 p0 - 3 p1 + p2
                    ax, ay, az = _to_world(poses[1], qx, qy, qz)
                    cx, cy, cz = _to_world(poses[2], qx, qy, qz)
                    bx = 3.0 * (x - ax) + cx
                    by = 3.0 * (y - ay) + cy
                    bz = 3.0 * (z - az) + cz
                else:  # one sub-step a step: this sub-step's displacement stands for it
                    ax, ay, az = _to_world(poses[1], qx, qy, qz)
                    bx = 2.0 * x - ax
                    by = 2.0 * y - ay
                    bz = 2.0 * z - az
                vx = particle_velocity[i, 0] - h * gravity[0] - (x - bx) / h
                vy = particle_velocity[i, 1] - h * gravity[1] - (y - by) / h
                vz = particle_velocity[i, 2] - h * gravity[2] - (z - bz) / h
                if vx * vx + vy * vy + vz * vz > rest_speed * rest_speed:
                    w = -w
            particle_weight[i] = w


@njit(cache=True)
def _block_size(particle_count, neighbour, neighbour_start, neighbour_count):
    """Blocks for :func:`grain_contacts_gs`: an eighth of the particles, or the lists'
    reach if that is longer (then fewer blocks, one if it must), rounded up to even."""
    size = max(list_reach(particle_count, neighbour, neighbour_start, neighbour_count) + 1,
               (particle_count + 7) // 8, 1)
    return size + (size & 1)  # even: a grain's two particles in one block (contact_pass)


@njit(cache=True)
def list_reach(particle_count, neighbour, neighbour_start, neighbour_count):
    """The largest j - i over the partner lists [indices]."""
    worst = 0
    for i in range(particle_count):
        s0 = neighbour_start[i]
        for k in range(s0, s0 + neighbour_count[i]):
            worst = max(worst, neighbour[k] - i)
    return worst


@njit(cache=True, inline="always")
def _predict(i, h, gx, gy, gz, speed_limit, particle_position, particle_velocity,
             particle_predicted):
    """v += g h (capped at ``speed_limit`` [m/s]); x* = x + v h."""
    vx = particle_velocity[i, 0] + h * gx
    vy = particle_velocity[i, 1] + h * gy
    vz = particle_velocity[i, 2] + h * gz
    s2 = vx * vx + vy * vy + vz * vz
    if s2 > speed_limit * speed_limit:
        f = speed_limit / math.sqrt(s2)
        vx *= f
        vy *= f
        vz *= f
    particle_velocity[i, 0] = vx
    particle_velocity[i, 1] = vy
    particle_velocity[i, 2] = vz
    particle_predicted[i, 0] = particle_position[i, 0] + h * vx
    particle_predicted[i, 1] = particle_position[i, 1] + h * vy
    particle_predicted[i, 2] = particle_position[i, 2] + h * vz


@njit(cache=True, inline="always")
def _sweep_particle(i, pan, radius, pose_start, pose_end, particle_position, particle_predicted,
                    particle_pan_start, particle_pan_ref):
    """The particle's motion over the sub-step, seen from the pan (moving from
    ``pose_start`` to ``pose_end``), swept against the metal (:func:`_sweep`); x* is set to
    where it stops. ``particle_pan_start`` (P, 6): the start, pan frame (its friction's
    reference), and the pan friction's correction so far this sub-step, set to 0."""
    px, py, pz = _to_pan(pose_start, particle_position[i, 0], particle_position[i, 1],
                         particle_position[i, 2])
    particle_pan_start[i, 0] = px
    particle_pan_start[i, 1] = py
    particle_pan_start[i, 2] = pz
    for d in range(3, 6):  # no pan friction applied yet this sub-step (_pan_contact)
        particle_pan_start[i, d] = 0.0
    qx, qy, qz = _to_pan(pose_end, particle_predicted[i, 0], particle_predicted[i, 1],
                         particle_predicted[i, 2])
    # the clearance reference, taken in the last sub-step's passes with the pan at
    # pose_start, bounds the distance at p; where it clears the whole motion p -> q by more
    # than r, _sweep would return q itself: not called
    ex = particle_position[i, 0] - particle_pan_ref[i, 0]
    ey = particle_position[i, 1] - particle_pan_ref[i, 1]
    ez = particle_position[i, 2] - particle_pan_ref[i, 2]
    mx = qx - px
    my = qy - py
    mz = qz - pz
    bound = (particle_pan_ref[i, 3] - math.sqrt(ex * ex + ey * ey + ez * ez)
             - math.sqrt(mx * mx + my * my + mz * mz))
    if bound - radius - PAN_REF_MARGIN > 0.0:
        _clearance_reference(i, bound, particle_predicted, particle_pan_ref)
        return
    sx, sy, sz, clear = _sweep(pan, radius, px, py, pz, qx, qy, qz)
    if sx != qx or sy != qy or sz != qz:
        wx, wy, wz = _to_world(pose_end, sx, sy, sz)
        particle_predicted[i, 0] = wx
        particle_predicted[i, 1] = wy
        particle_predicted[i, 2] = wz
    _clearance_reference(i, clear, particle_predicted, particle_pan_ref)


@njit(cache=True, inline="always")
def _clearance_reference(i, d, particle_predicted, particle_pan_ref):
    """Particle i's distance d [m] to the metal at x* now, or a lower bound of it
    (``particle_pan_ref[i]``: the point, world frame, then d): the pan's distance is
    1-Lipschitz, so while x* stays within d - r of that point the particle cannot touch the
    metal (:func:`_pan_contact`, :func:`_sweep_particle`). Valid within a step only (the
    pan's pose is that of the passes): :func:`step_kernel` voids them at its start."""
    particle_pan_ref[i, 0] = particle_predicted[i, 0]
    particle_pan_ref[i, 1] = particle_predicted[i, 1]
    particle_pan_ref[i, 2] = particle_predicted[i, 2]
    particle_pan_ref[i, 3] = d


@njit(cache=True, inline="always")
def _link(a, rest_length, max_move, particle_predicted):
    """The grain's two spheres (a, a + 1) back to their rest distance [m] (a stiff distance
    constraint: the grain is rigid), each moved half the error, at most ``max_move`` [m]."""
    b = a + 1
    ex = particle_predicted[a, 0] - particle_predicted[b, 0]
    ey = particle_predicted[a, 1] - particle_predicted[b, 1]
    ez = particle_predicted[a, 2] - particle_predicted[b, 2]
    length = math.sqrt(ex * ex + ey * ey + ez * ez)
    if length <= 0.0:
        return
    s = 0.5 * (length - rest_length) / length
    m = abs(s) * length
    if m > max_move:
        s *= max_move / m
    particle_predicted[a, 0] -= s * ex
    particle_predicted[a, 1] -= s * ey
    particle_predicted[a, 2] -= s * ez
    particle_predicted[b, 0] += s * ex
    particle_predicted[b, 1] += s * ey
    particle_predicted[b, 2] += s * ez


@njit(cache=True, inline="always")
def _pan_contact(i, last, pan, radius, mu_s, mu_k, pose, particle_pan_start,
                 particle_predicted, particle_contact, pan_load, pan_push, particle_pan_ref,
                 pan_anchor):
    """The particle out of the pan's metal, in the pan's frame (the pan at rest), with
    friction on its displacement along the surface over the sub-step (Macklin et al. 2014
    eq. 24, the pan of infinite mass); ``particle_contact[i]`` set to 1 if it touched.

    Coulomb's law on the sub-step as a whole, as the Lagrange multipliers of XPBD are
    clamped (Macklin, Müller & Chentanez 2016): the friction this contact has applied so
    far this sub-step (``particle_pan_start[i, 3:6]``, pan frame) plus the slip still left
    is what static friction must stop; it is held while within mu_s times the load (the
    overlap pushed out this sub-step, ``pan_push``, or the last, ``pan_load``, the larger),
    else the friction's total is set to mu_k times the load, along that slip. (Testing the
    slip left by the earlier passes alone against the load of all of them held a grain
    under a column at 25 deg with mu_s = 0.3: docs/grains.md.)"""
    ex = particle_predicted[i, 0] - particle_pan_ref[i, 0]
    ey = particle_predicted[i, 1] - particle_pan_ref[i, 1]
    ez = particle_predicted[i, 2] - particle_pan_ref[i, 2]
    if particle_pan_ref[i, 3] - radius - PAN_REF_MARGIN > 0.0 and (
            (particle_pan_ref[i, 3] - radius - PAN_REF_MARGIN) ** 2 > ex * ex + ey * ey + ez * ez):
        if last:
            pan_anchor[i, 0] = np.nan
        return  # still farther from the metal than r: no contact, distance() not needed
    qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                         particle_predicted[i, 2])
    d, nx, ny, nz = distance(pan, qx, qy, qz)
    _clearance_reference(i, d, particle_predicted, particle_pan_ref)
    pen = radius - d
    if pen <= 0.0:
        if last:
            pan_anchor[i, 0] = np.nan
        return
    qx += pen * nx
    qy += pen * ny
    qz += pen * nz
    rx = qx - particle_pan_start[i, 0]
    ry = qy - particle_pan_start[i, 1]
    rz = qz - particle_pan_start[i, 2]
    rn = rx * nx + ry * ny + rz * nz
    tx = rx - rn * nx
    ty = ry - rn * ny
    tz = rz - rn * nz
    push = pan_push[i] + pen
    pan_push[i] = push
    load = max(push, pan_load[i])
    hold = mu_s * load
    static = True
    anchored = False
    ax = pan_anchor[i, 0]
    if ax == ax:  # anchored (pan frame) where it last ended a sub-step static: as _pair_gs
        gx = qx - ax
        gy = qy - pan_anchor[i, 1]
        gz = qz - pan_anchor[i, 2]
        gn = gx * nx + gy * ny + gz * nz
        ux = gx - gn * nx
        uy = gy - gn * ny
        uz = gz - gn * nz
        cap = min(hold, ANCHOR_SLIP * 2.0 * radius)
        if ux * ux + uy * uy + uz * uz <= cap * cap:
            anchored = True
            tx = ux
            ty = uy
            tz = uz
    # the friction applied so far this sub-step, on the tangent plane here
    fx = particle_pan_start[i, 3]
    fy = particle_pan_start[i, 4]
    fz = particle_pan_start[i, 5]
    fn = fx * nx + fy * ny + fz * nz
    fx -= fn * nx
    fy -= fn * ny
    fz -= fn * nz
    if not anchored:
        sx = tx + fx  # the slip without the pan's friction of this sub-step
        sy = ty + fy
        sz = tz + fz
        s2 = sx * sx + sy * sy + sz * sz
        if s2 > hold * hold:  # kinetic: the total mu_k times the load (< the slip: mu_k <= mu_s)
            static = False
            c = mu_k * load / math.sqrt(s2)
            tx = c * sx - fx
            ty = c * sy - fy
            tz = c * sz - fz
    qx -= tx
    qy -= ty
    qz -= tz
    particle_pan_start[i, 3] = fx + tx
    particle_pan_start[i, 4] = fy + ty
    particle_pan_start[i, 5] = fz + tz
    # friction moves it along the surface; where the surface curves, back onto it
    d, nx, ny, nz = distance(pan, qx, qy, qz)
    if d < radius:
        pen = radius - d
        qx += pen * nx
        qy += pen * ny
        qz += pen * nz
    if last and not anchored:
        if static:
            pan_anchor[i, 0] = qx
            pan_anchor[i, 1] = qy
            pan_anchor[i, 2] = qz
        else:
            pan_anchor[i, 0] = np.nan
    wx, wy, wz = _to_world(pose, qx, qy, qz)
    particle_predicted[i, 0] = wx
    particle_predicted[i, 1] = wy
    particle_predicted[i, 2] = wz
    particle_contact[i] = 1


@njit(cache=True, inline="always")
def _finish(a, h, radius, counter_height, grain_state, particle_active, particle_position,
            particle_predicted, particle_velocity):
    """v = (x* - x)/h, x = x* for grain (a, a + 1) (Macklin et al. 2014, Algorithm 1); a
    grain that reaches the counter (y = counter_height [m]) is put on it at rest and marked
    landed: it stays. Returns 1 if it was not finite (then left where it was, at rest)."""
    for i in range(a, a + 2):
        for d in range(3):
            if not math.isfinite(particle_predicted[i, d]):
                for k in range(a, a + 2):
                    for e in range(3):
                        particle_predicted[k, e] = particle_position[k, e]
                        particle_velocity[k, e] = 0.0
                return 1
    low = min(particle_predicted[a, 1], particle_predicted[a + 1, 1]) - radius
    landed = low <= counter_height
    for i in range(a, a + 2):
        if landed:
            particle_predicted[i, 1] += counter_height - low
            for d in range(3):
                particle_velocity[i, d] = 0.0
        else:
            for d in range(3):
                particle_velocity[i, d] = (particle_predicted[i, d] - particle_position[i, d]) / h
        for d in range(3):
            particle_position[i, d] = particle_predicted[i, d]
    if landed:
        grain_state[a // 2] = LANDED
        particle_active[a] = 0
        particle_active[a + 1] = 0
    return 0


@njit(cache=True, parallel=True)
def grain_pass(settle, finish, predict, grain_count, h, gravity, speed_limit, radius,
               rest_length, max_move, pan_mu_s, pan_mu_k, counter_height, pan, pose, next_pose,
               grain_state, particle_active, particle_position,
               particle_velocity, particle_predicted, particle_pan_start, particle_contact,
               neighbour_start, neighbour_count, contact_slots, pan_load, pan_push,
               particle_pan_ref, pan_anchor):
    """Per grain, in one parallel pass (each thread touches its grains only):

    - ``settle``: its spheres back to their rest distance (:func:`_link`) and out of the pan at ``pose`` (:func:`_pan_contact`),
      last, so every iteration ends with no particle in the metal;
    - ``finish``: the sub-step closed, velocities from positions (:func:`_finish`);
    - ``predict``: the next sub-step begun: the pushes of its contacts become their loads,
      gravity, x* (:func:`_predict`), and the motion
      to x* swept against the pan moving from ``pose`` to ``next_pose`` (:func:`_sweep`).

    Returns the number of grains found not finite."""
    bad = 0
    for g in prange(grain_count):
        bad += _grain(2 * g, settle, finish, predict, h, gravity, speed_limit, radius, rest_length,
                      max_move, pan_mu_s, pan_mu_k, counter_height, pan, pose, next_pose,
                      grain_state, particle_active, particle_position, particle_velocity,
                      particle_predicted, particle_pan_start, particle_contact, neighbour_start,
                      neighbour_count, contact_slots, pan_load, pan_push, particle_pan_ref,
                      pan_anchor)
    return bad


@njit(cache=True, inline="always")
def _grain(a, settle, finish, predict, h, gravity, speed_limit, radius, rest_length, max_move,
           pan_mu_s, pan_mu_k, counter_height, pan, pose, next_pose, grain_state, particle_active,
           particle_position, particle_velocity, particle_predicted, particle_pan_start,
           particle_contact, neighbour_start, neighbour_count, contact_slots, pan_load, pan_push,
           particle_pan_ref, pan_anchor):
    """What :func:`grain_pass` does to grain (a, a + 1); returns 1 if it was not finite.
    Out of play or an ingredient's (BODY: the body stages move those): nothing.
    ``contact_slots`` (slots, 2): each slot's load and push (the array ``contact_load`` and
    ``contact_push`` are views of: 30 arguments at most, CPython passes more as *args,
    which numba cannot inline)."""
    if particle_active[a] != GRAIN:
        return 0
    bad = 0
    if settle:
        _link(a, rest_length, max_move, particle_predicted)
        for i in range(a, a + 2):
            _pan_contact(i, finish, pan, radius, pan_mu_s, pan_mu_k, pose, particle_pan_start,
                         particle_predicted, particle_contact, pan_load, pan_push,
                         particle_pan_ref, pan_anchor)
    if finish:
        bad = _finish(a, h, radius, counter_height, grain_state, particle_active,
                      particle_position, particle_predicted, particle_velocity)
        if not particle_active[a]:
            return bad
    if predict:
        for i in range(a, a + 2):
            # this sub-step's pushes become the next one's loads
            s0 = neighbour_start[i]
            for k in range(s0, s0 + neighbour_count[i]):
                contact_slots[k, 0] = contact_slots[k, 1]
                contact_slots[k, 1] = 0.0
            pan_load[i] = pan_push[i]
            pan_push[i] = 0.0
            _predict(i, h, gravity[0], gravity[1], gravity[2], speed_limit, particle_position,
                     particle_velocity, particle_predicted)
            _sweep_particle(i, pan, radius, pose, next_pose, particle_position,
                            particle_predicted, particle_pan_start, particle_pan_ref)
    return bad


@njit(cache=True, inline="always")
def _block_contacts(lo, hi, last, diameter, mu_s, mu_k, max_move, particle_weight,
                    particle_active, particle_position, particle_predicted, neighbour,
                    neighbour_start, neighbour_count, contact_slots, contact_anchor, has_bodies,
                    particle_mu):
    """The contacts of rows lo..hi - 1 in order (Gauss-Seidel), each pair once. With
    ``has_bodies`` a pair's friction is the smaller of its two particles' (``particle_mu``
    (P, 2)), else mu_s, mu_k (every particle a grain's: the same values)."""
    for i in range(lo, hi):
        if not particle_active[i]:
            continue
        s0 = neighbour_start[i]
        for k in range(s0, s0 + neighbour_count[i]):
            j = neighbour[k]
            if j <= i or not particle_active[j]:
                continue
            if has_bodies:
                _pair_gs(i, k, j, last, diameter, min(particle_mu[i, 0], particle_mu[j, 0]),
                         min(particle_mu[i, 1], particle_mu[j, 1]), max_move, particle_weight,
                         particle_position, particle_predicted, contact_slots, contact_anchor)
            else:
                _pair_gs(i, k, j, last, diameter, mu_s, mu_k, max_move, particle_weight,
                         particle_position, particle_predicted, contact_slots, contact_anchor)


@njit(cache=True, parallel=True)
def contact_pass(finish, predict, block_size, particle_count, diameter, mu_s, mu_k, max_move,
                 particle_weight, neighbour, h, gravity, speed_limit, radius, rest_length,
                 pan_mu_s, pan_mu_k, counter_height, pan, pose, next_pose, grain_state,
                 particle_active, particle_position, particle_velocity, particle_predicted,
                 particle_pan_start, particle_contact, neighbour_start, neighbour_count,
                 contact_slots, pan_load, pan_push, particle_pan_ref, contact_anchor, pan_anchor,
                 has_bodies, particle_mu):
    """One iteration in two parallel regions: the Gauss-Seidel pass of the grain contacts
    (:func:`grain_contacts_gs`, blocks of ``block_size``, even, so no grain straddles two)
    and then, per grain, :func:`grain_pass` (settle, and ``finish``, ``predict``), each
    block's grains as soon as no contact of this pass will touch them again: after the
    odd block b's contacts, its thread settles blocks b and b + 1 (and block 0 with b = 1),
    which only blocks b - 1 (even: done) and b write. The same arithmetic in the same
    order per particle as the two stages apart; one parallel region fewer. Returns the
    number of grains found not finite."""
    block_count = (particle_count + block_size - 1) // block_size
    half = block_size // 2
    grain_count = particle_count // 2
    bad = 0
    for b in prange((block_count + 1) // 2):
        lo = 2 * b * block_size
        _block_contacts(lo, min(particle_count, lo + block_size), finish, diameter, mu_s,
                        mu_k, max_move, particle_weight, particle_active, particle_position,
                        particle_predicted, neighbour, neighbour_start, neighbour_count,
                        contact_slots, contact_anchor, has_bodies, particle_mu)
    # (one block: no odd block, one item that settles them all)
    for b in prange(max(block_count // 2, 1)):
        odd = 2 * b + 1
        lo = odd * block_size
        if lo < particle_count:
            _block_contacts(lo, min(particle_count, lo + block_size), finish, diameter,
                            mu_s, mu_k, max_move, particle_weight, particle_active,
                            particle_position, particle_predicted, neighbour,
                            neighbour_start, neighbour_count, contact_slots, contact_anchor,
                            has_bodies, particle_mu)
        first = 0 if odd == 1 else odd * half
        for g in range(first, min(grain_count, (odd + 2) * half)):
            bad += _grain(2 * g, True, finish, predict, h, gravity, speed_limit, radius,
                          rest_length, max_move, pan_mu_s, pan_mu_k, counter_height, pan, pose,
                          next_pose, grain_state, particle_active, particle_position,
                          particle_velocity, particle_predicted, particle_pan_start,
                          particle_contact, neighbour_start, neighbour_count, contact_slots,
                          pan_load, pan_push, particle_pan_ref, pan_anchor)
    return bad


@njit(cache=True, parallel=True)
def carry_loads(reorder, grain_order, particle_count, neighbour, neighbour_start,
                neighbour_count, old_neighbour, old_start, old_count, old_load, old_anchor,
                contact_load, contact_push, contact_anchor):
    """After the lists are rebuilt: each pair's load and static anchor from the old lists
    (packed as ``neighbour``: ``old_start``, ``old_count``; a row's first NEIGHBOUR_CAPACITY
    - 1 slots are looked in, as when the old row's length took its last column) where it
    was there, else 0 and none;
    pushes start at 0. With ``reorder`` the grains were renumbered (new grain g was
    ``grain_order[g]``): the pair is looked up by its old indices, in its old lower index's
    row, its anchor (x_row - x_other) turned round if that was the other particle. Pairs
    beyond the list width keep nothing (none in a pile)."""
    for i in prange(particle_count):
        oi = np.int64(i)
        if reorder:
            oi = 2 * grain_order[oi // 2] + (oi & 1)
        s0 = neighbour_start[i]
        for k in range(s0, s0 + neighbour_count[i]):
            oj = np.int64(neighbour[k])
            if reorder:
                oj = 2 * grain_order[oj // 2] + (oj & 1)
            row = min(oi, oj)
            other = max(oi, oj)
            sign = 1.0 if row == oi else -1.0
            load = 0.0
            ax = np.nan
            ay = az = 0.0
            o0 = old_start[row]
            for m in range(o0, o0 + min(old_count[row], NEIGHBOUR_CAPACITY - 1)):
                if old_neighbour[m] == other:
                    load = old_load[m]
                    ax = sign * old_anchor[m, 0]
                    ay = sign * old_anchor[m, 1]
                    az = sign * old_anchor[m, 2]
                    break
            contact_load[k] = load
            contact_push[k] = 0.0
            contact_anchor[k, 0] = ax
            contact_anchor[k, 1] = ay
            contact_anchor[k, 2] = az


@njit(cache=True)
def mark_fast(particle_count, limit, particle_active, particle_predicted, list_position, pose,
              particle_fast, shift):
    """``particle_fast[i]`` = 1 for each active particle whose drift since its list position
    was taken, in the pan's frame, differs from the mean drift ``shift`` (3,) (written) by
    ``limit`` [m] or more, else 0; returns how many. Two particles' distance changes by at
    most the sum of their drifts less any common vector, so rice sliding in the pan as one
    bed does not make every particle fast. Serial: cheaper than starting the threads."""
    sx = sy = sz = 0.0
    active = 0
    for i in range(particle_count):
        if particle_active[i]:
            qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                                 particle_predicted[i, 2])
            sx += qx - list_position[i, 0]
            sy += qy - list_position[i, 1]
            sz += qz - list_position[i, 2]
            active += 1
    if active > 0:
        sx /= active
        sy /= active
        sz /= active
    shift[0] = sx
    shift[1] = sy
    shift[2] = sz
    lim2 = limit * limit
    fast = 0
    for i in range(particle_count):
        particle_fast[i] = 0
        if particle_active[i]:
            qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                                 particle_predicted[i, 2])
            dx = qx - list_position[i, 0] - sx
            dy = qy - list_position[i, 1] - sy
            dz = qz - list_position[i, 2] - sz
            if dx * dx + dy * dy + dz * dz >= lim2:
                particle_fast[i] = 1
                fast += 1
    return fast


@njit(cache=True, parallel=True)
def _missing_pairs(fast_count, fast_list, cutoff, reach_limit, particle_predicted, particle_fast,
                   cell_start, grid_shape, grid_origin, grid_sorted, sorted_position, neighbour,
                   neighbour_start, neighbour_count, has_bodies, particle_body, missing,
                   missing_count):
    """For each fast particle f = ``fast_list[m]`` (m < ``fast_count``), its pairs within
    ``cutoff`` [m] that the lists lack, in the search's order, into ``missing[m]`` and their
    count into ``missing_count[m]`` (-1: a pair reaches ``reach_limit`` indices or more, or
    more are missing than a row of ``missing`` holds: the caller rebuilds). Reads the lists
    only, so the fast particles are searched in parallel (:func:`patch_lists`)."""
    cut2 = cutoff * cutoff
    inv_cell = 1.0 / cutoff
    width = missing.shape[1]
    for m in prange(fast_count):
        f = fast_list[m]
        xi = particle_predicted[f, 0]
        yi = particle_predicted[f, 1]
        zi = particle_predicted[f, 2]
        mate = f ^ 1
        n = 0
        cx, cy, cz, nseg = _home_cell(xi, yi, zi, grid_origin, inv_cell, grid_shape)
        for ddz in range(-1, 2):
            for ddy in range(-1, 2):
                for seg in range(nseg):
                    lo, hi = _row_items(cell_start, grid_shape, cx, cy, cz, ddz, ddy, seg, nseg)
                    for k in range(lo, hi):
                        j = grid_sorted[k]
                        if j == f or j == mate or (particle_fast[j] and j < f):
                            continue  # a pair of two fast ones: from the lower's side
                        if has_bodies and particle_body[f] >= 0 and particle_body[j] == particle_body[f]:
                            continue
                        dx = sorted_position[k, 0] - xi
                        dy = sorted_position[k, 1] - yi
                        dz = sorted_position[k, 2] - zi
                        if dx * dx + dy * dy + dz * dz > cut2 or n < 0:
                            continue
                        row = min(f, j)
                        other = max(f, j)
                        if other - row >= reach_limit:
                            n = -1
                            continue
                        present = False
                        s0 = neighbour_start[row]
                        for q in range(s0, s0 + neighbour_count[row]):
                            if neighbour[q] == other:
                                present = True
                                break
                        if not present:
                            if n < width:
                                missing[m, n] = j
                                n += 1
                            else:
                                n = -1
        missing_count[m] = n


@njit(cache=True)
def patch_lists(particle_count, cutoff, reach_limit, particle_active, particle_predicted,
                particle_fast, grid_key, grid_item, cell_start, grid_shape, grid_origin,
                grid_sorted, sorted_position, neighbour, neighbour_start, neighbour_room,
                neighbour_count, list_position, pose, shift, contact_load, contact_push,
                contact_anchor, has_bodies, particle_body, fast_list, missing, missing_count):
    """The partner lists mended for the particles marked fast (:func:`mark_fast`) instead of
    rebuilt: each fast particle's partners within ``cutoff`` [m] now (2r + 1.5 skin) found in
    a fresh grid and added to the lower index's row where missing (load and push 0), and its
    list position taken again. A pair of two slow particles is still covered by the last
    build (each has moved less than skin / 2); a pair with a fast one was tested now, and
    its slow member has moved less than skin / 2 since its own list position, so within 1.5
    skin + the fast one's next skin / 2 the pair is in the list. Pairs that have moved apart
    stay (the contact pass rejects them). The search is parallel and reads the lists only
    (:func:`_missing_pairs`: ``fast_list`` (P,) int64, ``missing`` (P, K) int32,
    ``missing_count`` (P,) int32, scratch); the pairs are then added serially, fast particle
    by fast particle in index order, each's in the search's order. A row whose room is
    taken (:func:`pack_lists`) is moved to the end of the slots in use with ``LIST_ROOM``
    more. Returns False (the caller rebuilds) where a row is full (NEIGHBOUR_CAPACITY
    partners, or no slots left to move it to) or a new pair reaches ``reach_limit`` indices
    or more (the colouring's blocks: :func:`_block_size`).
    """
    grid = Grid(grid_key, grid_item, cell_start, grid_shape, grid_origin, np.empty(1),
                grid_sorted, sorted_position, sorted_position, grid_sorted, grid_sorted,
                sorted_position)
    n = build_grid(particle_count, particle_predicted, particle_active, True, cutoff, grid)[0]
    for k in range(n):
        p = grid_sorted[k]
        for d in range(3):
            sorted_position[k, d] = particle_predicted[p, d]
    fast_count = 0
    for f in range(particle_count):
        if particle_fast[f]:
            fast_list[fast_count] = f
            fast_count += 1
    _missing_pairs(fast_count, fast_list, cutoff, reach_limit, particle_predicted, particle_fast,
                   cell_start, grid_shape, grid_origin, grid_sorted, sorted_position, neighbour,
                   neighbour_start, neighbour_count, has_bodies, particle_body, missing,
                   missing_count)
    for m in range(fast_count):
        if missing_count[m] < 0:
            return False
    for m in range(fast_count):
        f = fast_list[m]
        for q in range(missing_count[m]):
            j = np.int64(missing[m, q])
            row = min(f, j)
            other = max(f, j)
            s0 = neighbour_start[row]
            c = neighbour_count[row]
            if c >= NEIGHBOUR_CAPACITY:
                return False
            if c >= neighbour_room[row]:  # moved to the end, with more room
                t = neighbour_start[particle_count]
                if t + c + LIST_ROOM > neighbour.shape[0]:
                    return False
                for mm in range(c):
                    neighbour[t + mm] = neighbour[s0 + mm]
                    contact_load[t + mm] = contact_load[s0 + mm]
                    contact_push[t + mm] = contact_push[s0 + mm]
                    for d in range(3):
                        contact_anchor[t + mm, d] = contact_anchor[s0 + mm, d]
                neighbour_start[row] = t
                neighbour_room[row] = c + LIST_ROOM
                neighbour_start[particle_count] = t + c + LIST_ROOM
                s0 = t
            neighbour[s0 + c] = other
            contact_load[s0 + c] = 0.0
            contact_push[s0 + c] = 0.0
            contact_anchor[s0 + c, 0] = np.nan
            neighbour_count[row] = c + 1
        qx, qy, qz = _to_pan(pose, particle_predicted[f, 0], particle_predicted[f, 1],
                             particle_predicted[f, 2])
        list_position[f, 0] = qx - shift[0]  # so its drift less the mean is 0 now
        list_position[f, 1] = qy - shift[1]
        list_position[f, 2] = qz - shift[2]
    return True


@njit(cache=True)
def list_drift(particle_count, particle_active, particle_predicted, list_position, pose):
    """The farthest [m] an active particle has moved *in the pan's frame* since the lists
    were built (``list_position``: pan frame then; ``pose``: the pan now). Distances are the
    same in any frame, so two particles' distance has changed by at most twice this since
    the build, however the pan has moved: rice carried with the pan needs no rebuild.
    Serial: a pass over P points costs less than starting the threads."""
    worst = 0.0
    for i in range(particle_count):
        if particle_active[i]:
            qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                                 particle_predicted[i, 2])
            dx = qx - list_position[i, 0]
            dy = qy - list_position[i, 1]
            dz = qz - list_position[i, 2]
            worst = max(worst, dx * dx + dy * dy + dz * dz)
    return math.sqrt(worst)


@njit(cache=True, nogil=True)  # chahan play steps it on a worker while a frame is drawn
def step_kernel(substeps, iterations, h, gravity, speed_limit, radius, rest_length, skin,
                mu_s, mu_k, pan_mu_s, pan_mu_k, stack_scale, rest_speed, counter_height,
                reorder_interval, stabilise_passes,
                pan, poses, grain_count, grain_id, grain_state, particle_active, particle_position, particle_velocity,
                particle_predicted, particle_pan_start, particle_contact,
                grid_key, grid_item, cell_start, grid_shape, grid_origin, grid_sorted,
                sorted_position, grain_order, particle_buffer, grain_buffer, search_neighbour,
                neighbour, neighbour_start, neighbour_room, neighbour_count, list_position,
                contact_slots, contact_load, contact_push, pan_load, pan_push, old_neighbour,
                old_start, old_count, old_load,
                particle_weight, particle_pan_ref, particle_fast, contact_anchor, pan_anchor,
                old_anchor, counters, bodies, fast_list, missing_count, pan_ref_pose):
    """``substeps`` sub-steps of h [s], each ``iterations`` passes; the pan moves
    through ``poses`` (substeps + 1, 12) (the start, then the end of each sub-step).

    A sub-step (Macklin et al. 2014, Algorithm 1): predict and sweep against the pan; the
    partner lists if some particle has moved half the skin since they were built;
    ``stabilise_passes`` pre-stabilisation passes (their section 4.4: overlaps at the start
    positions pushed out of x and x*, making no velocity); then each iteration
    (:func:`contact_pass`) the grain contacts (Gauss-Seidel, each pair once, in place) and,
    per grain, its rigid link and the pan; velocities from positions. Stages that touch one
    grain only are fused into the passes' parallel regions: starting the threads costs more
    than most stages' work (and far more on a loaded machine).

    Every ``reorder_interval``-th list build (0: never) renumbers the grains in space first.
    The lists are mended (:func:`patch_lists`) instead of rebuilt where few particles
    (1 in ``PATCH_FRACTION`` or fewer) have moved half the skin in the pan's frame, up to
    ``PATCH_LIMIT`` times between builds (each build renumbers the grains, keeping the
    pairs' indices close).

    Ingredients (``bodies``: :class:`BodyTables`) are rigid bodies of spheres like the
    grains': in the same partner lists and contact passes, but begun, kept rigid, put out of
    the pan and finished as one piece each (:func:`body_predict`, :func:`body_pass` after
    each pass).

    counters (6,): in/out [lists valid (0 forces a rebuild)], incremented [list builds,
    list overflows, non-finite grains and bodies], in/out [patches since the last build],
    incremented [patches].

    ``pan_ref_pose`` (12,): the pan's pose the clearance references (``particle_pan_ref``)
    hold for (the last pass's, the end of the step); a step that starts from that pose (a
    caller that moves the pan only by stepping) keeps them: a reference is a point and a
    lower bound of the metal's distance there for the pan in that pose, so it bounds any
    particle's distance wherever the caller has put it (1-Lipschitz), and a skip it allows is
    exact (:func:`_sweep_particle`). Otherwise (or with the lists voided by the caller) they
    are voided, as every step did before 2026-12-18 (speed19c), which swept every particle
    against the pan at each step's start."""
    particle_count = 2 * grain_count
    keep = counters[0] != 0
    for d in range(12):
        keep = keep and pan_ref_pose[d] == poses[0, d]
    if not keep:
        for i in range(particle_count):
            particle_pan_ref[i, 3] = -np.inf
    diameter = 2.0 * radius
    max_move = 0.5 * radius
    g = math.sqrt(gravity[0] ** 2 + gravity[1] ** 2 + gravity[2] ** 2)
    up_x = up_y = up_z = 0.0
    if g > 0.0:
        up_x = -gravity[0] / g
        up_y = -gravity[1] / g
        up_z = -gravity[2] / g
    counters[3] += grain_pass(False, False, True, grain_count, h, gravity, speed_limit, radius,
                              rest_length, max_move, pan_mu_s, pan_mu_k, counter_height, pan,
                              poses[0], poses[1], grain_state, particle_active,
                              particle_position, particle_velocity, particle_predicted,
                              particle_pan_start, particle_contact, neighbour_start,
                              neighbour_count, contact_slots, pan_load, pan_push,
                              particle_pan_ref, pan_anchor)
    has_bodies = bodies.body_count > 0
    if has_bodies:
        body_predict(h, gravity, speed_limit, radius, pan, poses[0], poses[1], bodies,
                     particle_position, particle_velocity, particle_predicted, particle_pan_start,
                     particle_pan_ref, neighbour_start, neighbour_count, contact_load,
                     contact_push, pan_load, pan_push)
    shift = np.zeros(3)
    block_size = particle_count
    if counters[0] != 0:
        block_size = _block_size(particle_count, neighbour, neighbour_start, neighbour_count)
    for sub in range(substeps):
        pose = poses[sub + 1]
        fast = 0
        if counters[0] != 0:
            fast = mark_fast(particle_count, 0.5 * skin, particle_active, particle_predicted,
                             list_position, pose, particle_fast, shift)
        rebuild = counters[0] == 0 or fast > particle_count // PATCH_FRACTION or (
            fast > 0 and counters[4] >= PATCH_LIMIT)
        if fast > 0 and not rebuild:
            rebuild = not patch_lists(particle_count, diameter + 1.5 * skin,
                                      (particle_count + 7) // 8, particle_active,
                                      particle_predicted, particle_fast, grid_key, grid_item,
                                      cell_start, grid_shape, grid_origin, grid_sorted,
                                      sorted_position, neighbour, neighbour_start,
                                      neighbour_room, neighbour_count, list_position, pose, shift,
                                      contact_load, contact_push, contact_anchor, has_bodies,
                                      bodies.particle_body, fast_list, search_neighbour,
                                      missing_count)
            if not rebuild:
                # (the blocks stay: a mend adds no pair reaching (P + 7) // 8 indices, so
                # _block_size's maximum is what it was)
                counters[4] += 1
                counters[5] += 1
        if rebuild:
            reorder = reorder_interval > 0 and counters[1] % reorder_interval == 0
            # the packed lists in use, as they are, for the carry (rows' room included)
            for i in range(particle_count):
                old_start[i] = neighbour_start[i]
                old_count[i] = neighbour_count[i]
            for k in range(neighbour_start[particle_count]):
                old_neighbour[k] = neighbour[k]
                old_load[k] = contact_load[k]
                for d in range(3):
                    old_anchor[k, d] = contact_anchor[k, d]
            counters[2] += build_lists(reorder, particle_count, diameter + skin, grain_id,
                                       grain_state, particle_active, particle_position,
                                       particle_velocity, particle_predicted,
                                       particle_pan_start, pan_anchor, particle_contact, grid_key,
                                       grid_item, cell_start, grid_shape, grid_origin,
                                       grid_sorted, sorted_position, grain_order,
                                       particle_buffer, grain_buffer, search_neighbour,
                                       neighbour, neighbour_start, neighbour_room,
                                       neighbour_count, list_position, pose, bodies)
            carry_loads(reorder, grain_order, particle_count, neighbour, neighbour_start,
                        neighbour_count, old_neighbour, old_start, old_count, old_load,
                        old_anchor, contact_load, contact_push, contact_anchor)
            if reorder:  # the particles renumbered: their clearance references are stale
                for i in range(particle_count):
                    particle_pan_ref[i, 3] = -np.inf
            counters[0] = 1
            counters[1] += 1
            counters[4] = 0
            block_size = _block_size(particle_count, neighbour, neighbour_start, neighbour_count)
        stack_weights(particle_count, stack_scale, rest_speed, h, gravity, up_x, up_y, up_z,
                      poses, sub, particle_active, particle_position, particle_velocity,
                      particle_predicted, particle_weight, bodies.particle_inv_mass,
                      bodies.particle_body)
        for it in range(stabilise_passes):
            grain_contacts_gs(True, block_size, particle_count, diameter, mu_s, mu_k, max_move,
                              particle_weight, particle_active,
                              particle_position, particle_predicted, neighbour,
                              neighbour_start, neighbour_count, contact_slots, contact_anchor)
        for it in range(iterations):
            last = it == iterations - 1
            more = last and sub + 1 < substeps
            counters[3] += contact_pass(last, more, block_size, particle_count, diameter, mu_s,
                                        mu_k, max_move, particle_weight, neighbour, h, gravity,
                                        speed_limit, radius, rest_length, pan_mu_s, pan_mu_k,
                                        counter_height, pan, pose,
                                        poses[min(sub + 2, substeps)], grain_state,
                                        particle_active, particle_position,
                                        particle_velocity, particle_predicted,
                                        particle_pan_start, particle_contact, neighbour_start,
                                        neighbour_count, contact_slots, pan_load, pan_push,
                                        particle_pan_ref, contact_anchor, pan_anchor,
                                        has_bodies, bodies.particle_mu)
            if has_bodies:
                counters[3] += body_pass(last, more, h, gravity, speed_limit, radius,
                                         counter_height, pan, pose,
                                         poses[min(sub + 2, substeps)], bodies, grain_state,
                                         particle_active, particle_position, particle_velocity,
                                         particle_predicted, particle_pan_start,
                                         particle_contact, particle_pan_ref, neighbour_start,
                                         neighbour_count, contact_load, contact_push, pan_load,
                                         pan_push, pan_anchor)
    for d in range(12):  # the last passes' pan: what the clearance references hold for
        pan_ref_pose[d] = poses[substeps, d]


# ---------------------------------------------------------------------- ingredients (rigid bodies)

class BodyTables(NamedTuple):
    """The ingredients' arrays the kernels read (one structured tuple, not twenty arguments).

    body_count, grain_count: bodies B and the portion's grains N (slots with an id >= N hold
    body spheres). grain_mu (2,): a grain's (mu_s, mu_k). Per body sphere (Q,) in body order:
    sphere_body (its body), body_rest (Q, 3) [m] its offset in the body frame (each body's
    recentred on their mean), body_slot (its particle now; renumbered with the grains). Per
    body: body_start (B + 1,) its spheres' range; body_reach (B,) [m] its farthest sphere
    centre from its centre; body_inv_inertia (B, 3, 3) [1/m^2] body frame, unit sphere
    masses; body_inv_mass (B,) a sphere's inverse mass relative to a grain's sphere's;
    body_pair_mu, body_pan_mu (B, 2) (mu_s, mu_k) against rice or another body (the smaller
    of the two particles' values is used) and against the pan; body_quat (B, 4) its rotation
    (body -> world; the shape matching's warm start), body_state (B,) MOVING or LANDED;
    body_pan_push, body_pan_load (B,) [m]: the body's pan contact's push this sub-step and
    the last, body_pan_normal (B, 3) the pushes' vector sum this sub-step, pan frame
    (:func:`_body_friction`).
    Per particle (P,): particle_body (-1: a grain's), particle_mu (P, 2), particle_inv_mass.
    """

    body_count: int
    grain_count: int
    grain_mu: np.ndarray
    sphere_body: np.ndarray
    body_rest: np.ndarray
    body_slot: np.ndarray
    body_start: np.ndarray
    body_reach: np.ndarray
    body_inv_inertia: np.ndarray
    body_inv_mass: np.ndarray
    body_pair_mu: np.ndarray
    body_pan_mu: np.ndarray
    body_quat: np.ndarray
    body_state: np.ndarray
    body_pan_push: np.ndarray
    body_pan_load: np.ndarray
    body_pan_normal: np.ndarray
    particle_body: np.ndarray
    particle_mu: np.ndarray
    particle_inv_mass: np.ndarray


@njit(cache=True)
def _predict_body(b, h, gravity, speed_limit, radius, pan, pose, next_pose, bodies,
                  particle_position, particle_velocity, particle_predicted, particle_pan_start,
                  particle_pan_ref, neighbour_start, neighbour_count, contact_load, contact_push,
                  pan_load, pan_push, m, m0, m1, mo, c0, c1, co):
    """Body b's next sub-step begun as one rigid piece: its spheres' pushes become their
    loads; its velocity and spin from its spheres' velocities (the mean; the angular momentum
    over the inertia, unit sphere masses), gravity, the predicted pose, and the motion from
    the pose now (``pose``: the pan now) to it (``next_pose``: the pan then) swept against
    the pan as one piece (:func:`chahan.grains.rigid.sweep_body`): every sphere's x* on the
    pose where that stops. ``m``..``co``: (3, 3) and (3,) scratch."""
    lo = bodies.body_start[b]
    hi = bodies.body_start[b + 1]
    n = hi - lo
    rest = bodies.body_rest
    slot = bodies.body_slot
    cx = cy = cz = vx = vy = vz = 0.0
    bodies.body_pan_load[b] = bodies.body_pan_push[b]
    bodies.body_pan_push[b] = 0.0
    for d in range(3):
        bodies.body_pan_normal[b, d] = 0.0
    for k in range(lo, hi):
        i = slot[k]
        s0 = neighbour_start[i]
        for kk in range(s0, s0 + neighbour_count[i]):
            contact_load[kk] = contact_push[kk]
            contact_push[kk] = 0.0
        pan_load[i] = pan_push[i]
        pan_push[i] = 0.0
        cx += particle_position[i, 0]
        cy += particle_position[i, 1]
        cz += particle_position[i, 2]
        vx += particle_velocity[i, 0]
        vy += particle_velocity[i, 1]
        vz += particle_velocity[i, 2]
    cx /= n
    cy /= n
    cz /= n
    vx /= n
    vy /= n
    vz /= n
    lx = ly = lz = 0.0
    for k in range(lo, hi):
        i = slot[k]
        rx = particle_position[i, 0] - cx
        ry = particle_position[i, 1] - cy
        rz = particle_position[i, 2] - cz
        ux = particle_velocity[i, 0] - vx
        uy = particle_velocity[i, 1] - vy
        uz = particle_velocity[i, 2] - vz
        lx += ry * uz - rz * uy
        ly += rz * ux - rx * uz
        lz += rx * uy - ry * ux
    quat_matrix(bodies.body_quat[b], m)
    # omega = M I^-1 M^T L (the inertia is the body frame's)
    tx = m[0, 0] * lx + m[1, 0] * ly + m[2, 0] * lz
    ty = m[0, 1] * lx + m[1, 1] * ly + m[2, 1] * lz
    tz = m[0, 2] * lx + m[1, 2] * ly + m[2, 2] * lz
    inv = bodies.body_inv_inertia[b]
    sx = inv[0, 0] * tx + inv[0, 1] * ty + inv[0, 2] * tz
    sy = inv[1, 0] * tx + inv[1, 1] * ty + inv[1, 2] * tz
    sz = inv[2, 0] * tx + inv[2, 1] * ty + inv[2, 2] * tz
    wx = m[0, 0] * sx + m[0, 1] * sy + m[0, 2] * sz
    wy = m[1, 0] * sx + m[1, 1] * sy + m[1, 2] * sz
    wz = m[2, 0] * sx + m[2, 1] * sy + m[2, 2] * sz
    vx += h * gravity[0]
    vy += h * gravity[1]
    vz += h * gravity[2]
    v2 = vx * vx + vy * vy + vz * vz
    if v2 > speed_limit * speed_limit:
        f = speed_limit / math.sqrt(v2)
        vx *= f
        vy *= f
        vz *= f
    spin = math.sqrt(wx * wx + wy * wy + wz * wz)
    reach = bodies.body_reach[b]
    if spin * reach > speed_limit:  # no sphere faster than the limit from the spin alone
        f = speed_limit / (spin * reach)
        wx *= f
        wy *= f
        wz *= f
        spin *= f
    # the pose now and the predicted one, each in the pan's frame at its time
    c0[0], c0[1], c0[2] = _to_pan(pose, cx, cy, cz)
    c1[0], c1[1], c1[2] = _to_pan(next_pose, cx + h * vx, cy + h * vy, cz + h * vz)
    if spin > 0.0:
        rotate_about(m, wx / spin, wy / spin, wz / spin, spin * h, mo)
    else:
        for r in range(3):
            for c in range(3):
                mo[r, c] = m[r, c]
    for r in range(3):
        for c in range(3):
            m0[r, c] = pose[r] * m[0, c] + pose[3 + r] * m[1, c] + pose[6 + r] * m[2, c]
            m1[r, c] = (next_pose[r] * mo[0, c] + next_pose[3 + r] * mo[1, c]
                        + next_pose[6 + r] * mo[2, c])
    sweep_body(pan, radius, lo, hi, rest, reach, m0, c0, m1, c1, mo, co)
    # back to the world, the pan at next_pose
    for r in range(3):
        for c in range(3):
            m[r, c] = (next_pose[3 * r] * mo[0, c] + next_pose[3 * r + 1] * mo[1, c]
                       + next_pose[3 * r + 2] * mo[2, c])
    ex, ey, ez = _to_world(next_pose, co[0], co[1], co[2])
    for k in range(lo, hi):
        i = slot[k]
        px, py, pz = _to_pan(pose, particle_position[i, 0], particle_position[i, 1],
                             particle_position[i, 2])
        particle_pan_start[i, 0] = px
        particle_pan_start[i, 1] = py
        particle_pan_start[i, 2] = pz
        for d in range(3):
            particle_predicted[i, d] = (ex if d == 0 else (ey if d == 1 else ez)) + (
                m[d, 0] * rest[k, 0] + m[d, 1] * rest[k, 1] + m[d, 2] * rest[k, 2])
        particle_pan_ref[i, 3] = -np.inf  # its pan contact always looked at


@njit(cache=True)
def body_predict(h, gravity, speed_limit, radius, pan, pose, next_pose, bodies,
                 particle_position, particle_velocity, particle_predicted, particle_pan_start,
                 particle_pan_ref, neighbour_start, neighbour_count, contact_load, contact_push,
                 pan_load, pan_push):
    """:func:`_predict_body` for every body in play (the step's first sub-step; later ones
    are begun by :func:`body_pass`). Serial: a few dozen bodies."""
    m, m0, m1, mo = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    c0, c1, co = np.empty(3), np.empty(3), np.empty(3)
    for b in range(bodies.body_count):
        if bodies.body_state[b] == MOVING:
            _predict_body(b, h, gravity, speed_limit, radius, pan, pose, next_pose, bodies,
                          particle_position, particle_velocity, particle_predicted,
                          particle_pan_start, particle_pan_ref, neighbour_start, neighbour_count,
                          contact_load, contact_push, pan_load, pan_push, m, m0, m1, mo, c0, c1, co)


@njit(cache=True)
def _out_of_metal(lo, hi, slot, pan, radius, pose, particle_predicted, normal):
    """The body (spheres ``slot[lo:hi]``) moved as one piece out of the pan's metal at
    ``pose``: along the deepest sphere's normal by its overlap, up to 8 times (a body wedged
    between bottom and wall needs two or three); whatever overlap is left after that, each
    sphere pushed out on its own, so no sphere is ever left in the metal. Returns how far
    [m] it moved as one piece, the sum of those moves' vectors in ``normal`` (3,), pan frame."""
    moved = 0.0
    normal[0] = normal[1] = normal[2] = 0.0
    for _round in range(8):
        best = 0.0
        bx = by = bz = 0.0
        for k in range(lo, hi):
            i = slot[k]
            qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                                 particle_predicted[i, 2])
            d, nx, ny, nz = distance(pan, qx, qy, qz)
            d -= radius
            if d < best:
                best = d
                bx, by, bz = nx, ny, nz
        if best >= 0.0:
            return moved
        moved -= best
        normal[0] -= best * bx
        normal[1] -= best * by
        normal[2] -= best * bz
        wx = pose[0] * bx + pose[1] * by + pose[2] * bz
        wy = pose[3] * bx + pose[4] * by + pose[5] * bz
        wz = pose[6] * bx + pose[7] * by + pose[8] * bz
        for k in range(lo, hi):
            i = slot[k]
            particle_predicted[i, 0] -= best * wx
            particle_predicted[i, 1] -= best * wy
            particle_predicted[i, 2] -= best * wz
    for k in range(lo, hi):
        i = slot[k]
        qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                             particle_predicted[i, 2])
        d, nx, ny, nz = distance(pan, qx, qy, qz)
        if d < radius:
            pen = radius - d
            wx, wy, wz = _to_world(pose, qx + pen * nx, qy + pen * ny, qz + pen * nz)
            particle_predicted[i, 0] = wx
            particle_predicted[i, 1] = wy
            particle_predicted[i, 2] = wz
    return moved


@njit(cache=True)
def _body_pan_normal(lo, hi, slot, pan, radius, pose, particle_predicted, particle_contact,
                     normal):
    """Each of the body's spheres out of the pan's metal at ``pose`` along its own normal
    (no friction: the body's is :func:`_body_friction`), so the support's torque reaches the
    body through the next shape matching. Returns the body's share of the push (their sum
    over its sphere count: the shape matching moves the body by that) [m], and the pushes'
    vector sum in ``normal`` (3,), pan frame."""
    total = 0.0
    normal[0] = normal[1] = normal[2] = 0.0
    for k in range(lo, hi):
        i = slot[k]
        qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                             particle_predicted[i, 2])
        d, nx, ny, nz = distance(pan, qx, qy, qz)
        pen = radius - d
        if pen <= 0.0:
            continue
        total += pen
        normal[0] += pen * nx
        normal[1] += pen * ny
        normal[2] += pen * nz
        wx, wy, wz = _to_world(pose, qx + pen * nx, qy + pen * ny, qz + pen * nz)
        particle_predicted[i, 0] = wx
        particle_predicted[i, 1] = wy
        particle_predicted[i, 2] = wz
        particle_contact[i] = 1
    return total / (hi - lo)


@njit(cache=True)
def _body_friction(b, lo, hi, slot, pose, bodies, particle_pan_start, particle_predicted):
    """Coulomb friction of the pan on body b as one piece, once a sub-step, at its end
    (Macklin et al. 2014 eq. 24 for the body's centre): its displacement along the surface
    over the sub-step (pan frame) is removed while within mu_s times its pan contact's
    whole push this sub-step (``body_pan_push``), else cut by mu_k times it, along the
    pushes' mean direction. Tested once, on the whole sub-step's push and slip, it is
    Coulomb's block exactly (tested each pass on what the passes have left, a body's slip,
    cut a little each pass while its push is shared among its spheres, fell under the static
    cone and stuck at 25 deg). Acting on the centre it turns nothing: a body slides, none
    rolls (as a grain's sphere, whose friction also acts at its centre)."""
    push = bodies.body_pan_push[b]
    nx, ny, nz = bodies.body_pan_normal[b, 0], bodies.body_pan_normal[b, 1], bodies.body_pan_normal[b, 2]
    nl = math.sqrt(nx * nx + ny * ny + nz * nz)
    if push <= 0.0 or nl <= 0.0:
        return
    nx /= nl
    ny /= nl
    nz /= nl
    n = hi - lo
    rx = ry = rz = 0.0
    for k in range(lo, hi):
        i = slot[k]
        qx, qy, qz = _to_pan(pose, particle_predicted[i, 0], particle_predicted[i, 1],
                             particle_predicted[i, 2])
        rx += qx - particle_pan_start[i, 0]
        ry += qy - particle_pan_start[i, 1]
        rz += qz - particle_pan_start[i, 2]
    rx /= n
    ry /= n
    rz /= n
    rn = rx * nx + ry * ny + rz * nz
    tx = rx - rn * nx
    ty = ry - rn * ny
    tz = rz - rn * nz
    tl = math.sqrt(tx * tx + ty * ty + tz * tz)
    if tl <= 0.0:
        return
    f = 1.0
    if tl > bodies.body_pan_mu[b, 0] * push:
        f = min(bodies.body_pan_mu[b, 1] * push / tl, 1.0)
    wx = f * (pose[0] * tx + pose[1] * ty + pose[2] * tz)
    wy = f * (pose[3] * tx + pose[4] * ty + pose[5] * tz)
    wz = f * (pose[6] * tx + pose[7] * ty + pose[8] * tz)
    for k in range(lo, hi):
        i = slot[k]
        particle_predicted[i, 0] -= wx
        particle_predicted[i, 1] -= wy
        particle_predicted[i, 2] -= wz


@njit(cache=True)
def body_pass(finish, predict, h, gravity, speed_limit, radius, counter_height, pan, pose,
              next_pose, bodies, grain_state, particle_active, particle_position,
              particle_velocity, particle_predicted, particle_pan_start, particle_contact,
              particle_pan_ref, neighbour_start, neighbour_count, contact_load, contact_push,
              pan_load, pan_push, pan_anchor):
    """Per body in play, after a pass of the contacts (:func:`contact_pass`) has moved its
    spheres as it moves the grains': back to its rigid shape (shape matching, each sphere
    moved less than the way to the metal's mid-surface: :func:`chahan.grains.rigid.
    shape_match`), then its spheres out of the pan (:func:`_body_pan_normal`). With ``finish`` (the sub-step's last pass): rigid
    again, moved as one piece out of the metal (:func:`_out_of_metal`), the pan's friction on
    it (:func:`_body_friction`) and out of the metal again (friction moves it along a surface
    that may curve), put on the counter
    and landed if a sphere reaches it (it stays, as a grain does), velocities from
    positions; with ``predict`` the next sub-step begun (:func:`_predict_body`). Serial: a
    few dozen bodies cost less than starting the threads. Returns the bodies found not
    finite (left where they were, at rest)."""
    m, m0, m1, mo = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    c0, c1, co = np.empty(3), np.empty(3), np.empty(3)
    normal = np.empty(3)
    # a sphere moved less than r + t/2 by the fit cannot cross the metal's mid-surface, so the
    # pan contact that follows pushes it back out on the side it came from (a quarter of that
    # bent bodies falling onto rice: fits of up to 0.6 mm)
    cap = 0.9 * (pan[4] + radius)
    slot = bodies.body_slot
    bad = 0
    for b in range(bodies.body_count):
        if bodies.body_state[b] != MOVING:
            continue
        lo = bodies.body_start[b]
        hi = bodies.body_start[b + 1]
        shape_match(lo, hi, slot, bodies.body_rest, bodies.body_quat[b], m, cap,
                    particle_predicted)
        bodies.body_pan_push[b] += _body_pan_normal(lo, hi, slot, pan, radius, pose,
                                                    particle_predicted, particle_contact, normal)
        for d in range(3):
            bodies.body_pan_normal[b, d] += normal[d]
        if not finish:
            continue
        shape_match(lo, hi, slot, bodies.body_rest, bodies.body_quat[b], m, cap,
                    particle_predicted)
        bodies.body_pan_push[b] += _out_of_metal(lo, hi, slot, pan, radius, pose,
                                                 particle_predicted, normal)
        for d in range(3):
            bodies.body_pan_normal[b, d] += normal[d]
        _body_friction(b, lo, hi, slot, pose, bodies, particle_pan_start, particle_predicted)
        _out_of_metal(lo, hi, slot, pan, radius, pose, particle_predicted, normal)
        finite = True
        low = np.inf
        for k in range(lo, hi):
            i = slot[k]
            for d in range(3):
                if not math.isfinite(particle_predicted[i, d]):
                    finite = False
            low = min(low, particle_predicted[i, 1] - radius)
        if not finite:
            bad += 1
            for k in range(lo, hi):
                i = slot[k]
                for d in range(3):
                    particle_predicted[i, d] = particle_position[i, d]
                    particle_velocity[i, d] = 0.0
            low = np.inf
            for k in range(lo, hi):
                low = min(low, particle_position[slot[k], 1] - radius)
        landed = low <= counter_height
        for k in range(lo, hi):
            i = slot[k]
            if landed:
                particle_predicted[i, 1] += counter_height - low
                for d in range(3):
                    particle_velocity[i, d] = 0.0
            elif finite:
                for d in range(3):
                    particle_velocity[i, d] = (particle_predicted[i, d] - particle_position[i, d]) / h
            for d in range(3):
                particle_position[i, d] = particle_predicted[i, d]
        if landed:
            bodies.body_state[b] = LANDED
            for k in range(lo, hi):
                i = slot[k]
                particle_active[i] = 0
                grain_state[i // 2] = LANDED
        elif predict:
            _predict_body(b, h, gravity, speed_limit, radius, pan, pose, next_pose, bodies,
                          particle_position, particle_velocity, particle_predicted,
                          particle_pan_start, particle_pan_ref, neighbour_start, neighbour_count,
                          contact_load, contact_push, pan_load, pan_push, m, m0, m1, mo, c0, c1, co)
    return bad
