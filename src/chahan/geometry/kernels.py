"""numba kernels for the ring grid: the radius query the models call thousands of times a second."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def query_disc(px, pz, radius, positions, bucket_start, bucket_items, origin, bucket_size, bucket_dim, out):
    """Indices of the vertices within ``radius`` of ``(px, pz)``, written into ``out``.

    positions: (N, 2) [m]; bucket_start: (B+1,) CSR offsets into bucket_items (N,) of a
    square bucket grid of side ``bucket_size`` [m] and ``bucket_dim`` buckets a side whose
    corner is ``origin`` (2,). out: (K,) int64, K >= the most vertices a query can find.
    Returns the count found (the first ``count`` entries of ``out``); stops at len(out).
    """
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
