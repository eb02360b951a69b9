"""numba kernels of the proposed model's grid <-> lump conversions and display (SPEC 4).

``query`` stands for the six arrays of :meth:`chahan.geometry.RingGrid.query_buffers`;
``scratch`` is a preallocated int64 buffer for the radius queries. Heights [m], areas
[m^2], volumes [m^3], positions (x, z) [m] in the pan frame. ``reference.py`` holds the
brute-force numpy versions the tests compare against.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from chahan.geometry.kernels import nearest_vertex, query_disc

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True)
def _disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim, scratch):
    """Vertices within ``radius``, or the nearest vertex when there are none (a lump
    beyond the rim still has somewhere to put its rice)."""
    count = query_disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                       scratch)
    if count == 0:
        scratch[0] = nearest_vertex(px, pz, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                                    scratch)
        count = 1
    return count


@njit(cache=True)
def extract_lump(composite, areas, px, pz, radius, spacing, volume_max, floor, positions, bucket_start,
                 bucket_items, origin, bucket_size, bucket_dim, scratch):
    """Grid -> lump at one generation point (42); returns the volume taken [m^3].

    Each composite vertex i within ``radius`` loses the volume
    ``M_i = (1/sqrt(2 pi)) exp(-d_i^2 / 2) V_max / n`` (d_i in grid spacings, n the
    vertices within the radius), i.e. the height ``M_i / A_i``, but at most what it holds
    above ``floor`` [m] (0 on the scan line; the wall height for overflow).
    """
    count = query_disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                       scratch)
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
def deposit_lump(composite, areas, px, pz, radius, volume, positions, bucket_start, bucket_items, origin,
                 bucket_size, bucket_dim, scratch):
    """Lump -> grid (46): the vertices within ``radius`` gain the height ``v / sum A``."""
    count = _disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim, scratch)
    area = 0.0
    for k in range(count):
        area += areas[scratch[k]]
    rise = volume / area
    for k in range(count):
        composite[scratch[k]] += rise


@njit(cache=True)
def volume_within(heights, areas, px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size,
                  bucket_dim, scratch):
    """sum f_j A_j over the vertices within ``radius`` [m^3] (the 3.8 return test)."""
    count = query_disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                       scratch)
    total = 0.0
    for k in range(count):
        j = scratch[k]
        total += heights[j] * areas[j]
    return total


@njit(cache=True)
def add_lump_display(display, areas, lump_xz, lump_volume, radius, spacing, positions, bucket_start, bucket_items,
                     origin, bucket_size, bucket_dim, scratch):
    """Display grid (48)-(50): each lump adds ``H_j = H_j1 + H_j2`` to the vertices within
    ``radius`` of it, carrying exactly its volume.

    ``H_j1 = h (1/sqrt(2 pi)) exp(-(d/h)^2 / 2)`` [m] (a bump of fixed shape, SPEC 4.9
    Decision); ``H_j2 = (v - sum H_j1 A_j) / sum A_j`` (an even layer with the rest); when
    ``v < sum H_j1 A_j`` the bump is scaled to carry exactly ``v`` and ``H_j2 = 0``.
    lump_xz: (L, 2); lump_volume: (L,).
    """
    for m in range(lump_xz.shape[0]):
        v = lump_volume[m]
        if v <= 0.0:
            continue
        px = lump_xz[m, 0]
        pz = lump_xz[m, 1]
        count = _disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                      scratch)
        bump_volume = 0.0
        area = 0.0
        for k in range(count):
            j = scratch[k]
            dx = (positions[j, 0] - px) / spacing
            dz = (positions[j, 1] - pz) / spacing
            bump_volume += spacing * _INV_SQRT_2PI * math.exp(-0.5 * (dx * dx + dz * dz)) * areas[j]
            area += areas[j]
        if v < bump_volume:
            scale = v / bump_volume
            layer = 0.0
        else:
            scale = 1.0
            layer = (v - bump_volume) / area
        for k in range(count):
            j = scratch[k]
            dx = (positions[j, 0] - px) / spacing
            dz = (positions[j, 1] - pz) / spacing
            display[j] += scale * spacing * _INV_SQRT_2PI * math.exp(-0.5 * (dx * dx + dz * dz)) + layer


@njit(cache=True)
def warped_volume(previous, current, areas, occupied_height, distance, positions, bucket_start, bucket_items, origin,
                  bucket_size, bucket_dim, scratch):
    """The warp metric (issue 4): volume that appeared this step at vertices farther than
    ``distance`` from every vertex that held rice (height > occupied_height) the step before."""
    total = 0.0
    for i in range(current.shape[0]):
        gain = current[i] - previous[i]
        if gain <= 0.0 or current[i] <= occupied_height:
            continue
        count = query_disc(positions[i, 0], positions[i, 1], distance, positions, bucket_start, bucket_items,
                           origin, bucket_size, bucket_dim, scratch)
        near = False
        for k in range(count):
            if previous[scratch[k]] > occupied_height:
                near = True
                break
        if not near:
            total += gain * areas[i]
    return total


@njit(cache=True)
def confine_bodies(particles, particle_slot, positions, velocities, radius, pan_radius, wall_height, mu, g_normal,
                   dt, fixed):
    """Keep bodies on the pan bottom (particle y >= r) and inside the wall below Y_S
    (particle radial distance <= R - r), in place on ``positions`` (B, 3) and ``velocities``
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
            below = radius - particles[k, 1]
            if below > lift[b]:
                lift[b] = below
            if particles[k, 1] < wall_height:
                out = math.sqrt(particles[k, 0] ** 2 + particles[k, 2] ** 2) - (pan_radius - radius)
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


@njit(cache=True)
def activate_near(targets, reach, wall_points, pan_radius, positions, bucket_start, bucket_items, origin,
                  bucket_size, bucket_dim, scratch, active):
    """Set ``active`` for the surface particles an ingredient may touch, whatever (47) says:
    the vertex particles (the first N, one per vertex) within ``reach`` [m] of any target
    (Q, 3) in plan, and the wall particles (W, 3; after them) within ``reach`` in space."""
    n_vertices = positions.shape[0]
    r2 = reach * reach
    for q in range(targets.shape[0]):
        tx = targets[q, 0]
        ty = targets[q, 1]
        tz = targets[q, 2]
        count = query_disc(tx, tz, reach, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim,
                           scratch)
        for m in range(count):
            active[scratch[m]] = True
        if math.sqrt(tx * tx + tz * tz) > pan_radius - reach:
            for w in range(wall_points.shape[0]):
                dx = wall_points[w, 0] - tx
                dy = wall_points[w, 1] - ty
                dz = wall_points[w, 2] - tz
                if dx * dx + dy * dy + dz * dz <= r2:
                    active[n_vertices + w] = True
