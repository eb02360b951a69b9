"""numba kernels for the ring grid: the radius query the models call thousands of times a second,
the nearest vertex, and the queries the metrics share (the warp)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def query_disc(px, pz, radius, query, out):
    """Indices of the vertices within ``radius`` of ``(px, pz)``, written into ``out``.

    query: :meth:`RingGrid.query_buffers`, the tuple (positions (N, 2) [m], bucket_start (B+1,)
    CSR offsets into bucket_items (N,) of a square bucket grid of side ``bucket_size`` [m] and
    ``bucket_dim`` buckets a side whose corner is ``origin`` (2,)). out: (K,) int64, K >= the
    most vertices a query can find. Returns the count found (the first ``count`` entries of
    ``out``); stops at len(out).
    """
    positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim = query
    r2 = radius * radius
    i0 = int(np.floor((px - radius - origin[0]) / bucket_size))
    i1 = int(np.floor((px + radius - origin[0]) / bucket_size))
    j0 = int(np.floor((pz - radius - origin[1]) / bucket_size))
    j1 = int(np.floor((pz + radius - origin[1]) / bucket_size))
    i0 = max(i0, 0)
    j0 = max(j0, 0)
    i1 = min(i1, bucket_dim - 1)
    j1 = min(j1, bucket_dim - 1)
    count = 0
    capacity = out.shape[0]
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            b = j * bucket_dim + i
            for k in range(bucket_start[b], bucket_start[b + 1]):
                v = bucket_items[k]
                dx = positions[v, 0] - px
                dz = positions[v, 1] - pz
                if dx * dx + dz * dz <= r2:
                    if count < capacity:
                        out[count] = v
                    count += 1
    return min(count, capacity)


@njit(cache=True)
def _closest(px, pz, positions, candidates, count):
    """The candidate vertex (the first ``count`` of ``candidates``, or all when it is None)
    nearest to (px, pz); -1 when there is none."""
    best = -1
    best_d = 1e300
    total = positions.shape[0] if candidates is None else count
    for m in range(total):
        v = m if candidates is None else candidates[m]
        dx = positions[v, 0] - px
        dz = positions[v, 1] - pz
        d = dx * dx + dz * dz
        if d < best_d:
            best_d = d
            best = v
    return best


@njit(cache=True)
def nearest_vertex(px, pz, query, scratch):
    """The vertex nearest to ``(px, pz)``: searched among those within one bucket (one grid
    spacing, which always holds a vertex inside the disc), else over all vertices (a point
    beyond the rim)."""
    positions, bucket_size = query[0], query[4]
    count = query_disc(px, pz, bucket_size, query, scratch)
    best = _closest(px, pz, positions, scratch, count)
    return best if best >= 0 else _closest(px, pz, positions, None, 0)


@njit(cache=True)
def nearest_vertices(points, query, scratch, out):
    """:func:`nearest_vertex` of each of ``points`` (K, 2), into ``out`` (K,)."""
    for k in range(points.shape[0]):
        out[k] = nearest_vertex(points[k, 0], points[k, 1], query, scratch)


@njit(cache=True)
def warped_volume(previous, current, areas, occupied_height, distance, query, scratch):
    """The warp metric (issue 4): volume that appeared this step at vertices farther than
    ``distance`` from every vertex that held rice (height > occupied_height) the step before."""
    positions = query[0]
    total = 0.0
    for i in range(current.shape[0]):
        gain = current[i] - previous[i]
        if gain <= 0.0 or current[i] <= occupied_height:
            continue
        count = query_disc(positions[i, 0], positions[i, 1], distance, query, scratch)
        near = False
        for k in range(count):
            if previous[scratch[k]] > occupied_height:
                near = True
                break
        if not near:
            total += gain * areas[i]
    return total
