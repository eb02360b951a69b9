"""Contacts of the particle engine: the pair force, the contact history, and the one loop
over a sphere's partner candidates (SPEC §3; thesis §2.2.5, eqs. 29-39; Cundall & Strack 1979).

:func:`contact_stage` is a ``prange`` over chunks of bodies in which each body particle
gathers its own force from all its partners, in the same order whatever the thread count:
results are bitwise identical for any thread count. A contact partner is encoded as
``p >= 0`` for body particle ``p`` and ``-(s + 1)`` for static particle ``s``.

The per-candidate work is inlined (``inline="always"``), not called: a call that passes
numba arrays pays for their reference counts. Inlined functions take flat tuples of scalars
and the state's namedtuples (:mod:`~chahan.particles.structs`), never tuples of tuples
(numba's parfor array analysis trips on those).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .grids import _box_items, _candidates, _near_items, _search_start
from .structs import HISTORY_COUNT, HISTORY_PARTNER, HISTORY_ROLL, HISTORY_ROW, HISTORY_SHEAR, \
    HISTORY_SLIDING, PARTICLE_FORCE, PARTICLE_TORQUE

# A rigid body of this many spheres or more gathers its partner candidates once, from the
# box around all its spheres, and each sphere tests only those; fewer, and each sphere
# searches the cells around it (on the bench scenario, boxes from 3 spheres are as fast as
# from 2 and much faster than none; a lump of 2 gains nothing).
BOX_MIN_SPHERES = 3
# candidates a body's box holds, per grid (more: its spheres search their cells), + 1 spare
BOX_CAPACITY = 257

# Contact arithmetic may fuse a multiply and an add (a few per cent faster) but never
# reorders: each fused operation is as odd under exchanging i and j as the pair it
# replaces, so Newton's third law still holds bitwise (see _pair_force).
_CONTRACT = {"contract"}


@njit(cache=True, inline="always")
def _rolling_moment(mx, my, mz, nrx, nry, nrz, ox, oy, oz, m_cap, k_r, dt):
    """A contact's rolling moment M_r [N m] turned with the tangent plane (normal n), wound by
    the rolling part of the relative rotation omega_i - omega_j = (ox, oy, oz) [rad/s],
    M_r -= k_r (omega_i - omega_j)_t dt, and capped at ``m_cap`` (see :func:`_pair_force`)."""
    mn = mx * nrx + my * nry + mz * nrz
    on = ox * nrx + oy * nry + oz * nrz
    mx = mx - mn * nrx - k_r * (ox - on * nrx) * dt
    my = my - mn * nry - k_r * (oy - on * nry) * dt
    mz = mz - mn * nrz - k_r * (oz - on * nrz) * dt
    m = math.sqrt(mx * mx + my * my + mz * mz)
    if m > m_cap:
        scale = m_cap / m
        mx *= scale
        my *= scale
        mz *= scale
    return mx, my, mz


@njit(cache=True, fastmath=_CONTRACT)
def _pair_force(offset, d2, vi, wi, vj, wj, spring, was_sliding, moment, mu_s, mu_k,
                constants):
    """Force on particle i from partner j at x_j - x_i = ``offset`` (3-tuple) [m],
    d2 = |x_j - x_i|^2 <= (2r)^2, eqs. (29)-(39), plus the rolling resistance when
    ``mu_r > 0`` (see below). vi, wi, vj, wj: the two particles' velocities [m/s] and
    angular velocities [rad/s] (3-tuples); ``spring``, ``was_sliding`` and ``moment``: the
    pair's shear spring [m], sliding flag and rolling moment [N m] from last step's history
    (zeros for a new contact); constants: (radius, k_n, k_s, eta, mu_r, k_r, dt, (2r)^2).

    Returns (F (3), lever x F + rolling moment (3), new shear spring (3), sliding,
    new rolling moment (3)).
    Every operation is odd under exchanging i and j, so the two evaluations of a
    body-body pair give exactly opposite forces, shear springs and rolling moments:
    Newton's third law holds bitwise.

    Rolling resistance: the elastic-plastic spring of Ai, Chen, Rotter & Ooi 2011
    (their model C, after Iwashita & Oda 1998) without its optional dashpot (the
    tangential dashpot already damps rocking, which moves the contact point). A
    moment M_r kept per contact is turned with the tangent plane, wound by the
    rolling part of the relative rotation, M_r -= k_r (omega_i - omega_j)_t dt, and
    capped at mu_r R_r k_n delta, with R_r = r/2 (equal spheres) and
    k_r = 2.25 k_n mu_r^2 R_r^2.
    """
    radius, k_n, k_s, eta, mu_r, k_r, dt, _ = constants
    dx, dy, dz = offset
    vix, viy, viz = vi
    wix, wiy, wiz = wi
    vjx, vjy, vjz = vj
    wjx, wjy, wjz = wj
    sx, sy, sz = spring
    mx, my, mz = moment
    diam = 2.0 * radius
    d = math.sqrt(d2)
    # n_ij = (x_j - x_i)/|x_j - x_i| (30); overlap delta = 2r - d
    inv_d = 1.0 / d  # one division, not three; x -> -x still flips n exactly
    nrx = dx * inv_d
    nry = dy * inv_d
    nrz = dz * inv_d
    delta = diam - d
    # contact point midway: lever arms +-(x_j - x_i)/2
    lx = 0.5 * dx
    ly = 0.5 * dy
    lz = 0.5 * dz
    # contact-point velocities u_i, u_j (38); w = u_i - u_j
    rwx = (vix + (wiy * lz - wiz * ly)) - (vjx + (wjy * (-lz) - wjz * (-ly)))
    rwy = (viy + (wiz * lx - wix * lz)) - (vjy + (wjz * (-lx) - wjx * (-lz)))
    rwz = (viz + (wix * ly - wiy * lx)) - (vjz + (wjx * (-ly) - wjy * (-lx)))
    wn = rwx * nrx + rwy * nry + rwz * nrz
    wtx = rwx - wn * nrx
    wty = rwy - wn * nry
    wtz = rwz - wn * nrz
    # normal spring (30) plus the normal part of the damping (38); not clipped at 0
    fn = k_n * delta
    Fx = -(fn + eta * wn) * nrx
    Fy = -(fn + eta * wn) * nry
    Fz = -(fn + eta * wn) * nrz
    # (sx, sy, sz): the shear spring from the contact history (32), 0 for a new contact
    # [c_ij]_s: projected on the current tangent plane, then advanced by w_t dt
    sn = sx * nrx + sy * nry + sz * nrz
    sx = sx - sn * nrx + wtx * dt
    sy = sy - sn * nry + wty * dt
    sz = sz - sn * nrz + wtz * dt
    # trial shear force: restoring spring (33) plus the tangential damping (38)
    ftx = -k_s * sx - eta * wtx
    fty = -k_s * sy - eta * wty
    ftz = -k_s * sz - eta * wtz
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    # Coulomb (35)-(37): a sticking contact slips above mu_s |F_n|, a slipping one
    # keeps slipping while above mu_k |F_n| (else a steady slide would stick-slip)
    sliding = ft > (mu_k * fn if was_sliding else mu_s * fn)
    if sliding:
        scale = mu_k * fn / ft
        ftx *= scale
        fty *= scale
        ftz *= scale
        if k_s > 0.0:
            # cut the spring back so that spring + damping is exactly the cap
            sx = -(ftx + eta * wtx) / k_s
            sy = -(fty + eta * wty) / k_s
            sz = -(ftz + eta * wtz) / k_s
    Fx += ftx
    Fy += fty
    Fz += ftz
    tx = ly * Fz - lz * Fy
    ty = lz * Fx - lx * Fz
    tz = lx * Fy - ly * Fx
    if mu_r > 0.0:
        mx, my, mz = _rolling_moment(mx, my, mz, nrx, nry, nrz, wix - wjx, wiy - wjy,
                                     wiz - wjz, mu_r * 0.5 * radius * fn, k_r, dt)
        tx += mx
        ty += my
        tz += mz
    return (Fx, Fy, Fz, tx, ty, tz, sx, sy, sz, sliding, mx, my, mz)


@njit(cache=True, inline="always")
def _sum6(a, b):
    """The first six components of ``b`` added to the 6-tuple ``a`` (force, torque)."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@njit(cache=True, inline="always")
def _contact(a, row, cur, old_count, new_count, q, offset, d2, vi, wi, vj, wj, mu_s, mu_k,
             constants, history):
    """One contact of the body particle at grid position ``a`` with partner ``q``: last
    step's shear spring and rolling moment from its history row ``row`` of buffer ``cur``
    (``old_count`` contacts; zero for a new contact), the force of :func:`_pair_force`, and
    the new history in slot ``new_count`` of row ``a`` of buffer ``1 - cur`` if there is
    room. Returns (F (3), torque (3), whether it was written)."""
    hist_partner = history[HISTORY_PARTNER]  # written: by index (see structs)
    hist_shear = history[HISTORY_SHEAR]
    hist_sliding = history[HISTORY_SLIDING]
    hist_roll = history[HISTORY_ROLL]
    mu_r = constants[4]
    # the search walks the same partners in the same order every step, so the match is
    # nearly always at this contact's own index
    h = new_count
    if h >= old_count or hist_partner[cur, row, h] != q:
        h = 0
        while h < old_count and hist_partner[cur, row, h] != q:
            h += 1
    sx = sy = sz = 0.0
    mx = my = mz = 0.0
    was_sliding = False
    if h < old_count:
        sx = hist_shear[cur, row, h, 0]
        sy = hist_shear[cur, row, h, 1]
        sz = hist_shear[cur, row, h, 2]
        was_sliding = hist_sliding[cur, row, h] != 0
        if mu_r > 0.0:
            mx = hist_roll[cur, row, h, 0]
            my = hist_roll[cur, row, h, 1]
            mz = hist_roll[cur, row, h, 2]
    r = _pair_force(offset, d2, vi, wi, vj, wj, (sx, sy, sz), was_sliding, (mx, my, mz),
                    mu_s, mu_k, constants)
    written = new_count < hist_partner.shape[2]
    if written:
        nxt = 1 - cur
        hist_partner[nxt, a, new_count] = q
        hist_shear[nxt, a, new_count, 0] = r[6]
        hist_shear[nxt, a, new_count, 1] = r[7]
        hist_shear[nxt, a, new_count, 2] = r[8]
        hist_sliding[nxt, a, new_count] = 1 if r[9] else 0
        if mu_r > 0.0:
            hist_roll[nxt, a, new_count, 0] = r[10]
            hist_roll[nxt, a, new_count, 1] = r[11]
            hist_roll[nxt, a, new_count, 2] = r[12]
    return r[0], r[1], r[2], r[3], r[4], r[5], written


@njit(cache=True, inline="always")
def _partner(static, j, me, ft, n, grid, bodies, history, constants):
    """The item at grid position ``j`` of ``grid`` (the statics' if ``static``, else the
    body particles') as a candidate partner of the body particle ``me`` = (grid position a,
    body b, history row, its old contact count, history buffer cur, x, y, z [m], v (3)
    [m/s], omega (3) [rad/s], mu_s, mu_k): if it touches (within 2r; a body particle of
    another body), its contact (:func:`_contact`) added into the force and torque ``ft``
    with history slot ``n``. Friction: the sphere's (``me``) and, for a body partner, the
    smaller of that and its body's. Returns (ft, n, touched 0/1, 1 if no history slot was
    left else 0)."""
    a, b, row, old_count, cur, xi, yi, zi, vix, viy, viz, wix, wiy, wiz, mu_s, mu_k = me
    other = -1
    if not static:
        other = grid.sorted_body[j]
        if other == b:
            return ft, n, 0, 0  # a sphere of its own rigid body
    position = grid.sorted_position
    dx = position[j, 0] - xi
    dy = position[j, 1] - yi
    dz = position[j, 2] - zi
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > constants[7] or d2 == 0.0:
        return ft, n, 0, 0  # apart (d > 2r), or coincident: no normal
    velocity = grid.sorted_velocity
    vj = (velocity[j, 0], velocity[j, 1], velocity[j, 2])
    if static:
        q = -(grid.source[j] + 1)
        wj = (0.0, 0.0, 0.0)
    else:
        q = grid.source[j]
        spin = grid.sorted_angular_velocity
        wj = (spin[j, 0], spin[j, 1], spin[j, 2])
        mu_s = min(mu_s, bodies.mu_s[other])
        mu_k = min(mu_k, bodies.mu_k[other])
    r = _contact(a, row, cur, old_count, n, q, (dx, dy, dz), d2, (vix, viy, viz),
                 (wix, wiy, wiz), vj, wj, mu_s, mu_k, constants, history)
    ft = _sum6(ft, r)
    if r[6]:
        return ft, n + 1, 1, 0
    return ft, n, 1, 1


@njit(cache=True, inline="always")
def _sphere_partners(static, me, ft, n, grid, inv_cell, coarse, listed, partner_list, box,
                     candidates, near, bodies, history, constants):
    """Every contact of the body particle ``me`` (see :func:`_partner`) with the items of
    ``grid``, added into ``ft`` from history slot ``n``. The candidates: its Verlet list
    (row a of ``partner_list``, ``listed`` of them; -1: none, or it overflowed); else the
    ``box`` (-1: none) ``candidates`` its body gathered (:func:`_box_items`; into ``near``:
    those near this sphere, :func:`_near_items`); else the cells around it
    (8 of a ``coarse`` grid, else 27). Each source has its own loop: a choice made per
    candidate would cost the grid's loop. Returns (ft (6), n, contacts, without a slot), flat:
    a nested tuple unpacked here trips numba's parfor array analysis."""
    a = me[0]
    hits = 0
    missed = 0
    if listed >= 0:
        for t in range(listed):
            ft, n, hit, miss = _partner(static, partner_list[a, t], me, ft, n, grid, bodies,
                                        history, constants)
            hits += hit
            missed += miss
    elif box >= 0:
        kept = _near_items(candidates, box, grid.sorted_position, me[5], me[6], me[7],
                           constants[7], near)
        for t in range(kept):
            ft, n, hit, miss = _partner(static, near[t], me, ft, n, grid, bodies, history,
                                        constants)
            hits += hit
            missed += miss
    else:
        cx, cy, cz, nseg, rows = _search_start(coarse, me[5], me[6], me[7], grid.origin,
                                               inv_cell, grid.shape)
        for ddz in range(rows):
            for ddy in range(rows):
                for seg in range(nseg):
                    lo, hi = _candidates(coarse, grid.cell_start, grid.shape, cx, cy, cz, ddz,
                                         ddy, seg, nseg)
                    for t in range(lo, hi):
                        ft, n, hit, miss = _partner(static, t, me, ft, n, grid, bodies,
                                                    history, constants)
                        hits += hit
                        missed += miss
    return ft[0], ft[1], ft[2], ft[3], ft[4], ft[5], n, hits, missed


@njit(cache=True, inline="always")
def _box_gather(p0, p1, b, particle_position, reach, body_grid, static_grid, search, buf,
                sbuf):
    """The candidates of body ``b`` (spheres p0..p1-1) in each grid, gathered once from the
    box around its spheres grown by ``reach`` [m] into ``buf`` and ``sbuf``
    (:func:`_box_items`). Returns their counts, (-1, -1) with 1 if either overflowed (its
    spheres search their cells), else 0."""
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    for p in range(p0, p1):
        lo0 = min(lo0, particle_position[p, 0])
        hi0 = max(hi0, particle_position[p, 0])
        lo1 = min(lo1, particle_position[p, 1])
        hi1 = max(hi1, particle_position[p, 1])
        lo2 = min(lo2, particle_position[p, 2])
        hi2 = max(hi2, particle_position[p, 2])
    lo0 -= reach
    lo1 -= reach
    lo2 -= reach
    hi0 += reach
    hi1 += reach
    hi2 += reach
    lo = (lo0, lo1, lo2)
    hi = (hi0, hi1, hi2)
    nbox = _box_items(lo, hi, 0.0, body_grid, search[4], True, b, buf)
    nsbox = _box_items(lo, hi, search[6], static_grid, search[5], False, b, sbuf)
    if nbox >= buf.shape[0] or nsbox >= sbuf.shape[0]:
        return -1, -1, 1
    return nbox, nsbox, 0


@njit(cache=True, inline="always")
def _sphere_contacts(p, b, nbox, nsbox, box_rows, bodies, particles, body_grid, static_grid,
                     buffers, history, search, constants):
    """All contacts of body particle ``p`` of body ``b``: its body partners, then the
    statics; writes its force, torque and new history row (its grid position). ``nbox``,
    ``nsbox``: its body's box candidates in each grid (-1: none), in rows 0 and 1 of
    ``box_rows`` (4, K). Returns (body-body contacts, body-static contacts, contacts without
    a history slot)."""
    cur = search[0]
    coarse = search[1]
    use_lists = search[2]
    a = body_grid.rank[p]
    row = history.row[cur, p]
    old_count = history.count[cur, row] if row >= 0 else 0
    position = particles.position
    velocity = particles.velocity
    spin = bodies.angular_velocity
    mu_s = bodies.mu_s[b]
    mu_k = bodies.mu_k[b]
    me = (a, b, row, old_count, cur, position[p, 0], position[p, 1], position[p, 2],
          velocity[p, 0], velocity[p, 1], velocity[p, 2], spin[b, 0], spin[b, 1], spin[b, 2],
          mu_s, mu_k)
    listed = -1
    if use_lists and buffers.body_list_count[a] <= buffers.body_list.shape[1]:
        listed = buffers.body_list_count[a]
    ft = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # force and torque
    n = 0  # history slots taken
    f0, f1, f2, f3, f4, f5, n, bb, ov = _sphere_partners(
        False, me, ft, n, body_grid, search[4], coarse, listed, buffers.body_list, nbox,
        box_rows[0], box_rows[2], bodies, history, constants)
    # statics, the same ways, with the smaller of the body's and the world's friction; their
    # grid is coarse whenever there are no lists
    me = (a, b, row, old_count, cur, position[p, 0], position[p, 1], position[p, 2],
          velocity[p, 0], velocity[p, 1], velocity[p, 2], spin[b, 0], spin[b, 1], spin[b, 2],
          min(mu_s, search[8]), min(mu_k, search[9]))
    listed = -1
    if use_lists and buffers.static_list_count[a] <= buffers.static_list.shape[1]:
        listed = buffers.static_list_count[a]
    ft = (f0, f1, f2, f3, f4, f5)
    f0, f1, f2, f3, f4, f5, n, bs, ovs = _sphere_partners(
        True, me, ft, n, static_grid, search[5], not use_lists, listed, buffers.static_list,
        nsbox, box_rows[1], box_rows[3], bodies, history, constants)
    # written: by index (see structs)
    history[HISTORY_COUNT][1 - cur, a] = n
    history[HISTORY_ROW][1 - cur, p] = a
    force = particles[PARTICLE_FORCE]
    torque = particles[PARTICLE_TORQUE]
    force[p, 0] = f0
    force[p, 1] = f1
    force[p, 2] = f2
    torque[p, 0] = f3
    torque[p, 1] = f4
    torque[p, 2] = f5
    return bb, bs, ov + ovs


@njit(cache=True, parallel=True, fastmath=_CONTRACT)
def contact_stage(cur, coarse, use_lists, box_min, params, bodies, particles, body_grid,
                  static_grid, buffers, history):
    """Contact force and torque on every body particle (into ``particles.force`` and
    ``.torque``), ``prange`` over chunks of bodies.

    Each body particle gathers its own force from all its partners (a body-body pair is
    evaluated once from each side), so threads never write to the same particle: first its
    body partners, then the statics. The candidates are the particle's Verlet lists
    (``use_lists``, see :func:`~chahan.particles.grids.build_neighbour_lists`; row
    ``body_grid.rank[p]``, the particle's grid position); else, for a body of ``box_min``
    spheres or more (the step: ``BOX_MIN_SPHERES``), the items of each grid inside the box
    around all its spheres grown by 2r, gathered once for the body into its chunk's rows 0
    and 1 of ``buffers.box`` (C, 4, K) (rows 2 and 3: a sphere's partners among them); else
    the 27 cells around it in each grid (cells >= 2r plus whatever the items moved since the
    grid was built); with ``coarse``, the body particles' grid has cells of at least twice
    that, and 8 of them hold every candidate; without lists the statics' grid always has
    (see :func:`~chahan.particles.step.step_kernel`). Reads each particle's contact history
    from buffer ``cur`` and writes the new one to row ``body_grid.rank[p]`` of ``1 - cur``.
    Friction per pair: body-body contacts take the smaller mu_s and the smaller mu_k of the
    two bodies, body-static contacts the smaller of the body's and the world's; min is
    symmetric, so both sides of a pair agree. Returns (body-body contacts, body-static
    contacts, contacts that found no free history slot, bodies whose box overflowed).

    Chunk c of C (C at most the box buffer's rows) takes the bodies whose first sphere is
    in its share of the grid order; a particle's sum does not depend on which chunk or
    thread computes it.
    """
    radius = params.radius
    diam2 = 4.0 * radius * radius
    reach = 2.0 * radius
    constants = (radius, params.k_n, params.k_s, params.eta, params.mu_r, params.k_r,
                 params.dt, diam2)
    # how far past a box the statics' cells are visited: they moved since their (coarse)
    # grid was built by at most its cell's half less the reach (see step_kernel)
    static_margin = max(0.0, 0.5 * static_grid.size[0] - reach)
    search = (cur, coarse, use_lists, box_min, 1.0 / body_grid.size[0],
              1.0 / static_grid.size[0], static_margin, reach, params.mu_s, params.mu_k)
    box_buffer = buffers.box
    body_count = bodies.count
    particle_start = bodies.particle_start
    particle_body = particles.body
    source = body_grid.source
    particle_count = particle_start[body_count]
    chunks = max(1, min(box_buffer.shape[0], body_count))
    bb = 0
    bs = 0
    ov = 0
    box_over = 0
    for c in prange(chunks):
        box_rows = box_buffer[c]
        # the bodies whose first sphere lies in this chunk's share of the grid, in grid
        # order: neighbours in turn, whose candidates are in cache
        for first in range((c * particle_count) // chunks, ((c + 1) * particle_count) // chunks):
            b = particle_body[source[first]]
            p0 = particle_start[b]
            if source[first] != p0:
                continue  # not its first sphere
            p1 = particle_start[b + 1]
            nbox = -1   # the body's candidates in each grid (-1: its spheres search cells)
            nsbox = -1
            if not use_lists and p1 - p0 >= box_min:
                nbox, nsbox, over = _box_gather(p0, p1, b, particles.position, reach,
                                                body_grid, static_grid, search, box_rows[0],
                                                box_rows[1])
                box_over += over
            for p in range(p0, p1):
                hb, hs, miss = _sphere_contacts(p, b, nbox, nsbox, box_rows, bodies, particles,
                                                body_grid, static_grid, buffers, history,
                                                search, constants)
                bb += hb
                bs += hs
                ov += miss
    return bb, bs, ov, box_over
