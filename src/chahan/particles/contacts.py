"""Contacts of the particle engine: the pair force, the contact history, and the one loop
over a sphere's partner candidates (SPEC §3; thesis §2.2.5, eqs. 29-39; Cundall & Strack 1979).

:func:`contact_stage` is a ``prange`` over chunks of bodies in which each body particle
gathers its own force from all its partners (a body-body pair is evaluated once from each
side), so threads never write to the same particle, and in the same order whatever the
thread count: results are bitwise identical for any thread count. A contact partner is
encoded as ``p >= 0`` for body particle ``p`` and ``-(s + 1)`` for static particle ``s``.

A sphere's candidates: its Verlet lists when the step keeps them
(:func:`~chahan.particles.grids.build_neighbour_lists`, row ``body_grid.rank[p]``, the
particle's grid position); else, for a body of ``BOX_MIN_SPHERES`` spheres or more, the
items of each grid inside the box around all its spheres grown by 2r, gathered once for the
body into its chunk's scratch rows; else the 27 cells around it in each grid (cells >= 2r
plus whatever the items moved since the grid was built; 8 cells of a coarse grid, cells of
twice that). Friction per pair: body-body contacts take the smaller mu_s and the smaller mu_k
of the two bodies, body-static contacts the smaller of the body's and the world's; min is
symmetric, so both sides of a pair agree.

The per-candidate work is inlined (``inline="always"``), not called: a call that passes
numba arrays pays for their reference counts, and so does each read of an array out of a
tuple inside a ``prange``. So the inlined helpers take the arrays one by one (up to 23 of
them: the price of not paying a reference count per candidate) and flat tuples of scalars,
never tuples of tuples (numba's parfor array analysis trips on those).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .grids import _box_items, _candidates, _near_items, _search_start

# A rigid body of this many spheres or more gathers its partner candidates once, from the
# box around all its spheres, and each sphere tests only those; fewer, and each sphere
# searches the cells around it (on the bench scenario, boxes from 3 spheres are as fast as
# from 2 and much faster than none; a lump of 2 gains nothing).
BOX_MIN_SPHERES = 3
# candidates a body's box holds, per grid (more: its spheres search their cells), + 1 spare
BOX_CAPACITY = 257

# A contact's flags in the history (hist_sliding): sliding (35)-(37), and a latched impact
# (see _pair_force)
SLIDING = 1
IMPACT = 2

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


@njit(cache=True, inline="always")
def _shear_force(spring, normal, wt, fn, was_sliding, mu_s, mu_k, k_s, eta, dt):
    """The tangential force of a contact (32)-(37): its shear spring from the history
    (``spring`` [m], zeros for a new contact) projected on the tangent plane (``normal``)
    and advanced by the tangential contact-point velocity ``wt`` [m/s] over dt, its restoring
    force plus damping, capped by Coulomb against the normal spring force ``fn`` [N].
    Returns (F_t (3), the new spring (3), sliding)."""
    sx, sy, sz = spring
    nrx, nry, nrz = normal
    wtx, wty, wtz = wt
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
    return ftx, fty, ftz, sx, sy, sz, sliding


@njit(cache=True, fastmath=_CONTRACT)
def _pair_force(offset, d2, vi, wi, vj, wj, spring, was_sliding, moment, mu_s, mu_k,
                constants, impact):
    """Force on particle i from partner j at x_j - x_i = ``offset`` (3-tuple) [m],
    d2 = |x_j - x_i|^2 <= (2r)^2, eqs. (29)-(39), plus the rolling resistance when
    ``mu_r > 0`` (see below). vi, wi, vj, wj: the two particles' velocities [m/s] and
    angular velocities [rad/s] (3-tuples); ``spring``, ``was_sliding`` and ``moment``: the
    pair's shear spring [m], sliding flag and rolling moment [N m] from last step's history
    (zeros for a new contact); constants: (radius, k_n, k_s, eta, mu_r, k_r, dt, (2r)^2,
    impact_speed, k_impact); ``impact``: 1 if the contact is a latched impact (below), 0 if not,
    -1 for a new contact.

    Impacts (issue 21 point 7; ours): a contact that begins closing faster than
    ``impact_speed`` [m/s] (w.n at its first sub-step, having arrived in it: delta <= w.n dt) is
    an impact, and its normal spring is k_n + k_impact for as long as it keeps closing; from the
    sub-step it stops closing (w.n <= 0, its deepest) on, it is the soft k_n again. So a fast
    body is stopped by the stiff spring and the energy that spring stored is lost at the turn (a
    plastic landing: rice does not bounce), while a contact that starts slowly, as every resting
    and rolling one does, is the soft spring k_n delta throughout, to the bit (k_impact = 0: off).
    The spring's force is the |F_n| that caps friction (35) and the rolling moment.

    Returns (F (3), lever x F + rolling moment (3), new shear spring (3), sliding,
    new rolling moment (3), impact).
    Every operation is odd under exchanging i and j, so the two evaluations of a
    body-body pair give exactly opposite forces, shear springs and rolling moments:
    Newton's third law holds bitwise.

    Rolling resistance: the elastic-plastic spring of Ai, Chen, Rotter & Ooi 2011
    (their model C, after Iwashita & Oda 1998) without its optional dashpot (the
    tangential dashpot already damps rocking, which moves the contact point). A
    moment M_r kept per contact is turned with the tangent plane, wound by the
    rolling part of the relative rotation, M_r -= k_r (omega_i - omega_j)_t dt, and
    capped at mu_r R_r |F_n|, with R_r = r/2 (equal spheres) and
    k_r = 2.25 k_n mu_r^2 R_r^2.
    """
    radius, k_n, k_s, eta, mu_r, k_r, dt, _, impact_speed, k_impact = constants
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
    # normal spring (30) plus the normal part of the damping (38); not clipped at 0; stiffer by
    # k_impact while an impact closes (wn is the same to the bit from both sides of a pair)
    fn = k_n * delta
    if impact < 0:
        impact = 1 if k_impact > 0.0 and wn > impact_speed and delta <= wn * dt else 0
    elif impact > 0 and wn <= 0.0:
        impact = 0
    if impact > 0:
        fn += k_impact * delta
    Fx = -(fn + eta * wn) * nrx
    Fy = -(fn + eta * wn) * nry
    Fz = -(fn + eta * wn) * nrz
    ftx, fty, ftz, sx, sy, sz, sliding = _shear_force((sx, sy, sz), (nrx, nry, nrz),
                                                      (wtx, wty, wtz), fn, was_sliding, mu_s,
                                                      mu_k, k_s, eta, dt)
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
    return (Fx, Fy, Fz, tx, ty, tz, sx, sy, sz, sliding, mx, my, mz, impact)


@njit(cache=True, inline="always")
def _sum6(a, b):
    """The first six components of ``b`` added to the 6-tuple ``a`` (force, torque)."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@njit(cache=True, inline="always")
def _contact(slot, offset, d2, vi, wi, vj, wj, mu_s, mu_k, constants, hist_partner, hist_shear,
             hist_sliding, hist_roll):
    """One contact of the body particle at grid position ``a`` with partner ``q``, ``slot`` =
    (a, row, cur, old_count, new_count, q): last step's shear spring and rolling moment from
    its history row ``row`` of buffer ``cur`` (``old_count`` contacts; zero for a new
    contact), the force of :func:`_pair_force`, and the new history in slot ``new_count`` of
    row ``a`` of buffer ``1 - cur`` if there is room. Returns (F (3), torque (3), whether it
    was written)."""
    a, row, cur, old_count, new_count, q = slot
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
    impact = -1  # a new contact
    if h < old_count:
        sx = hist_shear[cur, row, h, 0]
        sy = hist_shear[cur, row, h, 1]
        sz = hist_shear[cur, row, h, 2]
        flags = hist_sliding[cur, row, h]
        was_sliding = (flags & SLIDING) != 0
        impact = 1 if (flags & IMPACT) != 0 else 0
        if mu_r > 0.0:
            mx = hist_roll[cur, row, h, 0]
            my = hist_roll[cur, row, h, 1]
            mz = hist_roll[cur, row, h, 2]
    r = _pair_force(offset, d2, vi, wi, vj, wj, (sx, sy, sz), was_sliding, (mx, my, mz),
                    mu_s, mu_k, constants, impact)
    written = new_count < hist_partner.shape[2]
    if written:
        nxt = 1 - cur
        hist_partner[nxt, a, new_count] = q
        hist_shear[nxt, a, new_count, 0] = r[6]
        hist_shear[nxt, a, new_count, 1] = r[7]
        hist_shear[nxt, a, new_count, 2] = r[8]
        hist_sliding[nxt, a, new_count] = (SLIDING if r[9] else 0) | (IMPACT if r[13] else 0)
        if mu_r > 0.0:
            hist_roll[nxt, a, new_count, 0] = r[10]
            hist_roll[nxt, a, new_count, 1] = r[11]
            hist_roll[nxt, a, new_count, 2] = r[12]
    return r[0], r[1], r[2], r[3], r[4], r[5], written


@njit(cache=True, inline="always")
def _partner(static, j, me, ft, n, sorted_body, position, velocity, spin, source, body_mu_s,
             body_mu_k, hist_partner, hist_shear, hist_sliding, hist_roll, constants):
    """The item at grid position ``j`` of a grid (the statics' if ``static``, else the body
    particles'; its ``sorted_body``, ``sorted_position``, ``sorted_velocity``,
    ``sorted_angular_velocity`` and ``source``) as a candidate partner of the body particle
    ``me`` = (grid position a, body b, history row, its old contact count, history buffer
    cur, x, y, z [m], v (3) [m/s], omega (3) [rad/s], mu_s, mu_k): if it touches (within 2r;
    a body particle of another body), its contact (:func:`_contact`) added into the force and
    torque ``ft`` with history slot ``n``. Friction: the sphere's (``me``) and, for a body
    partner, the smaller of that and its body's (``body_mu_s``, ``body_mu_k``). Returns (ft,
    n, touched 0/1, 1 if no history slot was left else 0). Arrays, not the state's tuples:
    inside a ``prange`` each read of a tuple's array pays a reference count."""
    a, b, row, old_count, cur, xi, yi, zi, vix, viy, viz, wix, wiy, wiz, mu_s, mu_k = me
    other = -1
    if not static:
        other = sorted_body[j]
        if other == b:
            return ft, n, 0, 0  # a sphere of its own rigid body
    dx = position[j, 0] - xi
    dy = position[j, 1] - yi
    dz = position[j, 2] - zi
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > constants[7] or d2 == 0.0:
        return ft, n, 0, 0  # apart (d > 2r), or coincident: no normal
    vj = (velocity[j, 0], velocity[j, 1], velocity[j, 2])
    if static:
        q = -(source[j] + 1)
        wj = (0.0, 0.0, 0.0)
    else:
        q = source[j]
        wj = (spin[j, 0], spin[j, 1], spin[j, 2])
        mu_s = min(mu_s, body_mu_s[other])
        mu_k = min(mu_k, body_mu_k[other])
    r = _contact((a, row, cur, old_count, n, q), (dx, dy, dz), d2, (vix, viy, viz),
                 (wix, wiy, wiz), vj, wj, mu_s, mu_k, constants, hist_partner, hist_shear,
                 hist_sliding, hist_roll)
    ft = _sum6(ft, r)
    if r[6]:
        return ft, n + 1, 1, 0
    return ft, n, 1, 1


@njit(cache=True, inline="always")
def _sphere_partners(static, me, ft, n, sorted_body, position, velocity, spin, source,
                     cell_start, shape, origin, way, partner_list, candidates, near, body_mu_s,
                     body_mu_k, hist_partner, hist_shear, hist_sliding, hist_roll, constants):
    """Every contact of the body particle ``me`` (see :func:`_partner`) with the items of a
    grid (its arrays as :func:`_partner` takes them, and ``cell_start``, ``shape``,
    ``origin``), added into ``ft`` from history slot ``n``. ``way`` = (inv_cell, coarse,
    listed, box) says where the candidates are: its Verlet list (row a of ``partner_list``,
    ``listed`` of them; -1: none, or it overflowed); else the ``box`` (-1: none)
    ``candidates`` its body gathered (:func:`_box_items`; into ``near``: those near this
    sphere, :func:`_near_items`); else the cells around it (8 of a ``coarse`` grid, else
    27). Each source has its own loop: a choice made per candidate would cost the grid's
    loop. Returns (ft (6), n, contacts, without a slot), flat: a nested tuple unpacked here
    trips numba's parfor array analysis."""
    inv_cell, coarse, listed, box = way
    a = me[0]
    hits = 0
    missed = 0
    if listed >= 0:
        for t in range(listed):
            ft, n, hit, miss = _partner(static, partner_list[a, t], me, ft, n, sorted_body,
                                        position, velocity, spin, source, body_mu_s, body_mu_k,
                                        hist_partner, hist_shear, hist_sliding, hist_roll,
                                        constants)
            hits += hit
            missed += miss
    elif box >= 0:
        kept = _near_items(candidates, box, position, me[5], me[6], me[7], constants[7], near)
        for t in range(kept):
            ft, n, hit, miss = _partner(static, near[t], me, ft, n, sorted_body, position,
                                        velocity, spin, source, body_mu_s, body_mu_k,
                                        hist_partner, hist_shear, hist_sliding, hist_roll,
                                        constants)
            hits += hit
            missed += miss
    else:
        cx, cy, cz, nseg, rows = _search_start(coarse, me[5], me[6], me[7], origin, inv_cell,
                                               shape)
        for ddz in range(rows):
            for ddy in range(rows):
                for seg in range(nseg):
                    lo, hi = _candidates(coarse, cell_start, shape, cx, cy, cz, ddz, ddy, seg,
                                         nseg)
                    for t in range(lo, hi):
                        ft, n, hit, miss = _partner(static, t, me, ft, n, sorted_body,
                                                    position, velocity, spin, source,
                                                    body_mu_s, body_mu_k, hist_partner,
                                                    hist_shear, hist_sliding, hist_roll,
                                                    constants)
                        hits += hit
                        missed += miss
    return ft[0], ft[1], ft[2], ft[3], ft[4], ft[5], n, hits, missed


@njit(cache=True, inline="always")
def _box_span(p0, p1, particle_position, reach):
    """The box around spheres p0..p1-1 grown by ``reach`` [m]: (lo (3), hi (3))."""
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    for p in range(p0, p1):
        lo0 = min(lo0, particle_position[p, 0])
        hi0 = max(hi0, particle_position[p, 0])
        lo1 = min(lo1, particle_position[p, 1])
        hi1 = max(hi1, particle_position[p, 1])
        lo2 = min(lo2, particle_position[p, 2])
        hi2 = max(hi2, particle_position[p, 2])
    return (lo0 - reach, lo1 - reach, lo2 - reach, hi0 + reach, hi1 + reach, hi2 + reach)


@njit(cache=True, inline="always")
def _sphere_start(p, b, cur, rank, hist_row, hist_count, particle_position, particle_velocity,
                  body_spin, mu_s, mu_k):
    """The body particle ``p`` of body ``b`` as :func:`_partner` takes it (``me``), with
    friction ``mu_s``, ``mu_k``."""
    a = rank[p]
    row = hist_row[cur, p]
    old_count = hist_count[cur, row] if row >= 0 else 0
    return (a, b, row, old_count, cur, particle_position[p, 0], particle_position[p, 1],
            particle_position[p, 2], particle_velocity[p, 0], particle_velocity[p, 1],
            particle_velocity[p, 2], body_spin[b, 0], body_spin[b, 1], body_spin[b, 2], mu_s,
            mu_k)


@njit(cache=True, inline="always")
def _sphere_store(p, a, nxt, n, f0, f1, f2, f3, f4, f5, hist_count, hist_row, force, torque):
    """Body particle ``p`` (grid position ``a``) done: its history count ``n`` and row into
    buffer ``nxt``, its force (f0, f1, f2) and torque (f3, f4, f5)."""
    hist_count[nxt, a] = n
    hist_row[nxt, p] = a
    force[p, 0] = f0
    force[p, 1] = f1
    force[p, 2] = f2
    torque[p, 0] = f3
    torque[p, 1] = f4
    torque[p, 2] = f5


@njit(cache=True, parallel=True, fastmath=_CONTRACT)
def contact_stage(cur, coarse, use_lists, box_min, params, bodies, particles, body_grid,
                  static_grid, buffers, history):
    """Contact force and torque on every body particle (into ``particles.force`` and
    ``.torque``), ``prange`` over chunks of bodies: its body partners, then the statics, each
    sphere's candidates from its Verlet lists (``use_lists``), else from its body's box (bodies
    of ``box_min`` spheres or more; the step's ``BOX_MIN_SPHERES``), else from the cells
    around it (8 of a ``coarse`` grid, else 27; the statics' grid is coarse whenever there
    are no lists). History is read from buffer ``cur`` and written to ``1 - cur``. Returns
    (body-body contacts, body-static contacts, contacts that found no free history slot,
    bodies whose box overflowed). The module's docstring says why it is built this way.
    """
    radius = params.radius
    reach = 2.0 * radius
    constants = (radius, params.k_n, params.k_s, params.eta, params.mu_r, params.k_r,
                 params.dt, reach * reach, params.impact_speed, params.k_impact)
    # how far past a box the statics' cells are visited: they moved since their (coarse)
    # grid was built by at most its cell's half less the reach (see step_kernel)
    static_margin = max(0.0, 0.5 * static_grid.size[0] - reach)
    body_inv_cell = 1.0 / body_grid.size[0]
    static_inv_cell = 1.0 / static_grid.size[0]
    # Every array the loop uses is unpacked from its tuple here: inside the prange each read
    # of a tuple's array pays a reference count (and a namedtuple's getattr of an array the
    # loop writes loses the writes to parfor's alias analysis; see structs).
    _, particle_start, _, _, body_mu_s, body_mu_k, _, _, _, _, _, body_spin = bodies
    _, particle_body, _, particle_position, particle_velocity, force, torque = particles
    _, _, b_cells, b_shape, b_origin, _, source, b_position, b_velocity, rank, sorted_body, \
        b_spin = body_grid
    _, _, s_cells, s_shape, s_origin, _, s_source, s_position, s_velocity, _, _, _ = static_grid
    body_list, body_list_count, static_list, static_list_count, _, box_buffer = buffers
    hist_count, hist_row, hist_partner, hist_shear, hist_sliding, hist_roll = history
    world_mu_s, world_mu_k = params.mu_s, params.mu_k
    kb = body_list.shape[1]
    ks = static_list.shape[1]
    nxt = 1 - cur
    particle_count = particle_start[bodies.count]
    chunks = max(1, min(box_buffer.shape[0], bodies.count))
    bb = bs = ov = box_over = 0
    for c in prange(chunks):
        # rows 0 and 1: a body's candidates in each grid; 2 and 3: a sphere's among them
        buf, sbuf, near, snear = box_buffer[c, 0], box_buffer[c, 1], box_buffer[c, 2], \
            box_buffer[c, 3]
        # the bodies whose first sphere lies in this chunk's share of the grid, in grid
        # order: neighbours in turn, whose candidates are in cache (and a particle's sum does
        # not depend on which chunk or thread computes it)
        for first in range((c * particle_count) // chunks, ((c + 1) * particle_count) // chunks):
            b = particle_body[source[first]]
            p0, p1 = particle_start[b], particle_start[b + 1]
            if source[first] != p0:
                continue  # not its first sphere
            nbox = nsbox = -1  # the body's candidates in each grid (-1: its spheres search cells)
            if not use_lists and p1 - p0 >= box_min:
                lo0, lo1, lo2, hi0, hi1, hi2 = _box_span(p0, p1, particle_position, reach)
                lo, hi = (lo0, lo1, lo2), (hi0, hi1, hi2)
                nbox = _box_items(lo, hi, 0.0, b_position, sorted_body, b_cells, b_shape,
                                  b_origin, body_inv_cell, True, b, buf)
                nsbox = _box_items(lo, hi, static_margin, s_position, sorted_body, s_cells,
                                   s_shape, s_origin, static_inv_cell, False, b, sbuf)
                if nbox >= buf.shape[0] or nsbox >= sbuf.shape[0]:
                    nbox = nsbox = -1
                    box_over += 1
            mu_s, mu_k = body_mu_s[b], body_mu_k[b]
            for p in range(p0, p1):
                me = _sphere_start(p, b, cur, rank, hist_row, hist_count, particle_position,
                                   particle_velocity, body_spin, mu_s, mu_k)
                a = me[0]
                listed = body_list_count[a] if use_lists and body_list_count[a] <= kb else -1
                f0, f1, f2, f3, f4, f5, n, hb, miss_b = _sphere_partners(
                    False, me, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0, sorted_body, b_position,
                    b_velocity, b_spin, source, b_cells, b_shape, b_origin,
                    (body_inv_cell, coarse, listed, nbox), body_list, buf, near, body_mu_s,
                    body_mu_k, hist_partner, hist_shear, hist_sliding, hist_roll, constants)
                # the statics with the smaller of the body's and the world's friction
                me = me[:14] + (min(mu_s, world_mu_s), min(mu_k, world_mu_k))
                listed = static_list_count[a] if use_lists and static_list_count[a] <= ks \
                    else -1
                f0, f1, f2, f3, f4, f5, n, hs, miss_s = _sphere_partners(
                    True, me, (f0, f1, f2, f3, f4, f5), n, sorted_body, s_position,
                    s_velocity, b_spin, s_source, s_cells, s_shape, s_origin,
                    (static_inv_cell, not use_lists, listed, nsbox), static_list, sbuf, snear,
                    body_mu_s, body_mu_k, hist_partner, hist_shear, hist_sliding, hist_roll,
                    constants)
                bb += hb
                bs += hs
                ov += miss_b + miss_s
                _sphere_store(p, a, nxt, n, f0, f1, f2, f3, f4, f5, hist_count, hist_row,
                              force, torque)
    return bb, bs, ov, box_over
