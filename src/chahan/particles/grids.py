"""Contact grids and neighbour buffers of the particle engine (SPEC §3, thesis §2.2.4, Fig. 8).

Uniform cell grids by counting sort, the items' state gathered into cell order, the searches
of the cells around a point (27 cells, or 8 of a coarse grid), the gathers of a body's box,
and Verlet lists (Verlet 1967) of fixed capacity that report how many overflowed. A grid is a
:data:`~chahan.particles.structs.Grid` tuple.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

@njit(cache=True)
def cell_coordinate(x, origin, inv_cell, n):
    c = int(math.floor((x - origin) * inv_cell))
    if c < 0 or c >= n:
        c %= n  # Python semantics: wraps into [0, n); rare (an integer division)
    return c


@njit(cache=True)
def wrap_neighbour(c, n):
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
    cx = cell_coordinate(x, origin[0], inv_cell, nx)
    cy = cell_coordinate(y, origin[1], inv_cell, shape[1])
    cz = cell_coordinate(z, origin[2], inv_cell, shape[2])
    return cx, cy, cz, 1 if (cx >= 1 and cx <= nx - 2) else 3


@njit(cache=True, inline="always")
def _row_items(cell_start, shape, cx, cy, cz, ddz, ddy, seg, nseg):
    """Item range [lo, hi) of the x-row of cells (cx - 1 .. cx + 1, cy + ddy, cz + ddz),
    or of its cell ``seg`` when it wraps (``nseg`` 3): the 27 cells around (cx, cy, cz)
    are 9 such rows."""
    nx = shape[0]
    ny = shape[1]
    base = nx * (wrap_neighbour(cy + ddy, ny) + ny * wrap_neighbour(cz + ddz, shape[2]))
    if nseg == 1:
        return cell_start[base + cx - 1], cell_start[base + cx + 2]
    c = base + wrap_neighbour(cx + seg - 1, nx)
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
    cx = cell_coordinate(x, origin[0], inv_cell, nx)
    cy = cell_coordinate(y, origin[1], inv_cell, shape[1])
    cz = cell_coordinate(z, origin[2], inv_cell, shape[2])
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
    base = nx * (wrap_neighbour(y, ny) + ny * wrap_neighbour(z, shape[2]))
    if nseg == 1:
        return cell_start[base + x0], cell_start[base + x0 + 2]
    c = base + wrap_neighbour(x0 + seg, nx)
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
def _box_items(lo, hi, margin, position, sorted_body, cell_start, shape, origin, inv_cell,
               skip_body, my_body, buf):
    """The grid positions of the items of a grid (its ``sorted_position``, now, and
    ``cell_start``, ``shape``, ``origin``) inside the box [lo, hi] (3-tuples) [m], in cell
    order, into ``buf``; with ``skip_body``, not those of body ``my_body`` (the grid's
    ``sorted_body``). Cells are visited out to ``margin`` [m] past the box: the farthest an
    item has moved since the grid was built. Returns their count: more than
    ``buf.size - 1`` when they do not fit (the caller falls back). Arrays, not the Grid: it
    runs inside a ``prange``, where each read of a tuple's array pays a reference count."""
    lo0, lo1, lo2 = lo
    hi0, hi1, hi2 = hi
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
def build_grid(count, position, active, use_mask, cell_size, grid):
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

    Outputs, into the :data:`~chahan.particles.structs.Grid` ``grid``: ``shape`` (3,)
    [cells], ``origin`` (3,) [m], ``size`` [m] (= ``cell_size``), ``cell_start`` (cells + 1,):
    the items of cell c are ``source[cell_start[c]:cell_start[c + 1]]``, in source order.
    Returns (the number of items, 1 if the cells were capped and wrap, else 0).
    """
    item_key = grid.key
    item_source = grid.item
    grid.size[0] = cell_size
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
    cell_cap = grid.cell_start.shape[0] - 1
    # +3: one padding cell each side and the partial cell at the top
    nx = min(int((hi0 - lo0) * inv_cell) + 3, 1 << 20)
    ny = min(int((hi1 - lo1) * inv_cell) + 3, 1 << 20)
    nz = min(int((hi2 - lo2) * inv_cell) + 3, 1 << 20)
    capped = 1 if nx * ny * nz > cell_cap else 0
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
    grid.shape[0] = nx
    grid.shape[1] = ny
    grid.shape[2] = nz
    grid.origin[0] = ox
    grid.origin[1] = oy
    grid.origin[2] = oz
    cells = nx * ny * nz
    for k in range(n):
        i = item_source[k]
        cx = cell_coordinate(position[i, 0], ox, inv_cell, nx)
        cy = cell_coordinate(position[i, 1], oy, inv_cell, ny)
        cz = cell_coordinate(position[i, 2], oz, inv_cell, nz)
        item_key[k] = cx + nx * (cy + ny * cz)
    _counting_sort(n, cells, item_key, item_source, grid.cell_start, grid.source)
    return n, capped


@njit(cache=True, inline="always")
def _counting_sort(n, cells, item_key, item_source, cell_start, sorted_source):
    """The ``n`` items ``item_source`` (n,), in cells ``item_key`` (n,), into
    ``sorted_source`` in cell order; ``cell_start`` (cells + 1,): each cell's first."""
    # counts, inclusive prefix (cell ends), then a reverse scatter that decrements the ends
    # into starts and keeps source order inside a cell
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


@njit(cache=True, inline="always")
def gather_body_items(particles, bodies, grid):
    """Copy the body particles' state into the order of their ``grid``, so neighbour loops
    read memory in sequence; its ``rank`` (P,): each particle's grid position."""
    for j in range(particles.count):
        p = grid.source[j]
        grid.rank[p] = j
        b = particles.body[p]
        grid.sorted_body[j] = b
        for d in range(3):
            grid.sorted_position[j, d] = particles.position[p, d]
            grid.sorted_velocity[j, d] = particles.velocity[p, d]
            grid.sorted_angular_velocity[j, d] = bodies.angular_velocity[b, d]


@njit(cache=True, inline="always")
def gather_static_items(n, statics, grid):
    """Copy the ``n`` active statics' state into the order of their ``grid``."""
    for j in range(n):
        s = grid.source[j]
        for d in range(3):
            grid.sorted_position[j, d] = statics.position[s, d]
            grid.sorted_velocity[j, d] = statics.velocity[s, d]


@njit(cache=True, inline="always")
def _partners_within(a, xi, yi, zi, cut2, position, cell_start, shape, origin, inv_cell,
                     sorted_body, my_body, out):
    """The grid positions of the items of a grid (its ``sorted_position``, ``cell_start``,
    ``shape``, ``origin``) within sqrt(cut2) of (xi, yi, zi), skipping those of body
    ``my_body`` (``sorted_body``; -1: none), into row ``a`` of ``out`` as far as it holds;
    returns how many there are. Arrays, not the Grid: it runs inside a ``prange``, where
    each read of a tuple's array pays a reference count."""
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
def build_neighbour_lists(particle_count, body_grid, static_grid, cutoff, buffers):
    """Verlet lists (Verlet 1967), into ``buffers``: for each body particle at grid position
    ``a``, the grid positions of the body particles of other bodies (``body_list`` (P, Kb))
    and of the statics (``static_list`` (P, Ks)) within ``cutoff`` = 2r + skin of it now,
    from the two grids (cells >= cutoff). A count above the capacity (Kb or Ks) means the
    list overflowed and the contact stage searches that particle's cells instead. The
    particles' positions now go to ``list_position`` (P, 3), for the skin check.
    ``prange``; each particle writes only its own rows. Returns how many body lists and how
    many statics' lists overflowed."""
    body_sorted_body = body_grid.sorted_body
    body_sorted_position = body_grid.sorted_position
    body_cell_start = body_grid.cell_start
    body_shape = body_grid.shape
    body_origin = body_grid.origin
    static_sorted_position = static_grid.sorted_position
    static_cell_start = static_grid.cell_start
    static_shape = static_grid.shape
    static_origin = static_grid.origin
    body_list = buffers.body_list
    body_list_count = buffers.body_list_count
    static_list = buffers.static_list
    static_list_count = buffers.static_list_count
    list_position = buffers.list_position
    kb = body_list.shape[1]
    ks = static_list.shape[1]
    cut2 = cutoff * cutoff
    body_inv_cell = 1.0 / body_grid.size[0]
    static_inv_cell = 1.0 / static_grid.size[0]
    body_over = 0
    static_over = 0
    for a in prange(particle_count):
        my_body = body_sorted_body[a]
        xi = body_sorted_position[a, 0]
        yi = body_sorted_position[a, 1]
        zi = body_sorted_position[a, 2]
        list_position[a, 0] = xi
        list_position[a, 1] = yi
        list_position[a, 2] = zi
        nb = _partners_within(a, xi, yi, zi, cut2, body_sorted_position, body_cell_start,
                              body_shape, body_origin, body_inv_cell, body_sorted_body,
                              my_body, body_list)
        ns = _partners_within(a, xi, yi, zi, cut2, static_sorted_position, static_cell_start,
                              static_shape, static_origin, static_inv_cell, body_sorted_body,
                              -1, static_list)
        body_list_count[a] = nb
        static_list_count[a] = ns
        body_over += 1 if nb > kb else 0
        static_over += 1 if ns > ks else 0
    return body_over, static_over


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

