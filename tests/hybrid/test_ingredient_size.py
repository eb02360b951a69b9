"""Ingredients at their real size and shape in the thesis's models (issue 21 point 8): a diced
egg is its kind's 8-10 mm cube of small spheres (not a 24 mm cube of the lumps' 6 mm ones),
rests on the rice, heats with its real mass, and is drawn in its shape."""

import math

import numpy as np
import pytest

from chahan import Control, Simulation, load_config
from chahan.hybrid.ingredients import catalogue
from chahan.hybrid.state import INGREDIENT
from chahan.render.frame import FrameView


def _sim(model="proposed", **overrides):
    return Simulation(load_config(overrides={"grid.rings": 10, **overrides}), model=model)


def _egg_body(sim, ident):
    """(its ingredients() item, the World's body id, its spheres' body-frame offsets (n, 3))."""
    h = sim.engine.bodies.state
    item = next(i for i in sim.ingredients() if i["id"] == ident)
    row = h.layout()[3][[int(k) for k in h.ingredients.ingredient_id].index(ident)]
    body = int(h.world.body_ids()[row])
    st = h.world.state
    slot = h.world._slot(body)
    offsets = st.particle_offset[st.body_particle_start[slot]:st.body_particle_start[slot + 1]]
    return item, body, offsets


@pytest.mark.parametrize("rings", [10, 20])
def test_an_egg_has_its_kinds_size_not_a_cube_of_the_lumps_spheres(rings):
    """Its spheres' extent along the cube's own axes, plus a sphere's diameter, is its drawn size,
    within the kind's 8-10 mm (the lumps' 2 x 2 x 2 cells were 4 r: 24 mm at n = 10); its
    spheres are smaller than the lumps' and the size is the one the grains model draws for it."""
    sim = _sim(**{"grid.rings": rings})
    low, high = catalogue()["egg"].size
    sizes = []
    for k in range(4):
        ident = sim.add_ingredient("egg")
        item, body, offsets = _egg_body(sim, ident)
        radius = item["radius"]
        assert radius < sim.particle_radius and radius == pytest.approx(
            sim.config.particles.ingredient_sphere_fraction * item["size"], rel=1e-12, abs=0.0)
        extent = np.ptp(offsets, axis=0) + 2.0 * radius  # the body frame is the cube's
        np.testing.assert_allclose(extent, item["size"], rtol=1e-9)
        assert low <= item["size"] <= high
        # the world positions too: no two spheres farther apart than the cube's diagonal
        p = item["pan_positions"]
        span = np.linalg.norm(p[:, None] - p[None], axis=2).max() + 2.0 * radius
        assert span <= math.sqrt(3.0) * item["size"] + 1e-9
        assert item["size"] < 4.0 * sim.particle_radius  # the lumps' 2 x 2 x 2 cube's edge
        sizes.append(item["size"])
    assert len(set(sizes)) == 4, "each piece its own size"
    grains = Simulation(load_config(overrides={"rice.volume": 2e-5}), model="grains")
    ids = [grains.add_ingredient("egg") for _ in range(4)]
    drawn = [grains.ingredients()[k]["scale"] * 4.0 for k in ids]
    np.testing.assert_allclose(drawn, sizes, rtol=1e-12)


def test_an_egg_rests_on_the_rice_and_heats_with_its_real_mass():
    """Dropped on the level pile at n = 20 it comes to rest with its lowest sphere's bottom on the
    rice surface, to less than a sphere's radius (it touches the surface particles at r + r_i, in
    the hollows between them: 1.3 mm deep for a 2.25 mm sphere among 3 mm ones 6 mm apart); its
    body's mass in the engine and its heat's are its cube's volume times the kind's density, and
    the hot pan's rice warms it. (At n = 10 the surface particles are 6 mm spheres 12 mm apart and
    a 9 mm egg settles among them, up to 7 mm under C: docs/model.md.)"""
    sim = _sim(**{"heat.pan_temperature": 200.0, "grid.rings": 20})
    ident = sim.add_ingredient("egg", (0.02, -0.01))
    for _ in range(120):
        sim.step(Control.rest())
    item, body, _ = _egg_body(sim, ident)
    spec = catalogue()["egg"]
    size, radius = item["size"], item["radius"]
    pan = item["pan_positions"]
    lowest = pan[np.argmin(pan[:, 1])]
    nearest = int(np.argmin(np.hypot(*(sim.grid.positions - lowest[[0, 2]]).T)))
    surface = sim.engine.bodies.state.composite[nearest]
    assert surface > 0.01, "on a pile of rice"
    gap = (lowest[1] - radius) - surface
    assert abs(gap) < radius, f"its lowest sphere is {gap * 1e3:+.2f} mm off the rice surface"
    world = sim.engine.bodies.state.world
    assert np.abs(world.body_velocity(body)).max() < 2e-3, "at rest"
    mass = spec.density * size ** 3
    assert world.body_mass(body) == pytest.approx(mass, rel=1e-12, abs=0.0)
    heat = sim.engine.bodies.heat
    m, capacity, _, _ = heat.kind_heat(spec, size)
    assert m == pytest.approx(mass, rel=1e-12, abs=0.0)
    assert capacity == pytest.approx(mass * spec.specific_heat, rel=1e-12, abs=0.0)
    assert heat.water[ident] <= mass * spec.water
    assert heat.temperature[ident] > sim.config.heat.initial_temperature


def test_light_spheres_contacts_are_scaled_to_the_lumps_contact_time():
    """A real-size ingredient's spheres are far lighter than a lump's (an onion ring's 12 mg over
    8); their contacts' k_n, k_s and eta are scaled by their mass over a lump sphere's, so each
    of their contacts lasts and is damped as a lump's, the dt rule from the lightest sphere holds
    at the lumps' sub-steps (with the lumps' k_n and eta it asked 73-4600 a step at n = 10:
    tools/ingredient_spheres.py), and every kind stays in the pan's bounds."""
    from chahan.particles.world import safe_dt

    sim = _sim()
    h, p = sim.engine.bodies.state, sim.engine.bodies.params
    sim.add_ingredients("egg:1,pea:1,shrimp:1,carrot:1,onion:1")
    world = h.world
    assert h.substeps == p.substeps
    assert world.time_step <= safe_dt(world.lightest_sphere_mass(), p.k_n, p.k_s, p.eta)
    st = world.state
    P = world.particle_count
    own = st.particle_radius[:P] < sim.particle_radius
    share = np.repeat(st.body_mass[: world.body_count] / np.diff(st.body_particle_start[: world.body_count + 1]),
                      np.diff(st.body_particle_start[: world.body_count + 1]))
    np.testing.assert_allclose(st.particle_contact_scale[:P][own], share[own] / world.params.particle_mass,
                               rtol=1e-12)
    assert st.particle_contact_scale[:P].min() < 0.05  # the onion ring's spheres
    for _ in range(60):
        sim.step(Control.from_tilt(math.radians(15.0), 0.0))
    assert len(sim.ingredients()) == 5
    for item in sim.ingredients():
        assert item["state"] == "in_pan"
        assert (item["pan_positions"][:, 1] - item["radius"]).min() >= -1e-9


def test_an_egg_is_drawn_with_its_shape_mesh_at_its_size():
    """The frame record: the egg comes with its pose and scale (size / 4, the cube mesh's 4 units
    a side) and is drawn as its kind's mesh, not as balls; the mesh's centre is its spheres'."""
    sim = _sim()
    ident = sim.add_ingredient("egg", (0.0, 0.03))
    for _ in range(10):
        sim.step(Control.from_tilt(math.radians(5.0), 0.0))
    frame = FrameView.from_simulation(sim)
    shapes, (balls, _, _) = frame.ingredient_shapes()
    assert list(shapes) == ["egg"] and len(balls) == 0
    item = next(i for i in sim.ingredients() if i["id"] == ident)
    assert shapes["egg"].scales[0] == pytest.approx(item["size"] / 4.0, rel=1e-12, abs=0.0)
    np.testing.assert_allclose(shapes["egg"].centres[0], item["positions"].mean(axis=0), atol=1e-9)
    rot = shapes["egg"].rotations[0]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    # the spheres lie inside the drawn cube (its half edge 2 units of the scale), to rounding
    local = (item["positions"] - shapes["egg"].centres[0]) @ rot
    assert np.abs(local).max() <= 2.0 * shapes["egg"].scales[0] - item["radius"] + 1e-9


def test_a_spilled_egg_keeps_its_size_and_shape_pose():
    """Over the rim and on the counter it is still its cube: its pose fitted to its spheres."""
    sim = _sim()
    ident = sim.add_ingredient("egg", (0.09, 0.0))
    base = Control.from_tilt(math.radians(60.0), 0.0)
    for i in range(240):
        push = 6.0 * math.sin(2 * math.pi * 3.0 * i / 60)
        sim.step(Control(base.orientation, (push, 0.5 * abs(push), 0.0)))
        item = next(i for i in sim.ingredients() if i["id"] == ident)
        if item["state"] == "spilled":
            break
    assert item["state"] == "spilled"
    local = (item["positions"] - item["centre"]) @ item["rotation"]
    assert np.abs(local).max() <= 2.0 * item["scale"] - item["radius"] + 1e-9
    assert item["scale"] == pytest.approx(item["size"] / 4.0)
    f = sim.engine.bodies.state.flight
    assert f.flight_radius[f.flight_role == INGREDIENT][0] == pytest.approx(item["radius"])


def test_a_kind_without_a_shape_keeps_its_cells_at_the_lumps_radius():
    """Another catalogue's kind with no shape and size: the thesis's models build it of its cells
    as before (spheres of the lumps' radius), and draw it as balls."""
    from dataclasses import replace

    sim = _sim()
    h = sim.engine.bodies.state if sim.engine.bodies is not None else None
    if h is None:
        sim.add_ingredient("pea")
        h = sim.engine.bodies.state
    h.kinds = {k: replace(v, shape=None, size=None) for k, v in h.kinds.items()}
    ident = sim.add_ingredient("egg")
    item, body, offsets = _egg_body(sim, ident)
    r = sim.particle_radius
    assert item["radius"] == r and item["size"] == 0.0 and "rotation" not in item
    np.testing.assert_allclose(np.ptp(offsets, axis=0), 2.0 * r, rtol=1e-9)
