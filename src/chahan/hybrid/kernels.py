"""numba kernels of the proposed model's grid <-> lump conversions and display (SPEC 4).

``query`` is the tuple :meth:`chahan.geometry.RingGrid.query_buffers` gives;
``scratch`` is a preallocated int64 buffer for the radius queries. Heights [m], areas
[m^2], volumes [m^3], positions (x, z) [m] in the pan frame. ``reference.py`` holds the
brute-force numpy versions the tests compare against.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from chahan.geometry.kernels import nearest_vertex, query_disc
from chahan.grains.pan import distance

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True)
def _disc(px, pz, radius, query, scratch):
    """Vertices within ``radius``, or the nearest vertex when there are none (a lump
    beyond the rim still has somewhere to put its rice)."""
    count = query_disc(px, pz, radius, query, scratch)
    if count == 0:
        scratch[0] = nearest_vertex(px, pz, query, scratch)
        count = 1
    return count


@njit(cache=True)
def extract_lump(composite, areas, px, pz, radius, spacing, volume_max, floor, query, scratch):
    """Grid -> lump at one generation point (42); returns the volume taken [m^3].

    Each composite vertex i within ``radius`` loses the volume
    ``M_i = (1/sqrt(2 pi)) exp(-d_i^2 / 2) V_max / n`` (d_i in grid spacings, n the
    vertices within the radius), i.e. the height ``M_i / A_i``, but at most what it holds
    above ``floor`` [m] (0 on the scan line; the wall height for overflow).
    """
    positions = query[0]
    count = query_disc(px, pz, radius, query, scratch)
    taken = 0.0
    if count == 0:
        return taken
    for k in range(count):
        i = scratch[k]
        dx = (positions[i, 0] - px) / spacing
        dz = (positions[i, 1] - pz) / spacing
        want = _INV_SQRT_2PI * math.exp(-0.5 * (dx * dx + dz * dz)) * volume_max / count
        have = (composite[i] - floor) * areas[i]
        if have <= 0.0:
            continue
        got = want if want < have else have
        composite[i] -= got / areas[i]
        if composite[i] < 0.0:
            composite[i] = 0.0
        taken += got
    return taken


@njit(cache=True)
def extract_lumps(composite, areas, points, radius, spacing, volume_max, floor, query, scratch, cut_scratch, taken):
    """Grid -> lumps at every generation point of ``points`` (P, 2) at once (42), into
    ``taken`` (P,) [m^3]: each point asks each vertex within ``radius`` for the volume
    :func:`extract_lump` takes, and a vertex asked for more than it holds above ``floor`` gives
    each the same fraction of what it asked. So the cuts do not depend on the order of the
    points, which a mirror image of the tilt reverses (issue 21); one cut alone is
    :func:`extract_lump`'s to rounding. cut_scratch: (2, N) float64.
    """
    positions = query[0]
    demand = cut_scratch[0]
    share = cut_scratch[1]
    for m in range(points.shape[0]):
        taken[m] = 0.0
        count = query_disc(points[m, 0], points[m, 1], radius, query, scratch)
        for k in range(count):
            demand[scratch[k]] = 0.0
            share[scratch[k]] = -1.0  # not yet worked out
    for m in range(points.shape[0]):
        px, pz = points[m, 0], points[m, 1]
        count = query_disc(px, pz, radius, query, scratch)
        for k in range(count):
            i = scratch[k]
            dx = (positions[i, 0] - px) / spacing
            dz = (positions[i, 1] - pz) / spacing
            demand[i] += _INV_SQRT_2PI * math.exp(-0.5 * (dx * dx + dz * dz)) * volume_max / count
    for m in range(points.shape[0]):
        count = query_disc(points[m, 0], points[m, 1], radius, query, scratch)
        for k in range(count):
            i = scratch[k]
            if share[i] < 0.0:
                have = (composite[i] - floor) * areas[i]
                share[i] = 0.0 if have <= 0.0 or demand[i] <= 0.0 else min(1.0, have / demand[i])
    for m in range(points.shape[0]):
        px, pz = points[m, 0], points[m, 1]
        count = query_disc(px, pz, radius, query, scratch)
        for k in range(count):
            i = scratch[k]
            dx = (positions[i, 0] - px) / spacing
            dz = (positions[i, 1] - pz) / spacing
            got = _INV_SQRT_2PI * math.exp(-0.5 * (dx * dx + dz * dz)) * volume_max / count * share[i]
            composite[i] = max(composite[i] - got / areas[i], 0.0)
            taken[m] += got


@njit(cache=True)
def deposit_lump(composite, areas, px, pz, radius, volume, query, scratch):
    """Lump -> grid (46): the vertices within ``radius`` gain the height ``v / sum A``."""
    count = _disc(px, pz, radius, query, scratch)
    area = 0.0
    for k in range(count):
        area += areas[scratch[k]]
    rise = volume / area
    for k in range(count):
        composite[scratch[k]] += rise


@njit(cache=True)
def volume_within(heights, areas, px, pz, radius, query, scratch):
    """sum f_j A_j over the vertices within ``radius`` [m^3] (the 3.8 return test)."""
    count = query_disc(px, pz, radius, query, scratch)
    total = 0.0
    for k in range(count):
        j = scratch[k]
        total += heights[j] * areas[j]
    return total


@njit(cache=True)
def add_lump_display(display, areas, lump_xz, lump_volume, radius, spacing, query, scratch):
    """Display grid (48)-(50): each lump adds ``H_j = H_j1 + H_j2`` to the vertices within
    ``radius`` of it, carrying exactly its volume.

    ``H_j1 = h (1/sqrt(2 pi)) exp(-(d/h)^2 / 2)`` [m] (a bump of fixed shape, SPEC 4.9
    Decision); ``H_j2 = (v - sum H_j1 A_j) / sum A_j`` (an even layer with the rest); when
    ``v < sum H_j1 A_j`` the bump is scaled to carry exactly ``v`` and ``H_j2 = 0``.
    lump_xz: (L, 2); lump_volume: (L,).
    """
    # exp(-(d/h)^2 / 2) of each vertex in the disc: the bump's volume needs it before the
    # heights can be written, and the exponential is most of this kernel's work
    gauss = np.empty(scratch.shape[0])
    positions = query[0]
    for m in range(lump_xz.shape[0]):
        v = lump_volume[m]
        if v <= 0.0:
            continue
        px = lump_xz[m, 0]
        pz = lump_xz[m, 1]
        count = _disc(px, pz, radius, query, scratch)
        bump_volume = 0.0
        area = 0.0
        for k in range(count):
            j = scratch[k]
            dx = (positions[j, 0] - px) / spacing
            dz = (positions[j, 1] - pz) / spacing
            gauss[k] = math.exp(-0.5 * (dx * dx + dz * dz))
            bump_volume += spacing * _INV_SQRT_2PI * gauss[k] * areas[j]
            area += areas[j]
        if v < bump_volume:
            scale = v / bump_volume
            layer = 0.0
        else:
            scale = 1.0
            layer = (v - bump_volume) / area
        for k in range(count):
            display[scratch[k]] += scale * spacing * _INV_SQRT_2PI * gauss[k] + layer


@njit(cache=True)
def confine_bodies(particles, particle_slot, positions, velocities, radius, pan_radius, wall_height, mu, g_normal,
                   dt, fixed):
    """Keep bodies on the pan bottom (particle y >= r) and inside the wall below Y_S
    (particle radial distance <= R - r), r each particle's ``radius`` (P,) [m] (a lump's the
    thesis's, an ingredient's its own spheres'), in place on ``positions`` (B, 3) and ``velocities``
    (B, 3); the velocity into the bottom or the wall is removed, and sliding on the bottom
    loses ``mu g_n dt`` of speed (kinetic friction). particles: (P, 3), moved along with
    their bodies; particle_slot: (P,) the body row of each. A body pushed in from the wall
    moves along its own radial direction, which may not clear a particle of a wide body at
    once: up to 8 passes. fixed: (B,) bool, set where a body was moved. Returns how many."""
    bodies = positions.shape[0]
    lift = np.zeros(bodies)
    push = np.zeros(bodies)
    shift = np.zeros((bodies, 3))
    for b in range(bodies):
        fixed[b] = False
    for sweep in range(8):
        lift[:] = 0.0
        push[:] = 0.0
        for k in range(particles.shape[0]):
            b = particle_slot[k]
            below = radius[k] - particles[k, 1]
            if below > lift[b]:
                lift[b] = below
            if particles[k, 1] < wall_height:
                out = math.sqrt(particles[k, 0] ** 2 + particles[k, 2] ** 2) - (pan_radius - radius[k])
                if out > push[b]:
                    push[b] = out
        moved = False
        for b in range(bodies):
            shift[b, 0] = 0.0
            shift[b, 1] = 0.0
            shift[b, 2] = 0.0
            if lift[b] <= 0.0 and push[b] <= 0.0:
                continue
            moved = True
            fixed[b] = True
            if lift[b] > 0.0:
                shift[b, 1] = lift[b]
                if velocities[b, 1] < 0.0:
                    velocities[b, 1] = 0.0
                speed = math.sqrt(velocities[b, 0] ** 2 + velocities[b, 2] ** 2)
                if speed > 0.0 and sweep == 0:
                    keep = max(0.0, 1.0 - mu * g_normal * dt / speed)
                    velocities[b, 0] *= keep
                    velocities[b, 2] *= keep
            if push[b] > 0.0:
                rho = math.sqrt(positions[b, 0] ** 2 + positions[b, 2] ** 2)
                if rho > 0.0:
                    ux = positions[b, 0] / rho
                    uz = positions[b, 2] / rho
                    # 1e-12 m past the limit, so rounding cannot leave it a hair outside
                    shift[b, 0] = -ux * (push[b] + 1e-12)
                    shift[b, 2] = -uz * (push[b] + 1e-12)
                    outward = velocities[b, 0] * ux + velocities[b, 2] * uz
                    if outward > 0.0:
                        velocities[b, 0] -= ux * outward
                        velocities[b, 2] -= uz * outward
            positions[b, 0] += shift[b, 0]
            positions[b, 1] += shift[b, 1]
            positions[b, 2] += shift[b, 2]
        if not moved:
            break
        for k in range(particles.shape[0]):
            b = particle_slot[k]
            particles[k, 0] += shift[b, 0]
            particles[k, 1] += shift[b, 1]
            particles[k, 2] += shift[b, 2]
    count = 0
    for b in range(bodies):
        if fixed[b]:
            count += 1
    return count


@njit(cache=True, inline="always")
def _paths(particles, velocities, first_p, last_p, lead, path):
    """Each sphere's path in plan into ``path`` (5, P) (start x, z, way x, z, 1 / its length^2
    or 0); returns the box (lox, hix, loz, hiz) around the body's paths."""
    lox = loz = np.inf
    hix = hiz = -np.inf
    for q in range(first_p, last_p):
        sx = lead * velocities[q, 0]
        sz = lead * velocities[q, 2]
        length2 = sx * sx + sz * sz
        path[0, q] = particles[q, 0]
        path[1, q] = particles[q, 2]
        path[2, q] = sx
        path[3, q] = sz
        path[4, q] = 1.0 / length2 if length2 > 0.0 else 0.0
        lox = min(lox, particles[q, 0], particles[q, 0] + sx)
        hix = max(hix, particles[q, 0], particles[q, 0] + sx)
        loz = min(loz, particles[q, 2], particles[q, 2] + sz)
        hiz = max(hiz, particles[q, 2], particles[q, 2] + sz)
    return lox, hix, loz, hiz


@njit(cache=True, inline="always")
def _activate_vertices(path, first_p, last_p, px, pz, box, reach, query, active):
    """One body's walk over the buckets of its box (``reach`` wider each side, and a bucket
    around its centre (px, pz)): each vertex not active yet tested against every path without
    a branch; returns the vertex nearest the centre within a bucket, or -1."""
    positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim = query
    lox, hix, loz, hiz = box
    r2 = reach * reach
    near2 = bucket_size * bucket_size  # nearest_vertex's disc
    i0 = max(int(math.floor((min(lox - reach, px - bucket_size) - origin[0]) / bucket_size)), 0)
    i1 = min(int(math.floor((max(hix + reach, px + bucket_size) - origin[0]) / bucket_size)), bucket_dim - 1)
    j0 = max(int(math.floor((min(loz - reach, pz - bucket_size) - origin[1]) / bucket_size)), 0)
    j1 = min(int(math.floor((max(hiz + reach, pz + bucket_size) - origin[1]) / bucket_size)), bucket_dim - 1)
    best = -1
    best_d = 1e300
    for j in range(j0, j1 + 1):
        for k in range(bucket_start[j * bucket_dim + i0], bucket_start[j * bucket_dim + i1 + 1]):
            v = bucket_items[k]
            if not active[v]:
                hit = False
                for q in range(first_p, last_p):
                    # the nearest point of the path, in plan: t in [0, 1] along it
                    ax = positions[v, 0] - path[0, q]
                    az = positions[v, 1] - path[1, q]
                    t = min(max((ax * path[2, q] + az * path[3, q]) * path[4, q], 0.0), 1.0)
                    dx = ax - t * path[2, q]
                    dz = az - t * path[3, q]
                    hit |= dx * dx + dz * dz <= r2
                active[v] = hit
            dx = positions[v, 0] - px
            dz = positions[v, 1] - pz
            d = dx * dx + dz * dz
            if d <= near2 and d < best_d:
                best_d = d
                best = v
    return best


@njit(cache=True, inline="always")
def _activate_wall(t, way, reach, wall, rows, row_start, offset, active):
    """The wall particles within ``reach`` of the path from ``t`` (3,) along ``way`` (3,): each
    row searched over the arc about the path's midpoint bearing, a row farther than ``reach``
    in height not at all. ``wall`` (points (W, 3), per row); ``row_start`` each row's first
    bearing; ``offset``: the wall's first row of ``active``."""
    wall_points, wall_per_row = wall
    tx, ty, tz = t
    sx, sy, sz = way
    r2 = reach * reach
    step = 2.0 * math.pi / wall_per_row
    wall_radius = math.sqrt(wall_points[0, 0] ** 2 + wall_points[0, 2] ** 2)
    length2 = sx * sx + sy * sy + sz * sz
    inverse = 1.0 / length2 if length2 > 0.0 else 0.0
    arc = reach + 0.5 * math.sqrt(length2)
    half = wall_per_row  # wall particles searched each side of the bearing: the whole row ...
    if arc < wall_radius:  # ... unless the arc is shorter
        half = int(math.asin(arc / wall_radius) / step) + 2
    whole = 2 * half + 1 >= wall_per_row
    bearing = math.atan2(tz + 0.5 * sz, tx + 0.5 * sx)
    y_low = min(ty, ty + sy)
    y_high = max(ty, ty + sy)
    for row in range(rows):
        first = row * wall_per_row
        height = wall_points[first, 1]
        dy = height - min(max(height, y_low), y_high)
        if dy * dy > r2:
            continue  # the whole row: farther in height than reach from every point of the path
        lo = 0  # the arc's first particle in the row, and how many
        count = wall_per_row
        if not whole:
            lo = (int(math.floor((bearing - row_start[row]) / step)) - half) % wall_per_row
            count = 2 * half + 1
        for k in range(lo, lo + count):
            w = first + (k - wall_per_row if k >= wall_per_row else k)  # (no division per particle)
            ax = wall_points[w, 0] - tx
            ay = wall_points[w, 1] - ty
            az = wall_points[w, 2] - tz
            u = min(max((ax * sx + ay * sy + az * sz) * inverse, 0.0), 1.0)
            dx = ax - u * sx
            dy = ay - u * sy
            dz = az - u * sz
            active[offset + w] |= dx * dx + dy * dy + dz * dz <= r2


@njit(cache=True)
def activate_near(particles, velocities, body_start, bodies, centres, reach, lead, wall, pan_radius, query, scratch,
                  active, nearest):
    """Set ``active`` for the surface particles an ingredient may touch, whatever (47) says:
    the vertex particles (the first N, one per vertex) within ``reach`` [m] in plan of the
    path of any particle of the body slots ``bodies`` (I,) (body b owns ``particles`` (P, 3)
    rows ``body_start[b]`` .. ``body_start[b + 1]``), and the wall particles (after them)
    within ``reach`` of it in space. A particle's path is the segment from where it is to where
    its velocity (``velocities`` (P, 3) [m/s]) takes it in ``lead`` [s]: the surface it may
    meet before it is activated again. On the way, ``nearest`` (I,) gets the vertex nearest
    each body's centre (``centres`` (B, 3), in plan), as :func:`nearest_vertex` finds it.

    Vertices: one walk per body over the buckets of the box around its paths, each vertex not
    active yet tested against every path without a branch (a branch per path mispredicts; one
    on the vertex does not, as in a pile most are active already). Every vertex within
    ``reach`` of a path, and within a bucket of the centre, lies in that box; those within a
    bucket of the centre are met in :func:`nearest_vertex`'s order, so the strict minimum
    picks the same one.

    The wall: ``wall`` = (points (W, 3), particles per row); rows at one height each, evenly
    spaced in angle, counter-clockwise in (x, z) (as the model builds them). A wall particle W
    within R of a point T lies within asin(R / |W|) of T's bearing, and one within ``reach``
    of a path within ``reach`` + half its length of its midpoint; so each row is searched over
    that arc, a particle to spare each side against rounding: the same particles are set as by
    testing every one (the reference's brute force).
    """
    wall_points, wall_per_row = wall
    n_vertices = query[0].shape[0]
    rows = wall_points.shape[0] // wall_per_row if wall_per_row > 0 else 0
    row_start = np.empty(rows)  # each row's first bearing
    for row in range(rows):
        row_start[row] = math.atan2(wall_points[row * wall_per_row, 2], wall_points[row * wall_per_row, 0])
    path = np.empty((5, particles.shape[0]))
    for i in range(bodies.shape[0]):
        b = bodies[i]
        first_p = body_start[b]
        last_p = body_start[b + 1]
        box = _paths(particles, velocities, first_p, last_p, lead, path)
        px = centres[b, 0]
        pz = centres[b, 2]
        best = _activate_vertices(path, first_p, last_p, px, pz, box, reach, query, active)
        if best < 0:  # no vertex within a bucket: beyond the rim
            best = nearest_vertex(px, pz, query, scratch)
        nearest[i] = best
        if rows == 0:
            continue
        for q in range(first_p, last_p):
            tx = particles[q, 0]
            tz = particles[q, 2]
            sx = lead * velocities[q, 0]
            sz = lead * velocities[q, 2]
            # the path's plan radius is largest at an end
            if max(math.sqrt(tx * tx + tz * tz), math.sqrt((tx + sx) ** 2 + (tz + sz) ** 2)) <= pan_radius - reach:
                continue
            _activate_wall((tx, particles[q, 1], tz), (sx, lead * velocities[q, 1], sz), reach, wall, rows,
                           row_start, n_vertices, active)


@njit(cache=True)
def follow_surface(previous, current, radius, dt, points, velocities):
    """Stage 4 (3.5, SPEC 4.4 Decision): vertex particle i (the first N rows of ``points``
    and ``velocities`` (S, 3)) sits a radius under last step's composite height
    ``previous[i]`` and rises at the height's rate (current - previous) / dt [m/s]."""
    for i in range(previous.shape[0]):
        points[i, 1] = previous[i] - radius
        velocities[i, 1] = (current[i] - previous[i]) / dt


@njit(cache=True)
def beyond_rim(positions, inner_radius, wall_height, out):
    """(44)'s test for each body centre of ``positions`` (B, 3): farther than ``inner_radius``
    (R') from the axis and at or above ``wall_height`` (Y_S); into ``out`` (B,) bool.
    Returns how many."""
    count = 0
    for b in range(positions.shape[0]):
        out[b] = math.hypot(positions[b, 0], positions[b, 2]) > inner_radius and positions[b, 1] >= wall_height
        if out[b]:
            count += 1
    return count


@njit(cache=True)
def add_drift(positions, velocities, drift, moved, inner_radius, rows, on_rice):
    """(43)'s carried velocity, in place: each body's velocity (B, 3) becomes its own (less
    last step's ``drift`` (B, 3)) plus this step's, ``moved`` (3,) [m/s] for a body whose
    centre (``positions`` (B, 3)) lies within ``inner_radius`` (R') of the axis and 0 for
    one beyond; of the ingredients (slot rows ``rows`` (I,)) only those ``on_rice`` (I,) are
    carried. ``drift`` becomes this step's."""
    carried = np.empty(positions.shape[0], dtype=np.bool_)
    for b in range(positions.shape[0]):
        carried[b] = math.hypot(positions[b, 0], positions[b, 2]) < inner_radius
    for i in range(rows.shape[0]):
        carried[rows[i]] = carried[rows[i]] and on_rice[i]
    for b in range(positions.shape[0]):
        for k in range(3):
            now = moved[k] if carried[b] else 0.0
            velocities[b, k] = (velocities[b, k] - drift[b, k]) + now
            drift[b, k] = now


@njit(cache=True)
def ingredients_on_rice(particles, body_start, bodies, nearest, composite, radius, sphere_radius, out):
    """Which ingredients ride on the rice, so that (43)'s carried velocity applies to them
    (issue 8): for each body slot of ``bodies`` (I,), its lowest sphere (each of radius
    ``sphere_radius`` (P,) [m]) reaches within a diameter of the rice's particles (``radius``
    [m], r) of the rice surface under its centre (the composite height C at ``nearest``
    (I,), the vertex nearest to it, from :func:`activate_near`) and there is rice there
    (C > r/2). particles: (P, 3); body_start: (B+1,) the first particle of each body slot.
    out: (I,) bool."""
    for i in range(bodies.shape[0]):
        b = bodies[i]
        lowest = np.inf
        for p in range(body_start[b], body_start[b + 1]):
            lowest = min(lowest, particles[p, 1] - sphere_radius[p])
        surface = composite[nearest[i]]
        out[i] = surface > 0.5 * radius and lowest < surface + 2.0 * radius


@njit(cache=True, inline="always")
def _touch_pan(particles, p0, p1, velocity, f, params, rot, origin, pan_velocity, omega, mu, radius):
    """Keep body ``f`` (its spheres ``particles[p0:p1]``, world frame) out of the pan's metal:
    the pan at rotation ``rot`` (3, 3) and place ``origin`` (3,), moving at ``pan_velocity``
    (3,) and turning at ``omega`` (3,). The deepest sphere closer than ``radius`` to the metal
    (the exact distance of chahan.grains.pan) lifts the body clear along the metal's normal;
    its velocity into the metal, relative to the metal there, is removed (no bounce) and its
    sliding slowed by ``mu`` times that (Coulomb). Up to 16 passes, for a sphere in a corner or a
    lump lying across the rim's lip (4 left such lumps up to 0.9 mm in the metal: issue 21's soak).
    Returns whether it touched."""
    touched = False
    for _ in range(16):
        best = radius
        bm = -1
        bx = by = bz = 0.0
        for m in range(p0, p1):
            dx = particles[m, 0] - origin[0]
            dy = particles[m, 1] - origin[1]
            dz = particles[m, 2] - origin[2]
            qx = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
            qy = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
            qz = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
            d, nx, ny, nz = distance(params, qx, qy, qz)
            if d < best:
                best, bm, bx, by, bz = d, m, nx, ny, nz
        if bm < 0:
            break
        touched = True
        wx = rot[0, 0] * bx + rot[0, 1] * by + rot[0, 2] * bz
        wy = rot[1, 0] * bx + rot[1, 1] * by + rot[1, 2] * bz
        wz = rot[2, 0] * bx + rot[2, 1] * by + rot[2, 2] * bz
        push = radius - best + 1e-9
        for m in range(p0, p1):
            particles[m, 0] += wx * push
            particles[m, 1] += wy * push
            particles[m, 2] += wz * push
        # the metal's velocity where the sphere touches it
        rx = particles[bm, 0] - origin[0]
        ry = particles[bm, 1] - origin[1]
        rz = particles[bm, 2] - origin[2]
        sx = pan_velocity[0] + omega[1] * rz - omega[2] * ry
        sy = pan_velocity[1] + omega[2] * rx - omega[0] * rz
        sz = pan_velocity[2] + omega[0] * ry - omega[1] * rx
        ux = velocity[f, 0] - sx
        uy = velocity[f, 1] - sy
        uz = velocity[f, 2] - sz
        un = ux * wx + uy * wy + uz * wz
        if un < 0.0:
            tx = ux - un * wx
            ty = uy - un * wy
            tz = uz - un * wz
            slide = math.sqrt(tx * tx + ty * ty + tz * tz)
            keep = max(0.0, 1.0 + mu * un / slide) if slide > 0.0 else 0.0
            velocity[f, 0] = sx + keep * tx
            velocity[f, 1] = sy + keep * ty
            velocity[f, 2] = sz + keep * tz
    return touched


@njit(cache=True)
def fly(particles, start, velocity, landed, keeps, gravity, dt, radius, counter, pan, gone):
    """Everything that has left the pan, one step in the world frame, in place.

    A flying body (``landed`` < 0) falls under its ``gravity`` (F, 3) [m/s^2] in the pan's
    K sub-steps, kept out of the pan's metal after each (:func:`_touch_pan`, the pan where
    ``pan`` = (params, rotations (K, 3, 3), origins (K, 3), velocities (K, 3), omega (3,), mu)
    puts it at the end of each sub-step), and lands when its lowest sphere centre is below a
    radius (its spheres', ``radius`` (F,) [m]) above the floor: the counter (y = 0) where its
    centre lies within ``half_size`` of
    the counter's in x and z, else ``floor`` [m] for a body that ``keeps`` (an ingredient: it
    stays where it lands) and nothing for one that does not (a lump's rice falls on). It is
    lifted onto it, at rest (``landed`` = 0). A landed body that does not keep counts its
    resting time [s]. ``counter`` = (half_size, lifetime, floor). ``gone`` (F,): a body that
    does not keep has rested ``lifetime`` [s], fallen 1 m below the counter or left
    |x|, |z| <= 3 m. particles: (M, 3) every body's spheres in turn, body f's from
    ``start[f]`` (F+1,); velocity: (F, 3); landed: (F,); keeps: (F,) bool. Returns how many
    are gone."""
    half_size, lifetime, floor = counter
    params, rotations, origins, pan_velocities, omega, mu = pan
    substeps = rotations.shape[0]
    h = dt / substeps
    count = 0
    for f in range(start.shape[0] - 1):
        p0, p1 = start[f], start[f + 1]
        flying = landed[f] < 0
        gone[f] = False
        if keeps[f] and not flying:
            continue
        if flying:
            for k in range(substeps):
                for c in range(3):
                    velocity[f, c] += gravity[f, c] * h
                for m in range(p0, p1):
                    for c in range(3):
                        particles[m, c] += velocity[f, c] * h
                _touch_pan(particles, p0, p1, velocity, f, params, rotations[k], origins[k], pan_velocities[k],
                           omega, mu, radius[f])
        lowest = particles[p0, 1]
        cx = particles[p0, 0]
        cz = particles[p0, 2]
        for m in range(p0 + 1, p1):
            lowest = min(lowest, particles[m, 1])
            cx += particles[m, 0]
            cz += particles[m, 2]
        cx /= p1 - p0
        cz /= p1 - p0
        if flying:
            on_counter = abs(cx) <= half_size and abs(cz) <= half_size
            base = 0.0 if on_counter else (floor if keeps[f] else -np.inf)
            if lowest < base + radius[f]:
                lift = base + radius[f] - lowest
                for m in range(p0, p1):
                    particles[m, 1] += lift
                for k in range(3):
                    velocity[f, k] = 0.0
                landed[f] = 0.0
        elif not keeps[f]:
            landed[f] += dt
        if not keeps[f]:
            gone[f] = landed[f] >= lifetime or lowest < -1.0 or abs(cx) > 3.0 or abs(cz) > 3.0
            if gone[f]:
                count += 1
    return count


@njit(cache=True)
def clear_pan(particles, start, velocity, first, params, rot, origin, pan_velocity, omega, mu, radius):
    """:func:`_touch_pan` for the bodies from ``first`` on (those that have just left the pan,
    at its pose now: one over the rim may overlap its lip; ``radius`` (F,) [m] each body's
    spheres'). Returns how many touched."""
    count = 0
    for f in range(first, start.shape[0] - 1):
        if _touch_pan(particles, start[f], start[f + 1], velocity, f, params, rot, origin, pan_velocity, omega, mu,
                      radius[f]):
            count += 1
    return count


@njit(cache=True)
def toss_cut(heights, areas, thrown, px, pz, radius, volume_max, query, scratch):
    """Rice thrown off the pan at one point: the vertices within ``radius`` of (px, pz) where
    ``thrown`` (N,) lose all their rice, or the same share of it each when that is more than
    ``volume_max`` [m^3] (one lump's most, V_max of (42)). In place on ``heights`` (N,) [m].
    Returns (volume taken [m^3], its centroid x, z [m], the highest column it came from [m])."""
    positions = query[0]
    count = query_disc(px, pz, radius, query, scratch)
    have = 0.0
    top = 0.0
    for k in range(count):
        i = scratch[k]
        if thrown[i] and heights[i] > 0.0:
            have += heights[i] * areas[i]
            top = max(top, heights[i])
    if have <= 0.0:
        return 0.0, px, pz, 0.0
    share = volume_max / have if volume_max < have else 1.0
    taken = 0.0
    cx = 0.0
    cz = 0.0
    for k in range(count):
        i = scratch[k]
        if thrown[i] and heights[i] > 0.0:
            got = share * heights[i] * areas[i]
            heights[i] = 0.0 if share >= 1.0 else heights[i] - share * heights[i]
            taken += got
            cx += got * positions[i, 0]
            cz += got * positions[i, 1]
    return taken, cx / taken, cz / taken, top


@njit(cache=True)
def min_distance(a, b):
    """The smallest distance [m] from a row of ``a`` (P, 3) to a row of ``b`` (Q, 3); inf
    when either is empty (placing a new body clear of the others)."""
    best = np.inf
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            dx = a[i, 0] - b[j, 0]
            dy = a[i, 1] - b[j, 1]
            dz = a[i, 2] - b[j, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d < best:
                best = d
    return best



@njit(cache=True, inline="always")
def _closing(xi, vi, xj, vj, reach, horizon, trigger, kick):
    """Whether spheres at xi, xj (3,) [m] moving at vi, vj (3,) [m/s] may touch (centres ``reach``
    apart) within ``horizon`` [s] closing faster than ``trigger`` [m/s], ``kick`` [m/s] the most the
    step may add to their closing speed: their closing speed along the line of centres now, plus
    ``kick``, above the trigger, and the gap within what the relative speed plus ``kick`` covers."""
    dx, dy, dz = xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]
    ux, uy, uz = vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    u = math.sqrt(ux * ux + uy * uy + uz * uz)
    if d - reach > (u + kick) * horizon or d == 0.0:
        return False
    return (ux * dx + uy * dy + uz * dz) / d + kick > trigger


@njit(cache=True)
def impact_ahead(particle_position, particle_velocity, particle_body, particle_count, static_position,
                 static_velocity, static_active, static_count, radius, horizon, trigger, kick):
    """Whether some body particle may meet a partner (another body's particle, or an active static)
    within ``horizon`` [s] closing faster than ``trigger`` [m/s] (:func:`_closing`; ``kick`` [m/s]:
    gravity's |g| dt, which a body gains against a static; between bodies it cancels, but the
    contacts' pushes do not, so it is added to both). A World's state arrays (the first
    ``particle_count`` and ``static_count`` rows live). Brute force over the pairs of a sphere that
    is fast enough at all (its speed plus the fastest partner's plus ``kick`` above the trigger)."""
    vb = 0.0
    for i in range(particle_count):
        vb = max(vb, math.sqrt(particle_velocity[i, 0] ** 2 + particle_velocity[i, 1] ** 2
                               + particle_velocity[i, 2] ** 2))
    vs = 0.0
    for j in range(static_count):
        if static_active[j]:
            vs = max(vs, math.sqrt(static_velocity[j, 0] ** 2 + static_velocity[j, 1] ** 2
                                   + static_velocity[j, 2] ** 2))
    reach = 2.0 * radius
    for i in range(particle_count):
        xi, vi = particle_position[i], particle_velocity[i]
        x0, x1, x2 = xi[0], xi[1], xi[2]
        speed = math.sqrt(vi[0] ** 2 + vi[1] ** 2 + vi[2] ** 2)
        if speed + max(vb, vs) + kick <= trigger:
            continue
        if speed + vs + kick > trigger:
            # |vi - vj| <= speed + vs: a partner farther off than this along an axis is farther than
            # _closing's gap test allows (the margin outweighs the rounding), and is passed over
            # without its square roots
            far = reach + (speed + vs + kick) * horizon * (1.0 + 1e-9)
            for j in range(static_count):
                if static_active[j] and abs(static_position[j, 0] - x0) <= far \
                        and abs(static_position[j, 1] - x1) <= far and abs(static_position[j, 2] - x2) <= far \
                        and _closing(xi, vi, static_position[j], static_velocity[j], reach, horizon, trigger, kick):
                    return True
        far = reach + (speed + vb + kick) * horizon * (1.0 + 1e-9)
        for j in range(particle_count):
            if particle_body[j] != particle_body[i] and abs(particle_position[j, 0] - x0) <= far \
                    and abs(particle_position[j, 1] - x1) <= far and abs(particle_position[j, 2] - x2) <= far \
                    and _closing(xi, vi, particle_position[j], particle_velocity[j], reach, horizon, trigger, kick):
                return True
    return False
