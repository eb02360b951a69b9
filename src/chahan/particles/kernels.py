"""Numba kernels of the particle engine (SPEC §3; thesis §2.2; Cundall & Strack 1979).

Flat arrays in, outputs last; no kernel allocates. The stages are ``prange`` loops
(one thread: the serial step) in which each item's arithmetic is done by one thread,
in the same order whatever the thread count: results are bitwise identical for any
thread count.

Naming: ``particle_*`` are the body particles (P of them), ``body_*`` the rigid
bodies (slots 0..B-1), ``static_*`` the kinematic particles of infinite mass. There
are two contact grids: one of the body particles (``body_*`` grid arrays, rebuilt
every sub-step) and one of the active statics (``static_*`` grid arrays, rebuilt
once per step call at most); ``*_sorted_*`` hold their items' state in cell
order. A contact partner is encoded as ``p >= 0`` for body particle ``p`` and
``-(s + 1)`` for static particle ``s``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# ----------------------------------------------------------------------------- helpers

# Contact arithmetic may fuse a multiply and an add (a few per cent faster) but never
# reorders: each fused operation is as odd under exchanging i and j as the pair it
# replaces, so Newton's third law still holds bitwise (see _pair_force).
_CONTRACT = {"contract"}


@njit(cache=True)
def rotation_from_quaternion(s, x, y, z):
    """Rotation matrix R of the unit quaternion (s, x, y, z), row-major 9-tuple (eq. 25)."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - s * z), 2.0 * (x * z + s * y),
        2.0 * (x * y + s * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - s * x),
        2.0 * (x * z - s * y), 2.0 * (y * z + s * x), 1.0 - 2.0 * (x * x + y * y),
    )


@njit(cache=True, inline='always')
def _world_angular_velocity(b, R, body_inertia_inv, body_angular_momentum):
    """omega = R I(0)^-1 R^T L (eqs. 12, 28) of body slot ``b`` [rad/s], R its rotation."""
    Lx = body_angular_momentum[b, 0]
    Ly = body_angular_momentum[b, 1]
    Lz = body_angular_momentum[b, 2]
    # body-frame L
    bx = R[0] * Lx + R[3] * Ly + R[6] * Lz
    by = R[1] * Lx + R[4] * Ly + R[7] * Lz
    bz = R[2] * Lx + R[5] * Ly + R[8] * Lz
    Ii = body_inertia_inv[b]
    wx = Ii[0, 0] * bx + Ii[0, 1] * by + Ii[0, 2] * bz
    wy = Ii[1, 0] * bx + Ii[1, 1] * by + Ii[1, 2] * bz
    wz = Ii[2, 0] * bx + Ii[2, 1] * by + Ii[2, 2] * bz
    return (R[0] * wx + R[1] * wy + R[2] * wz,
            R[3] * wx + R[4] * wy + R[5] * wz,
            R[6] * wx + R[7] * wy + R[8] * wz)


@njit(cache=True, inline='always')
def _refresh_body(b, body_position, body_momentum, body_angular_momentum, body_orientation,
                  body_mass, body_inertia_inv, body_particle_start, particle_offset,
                  body_velocity, body_angular_velocity, particle_position, particle_velocity):
    """Derived state of body slot ``b`` from (M, P, L, q): v (11), omega (12)(28), p_t (18)."""
    M = body_mass[b]
    vx = body_momentum[b, 0] / M
    vy = body_momentum[b, 1] / M
    vz = body_momentum[b, 2] / M
    body_velocity[b, 0] = vx
    body_velocity[b, 1] = vy
    body_velocity[b, 2] = vz
    R = rotation_from_quaternion(body_orientation[b, 0], body_orientation[b, 1],
                                 body_orientation[b, 2], body_orientation[b, 3])
    wx, wy, wz = _world_angular_velocity(b, R, body_inertia_inv, body_angular_momentum)
    body_angular_velocity[b, 0] = wx
    body_angular_velocity[b, 1] = wy
    body_angular_velocity[b, 2] = wz
    X = body_position[b, 0]
    Y = body_position[b, 1]
    Z = body_position[b, 2]
    for p in range(body_particle_start[b], body_particle_start[b + 1]):
        ox = particle_offset[p, 0]
        oy = particle_offset[p, 1]
        oz = particle_offset[p, 2]
        rx = R[0] * ox + R[1] * oy + R[2] * oz
        ry = R[3] * ox + R[4] * oy + R[5] * oz
        rz = R[6] * ox + R[7] * oy + R[8] * oz
        particle_position[p, 0] = X + rx
        particle_position[p, 1] = Y + ry
        particle_position[p, 2] = Z + rz
        particle_velocity[p, 0] = vx + (wy * rz - wz * ry)
        particle_velocity[p, 1] = vy + (wz * rx - wx * rz)
        particle_velocity[p, 2] = vz + (wx * ry - wy * rx)


@njit(cache=True)
def refresh_bodies(slots, body_position, body_momentum, body_angular_momentum, body_orientation,
                   body_mass, body_inertia_inv, body_particle_start, particle_offset,
                   body_velocity, body_angular_velocity, particle_position, particle_velocity):
    """Recompute the derived state of the body slots ``slots`` (K,) after the caller set state."""
    for i in range(slots.shape[0]):
        _refresh_body(slots[i], body_position, body_momentum, body_angular_momentum,
                      body_orientation, body_mass, body_inertia_inv, body_particle_start,
                      particle_offset, body_velocity, body_angular_velocity,
                      particle_position, particle_velocity)


# ----------------------------------------------------------------------------- grid


@njit(cache=True)
def _cell_coordinate(x, origin, inv_cell, n):
    c = int(math.floor((x - origin) * inv_cell))
    if c < 0 or c >= n:
        c %= n  # Python semantics: wraps into [0, n); rare (an integer division)
    return c


@njit(cache=True)
def _wrap_neighbour(c, n):
    """(c mod n) for a neighbour cell coordinate c in [-1, n], without a division."""
    if c < 0:
        return c + n
    if c >= n:
        return c - n
    return c


@njit(cache=True, inline="always")
def _home_cell(x, y, z, origin, inv_cell, shape):
    """Cell (cx, cy, cz) of the point (x, y, z) in a grid, and how many item ranges an
    x-row of three cells around it takes: 1 (contiguous) unless it wraps (3)."""
    nx = shape[0]
    cx = _cell_coordinate(x, origin[0], inv_cell, nx)
    cy = _cell_coordinate(y, origin[1], inv_cell, shape[1])
    cz = _cell_coordinate(z, origin[2], inv_cell, shape[2])
    return cx, cy, cz, 1 if (cx >= 1 and cx <= nx - 2) else 3


@njit(cache=True, inline="always")
def _row_items(cell_start, shape, cx, cy, cz, ddz, ddy, seg, nseg):
    """Item range [lo, hi) of the x-row of cells (cx - 1 .. cx + 1, cy + ddy, cz + ddz),
    or of its cell ``seg`` when it wraps (``nseg`` 3): the 27 cells around (cx, cy, cz)
    are 9 such rows."""
    nx = shape[0]
    ny = shape[1]
    base = nx * (_wrap_neighbour(cy + ddy, ny) + ny * _wrap_neighbour(cz + ddz, shape[2]))
    if nseg == 1:
        return cell_start[base + cx - 1], cell_start[base + cx + 2]
    c = base + _wrap_neighbour(cx + seg - 1, nx)
    return cell_start[c], cell_start[c + 1]


@njit(cache=True, inline="always")
def _coarse_cell(x, y, z, origin, inv_cell, shape):
    """In a grid of cells at least twice the search radius, the lower cell (x0, y0, z0) of
    the 2 x 2 x 2 cells the search ball around (x, y, z) can reach (each axis: its own
    cell and the neighbour on the side it lies nearer), and how many item ranges an x-row
    of those two cells takes: 1 unless it wraps (2). May be -1 (wraps)."""
    nx = shape[0]
    fx = (x - origin[0]) * inv_cell
    fy = (y - origin[1]) * inv_cell
    fz = (z - origin[2]) * inv_cell
    cx = _cell_coordinate(x, origin[0], inv_cell, nx)
    cy = _cell_coordinate(y, origin[1], inv_cell, shape[1])
    cz = _cell_coordinate(z, origin[2], inv_cell, shape[2])
    x0 = cx - 1 if fx - math.floor(fx) < 0.5 else cx
    y0 = cy - 1 if fy - math.floor(fy) < 0.5 else cy
    z0 = cz - 1 if fz - math.floor(fz) < 0.5 else cz
    return x0, y0, z0, 1 if (x0 >= 0 and x0 + 1 <= nx - 1) else 2


@njit(cache=True, inline="always")
def _coarse_row(cell_start, shape, x0, y, z, seg, nseg):
    """Item range [lo, hi) of the x-row of cells (x0, x0 + 1) at (y, z) (each in -1..n:
    wrapped), or of its cell ``seg`` when it wraps (``nseg`` 2)."""
    nx = shape[0]
    ny = shape[1]
    base = nx * (_wrap_neighbour(y, ny) + ny * _wrap_neighbour(z, shape[2]))
    if nseg == 1:
        return cell_start[base + x0], cell_start[base + x0 + 2]
    c = base + _wrap_neighbour(x0 + seg, nx)
    return cell_start[c], cell_start[c + 1]


@njit(cache=True, inline="always")
def _search_start(coarse, x, y, z, origin, inv_cell, shape):
    """Where in a grid the candidates of the point (x, y, z) lie: (cx, cy, cz, nseg, rows)
    for :func:`_candidates`. The 27 cells around are 3 x 3 x-rows of three cells (rows 3,
    :func:`_home_cell`); in a coarse grid, 8 cells are 2 x 2 x-rows of two (rows 2,
    :func:`_coarse_cell`)."""
    if coarse:
        cx, cy, cz, nseg = _coarse_cell(x, y, z, origin, inv_cell, shape)
        return cx, cy, cz, nseg, 2
    cx, cy, cz, nseg = _home_cell(x, y, z, origin, inv_cell, shape)
    return cx, cy, cz, nseg, 3


@njit(cache=True, inline="always")
def _candidates(coarse, cell_start, shape, cx, cy, cz, ddz, ddy, seg, nseg):
    """Range [lo, hi) of the grid items in row (ddz, ddy), segment ``seg`` of
    :func:`_search_start`'s layout."""
    if coarse:
        return _coarse_row(cell_start, shape, cx, cy + ddy, cz + ddz, seg, nseg)
    return _row_items(cell_start, shape, cx, cy, cz, ddz - 1, ddy - 1, seg, nseg)


# A rigid body of this many spheres or more gathers its partner candidates once, from the
# box around all its spheres (:func:`_box_items`), and each sphere tests only those; fewer,
# and each sphere searches the cells around it. Measured on the bench scenario at n = 20
# with 100 ingredients (the egg, shrimp and carrot are 8, 6 and 4 spheres, a lump 2), the
# contact stage took 117 us a sub-step with boxes from 3 spheres, 118 from 2 and 171 with
# none (1 thread); the lumps alone, 28 us either way.
BOX_MIN_SPHERES = 3
# candidates a body's box holds, per grid (more: its spheres search their cells), + 1 spare
BOX_CAPACITY = 257


@njit(cache=True, inline="always")
def _axis_span(lo, hi, origin, inv_cell, n):
    """The cells c0..c1 along one axis of a grid of ``n`` cells that [lo, hi] [m] covers,
    unwrapped (they may lie outside 0..n-1; see :func:`build_grid`), every cell once if it
    covers n or more; and whether any needs wrapping."""
    c0 = int(math.floor((lo - origin) * inv_cell))
    c1 = int(math.floor((hi - origin) * inv_cell))
    if c1 - c0 + 1 >= n:
        return 0, n - 1, False
    return c0, c1, c0 < 0 or c1 >= n


@njit(cache=True, inline="always")
def _box_items(lo0, lo1, lo2, hi0, hi1, hi2, margin, position, skip_body, sorted_body,
               my_body, cell_start, shape, origin, inv_cell, buf):
    """The grid positions of the items of a grid (``position`` (n, 3) in cell order, now)
    inside the box [lo, hi] [m], in cell order, into ``buf``; with ``skip_body``, not those
    of body ``my_body`` (``sorted_body``). Cells are visited out to ``margin`` [m] past the
    box: the farthest an item has moved since the grid was built. Returns their count:
    more than ``buf.size - 1`` when they do not fit."""
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    x0, x1, xwrap = _axis_span(lo0 - margin, hi0 + margin, origin[0], inv_cell, nx)
    y0, y1, _ = _axis_span(lo1 - margin, hi1 + margin, origin[1], inv_cell, ny)
    z0, z1, _ = _axis_span(lo2 - margin, hi2 + margin, origin[2], inv_cell, nz)
    cap = buf.shape[0] - 1
    n = 0
    for cz in range(z0, z1 + 1):
        wz = cz if 0 <= cz < nz else cz % nz
        for cy in range(y0, y1 + 1):
            wy = cy if 0 <= cy < ny else cy % ny
            base = nx * (wy + ny * wz)
            # an x-row of cells is one range of items, or cell by cell where it wraps
            for seg in range(x1 - x0 + 1 if xwrap else 1):
                if xwrap:
                    c = base + (x0 + seg) % nx
                    first = cell_start[c]
                    last = cell_start[c + 1]
                else:
                    first = cell_start[base + x0]
                    last = cell_start[base + x1 + 1]
                # branch-free: a quarter or so are kept, a branch on it would mispredict
                for j in range(first, last):
                    x = position[j, 0]
                    y = position[j, 1]
                    z = position[j, 2]
                    keep = ((x >= lo0) & (x <= hi0) & (y >= lo1) & (y <= hi1) & (z >= lo2)
                            & (z <= hi2))
                    if skip_body:
                        keep &= sorted_body[j] != my_body
                    buf[min(n, cap)] = j  # (slot cap: a spare one, overwritten)
                    n += keep
            if n > cap:
                return n
    return n


@njit(cache=True, inline="always")
def _near_items(buf, n, position, xi, yi, zi, diam2, out):
    """Of the grid positions ``buf[:n]``, those whose items lie within sqrt(diam2) of
    (xi, yi, zi) (and not on it), into ``out``, in order; returns their count. Branch-free
    like :func:`_box_items`: in a box, a candidate touches often enough to mispredict."""
    m = 0
    for t in range(n):
        j = buf[t]
        dx = position[j, 0] - xi
        dy = position[j, 1] - yi
        dz = position[j, 2] - zi
        d2 = dx * dx + dy * dy + dz * dz
        out[m] = j
        m += (d2 <= diam2) & (d2 != 0.0)
    return m


@njit(cache=True)
def build_grid(count, position, active, use_mask, cell_size,
               item_key, item_source, cell_start, grid_shape, grid_origin, sorted_source):
    """Uniform grid of cell size ``cell_size`` by counting sort (§2.2.4, Fig. 8).

    Items are the rows ``i < count`` of ``position`` (N, 3) [m] (with
    ``use_mask``, only those with ``active[i]``). The box is the items' bounding
    box plus one cell of padding, so in the usual case no neighbour wraps. Its
    cell count is capped by ``cell_start.size - 1``: when the box would need
    more cells (a few particles far away: spilled rice falling), the largest axis
    is halved until it fits and cell coordinates wrap modulo the grid shape.
    Wrapping keeps detection exact: true neighbours are one cell apart before and
    after wrapping, and with >= 3 cells per axis the 27 wrapped cells are
    distinct; a far particle merely shares a cell with near ones and fails their
    distance test. So far particles cost nothing extra and break nothing.

    Outputs: ``grid_shape`` (3,) [cells], ``grid_origin`` (3,) [m],
    ``cell_start`` (cells + 1,): the items of cell c are
    ``sorted_source[cell_start[c]:cell_start[c + 1]]``, in source order.
    Returns the number of items.
    """
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    n = 0
    for i in range(count):
        if use_mask and not active[i]:
            continue
        x = position[i, 0]
        y = position[i, 1]
        z = position[i, 2]
        lo0 = min(lo0, x)
        hi0 = max(hi0, x)
        lo1 = min(lo1, y)
        hi1 = max(hi1, y)
        lo2 = min(lo2, z)
        hi2 = max(hi2, z)
        item_source[n] = i
        n += 1
    if n == 0:
        lo0 = lo1 = lo2 = hi0 = hi1 = hi2 = 0.0
    inv_cell = 1.0 / cell_size
    cell_cap = cell_start.shape[0] - 1
    # +3: one padding cell each side and the partial cell at the top
    nx = min(int((hi0 - lo0) * inv_cell) + 3, 1 << 20)
    ny = min(int((hi1 - lo1) * inv_cell) + 3, 1 << 20)
    nz = min(int((hi2 - lo2) * inv_cell) + 3, 1 << 20)
    while nx * ny * nz > cell_cap:
        if nx >= ny and nx >= nz:
            nx = max(3, nx // 2)
        elif ny >= nz:
            ny = max(3, ny // 2)
        else:
            nz = max(3, nz // 2)
    ox = lo0 - cell_size
    oy = lo1 - cell_size
    oz = lo2 - cell_size
    grid_shape[0] = nx
    grid_shape[1] = ny
    grid_shape[2] = nz
    grid_origin[0] = ox
    grid_origin[1] = oy
    grid_origin[2] = oz
    cells = nx * ny * nz
    for k in range(n):
        i = item_source[k]
        cx = _cell_coordinate(position[i, 0], ox, inv_cell, nx)
        cy = _cell_coordinate(position[i, 1], oy, inv_cell, ny)
        cz = _cell_coordinate(position[i, 2], oz, inv_cell, nz)
        item_key[k] = cx + nx * (cy + ny * cz)
    # counting sort: counts, inclusive prefix (cell ends), then a reverse scatter
    # that decrements the ends into starts and keeps source order inside a cell
    for c in range(cells + 1):
        cell_start[c] = 0
    for k in range(n):
        cell_start[item_key[k]] += 1
    acc = 0
    for c in range(cells):
        acc += cell_start[c]
        cell_start[c] = acc
    cell_start[cells] = n
    for k in range(n - 1, -1, -1):
        key = item_key[k]
        cell_start[key] -= 1
        sorted_source[cell_start[key]] = item_source[k]
    return n


@njit(cache=True)
def gather_body_items(n, sorted_source, particle_body, particle_position, particle_velocity,
                      body_angular_velocity, sorted_body, sorted_position, sorted_velocity,
                      sorted_angular_velocity, rank):
    """Copy the body particles' state into grid order, so neighbour loops read memory
    in sequence; ``rank`` (P,): each particle's grid position."""
    for j in range(n):
        p = sorted_source[j]
        rank[p] = j
        b = particle_body[p]
        sorted_body[j] = b
        for d in range(3):
            sorted_position[j, d] = particle_position[p, d]
            sorted_velocity[j, d] = particle_velocity[p, d]
            sorted_angular_velocity[j, d] = body_angular_velocity[b, d]


@njit(cache=True)
def gather_static_items(n, sorted_source, static_position, static_velocity,
                        sorted_position, sorted_velocity):
    """Copy the active statics' state into grid order."""
    for j in range(n):
        s = sorted_source[j]
        for d in range(3):
            sorted_position[j, d] = static_position[s, d]
            sorted_velocity[j, d] = static_velocity[s, d]


# ----------------------------------------------------------------------------- contacts


@njit(cache=True, fastmath=_CONTRACT)
def _pair_force(dx, dy, dz, d2, vix, viy, viz, wix, wiy, wiz, vjx, vjy, vjz, wjx, wjy, wjz,
                sx, sy, sz, was_sliding, mx, my, mz,
                radius, k_n, k_s, eta, mu_s, mu_k, mu_r, k_r, dt):
    """Force on particle i from partner j at x_j - x_i = (dx, dy, dz),
    d2 = |x_j - x_i|^2 <= (2r)^2, eqs. (29)-(39), plus the rolling resistance when
    ``mu_r > 0`` (see below). (sx, sy, sz), was_sliding and (mx, my, mz): the pair's
    shear spring, sliding flag and rolling moment from last step's history (zeros for
    a new contact). Scalars only, so numba inlines it.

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
        # turn with the tangent plane, then wind by the rolling relative rotation
        mn = mx * nrx + my * nry + mz * nrz
        ox = wix - wjx
        oy = wiy - wjy
        oz = wiz - wjz
        on = ox * nrx + oy * nry + oz * nrz
        mx = mx - mn * nrx - k_r * (ox - on * nrx) * dt
        my = my - mn * nry - k_r * (oy - on * nry) * dt
        mz = mz - mn * nrz - k_r * (oz - on * nrz) * dt
        m_cap = mu_r * 0.5 * radius * fn
        m = math.sqrt(mx * mx + my * my + mz * mz)
        if m > m_cap:
            scale = m_cap / m
            mx *= scale
            my *= scale
            mz *= scale
        tx += mx
        ty += my
        tz += mz
    return (Fx, Fy, Fz, tx, ty, tz, sx, sy, sz, sliding, mx, my, mz)


@njit(cache=True, inline="always")
def _partners_within(a, xi, yi, zi, cut2, position, cell_start, shape, origin, inv_cell,
                     sorted_body, my_body, out):
    """The grid positions of the items of a grid (``position`` (n, 3) in cell order) within
    sqrt(cut2) of (xi, yi, zi), skipping those of body ``my_body`` (-1: none), into row ``a``
    of ``out`` as far as it holds; returns how many there are."""
    n = 0
    width = out.shape[1]
    cx, cy, cz, nseg = _home_cell(xi, yi, zi, origin, inv_cell, shape)
    for ddz in range(-1, 2):
        for ddy in range(-1, 2):
            for seg in range(nseg):
                lo, hi = _row_items(cell_start, shape, cx, cy, cz, ddz, ddy, seg, nseg)
                for j in range(lo, hi):
                    if my_body >= 0 and sorted_body[j] == my_body:
                        continue
                    dx = position[j, 0] - xi
                    dy = position[j, 1] - yi
                    dz = position[j, 2] - zi
                    if dx * dx + dy * dy + dz * dz <= cut2:
                        if n < width:
                            out[a, n] = j
                        n += 1
    return n


@njit(cache=True, parallel=True)
def build_neighbour_lists(particle_count, body_sorted_body, body_sorted_position,
                          body_cell_start, body_grid_shape, body_grid_origin, body_cell_size,
                          static_sorted_position, static_cell_start, static_grid_shape,
                          static_grid_origin, static_cell_size, cutoff, body_list,
                          body_list_count, static_list, static_list_count, list_position):
    """Verlet lists (Verlet 1967): for each body particle at grid position ``a``, the grid
    positions of the body particles of other bodies (``body_list`` (P, Kb)) and of the
    statics (``static_list`` (P, Ks)) within ``cutoff`` = 2r + skin of it now, from the
    two grids (cells >= cutoff). A count above the capacity (Kb or Ks) means the list
    overflowed and the contact stage searches that particle's cells instead. The
    particles' positions now go to ``list_position`` (P, 3), for the skin check.
    ``prange``; each particle writes only its own rows."""
    cut2 = cutoff * cutoff
    body_inv_cell = 1.0 / body_cell_size
    static_inv_cell = 1.0 / static_cell_size
    for a in prange(particle_count):
        my_body = body_sorted_body[a]
        xi = body_sorted_position[a, 0]
        yi = body_sorted_position[a, 1]
        zi = body_sorted_position[a, 2]
        list_position[a, 0] = xi
        list_position[a, 1] = yi
        list_position[a, 2] = zi
        body_list_count[a] = _partners_within(
            a, xi, yi, zi, cut2, body_sorted_position, body_cell_start, body_grid_shape,
            body_grid_origin, body_inv_cell, body_sorted_body, my_body, body_list)
        static_list_count[a] = _partners_within(
            a, xi, yi, zi, cut2, static_sorted_position, static_cell_start, static_grid_shape,
            static_grid_origin, static_inv_cell, body_sorted_body, -1, static_list)


@njit(cache=True, parallel=True)
def list_drift(particle_count, body_source, particle_position, list_position):
    """The farthest any body particle has moved since its Verlet list was built [m]."""
    worst = 0.0
    for a in prange(particle_count):
        p = body_source[a]
        dx = particle_position[p, 0] - list_position[a, 0]
        dy = particle_position[p, 1] - list_position[a, 1]
        dz = particle_position[p, 2] - list_position[a, 2]
        worst = max(worst, dx * dx + dy * dy + dz * dz)
    return math.sqrt(worst)


@njit(cache=True, inline="always")
def _sum6(a, b):
    """The first six components of ``b`` added to the 6-tuple ``a`` (force, torque)."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@njit(cache=True, inline="always")
def _tally(ft, n, r):
    """One contact's result ``r`` of :func:`_contact` added in: force and torque to the
    6-tuple ``ft``, and its history slot ``n`` taken if it was written. Returns (ft, n,
    1 if no history slot was left else 0)."""
    if r[6]:
        return _sum6(ft, r), n + 1, 0
    return _sum6(ft, r), n, 1


@njit(cache=True, inline="always")
def _contact(a, row, cur, old_count, new_count, q, dx, dy, dz, d2, vi, wi, vj, wj, mu_s, mu_k,
             constants, hist_partner, hist_shear, hist_sliding, hist_roll):
    """One contact of a body particle with partner ``q``: last step's shear spring and
    rolling moment from its history row ``row`` of buffer ``cur`` (zero for a new
    contact), the force of :func:`_pair_force`, and the new history in slot
    ``new_count`` of its row ``a`` of buffer ``1 - cur`` if there is room. vi, wi, vj,
    wj: the two particles' velocities and angular velocities (3-tuples); constants:
    (radius, k_n, k_s, eta, mu_r, k_r, dt).

    Returns (F (3), torque (3), whether it was written). Inlined into the contact stage
    by numba (a real call passing arrays would pay for their reference counts; and
    CPython passes more than 30 arguments as a tuple, which numba's inliner refuses,
    hence the tuples).
    """
    radius, k_n, k_s, eta, mu_r, k_r, dt = constants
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
    r = _pair_force(dx, dy, dz, d2, vi[0], vi[1], vi[2], wi[0], wi[1], wi[2], vj[0], vj[1],
                    vj[2], wj[0], wj[1], wj[2], sx, sy, sz, was_sliding, mx, my, mz, radius,
                    k_n, k_s, eta, mu_s, mu_k, mu_r, k_r, dt)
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
def _body_partner(j, a, b, row, old_count, xi, yi, zi, vi, wi, mu_s, mu_k, ft, n, cur,
                  diam2, constants, body_source, sorted_body, sorted_position, sorted_velocity,
                  sorted_angular_velocity, body_mu_s, body_mu_k, hist_partner, hist_shear,
                  hist_sliding, hist_roll):
    """The body particle at grid position ``j`` as a candidate partner of the one at ``a``
    (of body ``b``, at (xi, yi, zi), velocity and angular velocity vi, wi (3-tuples),
    friction mu_s, mu_k; last step's history row ``row`` of ``old_count`` contacts, the
    new one row ``a``): if it touches (another body's, within 2r), its contact
    (:func:`_contact`) added into the force and torque ``ft`` with history slot ``n``.
    Returns (ft, n, touched 0/1, 1 if no history slot was left else 0). (Scalars and flat
    tuples: a tuple of tuples unpacked here trips numba's parfor array analysis.)"""
    other = sorted_body[j]
    if other == b:
        return ft, n, 0, 0  # a sphere of its own rigid body
    dx = sorted_position[j, 0] - xi
    dy = sorted_position[j, 1] - yi
    dz = sorted_position[j, 2] - zi
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > diam2 or d2 == 0.0:
        return ft, n, 0, 0  # apart (d > 2r), or coincident: no normal
    vj = (sorted_velocity[j, 0], sorted_velocity[j, 1], sorted_velocity[j, 2])
    wj = (sorted_angular_velocity[j, 0], sorted_angular_velocity[j, 1],
          sorted_angular_velocity[j, 2])
    r = _contact(a, row, cur, old_count, n, body_source[j], dx, dy, dz, d2, vi, wi, vj, wj,
                 min(mu_s, body_mu_s[other]), min(mu_k, body_mu_k[other]), constants,
                 hist_partner, hist_shear, hist_sliding, hist_roll)
    ft, n, missed = _tally(ft, n, r)
    return ft, n, 1, missed


@njit(cache=True, inline="always")
def _static_partner(j, a, row, old_count, xi, yi, zi, vi, wi, mu_s, mu_k, ft, n, cur,
                    diam2, constants, static_source, sorted_position, sorted_velocity,
                    hist_partner, hist_shear, hist_sliding, hist_roll):
    """:func:`_body_partner` for the static at grid position ``j`` (friction ``mu_s``,
    ``mu_k``: the smaller of the body's and the world's)."""
    dx = sorted_position[j, 0] - xi
    dy = sorted_position[j, 1] - yi
    dz = sorted_position[j, 2] - zi
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > diam2 or d2 == 0.0:
        return ft, n, 0, 0
    vj = (sorted_velocity[j, 0], sorted_velocity[j, 1], sorted_velocity[j, 2])
    r = _contact(a, row, cur, old_count, n, -(static_source[j] + 1), dx, dy, dz, d2, vi, wi,
                 vj, (0.0, 0.0, 0.0), mu_s, mu_k, constants, hist_partner, hist_shear,
                 hist_sliding, hist_roll)
    ft, n, missed = _tally(ft, n, r)
    return ft, n, 1, missed


@njit(cache=True, parallel=True, fastmath=_CONTRACT)
def contact_stage_parallel(body_count, body_particle_start, particle_body, particle_position,
                           particle_velocity, body_angular_velocity, body_rank, body_source,
                           body_sorted_body, body_sorted_position,
                           body_sorted_velocity, body_sorted_angular_velocity, body_cell_start,
                           body_grid_shape, body_grid_origin, body_cell_size, coarse,
                           static_source,
                           static_sorted_position, static_sorted_velocity, static_cell_start,
                           static_grid_shape, static_grid_origin, static_cell_size,
                           use_lists, body_list, body_list_count, static_list, static_list_count,
                           box_buffer, box_min, radius, k_n, k_s, eta, mu_s, mu_k, body_mu_s,
                           body_mu_k, mu_r, k_r, dt, cur, hist_count, hist_row, hist_partner,
                           hist_shear, hist_sliding, hist_roll, particle_force, particle_torque):
    """Contact force and torque on every body particle, ``prange`` over chunks of bodies.

    Each body particle gathers its own force from all its partners (a body-body pair
    is evaluated once from each side), so threads never write to the same particle:
    first its body partners, then the statics. The candidates are the particle's Verlet
    lists (``use_lists``, see :func:`build_neighbour_lists`; row ``body_rank[p]``, the
    particle's grid position); else, for a body of ``box_min`` spheres or more (the step:
    ``BOX_MIN_SPHERES``), the items of each grid inside the box around all its spheres
    grown by 2r, gathered once for the body into its chunk's rows 0 and 1 of
    ``box_buffer`` (C, 4, BOX_CAPACITY) (:func:`_box_items`; rows 2 and 3: a sphere's
    partners among them, :func:`_near_items`); else the 27 cells around it in each grid
    (cells >= 2r plus whatever the items moved since the grid was built); with
    ``coarse``, the body particles' grid has cells of at least twice that, and 8 of them
    hold every candidate; without lists the statics' grid always has (see
    :func:`step_kernel`). Reads each particle's contact history from buffer ``cur`` and
    writes the new one to row ``body_rank[p]`` of ``1 - cur``. Friction per pair:
    body-body contacts take the smaller mu_s and the smaller mu_k of the two bodies
    (``body_mu_s``, ``body_mu_k`` (B,)), body-static contacts the smaller of the body's
    and the world's (``mu_s``, ``mu_k``); min is symmetric, so both sides of a pair
    agree. Returns (body-body contacts, body-static contacts, contacts that found no free
    history slot).

    Chunk c of C (C at most ``box_buffer``'s rows) takes the bodies whose first sphere is
    in its share of the grid order; a particle's sum does not depend on which chunk or
    thread computes it. The per-candidate work is inlined (``inline="always"``), not
    called: a call that passes numba arrays pays for their reference counts, a third of
    this stage's time.
    """
    diam2 = 4.0 * radius * radius
    reach = 2.0 * radius
    constants = (radius, k_n, k_s, eta, mu_r, k_r, dt)
    body_inv_cell = 1.0 / body_cell_size
    static_inv_cell = 1.0 / static_cell_size
    # how far past a box the statics' cells are visited: they moved since their (coarse)
    # grid was built by at most its cell's half less the reach (see step_kernel)
    static_margin = max(0.0, 0.5 * static_cell_size - reach)
    particle_count = body_particle_start[body_count]
    chunks = max(1, min(box_buffer.shape[0], body_count))
    kb = body_list.shape[1]
    ks = static_list.shape[1]
    nxt = 1 - cur
    bb = 0
    bs = 0
    ov = 0
    for c in prange(chunks):
        buf = box_buffer[c, 0]
        sbuf = box_buffer[c, 1]
        near = box_buffer[c, 2]   # a sphere's partners among them
        snear = box_buffer[c, 3]
        # the bodies whose first sphere lies in this chunk's share of the grid, in grid
        # order: neighbours in turn, whose candidates are in cache
        for first in range((c * particle_count) // chunks, ((c + 1) * particle_count) // chunks):
            b = particle_body[body_source[first]]
            p0 = body_particle_start[b]
            if body_source[first] != p0:
                continue  # not its first sphere
            p1 = body_particle_start[b + 1]
            my_mu_s = body_mu_s[b]
            my_mu_k = body_mu_k[b]
            static_mu_s = min(my_mu_s, mu_s)
            static_mu_k = min(my_mu_k, mu_k)
            wi = (body_angular_velocity[b, 0], body_angular_velocity[b, 1],
                  body_angular_velocity[b, 2])
            nbox = -1   # the body's candidates in each grid (-1: its spheres search cells)
            nsbox = -1
            if not use_lists and p1 - p0 >= box_min:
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
                nbox = _box_items(lo0, lo1, lo2, hi0, hi1, hi2, 0.0, body_sorted_position,
                                  True, body_sorted_body, b, body_cell_start, body_grid_shape,
                                  body_grid_origin, body_inv_cell, buf)
                nsbox = _box_items(lo0, lo1, lo2, hi0, hi1, hi2, static_margin,
                                   static_sorted_position, False, body_sorted_body, b,
                                   static_cell_start, static_grid_shape, static_grid_origin,
                                   static_inv_cell, sbuf)
                if nbox >= buf.shape[0] or nsbox >= sbuf.shape[0]:
                    nbox = nsbox = -1
            boxed = nbox >= 0
            for p in range(p0, p1):
                # its grid position: the row of its Verlet lists and of its new history
                # (rows in grid order: a thread writes mostly its own share of them)
                a = body_rank[p]
                xi = particle_position[p, 0]
                yi = particle_position[p, 1]
                zi = particle_position[p, 2]
                vi = (particle_velocity[p, 0], particle_velocity[p, 1], particle_velocity[p, 2])
                row = hist_row[cur, p]
                old_count = hist_count[cur, row] if row >= 0 else 0
                n = 0
                ft = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # force and torque
                # body partners: from the list, or the box, or the 9 x-rows of the 27
                # cells around, or in a coarse grid (cells twice the reach: a sparse world)
                # 4 rows of 2 cells; each loop written apart, as a choice made per candidate
                # costs the grid's loop 5 %
                if use_lists and body_list_count[a] <= kb:
                    for t in range(body_list_count[a]):
                        ft, n, hit, missed = _body_partner(
                            body_list[a, t], a, b, row, old_count, xi, yi, zi, vi, wi, my_mu_s,
                            my_mu_k, ft, n, cur, diam2, constants, body_source,
                            body_sorted_body, body_sorted_position, body_sorted_velocity,
                            body_sorted_angular_velocity, body_mu_s, body_mu_k, hist_partner,
                            hist_shear, hist_sliding, hist_roll)
                        bb += hit
                        ov += missed  # (prange reductions: updated by += only)
                elif boxed:
                    for t in range(_near_items(buf, nbox, body_sorted_position, xi, yi, zi,
                                               diam2, near)):
                        ft, n, hit, missed = _body_partner(
                            near[t], a, b, row, old_count, xi, yi, zi, vi, wi, my_mu_s,
                            my_mu_k, ft, n, cur, diam2, constants, body_source,
                            body_sorted_body, body_sorted_position, body_sorted_velocity,
                            body_sorted_angular_velocity, body_mu_s, body_mu_k, hist_partner,
                            hist_shear, hist_sliding, hist_roll)
                        bb += hit
                        ov += missed
                else:
                    cx, cy, cz, nseg, rows = _search_start(coarse, xi, yi, zi,
                                                           body_grid_origin, body_inv_cell,
                                                           body_grid_shape)
                    for ddz in range(rows):
                        for ddy in range(rows):
                            for seg in range(nseg):
                                lo, hi = _candidates(coarse, body_cell_start, body_grid_shape,
                                                     cx, cy, cz, ddz, ddy, seg, nseg)
                                for t in range(lo, hi):
                                    ft, n, hit, missed = _body_partner(
                                        t, a, b, row, old_count, xi, yi, zi, vi, wi, my_mu_s,
                                        my_mu_k, ft, n, cur, diam2, constants, body_source,
                                        body_sorted_body, body_sorted_position,
                                        body_sorted_velocity, body_sorted_angular_velocity,
                                        body_mu_s, body_mu_k, hist_partner, hist_shear,
                                        hist_sliding, hist_roll)
                                    bb += hit
                                    ov += missed
                # statics, the same ways; their grid is coarse whenever there are no lists
                if use_lists and static_list_count[a] <= ks:
                    for t in range(static_list_count[a]):
                        ft, n, hit, missed = _static_partner(
                            static_list[a, t], a, row, old_count, xi, yi, zi, vi, wi,
                            static_mu_s, static_mu_k, ft, n, cur, diam2, constants,
                            static_source, static_sorted_position, static_sorted_velocity,
                            hist_partner, hist_shear, hist_sliding, hist_roll)
                        bs += hit
                        ov += missed
                elif boxed:
                    for t in range(_near_items(sbuf, nsbox, static_sorted_position, xi, yi,
                                               zi, diam2, snear)):
                        ft, n, hit, missed = _static_partner(
                            snear[t], a, row, old_count, xi, yi, zi, vi, wi, static_mu_s,
                            static_mu_k, ft, n, cur, diam2, constants, static_source,
                            static_sorted_position, static_sorted_velocity, hist_partner,
                            hist_shear, hist_sliding, hist_roll)
                        bs += hit
                        ov += missed
                else:
                    cx, cy, cz, nseg, rows = _search_start(not use_lists, xi, yi, zi,
                                                           static_grid_origin, static_inv_cell,
                                                           static_grid_shape)
                    for ddz in range(rows):
                        for ddy in range(rows):
                            for seg in range(nseg):
                                lo, hi = _candidates(not use_lists, static_cell_start,
                                                     static_grid_shape, cx, cy, cz, ddz, ddy,
                                                     seg, nseg)
                                for t in range(lo, hi):
                                    ft, n, hit, missed = _static_partner(
                                        t, a, row, old_count, xi, yi, zi, vi, wi, static_mu_s,
                                        static_mu_k, ft, n, cur, diam2, constants,
                                        static_source, static_sorted_position,
                                        static_sorted_velocity, hist_partner, hist_shear,
                                        hist_sliding, hist_roll)
                                    bs += hit
                                    ov += missed
                hist_count[nxt, a] = n
                hist_row[nxt, p] = a
                particle_force[p, 0] = ft[0]
                particle_force[p, 1] = ft[1]
                particle_force[p, 2] = ft[2]
                particle_torque[p, 0] = ft[3]
                particle_torque[p, 1] = ft[4]
                particle_torque[p, 2] = ft[5]
    return bb, bs, ov


# ----------------------------------------------------------------------------- integration


@njit(cache=True, inline='always')
def _integrate_sphere(b, dt, gx, gy, gz, particle_force, particle_torque, body_particle_start,
                      body_mass, body_inertia_inv, body_position, body_momentum,
                      body_angular_momentum, body_orientation, body_velocity,
                      body_angular_velocity, particle_position, particle_velocity):
    """:func:`_integrate_body` for a body of one sphere (offset 0, isotropic inertia):
    the same scheme with nothing to rotate. With I = c^-1 1, omega = c L in any
    frame and the free rotation keeps omega (no gyroscopic term), so the implicit
    midpoint is exact at once; q <- dq_world (x) q (22) with the same half-angle."""
    p = body_particle_start[b]
    M = body_mass[b]
    Px = body_momentum[b, 0] + (M * gx + particle_force[p, 0]) * dt
    Py = body_momentum[b, 1] + (M * gy + particle_force[p, 1]) * dt
    Pz = body_momentum[b, 2] + (M * gz + particle_force[p, 2]) * dt
    vx = Px / M
    vy = Py / M
    vz = Pz / M
    X = body_position[b, 0] + vx * dt
    Y = body_position[b, 1] + vy * dt
    Z = body_position[b, 2] + vz * dt
    Lx = body_angular_momentum[b, 0] + particle_torque[p, 0] * dt
    Ly = body_angular_momentum[b, 1] + particle_torque[p, 1] * dt
    Lz = body_angular_momentum[b, 2] + particle_torque[p, 2] * dt
    c_inv = body_inertia_inv[b, 0, 0]
    wx = c_inv * Lx
    wy = c_inv * Ly
    wz = c_inv * Lz
    body_momentum[b, 0] = Px
    body_momentum[b, 1] = Py
    body_momentum[b, 2] = Pz
    body_position[b, 0] = X
    body_position[b, 1] = Y
    body_position[b, 2] = Z
    body_angular_momentum[b, 0] = Lx
    body_angular_momentum[b, 1] = Ly
    body_angular_momentum[b, 2] = Lz
    if wx != 0.0 or wy != 0.0 or wz != 0.0:
        th = 0.5 * dt * math.sqrt(wx * wx + wy * wy + wz * wz)
        c = 1.0 / math.sqrt(1.0 + th * th)
        sc = 0.5 * dt * c
        dx = wx * sc
        dy = wy * sc
        dz = wz * sc
        qs = body_orientation[b, 0]
        qx = body_orientation[b, 1]
        qy = body_orientation[b, 2]
        qz = body_orientation[b, 3]
        ns = c * qs - dx * qx - dy * qy - dz * qz
        nxq = c * qx + qs * dx + (dy * qz - dz * qy)
        nyq = c * qy + qs * dy + (dz * qx - dx * qz)
        nzq = c * qz + qs * dz + (dx * qy - dy * qx)
        inv = 1.0 / math.sqrt(ns * ns + nxq * nxq + nyq * nyq + nzq * nzq)
        body_orientation[b, 0] = ns * inv
        body_orientation[b, 1] = nxq * inv
        body_orientation[b, 2] = nyq * inv
        body_orientation[b, 3] = nzq * inv
    body_velocity[b, 0] = vx
    body_velocity[b, 1] = vy
    body_velocity[b, 2] = vz
    body_angular_velocity[b, 0] = wx
    body_angular_velocity[b, 1] = wy
    body_angular_velocity[b, 2] = wz
    particle_position[p, 0] = X
    particle_position[p, 1] = Y
    particle_position[p, 2] = Z
    particle_velocity[p, 0] = vx
    particle_velocity[p, 1] = vy
    particle_velocity[p, 2] = vz
    if not (math.isfinite(X + Y + Z) and math.isfinite(Px + Py + Pz)
            and math.isfinite(Lx + Ly + Lz)):
        return 1
    return 0


@njit(cache=True, inline='always')
def _symmetric_axis(Ii):
    """The body axis k (0, 1, 2) about which the body-frame inverse inertia ``Ii`` (3, 3)
    is a symmetric top (diagonal, the other two entries equal: a row of spheres, a flat
    2 x 2, a cube), or -1."""
    if Ii[0, 1] != 0.0 or Ii[0, 2] != 0.0 or Ii[1, 2] != 0.0:
        return -1
    if Ii[1, 1] == Ii[2, 2]:
        return 0
    if Ii[0, 0] == Ii[2, 2]:
        return 1
    if Ii[0, 0] == Ii[1, 1]:
        return 2
    return -1


@njit(cache=True, inline='always')
def _symmetric_top_midpoint(k, Ii, ax, ay, az, dt):
    """The implicit midpoint step of Euler's free rotation, L' = L - dt w_m x L_m
    (L_m = (L + L')/2, w_m = Ii L_m), solved in closed form for a symmetric top about body
    axis ``k``: L_k stays, and the other two components (u, v), cyclic after k, solve
    (1 - gJ) (u', v') = (1 + gJ) (u, v) with J (u, v) = (-v, u) and
    g = dt (c_perp - c_axis) L_k / 2, so (u', v') = ((1 - g^2) (u, v) + 2g J (u, v)) / (1 + g^2):
    a rotation by 2 atan(g), exactly what the fixed-point sweeps converge to (to rounding).
    Returns the body-frame L' (3 components)."""
    if k == 0:
        axial, u, v = ax, ay, az
    elif k == 1:
        axial, u, v = ay, az, ax
    else:
        axial, u, v = az, ax, ay
    perp = Ii[1, 1] if k == 0 else Ii[0, 0]  # an entry off the axis (the two are equal)
    g = 0.5 * dt * (perp - Ii[k, k]) * axial
    scale = 1.0 / (1.0 + g * g)
    nu = ((1.0 - g * g) * u - 2.0 * g * v) * scale
    nv = ((1.0 - g * g) * v + 2.0 * g * u) * scale
    if k == 0:
        return axial, nu, nv
    if k == 1:
        return nv, axial, nu
    return nu, nv, axial


@njit(cache=True, inline='always')
def _integrate_body(b, dt, gx, gy, gz, particle_force, particle_torque, particle_offset,
                    body_particle_start, body_mass, body_inertia_inv,
                    body_position, body_momentum, body_angular_momentum, body_orientation,
                    body_velocity, body_angular_velocity, particle_position, particle_velocity):
    """One step of body slot ``b``; returns 0, or 1 if its state stopped being finite.

    Translation: symplectic Euler, P += F dt (13), v = P/M (11), x += v dt.
    Rotation: L += tau dt (14)(15); then the free rotation over dt by the implicit
    midpoint rule on Euler's equations in the body frame, which keeps |L| and the
    rotational kinetic energy of a torque-free body exactly (Simo & Wong 1991).
    It is the quaternion update (21)-(24) with omega taken at mid-step and the
    angle theta = 2 atan(|omega| dt / 2) (= |omega| dt + O(dt^3)). The midpoint
    equation is solved by fixed-point sweeps, or in closed form for a symmetric top
    (:func:`_symmetric_top_midpoint`: the lumps' rows of spheres, a flat 2 x 2, a cube).
    Bodies of one sphere take the fast path :func:`_integrate_sphere`.
    """
    if body_particle_start[b + 1] - body_particle_start[b] == 1:
        return _integrate_sphere(b, dt, gx, gy, gz, particle_force, particle_torque,
                                 body_particle_start, body_mass, body_inertia_inv,
                                 body_position, body_momentum, body_angular_momentum,
                                 body_orientation, body_velocity, body_angular_velocity,
                                 particle_position, particle_velocity)
    M = body_mass[b]
    X = body_position[b, 0]
    Y = body_position[b, 1]
    Z = body_position[b, 2]
    Fx = M * gx
    Fy = M * gy
    Fz = M * gz
    Tx = Ty = Tz = 0.0
    for p in range(body_particle_start[b], body_particle_start[b + 1]):
        fx = particle_force[p, 0]
        fy = particle_force[p, 1]
        fz = particle_force[p, 2]
        rx = particle_position[p, 0] - X
        ry = particle_position[p, 1] - Y
        rz = particle_position[p, 2] - Z
        Fx += fx
        Fy += fy
        Fz += fz
        # tau = sum r_f x F (15): lever to the particle centre plus the particle's
        # torque about its centre from the contact points
        Tx += ry * fz - rz * fy + particle_torque[p, 0]
        Ty += rz * fx - rx * fz + particle_torque[p, 1]
        Tz += rx * fy - ry * fx + particle_torque[p, 2]
    Px = body_momentum[b, 0] + Fx * dt
    Py = body_momentum[b, 1] + Fy * dt
    Pz = body_momentum[b, 2] + Fz * dt
    body_momentum[b, 0] = Px
    body_momentum[b, 1] = Py
    body_momentum[b, 2] = Pz
    X += Px / M * dt
    Y += Py / M * dt
    Z += Pz / M * dt
    body_position[b, 0] = X
    body_position[b, 1] = Y
    body_position[b, 2] = Z
    Lx = body_angular_momentum[b, 0] + Tx * dt
    Ly = body_angular_momentum[b, 1] + Ty * dt
    Lz = body_angular_momentum[b, 2] + Tz * dt
    body_angular_momentum[b, 0] = Lx
    body_angular_momentum[b, 1] = Ly
    body_angular_momentum[b, 2] = Lz

    qs = body_orientation[b, 0]
    qx = body_orientation[b, 1]
    qy = body_orientation[b, 2]
    qz = body_orientation[b, 3]
    R = rotation_from_quaternion(qs, qx, qy, qz)
    ax = R[0] * Lx + R[3] * Ly + R[6] * Lz  # L in the body frame, R^T L
    ay = R[1] * Lx + R[4] * Ly + R[7] * Lz
    az = R[2] * Lx + R[5] * Ly + R[8] * Lz
    Ii = body_inertia_inv[b]
    # implicit midpoint: L' = L - dt omega_m x L_m, L_m = (L + L')/2, omega_m = I0^-1 L_m
    top = _symmetric_axis(Ii)
    if top >= 0:
        ex, ey, ez = _symmetric_top_midpoint(top, Ii, ax, ay, az, dt)
        sweeps = 0
    else:
        ex = ax
        ey = ay
        ez = az
        sweeps = 50
    # in general by fixed-point sweeps, each contracting by about |omega| dt
    tol = 1e-15 * math.sqrt(ax * ax + ay * ay + az * az)
    for _ in range(sweeps):
        mx = 0.5 * (ax + ex)
        my = 0.5 * (ay + ey)
        mz = 0.5 * (az + ez)
        wx = Ii[0, 0] * mx + Ii[0, 1] * my + Ii[0, 2] * mz
        wy = Ii[1, 0] * mx + Ii[1, 1] * my + Ii[1, 2] * mz
        wz = Ii[2, 0] * mx + Ii[2, 1] * my + Ii[2, 2] * mz
        nx_ = ax - dt * (wy * mz - wz * my)
        ny_ = ay - dt * (wz * mx - wx * mz)
        nz_ = az - dt * (wx * my - wy * mx)
        change = abs(nx_ - ex) + abs(ny_ - ey) + abs(nz_ - ez)
        ex = nx_
        ey = ny_
        ez = nz_
        if change <= tol:
            break
    mx = 0.5 * (ax + ex)
    my = 0.5 * (ay + ey)
    mz = 0.5 * (az + ez)
    wx = Ii[0, 0] * mx + Ii[0, 1] * my + Ii[0, 2] * mz
    wy = Ii[1, 0] * mx + Ii[1, 1] * my + Ii[1, 2] * mz
    wz = Ii[2, 0] * mx + Ii[2, 1] * my + Ii[2, 2] * mz
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn > 0.0:
        # theta/2 = atan(|omega| dt/2), so cos and sin(theta/2)/|omega| need no trig
        th = 0.5 * wn * dt
        c = 1.0 / math.sqrt(1.0 + th * th)
        sc = 0.5 * dt * c
        dx = wx * sc
        dy = wy * sc
        dz = wz * sc
        # q <- q (x) dq_body, i.e. dq_world (x) q (22) with the axis R omega_m (23)
        ns = qs * c - qx * dx - qy * dy - qz * dz
        nxq = qs * dx + qx * c + qy * dz - qz * dy
        nyq = qs * dy + qy * c + qz * dx - qx * dz
        nzq = qs * dz + qz * c + qx * dy - qy * dx
        inv = 1.0 / math.sqrt(ns * ns + nxq * nxq + nyq * nyq + nzq * nzq)
        body_orientation[b, 0] = ns * inv
        body_orientation[b, 1] = nxq * inv
        body_orientation[b, 2] = nyq * inv
        body_orientation[b, 3] = nzq * inv
    _refresh_body(b, body_position, body_momentum, body_angular_momentum, body_orientation,
                  body_mass, body_inertia_inv, body_particle_start, particle_offset,
                  body_velocity, body_angular_velocity, particle_position, particle_velocity)
    if not (math.isfinite(X + Y + Z) and math.isfinite(Px + Py + Pz)
            and math.isfinite(Lx + Ly + Lz)):
        return 1
    return 0


@njit(cache=True, parallel=True)
def integrate_stage_parallel(body_count, dt, gx, gy, gz, particle_force, particle_torque,
                             particle_offset, body_particle_start, body_mass, body_inertia_inv,
                             body_position, body_momentum, body_angular_momentum,
                             body_orientation, body_velocity, body_angular_velocity,
                             particle_position, particle_velocity):
    """Advance every body by dt, ``prange`` over bodies."""
    bad = 0
    for b in prange(body_count):
        bad += _integrate_body(b, dt, gx, gy, gz, particle_force, particle_torque,
                               particle_offset, body_particle_start, body_mass,
                               body_inertia_inv, body_position, body_momentum,
                               body_angular_momentum, body_orientation, body_velocity,
                               body_angular_velocity, particle_position, particle_velocity)
    return bad


@njit(cache=True)
def advance_statics(static_count, static_items, dt, static_velocity, static_position,
                    static_sorted_velocity, static_sorted_position):
    """Kinematic statics: x += v dt, the same arithmetic on the grid's copy."""
    for s in range(static_count):
        for d in range(3):
            static_position[s, d] += static_velocity[s, d] * dt
    for j in range(static_items):
        for d in range(3):
            static_sorted_position[j, d] += static_sorted_velocity[j, d] * dt


# ----------------------------------------------------------------------------- step


@njit(cache=True)
def step_kernel(parallel, substeps, rebuild_static, statics_move, dt, radius, k_n, k_s, eta,
                mu_s, mu_k, mu_r, k_r, gravity, body_count, particle_count, static_count,
                particle_offset, particle_body, body_particle_start, body_mass,
                body_inertia_inv, body_mu_s, body_mu_k, static_active, static_velocity,
                body_key, body_item, body_cell_start, body_grid_shape, body_grid_origin,
                body_source, body_rank, body_sorted_body, body_sorted_position,
                body_sorted_velocity, body_sorted_angular_velocity, box_buffer,
                static_key, static_item, static_cell_start, static_grid_shape,
                static_grid_origin, static_grid_size, static_source, static_sorted_position,
                static_sorted_velocity, body_grid_size,
                cur, hist_count, hist_row, hist_partner, hist_shear, hist_sliding, hist_roll,
                particle_force, particle_torque,
                body_position, body_momentum, body_angular_momentum, body_orientation,
                body_velocity, body_angular_velocity, particle_position, particle_velocity,
                static_position, skin, keep_lists, body_list, body_list_count, static_list,
                static_list_count, list_position, counters):
    """``substeps`` steps of dt. Returns the live history buffer index.

    The statics' grid is built with cells 2r plus the farthest any active static
    moves until it is built again, so it stays exact while they move: once per call,
    or every few sub-steps when they move fast (see below); it is reused across calls
    while ``rebuild_static`` is False (statics unchanged and at rest);
    ``statics_move`` False skips moving them (all velocities zero). The body
    particles' grid is rebuilt every sub-step, unless ``skin`` > 0 [m]: then the
    contact stage walks Verlet lists of the partners within 2r + skin, and both grids
    and the lists are rebuilt only when some pair may have closed the skin (and at the
    start of a call unless ``keep_lists`` (nothing moved them since the last call), and
    whenever the statics' grid is rebuilt).
    counters (6,): out [grid items, contacts, overflows, non-finite bodies], in/out
    [static items], and incremented [list builds].
    """
    gx = gravity[0]
    gy = gravity[1]
    gz = gravity[2]
    static_items = counters[4]
    every = 0    # sub-steps between rebuilds of the statics' grid (0: reuse it)
    travel = 0.0  # the farthest an active static moves in a sub-step [m]
    if rebuild_static:
        vmax2 = 0.0
        for s in range(static_count):
            if static_active[s]:
                v2 = (static_velocity[s, 0] ** 2 + static_velocity[s, 1] ** 2
                      + static_velocity[s, 2] ** 2)
                vmax2 = max(vmax2, v2)
        travel = math.sqrt(vmax2) * dt
        # cells of 2r plus the statics' travel until the next rebuild: rebuilt often
        # enough that this margin stays under half a radius (fast surface particles
        # would otherwise blow the cells up and every body particle would test
        # dozens of statics), and once per call if they move slowly
        every = substeps
        if travel * substeps > 0.5 * radius:
            every = max(1, int(0.5 * radius / travel))
    bb = bs = ov = bad = 0
    overflow_total = 0
    use_lists = skin > 0.0
    reach = 2.0 * radius + skin  # the lists' cutoff, and the least cell of both grids
    coarse = False               # the body particles' grid has cells of twice the reach
    fresh = True                 # the Verlet lists must be built before this sub-step
    if use_lists and keep_lists:  # (statics at rest: only the bodies' drift counts)
        fresh = 2.0 * list_drift(particle_count, body_source, particle_position,
                                 list_position) >= skin
    since = 0                    # sub-steps since they were
    # Both paths run the prange kernels; World.step runs the serial one on one
    # thread (numba.set_num_threads; inside a kernel it would stop caching). A plain
    # loop calling per-item functions was 2.2x slower than a one-thread prange:
    # every call increfs and decrefs each of its ~30 array arguments (atomics), which
    # the prange's gufunc avoids (and its body calls no function with arrays).
    for sub in range(substeps):
        if every and sub % every == 0:
            margin = travel * min(every, substeps - sub)
            # rounded up so the kinematic updates' rounding cannot beat it
            static_grid_size[0] = reach + margin * (1.0 + 1e-9) + 1e-12 * radius
            if not use_lists:
                # searched every sub-step: cells of twice that, 8 of them around each
                # particle (4 item ranges, not 9; statics lie in sheets, so a cell holds
                # few: measured 5-6 % off the proposed model's engine time)
                static_grid_size[0] *= 2.0
            static_items = build_grid(static_count, static_position, static_active, True,
                                      static_grid_size[0], static_key, static_item,
                                      static_cell_start, static_grid_shape,
                                      static_grid_origin, static_source)
            gather_static_items(static_items, static_source, static_position,
                                static_velocity, static_sorted_position,
                                static_sorted_velocity)
            counters[4] = static_items
            fresh = True  # the statics' list entries are positions in this grid
        if fresh or not use_lists:
            # the body particles' grid: in grid order from here until it is rebuilt.
            # Searched every sub-step, a sparse one (under one particle in 8 cells of
            # the reach, by the last grid) is cheaper as cells of twice the reach: 4 item
            # ranges to visit, not 9
            if not use_lists:
                cells = (body_grid_shape[0] * body_grid_shape[1] * body_grid_shape[2]
                         * (body_grid_size[0] / reach) ** 3)
                coarse = 8 * particle_count < cells
            body_grid_size[0] = 2.0 * reach if coarse else reach
            build_grid(particle_count, particle_position, static_active, False,
                       body_grid_size[0], body_key, body_item, body_cell_start,
                       body_grid_shape, body_grid_origin, body_source)
        gather_body_items(particle_count, body_source, particle_body, particle_position,
                          particle_velocity, body_angular_velocity, body_sorted_body,
                          body_sorted_position, body_sorted_velocity,
                          body_sorted_angular_velocity, body_rank)
        if use_lists and fresh:
            build_neighbour_lists(particle_count, body_sorted_body, body_sorted_position,
                                  body_cell_start, body_grid_shape, body_grid_origin, reach,
                                  static_sorted_position, static_cell_start,
                                  static_grid_shape, static_grid_origin, static_grid_size[0],
                                  reach, body_list, body_list_count, static_list,
                                  static_list_count, list_position)
            fresh = False
            since = 0
            counters[5] += 1
        bb, bs, ov = contact_stage_parallel(
            body_count, body_particle_start, particle_body, particle_position, particle_velocity,
            body_angular_velocity, body_rank, body_source, body_sorted_body,
            body_sorted_position, body_sorted_velocity, body_sorted_angular_velocity,
            body_cell_start, body_grid_shape, body_grid_origin, body_grid_size[0], coarse,
            static_source, static_sorted_position, static_sorted_velocity, static_cell_start,
            static_grid_shape, static_grid_origin, static_grid_size[0], use_lists, body_list,
            body_list_count, static_list, static_list_count, box_buffer, BOX_MIN_SPHERES,
            radius, k_n, k_s, eta, mu_s, mu_k, body_mu_s, body_mu_k, mu_r, k_r, dt, cur,
            hist_count, hist_row, hist_partner, hist_shear, hist_sliding, hist_roll,
            particle_force, particle_torque)
        overflow_total += ov
        cur = 1 - cur
        bad += integrate_stage_parallel(
            body_count, dt, gx, gy, gz, particle_force, particle_torque, particle_offset,
            body_particle_start, body_mass, body_inertia_inv, body_position, body_momentum,
            body_angular_momentum, body_orientation, body_velocity, body_angular_velocity,
            particle_position, particle_velocity)
        if statics_move:
            advance_statics(static_count, static_items, dt, static_velocity, static_position,
                            static_sorted_velocity, static_sorted_position)
        if bad:
            break
        if use_lists:
            # a pair missing from the lists was farther than 2r + skin apart when they
            # were built; it can touch once the two have closed the skin between them
            since += 1
            drift = list_drift(particle_count, body_source, particle_position, list_position)
            if drift + max(drift, travel * since) >= skin:
                fresh = True
    counters[0] = particle_count + static_items
    counters[1] = bb // 2 + bs  # body-body pairs are seen from both sides
    counters[2] = overflow_total
    counters[3] = bad
    return cur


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
