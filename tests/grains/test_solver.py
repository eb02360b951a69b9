"""The grains solver against independent references: Coulomb's incline, projectile flight,
a cook's expectations of momentum, and the ledger and the metal as invariants.

Grain counts are small so each test takes seconds; each test says why its count still tests
its claim. The default solver settings (grains.substeps, grains.iterations) are used
throughout, so these are claims about what ships.
"""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.control import rotation_about
from chahan.grains.pan import PanShape, frying_pan
from chahan.grains.solver import GrainParams, GrainSolver, grain_count_for

G = 9.81
REST = (0.0, 0.15, 0.0)
# a flat plate 50 cm across with a 4 mm lip (a PanShape with a flat bottom and a vertical wall)
PLATE = PanShape("plate", 0.25, 0.002, math.pi / 2, 0.004, 0.003)


def _params(count, pan, **kw):
    base = GrainParams.from_config(load_config(), grain_count=count)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    fields.update(pan=pan, **kw)
    return GrainParams(**fields)


def _solver(count, pan, rotation=np.eye(3), **kw):
    return GrainSolver(_params(count, pan, **kw), rotation=rotation, position=REST, threads=1)


def _layer(count, gap=1.02):
    """Centres (pan frame) of a one-grain-thick layer on the bottom, grains along x."""
    side = int(math.ceil(math.sqrt(count / 2)))
    i = np.arange(count)
    x = (i % side - side / 2) * 0.005 * gap
    z = (i // side - side) * 0.0025 * gap
    return np.stack([x, np.full(count, 0.00125), z], axis=1)


def _pan_points(solver, points):
    r = solver.state.pan_pose[:9].reshape(3, 3)
    return points @ r.T + solver.state.pan_pose[9:]


def test_portion_count_follows_volume_packing_and_grain_size():
    # the arithmetic: 300 cm^3 at 0.6 of grains 5 x 2.5 x 2.5 mm (16.4 mm^3)
    assert grain_count_for(3e-4, 0.6, 0.005, 0.0025) == 11_001  # 1.8e-4 m^3 of grains / 16.36 mm^3
    assert GrainParams.from_config(load_config()).grain_count == 11_001
    assert GrainParams.from_config(load_config(overrides={"rice.volume": 1.5e-4})).grain_count == 5_500


@pytest.mark.parametrize("beta_deg", [12.0, 25.0, 35.0])
def test_a_layer_on_a_tilted_plate_stays_or_slides_as_coulomb_says(beta_deg):
    # 50 grains in one layer: enough that grain-grain contacts take part (they touch their
    # neighbours), few enough to stay one layer, where Coulomb's block on an incline is the
    # reference: it stays below atan(mu_s) = 16.7 deg, above it accelerates at g(sin - mu_k cos).
    beta = math.radians(beta_deg)
    rot = rotation_about((0.0, 0.0, 1.0), -beta)  # pan +x downhill
    s = _solver(50, PLATE, rotation=rot)
    s.place(_pan_points(s, _layer(50)), np.tile([1.0, 0.0, 0.0], (50, 1)) @ rot.T)
    x0 = s.to_pan(s.grain_positions())[:, 0].mean()
    t, x = [], []
    for k in range(15):  # 0.25 s: far from the lip at every angle
        s.step(rot, REST)
        t.append((k + 1) * s.params.dt)
        x.append(s.to_pan(s.grain_positions())[:, 0].mean() - x0)
    expected = G * (math.sin(beta) - s.params.pan_mu_k * math.cos(beta))
    if math.tan(beta) < s.params.pan_mu_s:
        assert abs(x[-1]) < 1e-4
    else:
        acceleration = 2.0 * np.polyfit(t, x, 2)[0]
        assert acceleration == pytest.approx(expected, rel=0.15)


def test_a_bed_two_grains_deep_on_a_tilted_plate_slides_as_one_block():
    # Coulomb's block again, now of two layers: the pan's friction carries both layers'
    # weight but must stop both layers' slide, so above atan(mu_s) the bed accelerates at
    # g(sin - mu_k cos) whatever its depth (the upper layer rides: rice on rice, mu 0.5 >
    # tan 25 deg). 2 x 60 grains, each upper grain on a lower one.
    beta = math.radians(25.0)
    rot = rotation_about((0.0, 0.0, 1.0), -beta)  # pan +x downhill
    lower = _layer(60)
    upper = lower + [0.0, 2.0 * 0.00125 * 1.02, 0.0]
    s = _solver(120, PLATE, rotation=rot)
    s.place(_pan_points(s, np.concatenate([lower, upper])), np.tile([1.0, 0.0, 0.0], (120, 1)) @ rot.T)
    s.settle(0.0)
    x0 = s.to_pan(s.grain_positions())[:, 0]
    t, x, x_top = [], [], []
    for k in range(15):
        s.step(rot, REST)
        t.append((k + 1) * s.params.dt)
        q = s.to_pan(s.grain_positions())
        x.append((q[:, 0] - x0).mean())
        x_top.append((q[60:, 0] - x0[60:]).mean())
    expected = G * (math.sin(beta) - s.params.pan_mu_k * math.cos(beta))
    assert 2.0 * np.polyfit(t, x, 2)[0] == pytest.approx(expected, rel=0.15)
    assert 2.0 * np.polyfit(t, x_top, 2)[0] == pytest.approx(expected, rel=0.15)  # the top too


def test_levelled_after_a_tilt_the_rice_goes_on():
    # 800 grains, a layer 2-3 grains deep over the frying pan's bottom: a bed that slides as
    # the portion does (grain on grain and on the pan), in a tenth of the test's time at 10 000.
    s = _solver(800, frying_pan())
    s.fill_pan(0)
    s.settle(0.2)
    beta = math.radians(25.0)
    # 0.3 s tilted (reached in 0.1 s), then levelled within 0.05 s
    for a in [beta * (k + 1) / 6 for k in range(6)] + [beta] * 12:
        s.step(rotation_about((0.0, 0.0, 1.0), -a), REST)
    at_level = s.to_pan(s.grain_positions())[:, 0].mean()
    for a in [beta * 2 / 3, beta / 3] + [0.0] * 40:
        s.step(rotation_about((0.0, 0.0, 1.0), -a), REST)
    later = s.to_pan(s.grain_positions())[:, 0].mean()
    # a heightfield stops dead (issue 19: 36.9 mm, then 36.9 mm); momentum carries it on
    assert later - at_level >= 0.015


def test_pan_dropped_faster_than_gravity_the_rice_lifts_off_and_comes_back():
    # 400 grains in a layer: lift-off is each grain's own flight, so a layer tests it as well
    # as a portion. The pan accelerates down at 1.5 g for 0.1 s, stops in the next 0.1 s and
    # waits; free fall is only 1 g, so the pan leaves the rice behind (the gap grows as
    # 0.25 g t^2: 12 mm at 0.1 s) and the rice falls back in.
    s = _solver(400, frying_pan())
    s.fill_pan(1)
    s.settle(0.2)
    dt = s.params.dt
    a = 1.5 * G
    y = REST[1]
    v = 0.0
    gaps = []
    for k in range(60):
        acc = -a if k < 6 else (a if k < 12 else 0.0)
        v += acc * dt
        y += v * dt
        if k >= 12:
            v, acc = 0.0, 0.0
        s.step(np.eye(3), (0.0, y, 0.0), (0.0, v, 0.0))
        clearance = s.metal_clearance()
        assert clearance.min() >= -1e-9          # never into the metal
        gaps.append(np.median(clearance))
    assert max(gaps[:8]) > 0.005                 # the rice left the pan's surface
    counts = s.counts()
    assert counts["grains_in_pan"] == 400        # and came back into it
    assert np.median(s.metal_clearance()) < 0.001


def test_dropped_at_3_m_per_s_nothing_ends_in_the_metal():
    # 200 grains from the middle of the pan at 3 m/s at points all over its inner surface
    # (bottom, fillet, wall): each meets the metal on its own, so 200 are 200 trials of the
    # sweep (the claim is per grain). The reference is geometry: a grain is in the pan's cavity
    # (above the bottom, inside the wall) unless it has been over the rim.
    shape = frying_pan()
    s = _solver(200, shape)
    rng = np.random.default_rng(3)
    ys = np.where(rng.uniform(size=200) < 0.4, 0.0, rng.uniform(0.0, shape.depth - 0.005, 200))
    rho = np.array([rng.uniform(0, shape.bottom_radius) if y == 0.0 else shape.inner_radius_at(y) for y in ys])
    phi = rng.uniform(0, 2 * np.pi, 200)
    targets = np.stack([rho * np.cos(phi), ys, rho * np.sin(phi)], axis=1)
    start = np.stack([rng.uniform(-0.04, 0.04, 200), rng.uniform(0.01, 0.03, 200), rng.uniform(-0.04, 0.04, 200)], axis=1)
    direction = targets - start
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    s.place(_pan_points(s, start), rng.normal(size=(200, 3)), 3.0 * direction)
    was_over_rim = np.zeros(200, dtype=bool)
    for _ in range(60):
        s.step(np.eye(3), REST)
        assert s.metal_clearance().min() >= -1e-9
        q = s.to_pan(s.grain_positions())
        was_over_rim |= q[:, 1] > shape.depth
        low = q[:, 1] < shape.depth - 0.01
        inner = np.array([shape.inner_radius_at(y) for y in q[:, 1]])
        in_cavity = (np.hypot(q[:, 0], q[:, 2]) < inner) & (q[:, 1] > 0.0)
        assert not (low & ~in_cavity & ~was_over_rim).any()
    assert was_over_rim.sum() < 200  # most stay: the test is about the metal, not a miss


def test_ledger_over_violent_input():
    # 300 grains shaken at up to 8 g and flipped over: enough to fill every state (in the pan,
    # flying, landed) many times over in 240 steps; the ledger is a per-grain invariant.
    count = 300
    s = _solver(count, frying_pan())
    s.fill_pan(2)
    rng = np.random.default_rng(8)
    dt = s.params.dt
    position = np.array(REST)
    velocity = np.zeros(3)
    angle = 0.0
    axis = np.array([1.0, 0.0, 0.0])
    landed_before = 0
    for k in range(240):
        acc = rng.uniform(-8 * G, 8 * G, 3) - 2.0 * (position - REST) / dt  # shaken, kept near
        velocity = np.clip(velocity + acc * dt, -3.0, 3.0)
        position = position + velocity * dt
        if k % 40 == 20:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
        angle += (math.pi / 10 if 20 <= k % 80 < 40 else -math.pi / 20) * rng.uniform(0.5, 1.0)
        rot = rotation_about(axis, angle) if k > 10 else np.eye(3)
        s.step(rot, position, velocity)
        c = s.counts()
        assert c["grains_in_pan"] + c["grains_in_flight"] + c["grains_landed"] == count
        assert c["grains_landed"] >= landed_before          # landed grains stay
        landed_before = c["grains_landed"]
        assert np.isfinite(s.state.particle_position).all() and c["non_finite_grains"] == 0
        assert np.all(s.metal_clearance()[s.state.particle_active == 1] >= -1e-9)
    landed = s.grain_landed()
    assert landed.any()
    lows = s.grain_positions()[landed, 1]
    assert np.all(lows >= 0.0) and np.all(lows < 0.005)    # on the counter, y = 0


def _sloshed(threads, steps, count=1500, resume_at=None):
    """A portion in the frying pan, settled, then sloshed and jerked sideways (so some
    grains slide, some fly: list builds and mends both happen) on ``threads`` threads;
    with ``resume_at``, saved there and resumed in a fresh solver."""
    s = GrainSolver(_params(count, frying_pan()), position=REST, threads=threads)
    s.fill_pan(0)
    s.settle(0.1)
    for k in range(steps):
        if k == resume_at:
            saved = s.state_arrays()
            s = GrainSolver(_params(count, frying_pan()), position=REST, threads=threads)
            s.load_state_arrays(saved)
        tilt = rotation_about((0.0, 0.0, 1.0), math.radians(20.0) * math.sin(0.4 * k))
        s.step(tilt, (0.01 * math.sin(0.7 * k), 0.15, 0.0), (0.3 * math.cos(0.7 * k), 0.0, 0.0))
    return s


def test_the_same_bit_for_bit_on_one_and_two_threads_and_after_a_resume():
    # the contact passes run blocks of grains in parallel (two colours); every particle is
    # written by one thread in a fixed order, so the thread count cannot change a bit; a
    # run saved and resumed mid-way steps exactly as the unbroken one
    one = _sloshed(1, 24)
    two = _sloshed(2, 24)
    resumed = _sloshed(2, 24, resume_at=12)
    c = one.counts()
    assert c["list_builds"] > 2 and c["non_finite_grains"] == 0
    for name, value in one.state_arrays().items():
        assert np.array_equal(value, two.state_arrays()[name], equal_nan=True), name
        assert np.array_equal(value, resumed.state_arrays()[name], equal_nan=True), name


def test_a_grain_riding_an_accelerating_pan_reads_as_at_rest_on_it():
    """GrainParams.rest_speed's test (kernels.stack_weights): a grain's velocity is its
    displacement over the previous sub-step, so the pan's must be over that one too. A pan
    rising as y = a t^2 / 2 (a = 15 m/s^2, a toss's; the step's Hermite curve holds a
    quadratic exactly) carries one grain at rest on it and another sliding at 5 cm/s along x:
    with a 1 mm/s threshold the first reads at rest (weight > 0) in both sub-steps, the second
    moving (< 0). Compared with this sub-step's displacement, as before, the first read a h =
    12.5 cm/s."""
    from chahan.grains import kernels
    from chahan.grains.solver import _pose, poses_through_step

    a, dt, substeps, t0 = 15.0, 1.0 / 60.0, 2, 0.1
    h = dt / substeps
    gravity = np.array([0.0, -G, 0.0])

    def y(t):
        return 0.15 + 0.5 * a * t * t

    poses = poses_through_step(_pose(np.eye(3), (0.0, y(t0), 0.0)), np.array([0.0, a * t0, 0.0]),
                               _pose(np.eye(3), (0.0, y(t0 + dt), 0.0)),
                               np.array([0.0, a * (t0 + dt), 0.0]), dt, substeps)
    for sub in range(substeps):
        t = t0 + sub * h
        lift = (y(t) - y(t - h)) / h  # the pan's rise over the previous sub-step [m/s]
        position = np.array([[0.0, y(t) + 0.00125, 0.0], [0.01, y(t) + 0.00125, 0.0]])
        velocity = np.array([[0.0, lift, 0.0], [0.05, lift, 0.0]]) + h * gravity  # predicted
        weight = np.zeros(2)
        kernels.stack_weights(2, 1600.0, 1e-3, h, gravity, 0.0, 1.0, 0.0, poses, sub,
                              np.ones(2, dtype=np.uint8), position, velocity, position.copy(),
                              weight, np.ones(2), np.full(2, -1, dtype=np.int64))
        assert weight[0] > 0.0 and weight[1] < 0.0, (sub, weight)
