"""The partner lists mended in place (kernels.mark_fast, kernels.patch_lists) against a
brute-force search of every pair: however many particles have moved past half the skin,
after the mend every pair that touches is listed, once, in its lower index's row.

Since 2026-12-18 (speed19b) a sloshing bed is mended, not rebuilt, while up to a quarter of
its particles are fast (~8 % are, every sub-step), so the lists' completeness rests on the
mend's argument (a slow particle has moved less than skin / 2 since its own list position, a
fast one is searched again within 2r + 1.5 skin): this drives it directly, round after
round, with a fifth of the particles moved 0.35-0.8 mm each round and the rest drifting less
than half the skin in all, plus a common shift (rice sliding as one bed), which the
mend must not count."""

import numpy as np

from chahan.grains import kernels

from grain_lists import brute_pairs, build_lists, solver


def _listed(st, p):
    out = []
    for i in range(p):
        a = st.neighbour_start[i]
        out.extend((i, int(j)) for j in st.neighbour[a:a + st.neighbour_count[i]])
    return out


def test_mended_lists_hold_every_touching_pair_however_many_particles_are_fast():
    s = solver()
    s.fill_pan(0)
    s.settle(0.2)   # lists built at rest
    st, sc, p = s.state, s._scratch, s.params
    n = 2 * s.slot_count
    # a fresh build from these positions, so every list position is where the particle is
    build_lists(s, True)
    rng = np.random.default_rng(7)
    rounds, mended = 10, 0
    half_skin = 0.5 * p.skin
    shift = np.zeros(3)
    # each particle drifts along its own direction (so a pair can close head on) until it is
    # 0.49 skin from its list position, a third of that a round; one in five each round jumps
    # 0.35-0.8 mm instead; a particle the mend re-searched starts a new drift
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    drifted = np.zeros(n)
    for k in range(rounds):
        x = sc.particle_predicted
        jump = rng.random(n) < 0.2
        step = np.minimum(0.49 * p.skin / 3.0, 0.49 * p.skin - drifted)
        jumps = rng.normal(size=(n, 3))
        jumps *= (rng.uniform(3.5e-4, 8e-4, n) / np.linalg.norm(jumps, axis=1))[:, None]
        x += np.where(jump[:, None], jumps, direction * step[:, None])
        drifted += np.where(jump, 0.0, step)
        x += np.array([2e-4, 0.0, -1e-4])   # and the bed slides as one
        marked = kernels.mark_fast(n, half_skin, st.particle_active, x, st.list_position,
                                   st.pan_pose, sc.particle_fast, shift)
        assert marked >= 0.15 * n   # far more than the 1 in 64 the old rule mended
        ok = kernels.patch_lists(
            n, 2 * p.radius + 1.5 * p.skin, (n + 7) // 8, st.particle_active, x,
            sc.particle_fast, sc.grid_key, sc.grid_item, sc.cell_start, sc.grid_shape,
            sc.grid_origin, sc.grid_sorted, sc.sorted_position, st.neighbour, st.neighbour_start,
            st.neighbour_room, st.neighbour_count, st.list_position, st.pan_pose, shift,
            st.contact_load, st.contact_push, st.contact_anchor, False, s.bodies.particle_body,
            sc.fast_list, sc.search_neighbour, sc.missing_count)
        if not ok:   # a row full or a pair beyond the blocks' reach: the solver rebuilds
            break
        mended += 1
        again = sc.particle_fast != 0
        drifted[again] = 0.0
        fresh = rng.normal(size=(int(again.sum()), 3))
        direction[again] = fresh / np.linalg.norm(fresh, axis=1, keepdims=True)
        listed = _listed(st, n)
        assert len(listed) == len(set(listed))                       # each pair once
        assert all(i < j for i, j in listed)                          # in the lower's row
        assert brute_pairs(x, st.particle_active, 2 * p.radius) <= set(listed)
    assert mended >= 8
