"""Ingredients at their real size in the grains solver (issue 19 point 5), against independent
references: a rigid fit by SVD (not the solver's own shape matching), the discrete ballistic
curve, Coulomb's incline, the pan's geometry, and the ledger as an invariant.

Counts are small so each test takes seconds; the default solver settings are used throughout.
"""

import math

import numpy as np
import pytest

from chahan import Simulation
from chahan.config import load_config
from chahan.control import Control, rotation_about
from chahan.errors import UserError
from chahan.grains.ingredients import body_physics, body_shape
from chahan.grains.pan import PanShape, frying_pan
from chahan.grains.rigid import extract_rotation_reference
from chahan.grains.solver import GrainParams, GrainSolver
from chahan.hybrid.ingredients import catalogue

G = 9.81
REST = (0.0, 0.15, 0.0)
PLATE = PanShape("plate", 0.25, 0.002, math.pi / 2, 0.004, 0.003)
KINDS = ("egg", "pea", "shrimp", "carrot", "onion")


def _solver(count, pan, rotation=np.eye(3)):
    base = GrainParams.from_config(load_config(), grain_count=count)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    fields.update(pan=pan)
    return GrainSolver(GrainParams(**fields), rotation=rotation, position=REST, threads=1)


def _body(solver, kind, centre_pan, velocity=(0.0, 0.0, 0.0), turn=np.eye(3)):
    """An ingredient of ``kind`` (its middle size) at pan-frame ``centre_pan``, turned by ``turn``."""
    spec = catalogue()[kind]
    shape = body_shape(spec.shape, 0.5 * sum(spec.size), solver.params.radius)
    r = solver.state.pan_pose[:9].reshape(3, 3)
    rest = shape.rest @ turn.T @ r.T
    centre = np.asarray(centre_pan, dtype=float) @ r.T + solver.state.pan_pose[9:]
    return solver.add_body(rest, centre, np.eye(3), velocity, **body_physics(spec, shape, load_config()))


def _no_grains(solver):
    solver.hold(np.arange(solver.params.grain_count))


def deviation(solver, b):
    """The largest distance [m] of body b's spheres from the rigid pose that best fits them
    (Kabsch by SVD: an oracle independent of the solver's iterative extraction)."""
    x = solver.state.particle_position[solver.body_spheres(b)]
    rest = solver.body_rest(b)
    c = x.mean(axis=0)
    r = extract_rotation_reference((x - c).T @ rest)
    return float(np.abs(x - (c + rest @ r.T)).max())


def _rotation_angle(a, b):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(a.T @ b) - 1.0) / 2.0))))


def test_shapes_are_their_real_size_and_closed_to_grains():
    r = 0.00125
    for kind in KINDS:
        spec = catalogue()[kind]
        for size in spec.size:
            shape = body_shape(spec.shape, size, r)
            assert len(shape.rest) % 2 == 0 and np.allclose(shape.rest.mean(axis=0), 0.0, atol=1e-15)
            extent = shape.rest.max(axis=0) - shape.rest.min(axis=0) + 2 * r
            # the largest extent is the size (a ball of points: within 6 %; the curl: a fifth, its fan is drawn only)
            assert extent.max() == pytest.approx(size, rel={"curl": 0.2, "ball": 0.06}.get(spec.shape, 0.02))
            d = np.linalg.norm(shape.rest[:, None] - shape.rest[None], axis=2)
            np.fill_diagonal(d, np.inf)
            assert d.min(axis=1).max() <= 2 * r + 1e-12  # no neighbour farther than a diameter


def test_a_body_stays_rigid_while_it_tumbles_in_a_slosh():
    # a thin portion sloshed at 25 deg and tossed, with every kind in it: each body's spheres
    # stay on one rigid pose (SVD fit) while it turns through tens of degrees
    sim = Simulation(load_config(overrides={"rice.volume": 4e-5}), model="grains")
    for kind in KINDS:
        sim.add_ingredient(kind)
        sim.add_ingredient(kind)
    s = sim.engine.solver
    start = s.body_poses()[0]
    worst = 0.0
    for k in range(120):
        t = k * sim.config.sim.dt
        lift = (0.0, 14.0 if 60 <= k < 66 else (-9.0 if 66 <= k < 75 else 0.0), 0.0)
        sim.step(Control.from_tilt(math.radians(25.0 * math.sin(2 * math.pi * 1.5 * t)), 0.0, lift))
        worst = max(worst, max(deviation(s, b) for b in range(s.body_count)))
    turned = [_rotation_angle(a, b) for a, b in zip(start, s.body_poses()[0])]
    assert worst < 1e-9
    assert max(turned) > 30.0


def test_a_body_falls_ballistically_and_comes_to_rest_on_the_bottom():
    s = _solver(1, frying_pan())
    _no_grains(s)
    b = _body(s, "egg", (0.0, 0.06, 0.0))
    y0 = s.body_poses()[1][b, 1]
    h = s.params.dt / s.params.substeps
    r = s.params.radius
    lowest = s.body_rest(b)[:, 1].min()
    for k in range(90):
        s.step(np.eye(3), REST)
        n = (k + 1) * s.params.substeps
        free = y0 - G * h * h * n * (n + 1) / 2.0   # semi-implicit Euler's curve, sub-step by sub-step
        if free + lowest - r > REST[1] + 0.002:       # not yet near the bottom
            assert s.body_poses()[1][b, 1] == pytest.approx(free, abs=1e-9)
    v = s.state.particle_velocity[s.body_spheres(b)]
    q = s.to_pan(s.state.particle_position[s.body_spheres(b)])
    assert np.abs(v).max() < 1e-3
    assert q[:, 1].min() == pytest.approx(r, abs=5e-5)     # on the bottom, a face down
    assert deviation(s, b) < 1e-9


def test_a_body_dropped_onto_the_rice_rests_on_it():
    sim = Simulation(load_config(overrides={"rice.volume": 1e-4}), model="grains")
    s = sim.engine.solver
    top = s.to_pan(s.grain_positions())[:, 1].max()
    b = sim.add_ingredient("egg", (0.0, top + 0.03, 0.0))
    for _ in range(60):
        sim.step(Control.rest())
    q = s.to_pan(s.state.particle_position[s.body_spheres(b)])
    v = s.state.particle_velocity[s.body_spheres(b)]
    assert q[:, 1].min() > s.params.radius + 0.0015          # held up by the rice, not on the metal
    assert q[:, 1].max() < top + 0.03                          # it fell onto it
    assert np.linalg.norm(v.mean(axis=0)) < 0.02               # come to rest (its corners may rock)


def test_eggs_thrown_at_3_m_per_s_never_have_a_sphere_in_the_metal():
    # 16 egg cubes from the middle of the pan at 3 m/s at its bottom, fillet and wall, through
    # a layer of rice, turned at random: every sphere of every body stays out of the metal at
    # every step, and no body leaves the cavity but over the rim
    shape = frying_pan()
    s = _solver(300, shape)
    s.fill_pan(4)
    rng = np.random.default_rng(5)
    count = 16
    ys = np.where(np.arange(count) < 6, 0.0, rng.uniform(0.0, shape.depth - 0.01, count))
    rho = np.array([rng.uniform(0, shape.bottom_radius) if y == 0.0 else shape.inner_radius_at(y) for y in ys])
    phi = 2 * np.pi * (np.arange(count) + rng.uniform(0, 0.5, count)) / count
    targets = np.stack([rho * np.cos(phi), ys, rho * np.sin(phi)], axis=1)
    starts = np.stack([0.03 * np.cos(phi), np.full(count, 0.03), 0.03 * np.sin(phi)], axis=1)
    for k in range(count):
        d = targets[k] - starts[k]
        q = rng.normal(size=4)
        w, x, y, z = q / np.linalg.norm(q)
        turn = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        _body(s, "egg", starts[k], 3.0 * d / np.linalg.norm(d), turn)
    over_rim = np.zeros(count, dtype=bool)
    for _ in range(45):
        s.step(np.eye(3), REST)
        clear = s.metal_clearance()
        assert np.all(clear[s.state.particle_active > 0] >= -1e-9)
        c = s.to_pan(s.body_poses()[1])
        over_rim |= c[:, 1] > shape.depth
        inner = np.array([shape.inner_radius_at(max(0.0, y)) for y in c[:, 1]])
        in_cavity = (np.hypot(c[:, 0], c[:, 2]) < inner) & (c[:, 1] > 0.0)
        assert (in_cavity | over_rim | s.body_landed()).all()
    assert max(deviation(s, b) for b in range(count)) < 1e-9
    assert over_rim.sum() < count


@pytest.mark.parametrize("beta_deg", [10.0, 25.0, 35.0])
def test_a_body_on_a_tilted_plate_stays_or_slides_as_coulomb_says(beta_deg):
    # an egg cube face down on the plate: below atan(mu_s) = 16.7 deg (the oiled pan's 0.3,
    # less than the egg's 0.6) it stays; above it slides at g(sin - mu_k cos)
    beta = math.radians(beta_deg)
    rot = rotation_about((0.0, 0.0, 1.0), -beta)
    s = _solver(1, PLATE, rotation=rot)
    _no_grains(s)
    r = s.params.radius
    b = _body(s, "egg", (0.0, r + 0.5 * np.ptp(body_shape("cube", 0.009, r).rest[:, 1]), 0.0))
    mu_s, mu_k = s.bodies.body_pan_mu[b]
    x0 = s.to_pan(s.body_poses()[1])[b, 0]
    t, x = [], []
    for k in range(15):
        s.step(rot, REST)
        t.append((k + 1) * s.params.dt)
        x.append(s.to_pan(s.body_poses()[1])[b, 0] - x0)
    if math.tan(beta) < mu_s:
        assert abs(x[-1]) < 1e-4
    else:
        acceleration = 2.0 * np.polyfit(t, x, 2)[0]
        assert acceleration == pytest.approx(G * (math.sin(beta) - mu_k * math.cos(beta)), rel=0.15)


def test_no_ingredient_is_lost_over_violent_input():
    # 300 grains and 15 bodies shaken at up to 8 g and flipped: every body in the pan, flying
    # or landed at every step, landed ones stay, nothing in the metal, nothing not finite
    count = 300
    s = _solver(count, frying_pan())
    s.fill_pan(2)
    for k in range(15):
        a = 2 * math.pi * k / 15
        _body(s, KINDS[k % 5], (0.05 * math.cos(a), 0.035, 0.05 * math.sin(a)))
    rng = np.random.default_rng(8)
    dt = s.params.dt
    position, velocity = np.array(REST), np.zeros(3)
    angle, axis = 0.0, np.array([1.0, 0.0, 0.0])
    landed_before = np.zeros(15, dtype=bool)
    for k in range(240):
        acc = rng.uniform(-8 * G, 8 * G, 3) - 2.0 * (position - REST) / dt
        velocity = np.clip(velocity + acc * dt, -3.0, 3.0)
        position = position + velocity * dt
        if k % 40 == 20:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
        angle += (math.pi / 10 if 20 <= k % 80 < 40 else -math.pi / 20) * rng.uniform(0.5, 1.0)
        s.step(rotation_about(axis, angle) if k > 10 else np.eye(3), position, velocity)
        places = s.body_places()
        assert places.size == 15 and set(places) <= {0, 1, 2}
        landed = s.body_landed()
        assert (landed >= landed_before).all()
        landed_before = landed
        assert np.isfinite(s.state.particle_position).all() and s.state.counters[3] == 0
        assert np.all(s.metal_clearance()[s.state.particle_active > 0] >= -1e-9)
        c = s.counts()
        assert c["grains_in_pan"] + c["grains_in_flight"] + c["grains_landed"] == count
    assert landed_before.any()
    for b in np.flatnonzero(landed_before):
        low = s.state.particle_position[s.body_spheres(b), 1].min() - s.params.radius
        assert -1e-12 <= low < 1e-9                                # on the counter, y = 0


def _cooked(steps, save_at=None, path=None):
    sim = Simulation(load_config(overrides={"rice.volume": 4e-5}), model="grains")
    sim.add_ingredients("egg:2,shrimp:1,pea:2,onion:1,carrot:1")
    for k in range(steps):
        if k == save_at:
            sim.save_state(path)
        sim.step(Control.from_tilt(math.radians(20.0 * math.sin(k / 9.0)), 0.4))
    return sim


def test_a_run_with_ingredients_resumes_bit_for_bit(tmp_path):
    path = tmp_path / "s.npz"
    whole = _cooked(50, save_at=25, path=path)
    resumed = Simulation.load_state(path)
    for k in range(25, 50):
        resumed.step(Control.from_tilt(math.radians(20.0 * math.sin(k / 9.0)), 0.4))
    a, b = whole.state_arrays(), resumed.state_arrays()
    assert sorted(a) == sorted(b)
    for name in a:
        if a[name].dtype.kind in "fc":
            assert np.array_equal(a[name], b[name], equal_nan=True), name
        else:
            assert np.array_equal(a[name], b[name]), name
    for x, y in zip(whole.ingredients(), resumed.ingredients()):
        assert x["kind"] == y["kind"] and np.array_equal(x["rotation"], y["rotation"])
        assert np.array_equal(x["centre"], y["centre"]) and x["scale"] == y["scale"]


def test_the_model_reports_and_refuses_ingredients_as_the_others_do():
    sim = Simulation(load_config(overrides={"rice.volume": 4e-5}), model="grains")
    before = sim.volumes()
    ids = sim.add_ingredients("egg:2,pea:3")
    assert ids == [0, 1, 2, 3, 4]
    assert sim.volumes() == before                       # the rice's volume is the rice's
    c = sim.counts()
    assert c["ingredients"] == 5 and c["ingredients_spilled"] == 0
    items = sim.ingredients()
    assert [i["kind"] for i in items] == ["egg", "egg", "pea", "pea", "pea"]
    for i in items:
        assert i["state"] == "in_pan" and i["rotation"].shape == (3, 3) and i["scale"] > 0.0
    with pytest.raises(UserError, match="kinds: egg, shrimp, pea, carrot, onion"):
        sim.add_ingredient("tofu")
    with pytest.raises(UserError, match="must be within"):
        sim.add_ingredient("egg", (0.2, 0.0))
    with pytest.raises(UserError, match="above the pan's bottom"):
        sim.add_ingredient("egg", (0.0, -0.01, 0.0))
    with pytest.raises(UserError, match="metal"):
        sim.add_ingredient("egg", (0.0, 0.002, 0.0))


def test_switching_carries_the_ingredients_kind_and_place():
    config = load_config(overrides={"rice.volume": 4e-5})
    sim = Simulation(config, model="conventional")
    sim.add_ingredients("egg:2,shrimp:1,pea:2")
    places = {i["id"]: np.asarray(i["pan_positions"]).mean(axis=0) for i in sim.ingredients()}
    sim.set_model("grains")
    got = sim.ingredients()
    assert sorted(i["kind"] for i in got) == ["egg", "egg", "pea", "pea", "shrimp"]
    for i, (k, p) in zip(got, places.items()):
        assert np.hypot(*(np.asarray(i["pan_positions"]).mean(axis=0) - p)[[0, 2]]) < 0.02
    for _ in range(10):
        sim.step(Control.rest())
    sim.set_model("proposed")
    assert sorted(i["kind"] for i in sim.ingredients()) == ["egg", "egg", "pea", "pea", "shrimp"]
    v = sim.volumes()
    assert v["base"] + v["spilled"] == pytest.approx(config.rice.volume, rel=1e-12, abs=0.0)
