"""The grains solver's partner lists, packed row after row (kernels.pack_lists), against a
brute-force search of every pair, and a state saved in the older layout (one row of
kernels.NEIGHBOUR_CAPACITY slots a particle) resumed bit for bit.

1500 grains sloshed and jerked: list builds and mends (which move a full row to the end of
the slots in use) both happen, as in test_solver's bit-for-bit test."""

import math

import numpy as np

from chahan.control import rotation_about
from chahan.grains import kernels

from grain_lists import brute_pairs, build_lists, solver


def _slosh(s, k):
    tilt = rotation_about((0.0, 0.0, 1.0), math.radians(20.0) * math.sin(0.4 * k))
    s.step(tilt, (0.01 * math.sin(0.7 * k), 0.15, 0.0), (0.3 * math.cos(0.7 * k), 0.0, 0.0))


def _rows(st, i):
    a = st.neighbour_start[i]
    return st.neighbour[a:a + st.neighbour_count[i]]


def _check_rows(s):
    st = s.state
    p = 2 * s.slot_count
    start, room, count = st.neighbour_start, st.neighbour_room, st.neighbour_count
    assert np.all(count <= room) and np.all(count <= kernels.NEIGHBOUR_CAPACITY)
    order = np.argsort(start[:p], kind="stable")
    ends = start[:p][order] + room[order]
    assert np.all(ends[:-1] <= start[:p][order][1:])     # no two rows share a slot
    assert ends[-1] <= start[p] <= st.neighbour.size      # all within the slots in use


def test_packed_lists_hold_every_pair_within_the_cutoff_once_and_rows_never_overlap():
    s = solver()
    s.fill_pan(0)
    s.settle(0.1)
    for k in range(24):
        _slosh(s, k)
        _check_rows(s)   # builds and mends (a full row moved to the end) keep rows apart
    c = s.counts()
    assert c["list_builds"] > 2 and c["list_patches"] > 0
    # a build now, from the positions (as a step's first sub-step would), against brute force
    st, p = s.state, s.params
    cutoff = 2 * p.radius + p.skin
    overflow = build_lists(s, False)
    assert overflow == 0
    _check_rows(s)
    listed = [(i, int(j)) for i in range(2 * s.slot_count) for j in _rows(st, i)]
    assert len(listed) == len(set(listed))                    # each pair once
    assert set(listed) == brute_pairs(st.particle_position, st.particle_active, cutoff + 1e-12) \
        == brute_pairs(st.particle_position, st.particle_active, cutoff - 1e-12)
    # the packing is the point: fewer than half the old layout's 16 slots a particle
    assert st.neighbour_start[2 * s.slot_count] < 8 * 2 * s.slot_count


def _old_layout(arrays, width=kernels.NEIGHBOUR_CAPACITY):
    """The saved state as the solver wrote it before the lists were packed: (P, width) rows."""
    out = {k: v for k, v in arrays.items() if k not in ("neighbour_start", "neighbour_room")}
    start, count = arrays["neighbour_start"], arrays["neighbour_count"]
    p = count.size
    nb = np.zeros((p, width), np.int32)
    load = np.zeros((p, width))
    push = np.zeros((p, width))
    anchor = np.full((p, width, 3), np.nan, np.float32)
    for i in range(p):
        a, c = start[i], count[i]
        nb[i, :c] = arrays["neighbour"][a:a + c]
        load[i, :c] = arrays["contact_load"][a:a + c]
        push[i, :c] = arrays["contact_push"][a:a + c]
        anchor[i, :c] = arrays["contact_anchor"][a:a + c]
    out.update(neighbour=nb, contact_load=load, contact_push=push, contact_anchor=anchor)
    return out


def test_a_state_saved_in_the_unpacked_layout_resumes_bit_for_bit():
    s = solver()
    s.fill_pan(0)
    s.settle(0.1)
    for k in range(6):
        _slosh(s, k)
    saved = s.state_arrays()
    resumed = solver()
    resumed.load_state_arrays(_old_layout(saved))
    for k in range(6, 18):
        _slosh(s, k)
        _slosh(resumed, k)
    for name in ("particle_position", "particle_velocity", "grain_id", "counters"):
        assert np.array_equal(getattr(s.state, name), getattr(resumed.state, name)), name
