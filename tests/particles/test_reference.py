"""The grid contact step against the brute-force O(N^2) reference (1e-10 relative)."""

import numpy as np
import pytest

from chahan.particles import reference

from particle_builders import random_world


def _check_steps(w, steps=6, overflows=None):
    """``steps`` steps of ``w`` against the reference; the contacts checked. ``overflows``: a
    dict the steps' :meth:`World.overflow_counts` are added into."""
    checked = 0
    for _ in range(steps):
        f_ref, t_ref, shear_ref, slide_ref, contact_ref, roll_ref = \
            reference.world_contact_forces(w)
        w.step(1)
        if overflows is not None:
            for name, count in w.overflow_counts().items():
                overflows[name] = overflows.get(name, 0) + count
        f, t = w.particle_forces()
        scale = np.abs(f_ref).max()
        assert np.abs(f - f_ref).max() <= 1e-10 * scale
        assert np.abs(t - t_ref).max() <= 1e-10 * np.abs(t_ref).max()
        shear, sliding, roll = reference.dense_history(w)
        assert np.array_equal(sliding, slide_ref)
        assert np.abs(shear - shear_ref).max() <= 1e-10 * np.abs(shear_ref).max()
        assert np.abs(roll - roll_ref).max() <= 1e-10 * max(np.abs(roll_ref).max(), 1e-300)
        assert w.contact_count() == (np.triu(contact_ref[:, : w.particle_count], 1).sum()
                                     + contact_ref[:, w.particle_count:].sum())
        checked += contact_ref.sum()
    assert w.contact_overflow_count() == 0
    return checked


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_matches_reference(seed):
    w = random_world(seed)
    overflows = {}
    assert _check_steps(w, overflows=overflows) > 300  # a dense tangle: many contacts
    assert overflows == {"history": 0, "body_list": 0, "static_list": 0, "box": 0, "grid": 0}


def test_far_particles_change_nothing():
    """Spilled particles 10 km away wrap into the capped grid and are still exact."""
    w = random_world(5, far=40)
    assert w.state.body_grid_shape.prod() <= 4 * w.state.particle_offset.shape[0]
    _check_steps(w, steps=4)


def test_sliding_contacts_match_reference():
    """Low friction: most contacts slide, exercising the Coulomb cap and cut-back."""
    w = random_world(7, mu_s=0.05, mu_k=0.02)
    _check_steps(w, steps=6)
    assert reference.dense_history(w)[1].sum() > 50


@pytest.mark.parametrize("seed", [8, 9])
def test_mixed_body_friction_matches_reference(seed):
    """Bodies with their own (mu_s, mu_k): body-body pairs take the smaller of the
    two bodies' values, body-static pairs the smaller of the body's and the
    world's. Low world friction so both rules decide whether contacts slide."""
    w = random_world(seed, mu_s=0.1, mu_k=0.05, mixed_friction=True)
    mu = w.state.body_mu_s[: w.body_count]
    assert (mu < 0.1).any() and (mu > 0.1).any()
    _check_steps(w, steps=6)
    assert reference.dense_history(w)[1].sum() > 20
    # a friction changed mid-run, and bodies removed: the friction rows follow
    ids = w.body_ids()
    w.set_body_friction(int(ids[5]), 0.02, 0.01)
    w.set_body_friction(int(ids[6]), None, None)
    w.remove_bodies([int(ids[0]), int(ids[7])])
    assert w.body_friction(int(ids[5])) == (0.02, 0.01)
    assert w.body_friction(int(ids[6])) == (0.1, 0.05)
    _check_steps(w, steps=3)


def test_rolling_resistance_matches_reference():
    """mu_r > 0: rolling moments kept per contact, capped (many at the cap with this
    spin), bodies removed in between."""
    w = random_world(10, mu_r=0.3, mixed_friction=True)
    _check_steps(w, steps=4)
    roll = w.rolling_moments()
    assert np.abs(roll).max() > 0.0
    ids = w.body_ids()
    w.remove_bodies([int(ids[2]), int(ids[11])])
    _check_steps(w, steps=3)


@pytest.mark.parametrize("mu_r, skin", [(0.0, None), (0.2, None), (0.0, 0.0)])
def test_parallel_is_bitwise_serial(mu_r, skin):
    """Also searched without lists (skin 0), where bodies of 3 or 4 spheres take their
    candidates from their boxes."""
    import numba

    runs = []
    for parallel, threads in ((False, 1), (True, 1), (True, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        w = random_world(3, parallel=parallel, mixed_friction=True, mu_r=mu_r, skin=skin)
        w.step(30)
        runs.append((w.particle_positions(), w.body_orientations(), w.contacts()[2]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert np.array_equal(a, b)


def _at_rest_statics(w):
    """Stop random_world's statics, so the Verlet lists can outlive a step call."""
    ids = np.arange(w.static_count)
    w.set_static(ids, w.static_positions())
    return w


def test_verlet_lists_kept_across_calls_match_the_reference():
    w = _at_rest_statics(random_world(4, skin=0.004))
    w.step(1)
    builds = w.neighbour_list_builds()
    assert _check_steps(w, steps=40) > 1000
    assert w.neighbour_list_builds() - builds < 40  # kept between calls, rebuilt as needed


def test_overflowing_verlet_lists_fall_back_to_the_cells(monkeypatch):
    from chahan.particles.world import ParticleState
    monkeypatch.setattr(ParticleState, "body_list_capacity", 1)
    monkeypatch.setattr(ParticleState, "static_list_capacity", 1)
    w = _at_rest_statics(random_world(6, skin=0.004))
    overflows = {}
    assert _check_steps(w, steps=10, overflows=overflows) > 300
    assert (w.state.body_list_count[: w.particle_count] > 1).any()
    assert overflows["body_list"] > 0 and overflows["static_list"] > 0
    assert overflows["box"] == overflows["grid"] == 0


def test_verlet_lists_follow_the_grid_search_through_rebuilds():
    """A fast, dense tangle rebuilds its lists within step calls; the run stays the
    grid-searched run's (to rounding: the partners are summed in another order)."""
    lists, cells = (_at_rest_statics(random_world(8, skin=skin)) for skin in (0.001, 0.0))
    for k in (1, 7, 30, 2, 60):
        for w in (lists, cells):
            w.step(k)
    assert lists.neighbour_list_builds() > 10 and cells.neighbour_list_builds() == 0
    for b in lists.body_ids():
        assert np.allclose(lists.body_position(int(b)), cells.body_position(int(b)),
                           rtol=0, atol=1e-9)


@pytest.mark.parametrize("far", [0, 30])
def test_sparse_worlds_search_coarse_cells_exactly(far):
    """Searched every sub-step (skin 0), a sparse world's body grid takes cells of twice the
    reach and 8 of them (the coarse search); it finds the same contacts as the reference,
    also with far particles wrapping the capped grid."""
    w = random_world(9, n_bodies=150, box=0.25, far=far, skin=0.0)
    w.step(1)
    overflows = {}
    assert _check_steps(w, steps=8, overflows=overflows) > 20
    assert w.state.body_grid_size[0] == pytest.approx(2 * 2 * 0.005)
    # far particles make the body grid's cells capped: they wrap, and are counted
    assert (overflows["grid"] == 8) if far else (overflows["grid"] == 0)


def _boxed_bodies(w):
    from chahan.particles import contacts
    sizes = np.diff(w.state.body_particle_start[: w.body_count + 1])
    return int((sizes >= contacts.BOX_MIN_SPHERES).sum())


@pytest.mark.parametrize("seed", [11, 12])
def test_bodies_searching_their_boxes_match_the_reference(seed):
    """Searched every sub-step (skin 0), a body of BOX_MIN_SPHERES spheres or more gathers
    its candidates once from the box around its spheres (grids._box_items) and each
    sphere tests those: the dense tangle (fine cells) finds the reference's contacts."""
    w = random_world(seed, skin=0.0, mu_r=0.2, mixed_friction=True)
    assert _boxed_bodies(w) > 10
    assert _check_steps(w, steps=6) > 300
    assert w.state.body_grid_size[0] == pytest.approx(2 * 0.005)  # fine cells: dense


def test_overflowing_boxes_fall_back_to_the_cells(monkeypatch):
    """A box holding more candidates than its buffer takes, its spheres search their cells:
    still the reference's contacts."""
    from chahan.particles.world import ParticleState
    monkeypatch.setattr(ParticleState, "box_capacity", 4)  # 3 + 1 spare
    w = random_world(13, skin=0.0)
    assert w.state.box_buffer.shape[2] == 4
    assert _boxed_bodies(w) > 10
    overflows = {}
    assert _check_steps(w, steps=6, overflows=overflows) > 300
    assert overflows["box"] > 0
    assert overflows["history"] == overflows["grid"] == 0


def test_overflowing_contact_histories_are_counted():
    """A particle with more contacts than its history slots keeps the first ones' history;
    the rest are counted, and their forces are still the reference's from the history kept
    (a shear spring without a slot restarts from zero)."""
    w = random_world(14, capacity=2)
    missed = 0
    for _ in range(4):
        f_ref, t_ref, *_ = reference.world_contact_forces(w)
        w.step(1)
        f, t = w.particle_forces()
        assert np.abs(f - f_ref).max() <= 1e-10 * np.abs(f_ref).max()
        assert np.abs(t - t_ref).max() <= 1e-10 * np.abs(t_ref).max()
        counts = w.overflow_counts()
        assert counts["history"] == w.contact_overflow_count()
        missed += counts["history"]
    assert missed > 20


def _dense_impacts(w):
    """(P, P+S) int: 1 a latched impact, 0 a contact that is not, -1 no contact (the engine's raw
    history byte, bit 2)."""
    P, S = w.particle_count, w.static_count
    count, partner, _, flags, _ = w._history_by_particle()
    out = np.full((P, P + S), -1, dtype=np.int64)
    for i in range(P):
        for h in range(count[i]):
            q = partner[i, h]
            out[i, q if q >= 0 else P + (-q - 1)] = 1 if flags[i, h] & 2 else 0
    return out


def test_impacts_match_reference():
    """The impact spring (contacts._pair_force) against the brute-force reference: forces, shear
    springs, sliding and which contacts are impacts, sub-step by sub-step, in a tangle where many
    contacts begin faster than the trigger."""
    w = random_world(4, impact=(0.2, 6000.0))
    p = w.params
    assert p.dt <= p.impact_dt
    latched = 0
    for _ in range(8):
        shear, sliding, roll = reference.dense_history(w)
        st = w.state
        P, S = st.particle_count, st.static_count
        body = st.particle_body[:P]
        f_ref, t_ref, shear_ref, slide_ref, contact_ref, roll_ref, impact_ref = reference.contact_forces(
            p.radius, p.k_n, p.k_s, p.eta, p.mu_s, p.mu_k, p.dt, st.particle_position[:P],
            st.particle_velocity[:P], st.body_angular_velocity[body], body, st.static_position[:S],
            st.static_velocity[:S], st.static_active[:S], shear, sliding, st.body_mu_s[body],
            st.body_mu_k[body], p.mu_r, roll, _dense_impacts(w), p.impact_speed, p.k_impact)
        w.step(1)
        f, t = w.particle_forces()
        assert np.abs(f - f_ref).max() <= 1e-10 * np.abs(f_ref).max()
        assert np.abs(t - t_ref).max() <= 1e-10 * np.abs(t_ref).max()
        impacts = _dense_impacts(w)
        assert np.array_equal(np.where(contact_ref, impact_ref, -1), impacts)
        latched += int((impacts > 0).sum())
    assert latched > 10  # the check can fail: impacts latched and their stiffer springs were compared
