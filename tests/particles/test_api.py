"""The World API: validation, ids, statics, setters, bulk accessors."""

import math

import numpy as np
import pytest

from chahan.particles import World, reference
from chahan.particles.world import safe_dt

from particle_builders import random_world

R = 0.005
KW = dict(radius=R, k_n=1000.0, k_s=500.0, eta=0.1, mu_s=0.5, mu_k=0.4, density=1000.0)


def test_unsafe_dt_is_refused_in_one_line_naming_the_safe_dt():
    m = 1000.0 * 4 / 3 * math.pi * R ** 3
    limit = safe_dt(m, 1000.0, 500.0, 0.1)
    World(dt=limit, **KW)
    with pytest.raises(ValueError) as err:
        World(dt=1.01 * limit, **KW)
    msg = str(err.value)
    assert "\n" not in msg and f"safe dt is {limit:.6g} s" in msg
    w = World(dt=limit, **KW)
    with pytest.raises(ValueError, match="safe dt"):  # a lighter body needs a smaller dt
        w.add_body([[0, 0, 0]], [0, 0, 0], density=500.0)


@pytest.mark.parametrize("name", ["radius", "k_n", "eta", "mu_s", "density", "dt"])
def test_nan_parameters_are_refused_by_name(name):
    kw = dict(KW, dt=1e-5)
    kw[name] = float("nan")
    with pytest.raises(ValueError, match=name):
        World(**kw)


def test_nan_inputs_are_refused_by_name():
    w = World(dt=1e-5, **KW)
    with pytest.raises(ValueError, match="position"):
        w.add_body([[0, 0, 0]], [0, np.nan, 0])
    with pytest.raises(ValueError, match="offsets"):
        w.add_body([[0, 0, np.inf]], [0, 0, 0])
    with pytest.raises(ValueError, match="gravity"):
        w.set_gravity((0, np.nan, 0))
    ids = w.add_static([[0, 0, 0]])
    with pytest.raises(ValueError, match="points"):
        w.set_static(ids, [[np.nan, 0, 0]])
    with pytest.raises(ValueError, match="velocities"):
        w.set_static(ids, [[0, 0, 0]], [[0, np.inf, 0]])
    b = w.add_body([[0, 0, 0]], [1, 0, 0])
    with pytest.raises(ValueError, match="velocity"):
        w.set_body_velocity(b, (np.nan, 0, 0))
    with pytest.raises(ValueError, match="mu_k"):
        World(dt=1e-5, **dict(KW, mu_k=0.6))


def test_offsets_are_shifted_to_the_centre_of_mass():
    w = World(dt=1e-5, **KW)
    b = w.add_body([[0, 0, 0], [2 * R, 0, 0]], [1.0, 2.0, 3.0])
    assert np.allclose(w.body_position(b), [1.0 + R, 2.0, 3.0])
    assert np.allclose(w.particle_positions(), [[1.0, 2.0, 3.0], [1.0 + 2 * R, 2.0, 3.0]])
    assert w.body_mass(b) == pytest.approx(2 * 1000.0 * 4 / 3 * math.pi * R ** 3)
    heavy = w.add_body([[0, 0, 0]], [0, 0, 0], density=2000.0)
    assert w.body_mass(heavy) == pytest.approx(w.body_mass(b))


def test_ids_stay_valid_after_removal_and_history_follows():
    w = random_world(11)
    w.step(20)
    ids = w.body_ids()
    before = {int(b): w.body_position(int(b)) for b in ids}
    gone = [int(ids[3]), int(ids[10]), int(ids[-1])]
    w.remove_bodies(gone[:2])
    w.remove_body(gone[2])
    assert w.body_count == len(ids) - 3
    for b in w.body_ids():
        assert np.array_equal(w.body_position(int(b)), before[int(b)])
    with pytest.raises(ValueError, match="no body"):
        w.body_position(gone[0])
    assert set(w.particle_bodies()) == set(int(b) for b in w.body_ids())
    # the renumbered contact history still drives the same forces as the reference
    f_ref = reference.world_contact_forces(w)[0]
    w.step(1)
    f = w.particle_forces()[0]
    assert np.abs(f - f_ref).max() <= 1e-10 * np.abs(f_ref).max()
    new = w.add_body([[0, 0, 0]], [1.0, 1.0, 1.0])
    assert new > max(before)  # ids are never reused


def test_sorting_renumbers_slots_only_and_the_history_follows():
    w = random_world(12, mu_r=0.3, mixed_friction=True)
    twin = random_world(12, mu_r=0.3, mixed_friction=True)
    for x in (w, twin):
        x.step(30)
    ids = w.body_ids()
    before = {int(b): (w.body_position(int(b)), w.body_angular_momentum(int(b)),
                       w.body_friction(int(b))) for b in ids}
    w.sort_bodies()
    new_ids = w.body_ids()
    assert sorted(new_ids) == sorted(ids) and not np.array_equal(new_ids, ids)
    # slots now follow the cells of the centres of mass: z, then y, then x
    cell = np.floor((w.body_positions() - w.body_positions().min(0)) / (2 * 0.005)).astype(int)
    key = [tuple(c[::-1]) for c in cell]
    assert key == sorted(key)
    for b in new_ids:
        pos, ang, fr = before[int(b)]
        assert np.array_equal(w.body_position(int(b)), pos)
        assert np.array_equal(w.body_angular_momentum(int(b)), ang)
        assert w.body_friction(int(b)) == fr
    # the renumbered history (shear springs and rolling moments) drives the same forces
    # as the reference, and the run goes on as the unsorted twin's, to rounding
    f_ref = reference.world_contact_forces(w)[0]
    w.step(1)
    assert np.abs(w.particle_forces()[0] - f_ref).max() <= 1e-10 * np.abs(f_ref).max()
    w.step(200)
    twin.step(201)
    for b in new_ids:
        assert np.allclose(w.body_position(int(b)), twin.body_position(int(b)),
                           rtol=0, atol=1e-9)


def test_large_worlds_sort_themselves_and_small_ones_keep_their_slots():
    w = World(dt=1e-5, gravity=(0, 0, 0), **KW)
    for x in (3.0, 2.0, 1.0):
        w.add_body([[0, 0, 0]], [x, 0, 0])
    w.step(5)
    assert list(w.body_ids()) == [0, 1, 2]  # below World.sort_threshold particles
    w = World(dt=1e-5, gravity=(0, 0, 0), sort_interval=3, **KW)
    for x in (3.0, 2.0, 1.0):
        w.add_body([[0, 0, 0]], [x, 0, 0])
    w.step(1)
    assert list(w.body_ids()) == [2, 1, 0]
    with pytest.raises(ValueError, match="sort_interval"):
        World(dt=1e-5, sort_interval=-1, **KW)


def test_inactive_statics_are_not_in_the_grid():
    w = World(dt=1e-5, gravity=(0, 0, 0), **KW)
    w.add_body([[0, 0, 0]], [0, 0, 0])
    ids = w.add_static([[0, -1.9 * R, 0], [0, 1.9 * R, 0], [5, 5, 5]])
    w.step(1)
    assert w.grid_particle_count() == 4 and w.contact_count() == 2
    w.set_static_active(ids, [True, False, False])
    w.step(1)
    assert w.grid_particle_count() == 2 and w.contact_count() == 1
    assert w.body_velocity(0)[1] > 0  # pushed up by the only active static


def test_moving_statics_push_and_substeps_are_steps():
    a = World(dt=1e-5, gravity=(0, -9.81, 0), **KW)
    b = World(dt=1e-5, gravity=(0, -9.81, 0), **KW)
    for w in (a, b):
        w.add_body([[0, 0, 0], [R, R, 0]], [0, 2 * R, 0])
        w.add_static([[0, 0, 0], [R, 0, 0]], velocities=[[0, 0.2, 0], [0, 0.2, 0]])
    a.step(200)
    for _ in range(200):
        b.step(1)
    assert np.array_equal(a.particle_positions(), b.particle_positions())
    assert np.array_equal(a.static_positions(), b.static_positions())
    assert np.allclose(a.static_positions()[:, 1], 200 * 1e-5 * 0.2)
    assert a.body_velocity(0)[1] > 0


def test_setters_and_bulk_accessors():
    w = World(dt=1e-5, gravity=(0, 0, 0), **KW)
    ids = [w.add_body([[0, 0, 0], [2 * R, 0, 0]], [i * 0.1, 0, 0]) for i in range(5)]
    w.set_body_velocities(ids, np.tile([1.0, 0, 0], (5, 1)))
    w.set_body_angular_velocity(ids[2], (0, 0, 3.0))
    w.set_body_position(ids[4], (1.0, 1.0, 1.0))
    w.set_body_orientation(ids[1], (0, 0, 0, 1.0))
    assert np.allclose(w.body_velocities()[:, 0], 1.0)
    assert np.allclose(w.body_angular_velocity(ids[2]), (0, 0, 3.0))
    assert np.allclose(w.body_positions()[4], (1.0, 1.0, 1.0))
    pp = w.particle_positions()
    assert np.allclose(pp[8:10].mean(axis=0), (1.0, 1.0, 1.0))
    assert np.allclose(pp[2] - pp[3], (2 * R, 0, 0))  # rotated by pi about z
    assert w.body_orientations().shape == (5, 4)
    assert list(w.particle_bodies()) == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    v = w.particle_velocities()
    assert np.allclose(v[4], (1.0, -3.0 * R, 0)) and np.allclose(v[5], (1.0, 3.0 * R, 0))
    e = 0.5 * w.body_masses().sum() * 1.0 + 0.5 * (w.body_angular_momentum(ids[2])[2] * 3.0)
    assert w.kinetic_energy() == pytest.approx(e)
    # None: every body in slot order, as body_ids()
    w.remove_body(ids[0])
    v = np.arange(12.0).reshape(4, 3)
    w.set_body_velocities(None, v)
    assert np.allclose(w.body_velocities(), v)
    assert np.allclose(w.body_velocity(ids[3]), v[2])


def test_body_friction_is_validated_defaults_to_the_world_and_survives_removal():
    w = World(dt=1e-5, **KW)
    plain = w.add_body([[0, 0, 0]], [0, 0, 0])
    egg = w.add_body([[0, 0, 0]], [1, 0, 0], friction=(0.3, 0.2))
    pea = w.add_body([[0, 0, 0]], [2, 0, 0], friction=(0.9, 0.9))
    assert w.body_friction(plain) == (0.5, 0.4)
    assert w.body_friction(egg) == (0.3, 0.2)
    for bad in [(0.3, 0.4), (-0.1, -0.2), (np.nan, 0.1), (0.5, np.inf), (0.5, -0.1)]:
        with pytest.raises(ValueError) as err:
            w.set_body_friction(egg, *bad)
        assert "\n" not in str(err.value) and "mu_" in str(err.value)
        with pytest.raises(ValueError, match="mu_"):
            w.add_body([[0, 0, 0]], [3, 0, 0], friction=bad)
    with pytest.raises(ValueError, match="friction"):
        w.add_body([[0, 0, 0]], [3, 0, 0], friction=0.5)
    with pytest.raises(ValueError, match="no body"):
        w.set_body_friction(99, 0.5, 0.4)
    assert w.body_friction(egg) == (0.3, 0.2)  # a refused call changes nothing
    w.set_body_friction(plain, 0.7, 0.0)
    w.remove_body(egg)
    assert w.body_friction(plain) == (0.7, 0.0) and w.body_friction(pea) == (0.9, 0.9)
    w.set_body_friction(pea, None, None)
    assert w.body_friction(pea) == (0.5, 0.4)
