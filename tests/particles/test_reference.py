"""The grid contact step against the brute-force O(N^2) reference (1e-10 relative)."""

import numpy as np
import pytest

from chahan.particles import reference

from particle_builders import random_world


def _check_steps(w, steps=6):
    checked = 0
    for _ in range(steps):
        f_ref, t_ref, shear_ref, slide_ref, contact_ref = reference.world_contact_forces(w)
        w.step(1)
        f, t = w.particle_forces()
        scale = np.abs(f_ref).max()
        assert np.abs(f - f_ref).max() <= 1e-10 * scale
        assert np.abs(t - t_ref).max() <= 1e-10 * np.abs(t_ref).max()
        shear, sliding = reference.dense_history(w)
        assert np.array_equal(sliding, slide_ref)
        assert np.abs(shear - shear_ref).max() <= 1e-10 * np.abs(shear_ref).max()
        assert w.contact_count() == (np.triu(contact_ref[:, : w.particle_count], 1).sum()
                                     + contact_ref[:, w.particle_count:].sum())
        checked += contact_ref.sum()
    assert w.contact_overflow_count() == 0
    return checked


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_matches_reference(seed):
    w = random_world(seed)
    assert _check_steps(w) > 300  # a dense tangle, so the test sees many contacts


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


def test_parallel_is_bitwise_serial():
    import numba

    runs = []
    for parallel, threads in ((False, 1), (True, 1), (True, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        w = random_world(3, parallel=parallel)
        w.step(30)
        runs.append((w.particle_positions(), w.body_orientations(), w.contacts()[2]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert np.array_equal(a, b)
