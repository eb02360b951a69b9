"""Brute-force numpy versions of ``hybrid.kernels``: every vertex's distance computed
directly, no bucket grid. The tests' oracle."""

from __future__ import annotations

import math

import numpy as np

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def disc(positions, p, radius, nearest_if_empty=False):
    d2 = (positions[:, 0] - p[0]) ** 2 + (positions[:, 1] - p[1]) ** 2
    inside = np.nonzero(d2 <= radius * radius)[0]
    if len(inside) == 0 and nearest_if_empty:
        inside = np.array([int(np.argmin(d2))])
    return inside, np.sqrt(d2[inside])


def extract_lump(composite, areas, positions, p, radius, spacing, volume_max, floor=0.0):
    c = composite.copy()
    idx, d = disc(positions, p, radius)
    if len(idx) == 0:
        return c, 0.0
    want = _INV_SQRT_2PI * np.exp(-0.5 * (d / spacing) ** 2) * volume_max / len(idx)
    got = np.minimum(want, np.maximum(c[idx] - floor, 0.0) * areas[idx])
    c[idx] = np.maximum(c[idx] - got / areas[idx], 0.0)
    return c, float(got.sum())


def deposit_lump(composite, areas, positions, p, radius, volume):
    c = composite.copy()
    idx, _ = disc(positions, p, radius, nearest_if_empty=True)
    c[idx] += volume / areas[idx].sum()
    return c


def add_lump_display(display, areas, positions, lump_xz, lump_volume, radius, spacing):
    out = display.copy()
    for p, v in zip(lump_xz, lump_volume):
        if v <= 0:
            continue
        idx, d = disc(positions, p, radius, nearest_if_empty=True)
        h1 = spacing * _INV_SQRT_2PI * np.exp(-0.5 * (d / spacing) ** 2)
        bump = float(h1 @ areas[idx])
        if v < bump:
            out[idx] += h1 * (v / bump)
        else:
            out[idx] += h1 + (v - bump) / areas[idx].sum()
    return out


def activate_near(targets, paths, reach, wall_points, vertex_xz, active):
    """Every vertex particle within ``reach`` [m] in plan, and every wall particle within
    ``reach`` in space, of the path of any target (Q, 3): the segment from it to it +
    ``paths`` (Q, 3), tested one by one; ``active`` (N + W,) in place."""
    n = len(vertex_xz)
    for t, path in zip(targets, paths):
        for points, plan in ((vertex_xz, True), (wall_points, False)):
            a = (np.column_stack([points[:, 0], np.full(len(points), t[1]), points[:, 1]]) if plan
                 else points) - t
            s = path * np.array([1.0, 0.0, 1.0]) if plan else path
            length2 = float(s @ s)
            u = np.clip(a @ s / length2, 0.0, 1.0) if length2 > 0.0 else np.zeros(len(a))
            d = a - u[:, None] * s
            hit = (d ** 2).sum(axis=1) <= reach * reach
            if plan:
                active[:n] |= hit
            else:
                active[n:] |= hit
    return active


def _touch_pan(body, velocity, params, rot, origin, pan_velocity, omega, mu, radius):
    """:func:`chahan.hybrid.kernels._touch_pan` as numpy, for one body (its spheres ``body``):
    up to 16 passes, as the kernel (4 here, left behind when the kernel went to 16, passed while
    every sphere was a lump's; smaller ones in a corner need more)."""
    from chahan.grains.pan import distance

    for _ in range(16):
        q = (body - origin) @ rot
        found = [distance(params, *point) for point in q]
        d = np.array([x[0] for x in found])
        m = int(np.argmin(d))
        if d[m] >= radius:
            break
        normal = rot @ np.array(found[m][1:])
        body += normal * (radius - d[m] + 1e-9)
        metal = pan_velocity + np.cross(omega, body[m] - origin)
        u = velocity - metal
        un = float(u @ normal)
        if un < 0.0:
            t = u - un * normal
            slide = float(np.sqrt(t @ t))
            keep = max(0.0, 1.0 + mu * un / slide) if slide > 0.0 else 0.0
            velocity[:] = metal + keep * t


def fly(particles, start, velocity, landed, keeps, gravity, dt, radius, counter, pan):
    """The flight step as numpy, one body at a time, in place; returns ``gone`` (F,).
    ``radius``: each body's spheres' (F,) [m], or one for all."""
    radii = np.broadcast_to(np.asarray(radius, dtype=float), (len(start) - 1,))
    half_size, lifetime, floor = counter
    params, rotations, origins, pan_velocities, omega, mu = pan
    h = dt / len(rotations)
    gone = np.zeros(len(start) - 1, dtype=bool)
    for f in range(len(start) - 1):
        body = particles[start[f]:start[f + 1]]
        radius = radii[f]
        flying = landed[f] < 0
        if keeps[f] and not flying:
            continue
        if flying:
            for k in range(len(rotations)):
                velocity[f] += gravity[f] * h
                body += velocity[f] * h
                _touch_pan(body, velocity[f], params, rotations[k], origins[k], pan_velocities[k], omega, mu, radius)
        lowest, centre = body[:, 1].min(), body.mean(axis=0)
        if flying:
            on_counter = abs(centre[0]) <= half_size and abs(centre[2]) <= half_size
            base = 0.0 if on_counter else (floor if keeps[f] else -np.inf)
            if lowest < base + radius:
                body[:, 1] += base + radius - lowest
                velocity[f] = 0.0
                landed[f] = 0.0
        elif not keeps[f]:
            landed[f] += dt
        if not keeps[f]:
            gone[f] = landed[f] >= lifetime or lowest < -1.0 or abs(centre[0]) > 3.0 or abs(centre[2]) > 3.0
    return gone


def add_drift(positions, velocities, drift, moved, inner_radius, rows, on_rice):
    """(43)'s carried velocity as numpy: returns (velocities, drift) new."""
    carried = np.hypot(positions[:, 0], positions[:, 2]) < inner_radius
    carried[rows] &= on_rice
    now = np.where(carried[:, None], moved[None, :], 0.0)
    return (velocities - drift) + now, now


def confine_bodies(particles, particle_slot, positions, velocities, radius, pan_radius, wall_height, mu, g_normal,
                   dt):
    """:func:`chahan.hybrid.kernels.confine_bodies` as whole-array numpy, one pass at a time
    (at most 8). ``radius``: each particle's (P,) [m], or one for all. Returns new (particles,
    positions, velocities, fixed)."""
    particles, positions, velocities = particles.copy(), positions.copy(), velocities.copy()
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(particles),))
    bodies = len(positions)
    fixed = np.zeros(bodies, dtype=bool)
    for sweep in range(8):
        lift = np.zeros(bodies)
        np.maximum.at(lift, particle_slot, radius - particles[:, 1])
        push = np.zeros(bodies)
        low = particles[:, 1] < wall_height
        np.maximum.at(push, particle_slot[low],
                      np.sqrt(particles[low, 0] ** 2 + particles[low, 2] ** 2) - (pan_radius - radius[low]))
        moving = (lift > 0.0) | (push > 0.0)
        if not moving.any():
            break
        fixed |= moving
        shift = np.zeros((bodies, 3))
        up = lift > 0.0
        shift[up, 1] = lift[up]
        velocities[up & (velocities[:, 1] < 0.0), 1] = 0.0
        if sweep == 0:
            speed = np.sqrt(velocities[:, 0] ** 2 + velocities[:, 2] ** 2)
            sliding = up & (speed > 0.0)
            keep = np.maximum(0.0, 1.0 - mu * g_normal * dt / speed[sliding])
            velocities[sliding, 0] *= keep
            velocities[sliding, 2] *= keep
        rho = np.sqrt(positions[:, 0] ** 2 + positions[:, 2] ** 2)
        inward = (push > 0.0) & (rho > 0.0)
        ux, uz = positions[inward, 0] / rho[inward], positions[inward, 2] / rho[inward]
        shift[inward, 0] = -ux * (push[inward] + 1e-12)
        shift[inward, 2] = -uz * (push[inward] + 1e-12)
        outward = velocities[inward, 0] * ux + velocities[inward, 2] * uz
        v = velocities[inward]
        v[outward > 0.0, 0] -= (ux * outward)[outward > 0.0]
        v[outward > 0.0, 2] -= (uz * outward)[outward > 0.0]
        velocities[inward] = v
        positions += shift
        particles += shift[particle_slot]
    return particles, positions, velocities, fixed


def ingredients_on_rice(particles, body_start, bodies, nearest, composite, radius, sphere_radius=None):
    """:func:`chahan.hybrid.kernels.ingredients_on_rice` as numpy: returns ``out`` (I,) bool.
    ``sphere_radius`` (P,) [m]: the spheres' (None: ``radius``)."""
    own = np.full(len(particles), radius) if sphere_radius is None else np.asarray(sphere_radius, dtype=float)
    lowest = np.array([(particles[body_start[b]:body_start[b + 1], 1]
                        - own[body_start[b]:body_start[b + 1]]).min(initial=np.inf) for b in bodies])
    surface = composite[nearest]
    return (surface > 0.5 * radius) & (lowest < surface + 2.0 * radius)
