"""What the partner-list tests share (test_packed_lists, test_list_mends): a small solver in
the frying pan, a fresh list build from the positions now, and the brute-force pair search."""

import numpy as np

from chahan.config import load_config
from chahan.grains import kernels
from chahan.grains.pan import frying_pan
from chahan.grains.solver import GrainParams, GrainSolver

REST = (0.0, 0.15, 0.0)


def solver(count=1500):
    base = GrainParams.from_config(load_config(), grain_count=count)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    fields.update(pan=frying_pan())
    return GrainSolver(GrainParams(**fields), position=REST, threads=1)


def build_lists(s, renumber):
    """The lists built from the positions now (as a step's first sub-step would), cutoff
    2r + skin; ``renumber``: the grains renumbered in cell order too. Returns the overflow."""
    st, sc, p = s.state, s._scratch, s.params
    sc.particle_predicted[:] = st.particle_position
    return kernels.build_lists(
        renumber, 2 * s.slot_count, 2 * p.radius + p.skin, st.grain_id, st.grain_state,
        st.particle_active, st.particle_position, st.particle_velocity, sc.particle_predicted,
        sc.particle_pan_start, st.pan_anchor, sc.particle_contact, sc.grid_key, sc.grid_item,
        sc.cell_start, sc.grid_shape, sc.grid_origin, sc.grid_sorted, sc.sorted_position,
        sc.grain_order, sc.particle_buffer, sc.grain_buffer, sc.search_neighbour, st.neighbour,
        st.neighbour_start, st.neighbour_room, st.neighbour_count, st.list_position,
        st.pan_pose, s.bodies)


def brute_pairs(x, active, reach):
    """Every pair (lower, upper) of active particles of different grains within ``reach``."""
    idx = np.flatnonzero(active != 0)
    d = np.linalg.norm(x[idx, None, :] - x[None, idx, :], axis=2)
    ii, jj = np.nonzero(np.triu(d <= reach, 1))
    ii, jj = idx[ii], idx[jj]
    keep = (ii // 2) != (jj // 2)
    return set(zip(ii[keep].tolist(), jj[keep].tolist()))
