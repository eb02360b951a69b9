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


def travel(heights, areas, rim_band, rim_direction, rim_weight, s, travel_max, travel_gain, downhill_cos):
    """(6) over the downhill part of the rim band, a vertex on its end (to 1e-9) counted half,
    each by the share of its cell inside the band."""
    along = rim_direction @ np.asarray(s)
    weight = np.where(np.abs(along - downhill_cos) <= 1e-9, 0.5, (along > downhill_cos).astype(float))
    h = heights[rim_band]
    rim_volume = float(np.sum((weight * rim_weight * h * areas[rim_band])[h > 0]))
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


def apply_minimum_size(heights, areas, neighbours, min_height, tie=1e-9):
    """2.1.4, Jacobi: every vertex below h_min with a neighbour higher than itself gives its
    volume to its highest neighbours (equal shares; heights within ``tie`` relative tie), all
    decided from the heights before the pass; a vertex that is the top of its patch keeps its rice,
    one with no rice around goes and (2) hands its volume to the rest."""
    before = np.asarray(heights, dtype=float)
    h = before.copy()
    if min_height <= 0:
        return h
    lost = 0.0
    lone = []
    for i in np.nonzero((before > 0) & (before < min_height))[0]:
        nb = neighbours(i)
        top = before[nb].max(initial=0.0)
        if top <= 0:  # a lone crumb: gone, its volume handed to the rest by (2)
            lone.append(i)
            lost += before[i] * areas[i]
            continue
        if top <= before[i] * (1 + tie):
            continue
        receivers = nb[before[nb] >= top * (1 - tie)]
        h[receivers] += before[i] * areas[i] / len(receivers) / areas[receivers]
        h[i] -= before[i]
    volume = h @ areas
    if lone:
        rest = h.copy()
        rest[lone] = 0.0
        kept = rest @ areas  # not volume - lost: that cancels when nearly all the rice is crumbs
        if kept > 0:  # unless crumbs are all the rice there is
            h = rest * (volume / kept)
    return h


def collapse_slopes(heights, positions, areas, edges, g, tan_repose, passes):
    """SPEC 2.8 from its definition: elevations along u = -g/|g| of the 3D surface points,
    steepness against the horizontal distance. Each pass (Jacobi) measures every steep edge's
    move m_e from the heights before it, and moves m_e^2 / max(O_src, I_dst): O the sum of m_e over
    the steep edges a vertex gives by, I over those it takes by."""
    h = np.asarray(heights, dtype=float).copy()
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
        moves = []  # (src, dst, m_e)
        demand = np.zeros(len(h))  # what each vertex is asked to give ...
        receive = np.zeros(len(h))  # ... and to take
        for i, j in edges:
            rise, horizontal = measure(i, j)
            if abs(rise) > tan_repose * horizontal and h[i] + h[j] > 0:
                src, dst = (i, j) if rise > 0 else (j, i)
                moved = (abs(rise) - tan_repose * horizontal) / (u[1] * (1 + areas[src] / areas[dst]))
                moved = max(min(moved, h[src]), 0.0)
                moves.append((src, dst, moved))
                demand[src] += moved
                receive[dst] += moved
        for src, dst, moved in moves:
            if moved > 0:
                share = moved * moved / max(demand[src], receive[dst])
                h[src] -= share
                h[dst] += share * areas[src] / areas[dst]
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
