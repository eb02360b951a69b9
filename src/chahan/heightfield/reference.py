"""Plain-numpy (and plain-Python where order matters) versions of the conventional model's
stages: the oracle the tests hold ``kernels.py`` against. Written from SPEC 2 directly,
for clarity, not speed; same arguments as the kernels, returning new arrays.
"""

from __future__ import annotations

import math

import numpy as np


def apparent_tilt(g, max_tilt):
    g = np.asarray(g, dtype=float)
    gmag = float(np.linalg.norm(g))
    horizontal = math.hypot(g[0], g[2])
    if gmag == 0.0 or horizontal <= 1e-12 * gmag:
        return gmag, 0.0, 1.0, 0.0
    return gmag, min(math.atan2(horizontal, -g[1]), max_tilt), g[0] / horizontal, g[2] / horizontal


def centroid(heights, positions, areas):
    """(3), volume-weighted: G = sum(x f A) / V."""
    w = heights * areas
    volume = w.sum()
    if volume <= 0:
        return volume, 0.0, 0.0
    return volume, (w @ positions[:, 0]) / volume, (w @ positions[:, 1]) / volume


def travel(heights, areas, rim_band, rim_direction, s, travel_max, travel_gain, downhill_cos):
    """(6) over the downhill part of the rim band."""
    downhill = (rim_direction @ np.asarray(s)) >= downhill_cos
    h = heights[rim_band]
    rim_volume = float(np.sum((h * areas[rim_band])[downhill & (h > 0)]))
    return max(travel_max - travel_gain * rim_volume, 0.0), rim_volume


def bump_height(volume, density, gmag, beta, mu_s, mu_k, bump_rate, dt):
    """(7), Coulomb form."""
    if volume <= 0 or math.tan(beta) < mu_s:
        return 0.0
    m = density * volume
    return max(m * gmag * (math.sin(beta) - mu_k * math.cos(beta)) * math.sqrt(volume) * bump_rate * dt, 0.0)


def add_deformation_surface(heights, positions, d, s, a, b):  # the kernel also returns the volume added
    """(5), (8)-(10): heights + b sqrt(1 - (L/a)^2) where L = |S.(P - D)| < a."""
    out = heights.copy()
    if a <= 0 or b <= 0:
        return out
    ell = np.abs((positions - np.asarray(d)) @ np.asarray(s))
    inside = ell < a
    out[inside] += b * np.sqrt(1.0 - (ell[inside] / a) ** 2)
    return out


def correct_volume(heights, areas, target):
    """(2): y' = (v / V) y."""
    volume = heights @ areas
    return heights.copy() if volume <= 0 else heights * (target / volume)


def uphill_scan_mass(heights, positions, s, radius, spacing, volume):
    """2.1.4's scan line from the centre uphill: at 2n points, the vertex of the nearest ring
    nearest in angle (positions are used to find it, not the ring layout)."""
    if volume <= 0:
        return 0.0
    rings = int(round(radius / spacing))
    samples = 2 * rings
    phi = math.atan2(-s[1], -s[0])
    radii = np.hypot(positions[:, 0], positions[:, 1])
    angles = np.mod(np.arctan2(positions[:, 1], positions[:, 0]), 2 * math.pi)
    total = 0.0
    for k in range(samples):
        rho = (k + 0.5) * radius / samples
        ring = min(int(rho / spacing + 0.5), rings)
        on_ring = np.nonzero(np.abs(radii - ring * spacing) < 1e-9 * radius)[0]
        gap = np.abs(np.angle(np.exp(1j * (angles[on_ring] - phi))))
        total += heights[on_ring[np.argmin(gap)]] if ring > 0 else heights[0]
    return float(np.pi * radius**2 * total / (samples * volume))


def apply_minimum_size(heights, areas, neighbours, min_height):
    """2.1.4, in vertex order (each vertex sees the heights left by those before it)."""
    h = heights.copy()
    if min_height <= 0:
        return h
    for i in range(len(h)):
        if 0 < h[i] < min_height:
            nb = neighbours(i)
            j = nb[np.argmax(h[nb])]  # first highest, as the kernel
            h[j] += h[i] * areas[i] / areas[j]
            h[i] = 0.0
    return h


def collapse_slopes(heights, positions, areas, edges, g, tan_repose, passes, reverse):
    """SPEC 2.8 from its definition: elevations along u = -g/|g| of the 3D surface points,
    steepness against the horizontal distance; each pass lists the steep edges first, then
    relaxes them one at a time in the kernel's order."""
    h = heights.copy()
    g = np.asarray(g, dtype=float)
    u = -g / np.linalg.norm(g)
    if u[1] < 0.05:
        return h

    beta = np.arccos(np.clip(u[1], -1.0, 1.0))
    blend = np.radians(10.0)  # the run blends from the tops' to the feet's below 90 deg - theta_r
    w = np.clip((beta - (np.pi / 2 - np.arctan(tan_repose) - blend)) / blend, 0.0, 1.0)

    def measure(i, j):
        pi = np.array([positions[i, 0], h[i], positions[i, 1]])
        pj = np.array([positions[j, 0], h[j], positions[j, 1]])
        rise = u @ (pi - pj)
        delta = pj - pi
        feet = np.array([delta[0], 0.0, delta[2]])
        tops_run = np.linalg.norm(delta - (u @ delta) * u)
        return rise, tops_run + w * (np.linalg.norm(feet - (u @ feet) * u) - tops_run)

    for p in range(passes):
        backward = (p % 2 == 1) != reverse
        steep = []
        for k, (i, j) in enumerate(edges):
            rise, horizontal = measure(i, j)
            if abs(rise) > tan_repose * horizontal and h[i] + h[j] > 0:
                steep.append(k)
        for k in (steep[::-1] if backward else steep):
            i, j = edges[k]
            rise, horizontal = measure(i, j)
            if abs(rise) <= tan_repose * horizontal:
                continue
            src, dst = (i, j) if rise > 0 else (j, i)
            moved = (abs(rise) - tan_repose * horizontal) / (u[1] * (1 + areas[src] / areas[dst]))
            moved = min(moved, h[src])
            h[src] -= moved
            h[dst] += moved * areas[src] / areas[dst]
    return h


def steepest_slope(heights, positions, edges, g):
    """The steepest angle [rad] of any edge with rice at either end, against the apparent
    gravity: the quantity the slope collapse bounds."""
    g = np.asarray(g, dtype=float)
    u = -g / np.linalg.norm(g)
    i, j = edges[:, 0], edges[:, 1]
    has = (heights[i] > 0) | (heights[j] > 0)
    pi = np.column_stack([positions[i, 0], heights[i], positions[i, 1]])[has]
    pj = np.column_stack([positions[j, 0], heights[j], positions[j, 1]])[has]
    delta = pj - pi
    rise = np.abs(delta @ u)
    horizontal = np.linalg.norm(delta - np.outer(delta @ u, u), axis=1)
    return float(np.max(np.arctan2(rise, horizontal))) if len(rise) else 0.0
