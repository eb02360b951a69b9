"""numba kernels of the conventional heightfield model (SPEC 2, thesis 2.1).

One stage a function, each citing the thesis equation it implements; ``conventional_step``
runs them in SPEC 2's order in one compiled call, so a step costs no Python per stage.
``chahan.heightfield.reference`` holds a plain-numpy version of every stage: the tests'
oracle. Arrays: N vertices, E edges; heights [m], positions [m], areas [m^2].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros


# Indices into the packed parameter vector (see ConventionalParams.packed()).
P_DT = 0
P_DENSITY = 1
P_MU_S = 2
P_MU_K = 3
P_TRAVEL = 4          # T_a [m]
P_TRAVEL_GAIN = 5     # k_a [1/m^2]: travel lost per m^3 on the downhill rim
P_DOWNHILL_COS = 6
P_BUMP_RATE = 7       # T_b [1/(N m^1.5 s)]
P_MAX_TILT = 8        # [rad]
P_COLLAPSE = 9        # 1.0 on, 0.0 off
P_TAN_REPOSE = 10
P_COLLAPSE_PASSES = 11
P_MIN_HEIGHT = 12     # h_min [m]
P_NOISE_THRESHOLD = 13
P_SPACING = 14        # h = R/n [m], for the scan line's samples
P_NOISE_AMPLITUDE = 15  # [m]
P_SURFACE = 16        # 0.0 the thesis's half elliptic cylinder, 1.0 the lab's half-ellipsoid
P_ELLIPSOID_WIDTH = 17  # the half-ellipsoid's semi-axis across S, in standard deviations of the rice across S
P_NEGATIVE = 18       # 1.0: the surface is cut out of the rice at its uphill edge instead of added
P_COLLAPSE_TOLERANCE = 19  # [m] the collapse's passes stop once none moves more than this
P_CRUMB_VOLUME = 20   # [m^3] a patch apart from the bulk holding at most this slides on the bare pan
P_LOOSE_HEIGHT = 21   # [m] rice thinner than this (a grain) is loose grains on the metal, not a layer
PARAM_COUNT = 22

SURFACE_CYLINDER = 0.0
SURFACE_ELLIPSOID = 1.0

# Indices into the diagnostics vector each step writes.
D_VOLUME = 0          # volume before the step [m^3]
D_GX = 1              # centroid G (3) [m]
D_GZ = 2
D_TRAVEL = 3          # a (6) [m]
D_BUMP = 4            # b (7) [m]
D_DX = 5              # D = G + a S (5) [m]
D_DZ = 6
D_SX = 7              # S (4)
D_SZ = 8
D_BETA = 9            # tilt of the apparent gravity [rad]
D_GMAG = 10           # |g_app| [m/s^2]
D_NOISE_CONDITION = 11  # 1.0 when the noise condition of 2.1.4 holds
D_RIM_FRACTION = 12   # fraction of the volume on the downhill rim band (6)
D_SCAN_MASS = 13      # mass on the uphill half of the scan line, relative to an even layer's (2.1.4)
D_NOISE_APPLIED = 14  # 1.0 when noise was added this step
D_SURFACE_WIDTH = 15  # the half-ellipsoid's semi-axis c across S [m]; 0 for the cylinder
D_SURFACE_SIGN = 16   # +1 the surface was added at D, -1 cut out at the rice's uphill edge (negative)
D_CUT_X = 17          # the negative surface's centre [m] (G when it was not cut)
D_CUT_Z = 18
D_COLLAPSE_PASSES = 19  # passes the slope collapse made this step (it stops at collapse_passes)
D_COLLAPSE_LAST = 20    # the largest share its last pass moved [m] (settled when <= collapse_tolerance)
DIAG_COUNT = 21

# Values this close (relative, or absolute for cosines) count as equal where a stage picks by
# comparing them: mirror images of a vertex hold equal heights and lie at equal angles only to
# rounding, and a tie broken by rounding (or by vertex order) would send the rice one way round
# the pan (issue 21).
_TIE = 1e-9


@njit(cache=True)
def apparent_tilt(gx, gy, gz, max_tilt):
    """|g_app|, tilt beta and downhill direction S = (cos a, sin a) (4) of the apparent gravity.

    beta is the angle between g_app and the pan's -normal (SPEC 1), clamped to ``max_tilt``.
    With no sideways component S is (1, 0) and beta is 0.
    """
    gmag = math.sqrt(gx * gx + gy * gy + gz * gz)
    horizontal = math.sqrt(gx * gx + gz * gz)
    if gmag == 0.0 or horizontal <= 1e-12 * gmag:
        return gmag, 0.0, 1.0, 0.0
    beta = math.atan2(horizontal, -gy)
    if beta > max_tilt:
        beta = max_tilt
    return gmag, beta, gx / horizontal, gz / horizontal


@njit(cache=True)
def centroid(heights, positions, areas):
    """Volume V = sum f_i A_i and the volume-weighted centroid G (3) (SPEC 2.1 Decision)."""
    volume = 0.0
    mx = 0.0
    mz = 0.0
    for i in range(heights.shape[0]):
        w = heights[i] * areas[i]
        volume += w
        mx += w * positions[i, 0]
        mz += w * positions[i, 1]
    if volume <= 0.0:
        return volume, 0.0, 0.0
    return volume, mx / volume, mz / volume


@njit(cache=True)
def travel(heights, areas, rim_band, rim_direction, rim_weight, sx, sz, travel_max, travel_gain, downhill_cos):
    """Travel a of the deformation surface (6) and the volume on the downhill rim.

    ``a = T_a - k_a * (volume on the downhill rim band)`` when positive, else 0.
    rim_band: (M,) vertex indices within the rim band; rim_direction: (M, 2) their unit
    directions P/|P|; rim_weight: (M,) the share of each one's cell inside the band. Only those
    with (P/|P|).S >= downhill_cos count (SPEC 2.2 Decision).
    """
    rim_volume = 0.0
    for k in range(rim_band.shape[0]):
        i = rim_band[k]
        along = rim_direction[k, 0] * sx + rim_direction[k, 1] * sz
        # a vertex on the arc's end (to rounding) counts half: at the default 60 deg a tilt toward
        # a corner of the mesh puts rim vertices exactly there, and rounding alone decided whether
        # a tilt and its mirror image counted them (issue 21)
        weight = 0.5 if abs(along - downhill_cos) <= _TIE else (1.0 if along > downhill_cos else 0.0)
        if heights[i] > 0.0:
            rim_volume += weight * rim_weight[k] * heights[i] * areas[i]
    a = travel_max - travel_gain * rim_volume
    if a < 0.0:
        a = 0.0
    return a, rim_volume


@njit(cache=True)
def bump_height(volume, density, gmag, beta, mu_s, mu_k, bump_rate, dt):
    """Bump height b (7), Coulomb form (SPEC 2.3 Decision), T_b as a rate times dt.

    ``b = m g (sin beta - mu' cos beta) sqrt(V) T_b dt`` when ``tan beta >= mu``, else 0.
    """
    if volume <= 0.0 or math.tan(beta) < mu_s:
        return 0.0
    mass = density * volume
    b = mass * gmag * (math.sin(beta) - mu_k * math.cos(beta)) * math.sqrt(volume) * bump_rate * dt
    if b < 0.0:
        b = 0.0
    return b


@njit(cache=True)
def add_deformation_surface(heights, positions, areas, dx, dz, sx, sz, a, b):
    """Add the half-elliptic cylinder (5), (8)-(10): axis perpendicular to S through D.

    ``L = |S.(P - D)|`` (9); where ``L < a`` the height grows by ``b sqrt(1 - (L/a)^2)`` (10).
    The cylinder is 2R long, so it spans the whole pan (SPEC 2.4 Decision). Returns the
    volume added [m^3].
    """
    added = 0.0
    if a <= 0.0 or b <= 0.0:
        return added
    for i in range(heights.shape[0]):
        ell = abs(sx * (positions[i, 0] - dx) + sz * (positions[i, 1] - dz))
        if ell < a:
            q = ell / a
            y = b * math.sqrt(1.0 - q * q)
            heights[i] += y
            added += y * areas[i]
    return added


@njit(cache=True)
def spread_across(heights, positions, areas, volume, gxc, gzc, sx, sz):
    """The volume-weighted standard deviation [m] of the rice across S (along T = (-S_z, S_x))
    about the centroid: how wide the pile is, for the half-ellipsoid's semi-axis across S."""
    if volume <= 0.0:
        return 0.0
    total = 0.0
    for i in range(heights.shape[0]):
        t = -sz * (positions[i, 0] - gxc) + sx * (positions[i, 1] - gzc)
        total += heights[i] * areas[i] * t * t
    return math.sqrt(max(total / volume, 0.0))


@njit(cache=True)
def add_half_ellipsoid(heights, positions, areas, dx, dz, sx, sz, a, c, b):
    """The lab's half-ellipsoid deformation surface (Funahashi lab, 2013): centre D, semi-axes
    a along S, c across S, height b; where ``q^2 = (L/a)^2 + (L_T/c)^2 < 1`` (L = S.(P - D),
    L_T = T.(P - D), T = (-S_z, S_x)) the height grows by ``b sqrt(1 - q^2)``. Its volume is
    (2/3) pi a b c where it lies inside the pan. Returns the volume added [m^3]."""
    added = 0.0
    if a <= 0.0 or b <= 0.0 or c <= 0.0:
        return added
    for i in range(heights.shape[0]):
        px = positions[i, 0] - dx
        pz = positions[i, 1] - dz
        along = (sx * px + sz * pz) / a
        across = (-sz * px + sx * pz) / c
        q2 = along * along + across * across
        if q2 < 1.0:
            y = b * math.sqrt(1.0 - q2)
            heights[i] += y
            added += y * areas[i]
    return added


@njit(cache=True)
def uphill_edge(heights, positions, gxc, gzc, sx, sz):
    """How far [m] the rice reaches uphill of its centroid G along S: the least S.(P - G) over
    the vertices holding rice (<= 0; 0 with none)."""
    edge = 0.0
    for i in range(heights.shape[0]):
        if heights[i] > 0.0:
            s = sx * (positions[i, 0] - gxc) + sz * (positions[i, 1] - gzc)
            if s < edge:
                edge = s
    return edge


@njit(cache=True)
def cut_surface(heights, positions, areas, dx, dz, sx, sz, a, c, b, volume):
    """The negative deformation surface: the same shape as the positive one (the cylinder when
    ``c`` <= 0, else the half-ellipsoid) centred at (dx, dz), taken away from the rice, each
    vertex losing at most what it holds, and all of it at most half the ``volume`` (so (2)
    always has rice to scale back up). Returns the volume taken [m^3] (>= 0)."""
    taken = 0.0
    if a <= 0.0 or b <= 0.0:
        return taken
    for apply in range(2):
        # the first pass measures what the cut would take, the second takes it, scaled down
        # where it would take more than half the rice
        scale = 1.0 if apply == 0 or taken <= 0.5 * volume else 0.5 * volume / taken
        if apply == 1 and taken <= 0.0:
            return 0.0
        total = 0.0
        for i in range(heights.shape[0]):
            px = positions[i, 0] - dx
            pz = positions[i, 1] - dz
            along = (sx * px + sz * pz) / a
            q2 = along * along
            if c > 0.0:
                across = (-sz * px + sx * pz) / c
                q2 += across * across
            if q2 < 1.0:
                y = scale * min(b * math.sqrt(1.0 - q2), heights[i])
                if y > 0.0:
                    if apply == 1:
                        heights[i] -= y
                    total += y * areas[i]
        taken = total
    return taken


@njit(cache=True)
def deform(heights, positions, areas, gxc, gzc, sx, sz, a, b, volume, params):
    """Stage 4 of SPEC 2 with the surface the config picks; returns (the volume after it [m^3],
    the ellipsoid's c [m] or 0, the sign: +1 added at D = G + a S (5), -1 cut at the rice's uphill
    edge, and the centre (x, z) [m] of the cut, G when there was none).

    The thesis's half elliptic cylinder added at D, bit for bit as before; the lab's
    half-ellipsoid, c = ``P_ELLIPSOID_WIDTH`` standard deviations of the rice across S; the
    negative surface of either shape centred on the rice's uphill edge (where it ends along -S,
    on G's line), so it erodes the pile's tail, and (2) hands the volume back in proportion to
    height, mostly downhill. (Cut at G - a S instead, it digs a moat that the rice beyond it
    never crosses: at 25 deg the centroid stopped 12 mm from the centre.)
    """
    dx = gxc + a * sx                                                                # (5)
    dz = gzc + a * sz
    c = 0.0
    if params[P_SURFACE] == SURFACE_ELLIPSOID:
        c = params[P_ELLIPSOID_WIDTH] * spread_across(heights, positions, areas, volume, gxc, gzc, sx, sz)
        if c <= 0.0:
            return volume, c, 1.0, gxc, gzc
    if params[P_NEGATIVE] > 0.0:
        edge = uphill_edge(heights, positions, gxc, gzc, sx, sz)
        taken = cut_surface(heights, positions, areas, gxc + edge * sx, gzc + edge * sz, sx, sz, a, c, b, volume)
        return volume - taken, c, -1.0, gxc + edge * sx, gzc + edge * sz
    if c > 0.0:
        return volume + add_half_ellipsoid(heights, positions, areas, dx, dz, sx, sz, a, c, b), c, 1.0, gxc, gzc
    added = add_deformation_surface(heights, positions, areas, dx, dz, sx, sz, a, b)  # (8)-(10)
    return volume + added, c, 1.0, gxc, gzc


@njit(cache=True)
def rescale(heights, volume, target_volume):
    """Volume correction (2) when the volume V is known: ``y' = (v / V) y``."""
    if volume <= 0.0:
        return
    scale = target_volume / volume
    for i in range(heights.shape[0]):
        heights[i] *= scale


@njit(cache=True)
def correct_volume(heights, areas, target_volume):
    """Volume correction (2): ``y' = (v / V) y`` so the volume is ``target_volume`` again."""
    volume = 0.0
    for i in range(heights.shape[0]):
        volume += heights[i] * areas[i]
    if volume <= 0.0:
        return
    scale = target_volume / volume
    for i in range(heights.shape[0]):
        heights[i] *= scale


@njit(cache=True)
def ring_vertex(rho, phi, ring_start, rings, spacing):
    """The vertex at the ring nearest to radius ``rho`` [m] and, on it, nearest to the angle
    ``phi`` [rad]: ring k has 6k vertices at angles 2 pi j / 6k (an O(1) look-up)."""
    k = int(rho / spacing + 0.5)
    if k <= 0:
        return 0
    if k > rings:
        k = rings
    m = 6 * k
    j = int(math.floor(phi / (2.0 * math.pi) * m + 0.5)) % m
    return ring_start[k] + j


@njit(cache=True)
def uphill_scan_mass(heights, sx, sz, ring_start, rings, spacing, volume):
    """The mass on the scan line of 2.1.4: the line through the pan centre parallel to S,
    walked from the centre uphill (-S) to the rim. Returns the integral of the height along
    it relative to an even layer's, ``(int f ds) / ((V / (pi R^2)) R)``: 0 with the rice all
    downhill, 2/3 of its peak for a centred mound, well above 1 with the rice piled uphill.

    The height at each of 2n sample points is its ring vertex's (:func:`ring_vertex`), so the
    measure means the same at every grid size, unlike a band of vertices.
    """
    if volume <= 0.0:
        return 0.0
    radius = rings * spacing
    samples = 2 * rings
    phi = math.atan2(-sz, -sx)
    if phi < 0.0:
        phi += 2.0 * math.pi
    total = 0.0
    for k in range(samples):
        s = (k + 0.5) * radius / samples
        total += heights[ring_vertex(s, phi, ring_start, rings, spacing)]
    return math.pi * radius * radius * total / (samples * volume)


@njit(cache=True)
def next_uniform(rng_state):
    """A uniform number in [0, 1) from xorshift64* (state: uint64 array of 1, never 0)."""
    x = rng_state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng_state[0] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def add_noise(heights, areas, amplitude, rng_state):
    """Noise interpolation (2.1.4): a small random height in [0, amplitude) on every vertex.
    Returns the volume added [m^3]."""
    added = 0.0
    for i in range(heights.shape[0]):
        y = amplitude * next_uniform(rng_state)
        heights[i] += y
        added += y * areas[i]
    return added


@njit(cache=True, inline="always")
def _is_low(h, min_height):
    """Whether a height is rice below h_min (0 < h < h_min), branch-free."""
    return (h > 0.0) & (h < min_height)


@njit(cache=True)
def apply_minimum_size(heights, areas, neighbour_start, neighbour_index, min_height, before):
    """Minimum size (2.1.4): a vertex lower than h_min gives its volume to its highest
    neighbour (SPEC 2.7 Decision), shared equally between neighbours that tie for highest, and
    keeps what it is given meanwhile; a lone one, with no rice around, goes, its volume handed to
    the rest by (2) (unless crumbs are all the rice there is). Volume-exact.

    Jacobi, not in vertex order: every vertex decides from the heights before the pass
    (``before`` (N,), scratch), so the outcome does not depend on how the vertices are numbered
    and a tilt's mirror images give mirror-image rice (issue 21). A low vertex with no higher
    neighbour keeps its rice: it is the top of a thin patch that the rest of the patch runs
    into. (Gauss-Seidel in vertex order merged such a patch in one pass, but which way depended
    on the numbering; lone crumbs wandered off toward the lower-numbered neighbour.) Few vertices
    are low, so they are found 64 at a time as a bit mask (a loop LLVM vectorises) and only
    the set bits visited.
    """
    if min_height <= 0.0:
        return
    count = heights.shape[0]
    lost = 0.0
    for i in range(count):
        before[i] = heights[i]
    for c in range((count + 63) // 64):
        base = 64 * c
        mask = np.uint64(0)
        if base + 64 <= count:
            for b in range(64):
                mask |= np.uint64(_is_low(before[base + b], min_height)) << np.uint64(b)
        else:
            for b in range(count - base):
                mask |= np.uint64(_is_low(before[base + b], min_height)) << np.uint64(b)
        while mask:
            i = base + trailing_zeros(mask)
            mask &= mask - np.uint64(1)
            h = before[i]
            top = 0.0
            for k in range(neighbour_start[i], neighbour_start[i + 1]):
                top = max(top, before[neighbour_index[k]])
            if top <= 0.0:
                # a lone crumb, no rice around: it goes below, and (2)'s rescale hands its volume
                # to the rest (in vertex order it wandered to a dry neighbour, toward the centre)
                lost += h * areas[i]
                continue
            if top <= h * (1.0 + _TIE):
                continue  # the top of its patch: the patch runs into it
            ties = 0
            for k in range(neighbour_start[i], neighbour_start[i + 1]):
                ties += before[neighbour_index[k]] >= top * (1.0 - _TIE)
            share = h * areas[i] / ties
            for k in range(neighbour_start[i], neighbour_start[i + 1]):
                j = neighbour_index[k]
                if before[j] >= top * (1.0 - _TIE):
                    heights[j] += share / areas[j]
            heights[i] -= h  # what it was given this pass stays (>= 0: h was added to it, or it is h)
    if lost <= 0.0:
        return
    volume = 0.0
    kept = 0.0  # the rest, summed as it stands: volume - lost cancels when nearly all is crumbs
    for i in range(count):
        volume += heights[i] * areas[i]
        if not _is_lone(before, neighbour_start, neighbour_index, i, min_height):
            kept += heights[i] * areas[i]
    if kept <= 0.0:
        return  # crumbs are all the rice there is (an almost empty pan): they stay
    for i in range(count):
        if _is_lone(before, neighbour_start, neighbour_index, i, min_height):
            heights[i] -= before[i]
    rescale(heights, kept, volume)                                                       # (2)


@njit(cache=True, inline="always")
def _is_lone(before, neighbour_start, neighbour_index, i, min_height):
    """A vertex below h_min with no rice around (apply_minimum_size's lone crumb)."""
    if not _is_low(before[i], min_height):
        return False
    for k in range(neighbour_start[i], neighbour_start[i + 1]):
        if before[neighbour_index[k]] > 0.0:
            return False
    return True


@njit(cache=True)
def slide_crumbs(heights, positions, areas, neighbour_start, neighbour_index, sx, sz, max_volume, loose_height,
                 label, stack, patch_volume, before):
    """Rice on the bare pan slides (ours, issue 21). A layer at least a grain thick
    (``loose_height``) is rice on rice; the vertices holding that much, joined by edges, make
    patches, and the one holding the most is the bulk. Once the pan is tilted past the friction
    angle (the caller's test, the one of (7)) what lies on the bare metal slides downhill: a patch
    apart from the bulk holding at most ``max_volume`` [m^3] (a crumb), and rice thinner than a
    grain (loose grains) except where it touches a patch that stays. Each such vertex hands all
    its rice to its most downhill neighbour (those tied for it share), a vertex spacing a step,
    until it meets the bulk.

    The thesis moves only the bulk (its deformation surface and (2)): what the bulk left behind
    stood where it was, a film that 2.1.4 gathered into its tops and a lone column under
    h tan(theta_r) passes the slope collapse, so the bare bottom kept a regular grid of crumbs
    (the demo at 6 s). A vertex moves whole: split, its parts would fall under h_min and 2.1.4
    would gather them back. Jacobi (every vertex from the heights before), so no vertex order
    decides; volume-exact. Returns the volume moved [m^3].

    label, stack: (N,) int64 scratch; patch_volume: (N,) float64 scratch; before: (N,) scratch.
    """
    count = heights.shape[0]
    if max_volume <= 0.0 and loose_height <= 0.0:
        return 0.0
    for i in range(count):
        label[i] = -1
        before[i] = heights[i]
    # a grain deep to rounding: mirror images of a vertex hold equal heights only to rounding
    deep = loose_height * (1.0 - _TIE)
    patches = 0
    for seed in range(count):
        if heights[seed] < deep or heights[seed] <= 0.0 or label[seed] >= 0:
            continue
        label[seed] = patches
        top = 1
        stack[0] = seed
        total = 0.0
        while top > 0:
            top -= 1
            i = stack[top]
            total += heights[i] * areas[i]
            for k in range(neighbour_start[i], neighbour_start[i + 1]):
                j = neighbour_index[k]
                if heights[j] >= deep and heights[j] > 0.0 and label[j] < 0:
                    label[j] = patches
                    stack[top] = j
                    top += 1
        patch_volume[patches] = total
        patches += 1
    bulk = 0.0
    for q in range(patches):
        bulk = max(bulk, patch_volume[q])
    moved = 0.0
    for i in range(count):
        if before[i] <= 0.0:
            continue
        q = label[i]
        if q >= 0:
            v = patch_volume[q]
            if v > max_volume * (1.0 + _TIE) or v >= bulk * (1.0 - _TIE):  # the bulk (and ties for it) stays
                continue
        else:
            held = False  # loose grains touching a patch that stays are its foot
            for k in range(neighbour_start[i], neighbour_start[i + 1]):
                r = label[neighbour_index[k]]
                if r >= 0 and (patch_volume[r] > max_volume * (1.0 + _TIE) or patch_volume[r] >= bulk * (1.0 - _TIE)):
                    held = True
            if held:
                continue
        best = 0.0
        for k in range(neighbour_start[i], neighbour_start[i + 1]):
            j = neighbour_index[k]
            dx = positions[j, 0] - positions[i, 0]
            dz = positions[j, 1] - positions[i, 1]
            best = max(best, (dx * sx + dz * sz) / math.sqrt(dx * dx + dz * dz))
        if best <= _TIE:
            continue  # against the wall: nowhere lower to go
        ties = 0
        for k in range(neighbour_start[i], neighbour_start[i + 1]):
            j = neighbour_index[k]
            dx = positions[j, 0] - positions[i, 0]
            dz = positions[j, 1] - positions[i, 1]
            ties += (dx * sx + dz * sz) / math.sqrt(dx * dx + dz * dz) >= best - _TIE
        give = before[i] * areas[i] / ties
        heights[i] -= before[i]
        for k in range(neighbour_start[i], neighbour_start[i + 1]):
            j = neighbour_index[k]
            dx = positions[j, 0] - positions[i, 0]
            dz = positions[j, 1] - positions[i, 1]
            if (dx * sx + dz * sz) / math.sqrt(dx * dx + dz * dz) >= best - _TIE:
                heights[j] += give / areas[j]
        moved += before[i] * areas[i]
    return moved


# The steepness test's flags: fused multiply-adds but no reassociation, so each edge rounds
# the same whether LLVM vectorises the loop or not (an edge can sit exactly on the threshold).
_CONTRACT = {"contract"}


# Tilted past 90 deg - theta_r, a tall column's top leans along the pan normal less steeply than
# theta_r, so measured between the tops any height passes the collapse (issue 21: 60 deg for
# 2 s at n = 20 grew a 762 mm needle). Over this many radians below that tilt the run an edge's
# rise is measured over blends from the run between the tops to the run between the vertices'
# feet; below it the collapse is the one measured between the tops.
_FEET_BLEND = math.radians(10.0)


@njit(cache=True, fastmath=_CONTRACT, inline="always")
def _feet_weight(uy, tan_repose):
    """0 up to the blend, 1 from the tilt 90 deg - theta_r on (see _FEET_BLEND)."""
    beta = math.acos(min(max(uy, -1.0), 1.0))
    w = (beta - (0.5 * math.pi - math.atan(tan_repose) - _FEET_BLEND)) / _FEET_BLEND
    return min(max(w, 0.0), 1.0)


@njit(cache=True, fastmath=_CONTRACT, inline="always")
def _run(ddx, ddz, dh, rise, ux, uz, w):
    """The horizontal run of an edge: between the tops, blended by ``w`` toward the feet's."""
    tops = math.sqrt(max(ddx * ddx + dh * dh + ddz * ddz - rise * rise, 0.0))
    along = ux * ddx + uz * ddz
    feet = math.sqrt(max(ddx * ddx + ddz * ddz - along * along, 0.0))
    return tops + w * (feet - tops)


@njit(cache=True, fastmath=_CONTRACT, inline="always")
def _is_steep(heights, i, j, ddx, ddz, ux, uy, uz, t2, w):
    """Whether the edge (i, j), P_j - P_i = (ddx, ddz), is steeper than the angle of repose
    and has rice at either end (the test of :func:`collapse_slopes`, branch-free)."""
    hi = heights[i]
    hj = heights[j]
    dh = hj - hi
    rise = -(ux * ddx + uy * dh + uz * ddz)
    if w > 0.0:
        run = _run(ddx, ddz, dh, rise, ux, uz, w)
        return (rise * rise > t2 * run * run) & (hi + hj > 0.0)
    length2 = ddx * ddx + dh * dh + ddz * ddz
    return (rise * rise * (1.0 + t2) > t2 * length2) & (hi + hj > 0.0)


@njit(cache=True, fastmath=_CONTRACT)
def _steep_edges(heights, edge_i, edge_j, edge_dx, edge_dz, ux, uy, uz, t2, w, out):
    """Indices of the edges steeper than the angle of repose, ascending, into ``out``; returns
    how many. The cheap half of the collapse, and still most of its time: the edges are tested
    64 at a time into a bit mask, a loop with no stores that LLVM vectorises (gathering the
    heights), and only the set bits are written out."""
    count = edge_i.shape[0]
    n = 0
    for c in range(count // 64):
        mask = np.uint64(0)
        for b in range(64):
            k = 64 * c + b
            # Unsigned indices: numba's wraparound of negative ones costs a quarter more here.
            steep = _is_steep(heights, np.uint32(edge_i[k]), np.uint32(edge_j[k]), edge_dx[k], edge_dz[k],
                              ux, uy, uz, t2, w)
            mask |= np.uint64(steep) << np.uint64(b)
        while mask:
            out[n] = 64 * c + trailing_zeros(mask)
            n += 1
            mask &= mask - np.uint64(1)
    for k in range(count - count % 64, count):
        out[n] = k
        n += np.int64(_is_steep(heights, np.uint32(edge_i[k]), np.uint32(edge_j[k]), edge_dx[k], edge_dz[k],
                                ux, uy, uz, t2, w))
    return n


@njit(cache=True, fastmath=True, error_model="numpy")
def collapse_slopes(heights, areas, edge_i, edge_j, edge_dx, edge_dz, gx, gy, gz, tan_repose, passes, scratch,
                    moves, buffers, tolerance=0.0):
    """Slope collapse (SPEC 2.8; Sumner, O'Brien & Hodgins 1999): where the surface between
    two neighbours is steeper than the angle of repose against the apparent gravity, move
    volume from the higher to the lower toward where it is not. Volume-exact.

    Each pass finds the steep edges (i, j), with their vectors P_j - P_i = (dx, dz) [m], and
    what each alone would move to lie at the angle of repose, m_e, all from the heights before
    the pass (Jacobi: the result does not depend on the edges' order, so a tilt's mirror images
    give mirror-image rice; issue 21). An edge from s to d then moves m_e^2 / max(O_s, I_d), O_s
    the sum of m_e over the steep edges s gives by and I_d over those d takes by: its share of
    what its busier end is asked, so a peak asked by six edges gives a sixth each and nothing
    overshoots (the constraint averaging of position-based fluids, Macklin et al. 2014, weighted
    so an edge near the threshold weighs near nothing and the result is continuous in the
    heights). Elevations are measured along
    u = -g_app/|g_app|, over the horizontal run between the tops, blended toward the run between
    the vertices' feet from 10 deg below 90 deg - theta_r (see _FEET_BLEND); moving a height d
    off vertex i lowers its elevation by u_y d. The edge arrays are RingGrid.edge_i, edge_j,
    edge_dx, edge_dz (E,); scratch: (E,) int64; moves: (E,) and buffers: (2, N) float64 scratch.
    At most ``passes`` passes; they stop after one that moved no height by more than
    ``tolerance`` [m] (0: all ``passes``). Returns the passes made and the largest share the last
    one moved [m] (0 when no edge was steep). (numpy's error model: the areas are positive, so
    the divisions need no zero checks.)
    """
    gmag = math.sqrt(gx * gx + gy * gy + gz * gz)
    if gmag == 0.0:
        return 0, 0.0
    ux = -gx / gmag
    uy = -gy / gmag
    uz = -gz / gmag
    if uy < 0.05:
        return 0, 0.0  # pan near vertical or upside down: no heightfield answer
    t2 = tan_repose * tan_repose
    w = _feet_weight(uy, tan_repose)
    demand = buffers[0]
    receive = buffers[1]
    made = 0
    largest = 0.0
    for p in range(passes):
        count = _steep_edges(heights, edge_i, edge_j, edge_dx, edge_dz, ux, uy, uz, t2, w, scratch)
        if count == 0:
            largest = 0.0
            break
        made += 1
        largest = 0.0
        for m0 in range(count):
            k = np.uint64(scratch[m0])
            for v in (np.uint32(edge_i[k]), np.uint32(edge_j[k])):
                demand[v] = 0.0
                receive[v] = 0.0
        for m0 in range(count):
            # Unsigned indices skip numba's negative-index wraparound (fewer instructions here).
            k = np.uint64(scratch[m0])
            i = np.uint32(edge_i[k])
            j = np.uint32(edge_j[k])
            ddx = edge_dx[k]
            ddz = edge_dz[k]
            hi = heights[i]
            hj = heights[j]
            dh = hj - hi
            rise = -(ux * ddx + uy * dh + uz * ddz)  # elevation of i above j
            length2 = ddx * ddx + dh * dh + ddz * ddz
            horizontal = math.sqrt(max(length2 - rise * rise, 0.0))
            if w > 0.0:
                horizontal = _run(ddx, ddz, dh, rise, ux, uz, w)
            excess = abs(rise) - tan_repose * horizontal
            down = rise > 0.0
            src = i if down else j
            dst = j if down else i
            h_src = hi if down else hj
            ratio = areas[src] / areas[dst]
            # at least 0: an edge on the threshold can pass the steepness test while its excess
            # rounds below zero, and a negative amount would take rice off a dry vertex (h < 0)
            moved = max(min(excess / (uy * (1.0 + ratio)), h_src), 0.0)
            moves[k] = moved if down else -moved  # the sign says which end gives
            demand[src] += moved  # what src is asked to give ...
            receive[dst] += moved  # ... and dst to take
        for m0 in range(count):
            k = np.uint64(scratch[m0])
            i = np.uint32(edge_i[k])
            j = np.uint32(edge_j[k])
            moved = abs(moves[k])
            if moved <= 0.0:
                continue
            src = i if moves[k] > 0.0 else j
            dst = j if moves[k] > 0.0 else i
            busiest = max(demand[src], receive[dst])
            # moved / busiest <= 1, so the shares a vertex gives sum to at most what it holds (each
            # m_e is at most that);
            # the clamp catches the last rounding of that sum
            share = moved * (moved / busiest)
            heights[src] = max(heights[src] - share, 0.0)
            heights[dst] += share * (areas[src] / areas[dst])
            largest = max(largest, share)
        if largest <= tolerance:
            break
    return made, largest


@njit(cache=True)
def collapse_under(heights, areas, edge_i, edge_j, edge_dx, edge_dz, gx, gy, gz, params, passes, scratch, moves,
                   before):
    """The slope collapse (SPEC 2.8) under the apparent gravity (gx, gy, gz) [m/s^2], at most
    ``passes`` passes (the rest of ``params`` as packed): tilted past max_tilt the rice heaps as
    at max_tilt, as the bump takes it (else, near vertical, the collapse would stop and columns
    grow; issue 21). Returns (passes made, the last pass's largest move [m])."""
    gmag, beta, sx, sz = apparent_tilt(gx, gy, gz, params[P_MAX_TILT])
    cgx, cgy, cgz = gx, gy, gz
    if gy < 0.0 and -gy < gmag * math.cos(params[P_MAX_TILT]):
        cgx = gmag * math.sin(beta) * sx
        cgy = -gmag * math.cos(beta)
        cgz = gmag * math.sin(beta) * sz
    return collapse_slopes(heights, areas, edge_i, edge_j, edge_dx, edge_dz, cgx, cgy, cgz, params[P_TAN_REPOSE],
                           passes, scratch, moves, before, params[P_COLLAPSE_TOLERANCE])


@njit(cache=True)
def conventional_step(heights, positions, areas, rim_band, rim_direction, rim_weight, edge_i, edge_j, edge_dx, edge_dz,
                      neighbour_start, neighbour_index, ring_start, scratch, moves, before, params, gx, gy, gz,
                      target_volume, noise_enabled, rng_state, diag):
    """One step of the conventional model on ``heights`` (N,), in place, in SPEC 2's order.

    params: (PARAM_COUNT,) packed constants; (gx, gy, gz): apparent gravity in the pan frame
    [m/s^2]; target_volume: the volume the step must end with [m^3]; rng_state: (1,) uint64.
    diag: (DIAG_COUNT,) written with this step's G, a, b, D, S, beta and noise condition.
    scratch: (E,) int64, moves: (E,) and before: (2, N) float64, room for the minimum size and
    the slope collapse.
    """
    gmag, beta, sx, sz = apparent_tilt(gx, gy, gz, params[P_MAX_TILT])
    volume, gxc, gzc = centroid(heights, positions, areas)                          # (3)
    a, rim_volume = travel(heights, areas, rim_band, rim_direction, rim_weight, sx, sz,
                           params[P_TRAVEL], params[P_TRAVEL_GAIN], params[P_DOWNHILL_COS])  # (6)
    b = bump_height(volume, params[P_DENSITY], gmag, beta, params[P_MU_S], params[P_MU_K],
                    params[P_BUMP_RATE], params[P_DT])                                # (7)
    if gy >= 0.0:
        # the apparent gravity points off the bottom: the rice is not pressed on the pan and a
        # heightfield cannot fly, so it holds still (the clamp to max_tilt would slide it at
        # 80 deg under the full |g_app|, uphill for a pan dropped faster than g; issue 21)
        b = 0.0
    dx = gxc + a * sx                                                                # (5)
    dz = gzc + a * sz
    deformed, width, sign, cut_x, cut_z = deform(heights, positions, areas, gxc, gzc, sx, sz, a, b, volume, params)
    rescale(heights, deformed, target_volume)                                        # (2)
    rings = ring_start.shape[0] - 2
    scan = uphill_scan_mass(heights, sx, sz, ring_start, rings, params[P_SPACING], target_volume)
    condition = b > 0.0 and scan > params[P_NOISE_THRESHOLD]                         # 2.1.4
    noise_applied = False
    if condition and noise_enabled and params[P_NOISE_AMPLITUDE] > 0.0:
        added = add_noise(heights, areas, params[P_NOISE_AMPLITUDE], rng_state)
        rescale(heights, target_volume + added, target_volume)                       # (2)
        noise_applied = True
    apply_minimum_size(heights, areas, neighbour_start, neighbour_index, params[P_MIN_HEIGHT], before[0])  # 2.1.4
    if b > 0.0:
        # past the friction angle and pressed on the pan (b's own test): rice on the bare metal slides (ours)
        count = heights.shape[0]
        slide_crumbs(heights, positions, areas, neighbour_start, neighbour_index, sx, sz, params[P_CRUMB_VOLUME],
                     params[P_LOOSE_HEIGHT], scratch[:count], scratch[count:2 * count], moves[:count], before[0])
    collapse_passes, collapse_last = 0, 0.0
    if params[P_COLLAPSE] > 0.0:
        collapse_passes, collapse_last = collapse_under(
            heights, areas, edge_i, edge_j, edge_dx, edge_dz, gx, gy, gz, params, int(params[P_COLLAPSE_PASSES]),
            scratch, moves, before)                                                  # SPEC 2.8
    diag[D_VOLUME] = volume
    diag[D_GX] = gxc
    diag[D_GZ] = gzc
    diag[D_TRAVEL] = a
    diag[D_BUMP] = b
    diag[D_DX] = dx
    diag[D_DZ] = dz
    diag[D_SX] = sx
    diag[D_SZ] = sz
    diag[D_BETA] = beta
    diag[D_GMAG] = gmag
    diag[D_NOISE_CONDITION] = 1.0 if condition else 0.0
    diag[D_RIM_FRACTION] = rim_volume / volume if volume > 0.0 else 0.0
    diag[D_SCAN_MASS] = scan
    diag[D_NOISE_APPLIED] = 1.0 if noise_applied else 0.0
    diag[D_SURFACE_WIDTH] = width
    diag[D_SURFACE_SIGN] = sign
    diag[D_CUT_X] = cut_x
    diag[D_CUT_Z] = cut_z
    diag[D_COLLAPSE_PASSES] = collapse_passes
    diag[D_COLLAPSE_LAST] = collapse_last
