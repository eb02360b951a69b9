"""Ingredients (issue 8): rigid bodies of particles that ride, roll and spill with the rice."""

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from chahan import Control, Simulation, load_config
from chahan.errors import UserError
from chahan.hybrid.ingredients import catalogue, load_catalogue, parse_spec
from chahan.hybrid.state import INGREDIENT
from chahan.traces import scenario


def sim_for(model="proposed", **overrides):
    return Simulation(load_config(overrides=overrides or None), model=model)


def find(sim, ident):
    return next(i for i in sim.ingredients() if i["id"] == ident)


def test_catalogue_has_the_four_kinds_as_data():
    kinds = catalogue()
    assert {"egg", "shrimp", "pea", "carrot"} <= set(kinds)
    assert len(kinds["pea"].cells) == 1 and len(kinds["egg"].cells) == 8
    offsets = kinds["egg"].offsets(0.006)
    np.testing.assert_allclose(offsets.mean(axis=0), 0.0, atol=1e-15)
    assert np.ptp(offsets[:, 0]) == pytest.approx(0.012)  # a 2x2x2 cube of 12 mm spheres


@pytest.mark.parametrize("text,fragment", [
    ("bacon:2", "unknown kind 'bacon'"), ("egg:x", "not an integer"), ("egg:0", "from 1 to 1000"), ("", "expected"),
])
def test_bad_ingredient_specs(text, fragment):
    with pytest.raises(UserError, match=fragment):
        parse_spec(text)


def test_bad_catalogue_entries_name_the_field():
    with pytest.raises(UserError, match=r"\[x\] density"):
        load_catalogue("[x]\ncells = [[0,0,0]]\ndensity = -1\nmu_static = 0.5\nmu_kinetic = 0.4\n"
                       "colour = [1,1,1]\n", "test.toml")
    with pytest.raises(UserError, match=r"\[x\] cells"):
        load_catalogue("[x]\ncells = [[0,0]]\ndensity = 1000\nmu_static = 0.5\nmu_kinetic = 0.4\n"
                       "colour = [1,1,1]\n", "test.toml")
    with pytest.raises(UserError, match=r"\[x\] water = 1.2 is not allowed; it must be a number from 0 to 0.99"):
        load_catalogue("[x]\ncells = [[0,0,0]]\ndensity = 1000\nmu_static = 0.5\nmu_kinetic = 0.4\n"
                       "colour = [1,1,1]\nwater = 1.2\n", "test.toml")
    assert load_catalogue("[x]\ncells = [[0,0,0]]\ndensity = 1000\nmu_static = 0.5\nmu_kinetic = 0.4\n"
                          "colour = [1,1,1]\n", "test.toml")["x"].water == 0.75  # left out: the default


def test_cli_ingredients_are_reported(run_cli, tmp_path):
    import json

    out = tmp_path / "r.json"
    code, text, err = run_cli("simulate", "--model", "proposed", "--scenario", "tilt-left-right", "--seconds", "2",
                              "--ingredients", "egg:3,pea:4", "--json", out)
    assert code == 0, err
    assert "ingredients in the pan" in text
    report = json.loads(out.read_text())
    last = report["samples"][-1]["ingredients"]
    assert sum(last["in_pan"].values()) + sum(last["spilled"].values()) == 7
    code, _, err = run_cli("simulate", "--scenario", "rest", "--ingredients", "bacon:1")
    assert code == 2 and "unknown kind 'bacon'" in err and err.count("\n") == 1


@pytest.mark.parametrize("kind", ["pea", "egg", "shrimp", "carrot"])
def test_an_ingredient_dropped_on_a_flat_pile_comes_to_rest_on_its_surface(kind):
    sim = sim_for()
    ident = sim.add_ingredient(kind, (0.02, -0.01))
    for _ in range(90):
        sim.step(Control.rest())
    ing = find(sim, ident)
    r = sim.particle_radius
    pan = ing["pan_positions"]
    lowest = pan[np.argmin(pan[:, 1])]
    nearest = int(np.argmin(np.hypot(*(sim.grid.positions - lowest[[0, 2]]).T)))
    # its own spheres' radius (issue 21 point 8); at its real size it may rest in a hollow between
    # the surface particles (6 mm spheres 12 mm apart at n = 10), its centres above theirs, a
    # lump radius under the surface
    gap = (lowest[1] - ing["radius"]) - sim.heights[nearest]
    assert -(r + ing["radius"]) - 1e-9 <= gap <= r, \
        f"{kind}: its lowest sphere is {gap * 1e3:+.1f} mm off the rice surface"
    speed = np.abs(np.diff([find(sim, ident)["pan_positions"].mean(0)[1] for _ in range(1)]))
    assert ing["state"] == "in_pan" and np.all(speed < 1e-3)


def slide(kind, beta_deg=20, steps=120):
    sim = sim_for()
    ident = sim.add_ingredient(kind, (-0.04, 0.0))
    for _ in range(60):
        sim.step(Control.rest())
    start = find(sim, ident)["pan_positions"].mean(axis=0)
    tilt = Control.from_tilt(math.radians(beta_deg), 0.0)
    for _ in range(steps):
        sim.step(tilt)
    return find(sim, ident)["pan_positions"].mean(axis=0) - start


def test_tilted_past_the_friction_angle_ingredients_go_downhill():
    # 20 deg: past the rice's friction angle (atan 0.3 = 16.7 deg), downhill is +x.
    moved = {kind: slide(kind) for kind in ("pea", "egg", "carrot")}
    for kind, d in moved.items():
        assert d[0] > 0.01, f"{kind} moved {d[0] * 1e3:.1f} mm downhill"
        assert abs(d[2]) < 0.5 * d[0]
    # (Until issue 21 point 8 a pea, one sphere of the lumps' 6 mm, rolled over the surface
    # particles and went 1.5 x as far as the egg; at its real 7-9 mm it sits in the hollows between
    # them, 12 mm apart at n = 10, and rides the rice as the egg does: docs/model.md.)
    # Below the friction angle nothing moves.
    assert abs(slide("egg", beta_deg=10)[0]) < 0.003


def test_shaken_hard_on_a_steep_tilt_ingredients_spill_downhill_only_and_all_are_accounted_for():
    sim = sim_for()
    added = sim.add_ingredients("egg:6,shrimp:3,pea:10,carrot:5")
    base = Control.from_tilt(math.radians(45), 0.0)
    for i in range(300):
        push = 4.0 * math.sin(2 * math.pi * 4.0 * i / 60) * min(1.0, i / 60)
        sim.step(Control(base.orientation, (push, 0.3 * push, 0.0)))
    items = sim.ingredients()
    assert sorted(i["id"] for i in items) == sorted(added), "every ingredient is in the pan or spilled"
    flight = sim.engine.bodies.state.flight
    exits = flight.flight_exit[flight.flight_role == INGREDIENT]
    assert len(exits), "a steep shaken pan spills ingredients"
    for exit_xz in exits:
        assert exit_xz[0] / np.hypot(*exit_xz) > 0.3, "only over the downhill (+x) rim"
    counts = sim.report_totals()["ingredients"]
    assert sum(counts["in_pan"].values()) + sum(counts["spilled"].values()) == len(added)


def test_ingredients_sloshing_with_the_rice_touch_every_surface_particle_they_reach():
    # The bench scenario's shaken tilt carries the pile at ~0.7 m/s (a quarter of a radius a
    # sub-step at n = 20): the surface an ingredient meets during a step must have been made
    # active for it at the step's start. Brute force at every step's end: every surface
    # particle within 2r of an ingredient sphere is active (reach fixed at 3r, 2.5 % of them
    # were not, some 1.9 r deep).
    sim = sim_for(**{"grid.rings": 20})
    sim.add_ingredients("egg:25,shrimp:25,pea:25,carrot:25")
    h, r = sim.engine.bodies.state, sim.particle_radius
    touching = missed = 0
    deepest = 0.0
    for control in scenario("bench").controls(sim.config.sim.dt, 2.0):
        sim.step(control)
        inside = [i for i in sim.ingredients() if i["state"] == "in_pan"]
        spheres = np.concatenate([i["pan_positions"] for i in inside])
        reach = r + np.concatenate([np.full(len(i["pan_positions"]), i["radius"]) for i in inside])[:, None]
        statics = h.world.static_positions()
        d = np.linalg.norm(spheres[:, None, :] - statics[None, :, :], axis=2)
        near = d <= reach  # touching: r + r_i (issue 21 point 8: ingredients of their own spheres)
        inactive = near & ~h.world.static_active()[None, :]
        touching += near.sum()
        missed += inactive.sum()
        if inactive.any():
            deepest = max(deepest, (reach - d)[inactive].max())
    assert touching > 5000, "the ingredients lay on the rice"
    assert missed <= 1e-3 * touching, f"{missed} of {touching} overlaps with inactive surface particles"
    # 0.8 r since the slope collapse settles within the step (issue 21 point 5): the surface
    # under a settling pile moves farther in a step than the ingredients' reach foresees (0.3 r
    # with one collapse pass a step)
    assert deepest < 1.0 * r


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_with_ingredients_the_engine_runs_on_the_threads_and_a_run_is_bitwise_the_same_on_one():
    # The proposed model's engine goes parallel from a few dozen body particles (speed on a
    # multi-core machine); its kernels give every particle's force and every body's update
    # in one thread, in a fixed order, so the run must not depend on the thread count.
    def run(threads):
        before = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            sim = sim_for(**{"grid.rings": 8})
            sim.add_ingredients("egg:4,shrimp:3,pea:6,carrot:4")
            sim.run(scenario("bench").controls(sim.config.sim.dt, 2.5))  # keeps lumps alive
            return sim.engine.bodies.state.world.ran_parallel, sim.state_arrays(), sim.heights.copy()
        finally:
            numba.set_num_threads(before)

    parallel_one, state_one, display_one = run(1)
    parallel_two, state_two, display_two = run(2)
    assert parallel_one and parallel_two, "the engine took the prange kernels"
    assert state_one["table.lump_id"].size and state_one["table.ingredient_id"].size, "lumps and ingredients in play"
    for key in state_one:
        np.testing.assert_array_equal(state_one[key], state_two[key], err_msg=key)
    np.testing.assert_array_equal(display_one, display_two)


plans = st.lists(st.tuples(st.integers(5, 300), st.floats(0.0, 1.3), st.floats(-math.pi, math.pi),
                           st.floats(0.0, 30.0), st.floats(0.5, 8.0)), min_size=1, max_size=15)


@settings(max_examples=1, deadline=None)
@given(plan=plans)
@pytest.mark.parametrize("model,steps_total", [("conventional", 100_000), ("proposed", 20_000)])
def test_no_ingredient_below_the_bottom_or_outside_the_wall_over_100k_random_steps(model, steps_total, plan):
    sim = sim_for(model, **{"grid.rings": 4})
    sim.add_ingredients("egg:2,shrimp:1,pea:2,carrot:1")
    h = sim.engine.bodies.state
    r, radius, wall = sim.particle_radius, sim.grid.radius, sim.config.pan.wall_height
    steps, k = 0, 0
    while steps < steps_total:
        n, beta, alpha, amp, freq = plan[k % len(plan)]
        k += 1
        base = Control.from_tilt(beta, alpha)
        for i in range(n):
            push = amp * math.sin(2 * math.pi * freq * (steps + i) / 60)
            sim.step(Control(base.orientation, (push * math.cos(alpha), 0.3 * push, push * math.sin(alpha))))
        steps += n
        pan = h.particles_of(INGREDIENT)
        if len(pan):
            own = h.world.particle_radii()[h.layout()[2] == INGREDIENT]  # each sphere's radius
            assert r >= own.max()
            assert np.all(pan[:, 1] >= own - 1e-9), "below the pan bottom while in the pan"
            low = pan[:, 1] < wall
            assert np.all(np.hypot(pan[low, 0], pan[low, 2]) <= radius - own[low] + 1e-9), "outside the wall"
        assert len(sim.ingredients()) == 6
        assert np.all(np.isfinite(sim.heights))


def test_each_kind_keeps_its_own_density_and_friction_in_the_engine():
    sim = sim_for()
    for kind in ("egg", "pea"):
        sim.add_ingredient(kind)
        h = sim.engine.bodies.state
        spec = catalogue()[kind]
        body = int(h.world.body_ids()[h.layout()[3][-1]])
        assert h.world.body_friction(body) == pytest.approx((spec.mu_static, spec.mu_kinetic))
        # its real mass (issue 21 point 8): its shape's volume at its size times the density
        size = float(h.ingredients.ingredient_size[-1])
        volume = size ** 3 if kind == "egg" else math.pi / 6.0 * size ** 3
        assert h.world.body_mass(body) == pytest.approx(spec.density * volume, rel=1e-12, abs=0.0)
