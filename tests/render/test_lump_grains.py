"""Issue 21 points 5 and 8: a lump is drawn as the grains of the rice it holds, at its volume.

What is drawn of a lump's rice is measured on the frame record (FrameView): the spheres it gives
the renderer (``lump_particles``, each 4/3 pi r^3) plus the grains (``lump_grains``, each grain's
bulk: grain volume / packing). Before, every lump was drawn as its particles' spheres: a lump
of the spill's median 0.014 cm^3 as 1.81 cm^3 (2 spheres of 6 mm), 100 times its volume.
"""

import math

import numpy as np
import pytest

from chahan.grains.solver import grain_volume
from chahan.render.frame import FrameView

R = 0.006  # [m] the particles' radius at n = 10
L, W, PACKING = 0.005, 0.0025, 0.6
GRAIN_BULK = grain_volume(L, W) / PACKING  # [m^3] the rice one drawn grain stands for: 27.3 mm^3


def drawn_volume(frame: FrameView) -> float:
    """[m^3] the rice drawn for the lumps and the landed points: spheres and grains."""
    spheres = len(frame.lump_particles()[0]) * 4.0 / 3.0 * math.pi * frame.particle_radius ** 3
    grains = frame.lump_grains() if hasattr(frame, "lump_grains") else None
    return spheres + (0.0 if grains is None else len(grains["centres"]) * GRAIN_BULK)


def grain_count(frame: FrameView) -> int:
    grains = frame.lump_grains()
    return 0 if grains is None else len(grains["centres"])


def two_sphere_lump(ident, centre, volume, state="in_pan", axis=(1.0, 0.0, 0.0)):
    c, a = np.asarray(centre, dtype=float), R * np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    p = np.array([c - a, c + a])
    return {"id": ident, "volume": volume, "state": state, "pan_positions": p, "positions": p + [0.0, 0.15, 0.0]}


def spill_lumps(count=200, seed=3):
    """Lumps of the spill's sizes: log-normal about the issue's median 0.014 cm^3, a few of the
    6 cm^3 cap; a quarter of them spilled on the counter."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        v = 6e-6 if k % 20 == 0 else float(np.exp(rng.normal(math.log(1.4e-8), 1.2)))
        c = [rng.uniform(-0.08, 0.08), 0.01, rng.uniform(-0.08, 0.08)]
        lump = two_sphere_lump(k, c, v, axis=rng.normal(size=3))
        if k % 4 == 0:
            lump["state"] = "spilled"
            lump["positions"] = lump["positions"] + [0.25, -0.15 + R - lump["positions"][:, 1].min() + 0.15, 0.0]
        out.append(lump)
    return out


def test_lumps_are_drawn_at_their_volume_not_their_spheres():
    frame = FrameView(lumps=spill_lumps(), particle_radius=R)
    held = sum(lump["volume"] for lump in frame.lumps)
    drawn = drawn_volume(frame)
    # on main: 200 lumps x 1.81 cm^3 = 362 cm^3 drawn for ~48 cm^3 of rice (and the median lump 130x)
    assert drawn == pytest.approx(held, rel=0.05), (drawn * 1e6, held * 1e6)
    # each lump within one grain's bulk of its own volume (the count is rounded up or down)
    for lump in frame.lumps:
        one = drawn_volume(FrameView(lumps=[lump], particle_radius=R))
        assert abs(one - lump["volume"]) < GRAIN_BULK, (lump["id"], one, lump["volume"])


def test_the_median_spill_lump_and_the_capped_lump():
    """A lump's grains are its volume's, rounded down or up by its id: on average exact."""
    for volume in (1.4e-8, 6e-6):  # the median spilled lump (0.51 grain); the cap (220.0 grains)
        x = volume * PACKING / grain_volume(L, W)
        counts = np.array([grain_count(FrameView(lumps=[two_sphere_lump(k, (0, 0.01, 0), volume)]))
                           for k in range(200)])
        assert set(counts) <= {math.floor(x), math.ceil(x)}, (volume, set(counts))
        assert abs(counts.mean() - x) < 0.02, (volume, counts.mean(), x)


def test_landed_rice_is_drawn_at_its_volume():
    rng = np.random.default_rng(5)
    points = np.c_[rng.uniform(0.2, 0.3, 300), np.full(300, R), rng.uniform(-0.05, 0.05, 300)]
    volumes = rng.uniform(0.0, 3e-6, 300)
    frame = FrameView(landed=points, landed_volumes=volumes, particle_radius=R)
    assert drawn_volume(frame) == pytest.approx(volumes.sum(), rel=0.03)
    grains = frame.lump_grains()
    assert grains["rice_volume"] == pytest.approx(volumes.sum())
    # on the counter, not in it: the grains' centres are above it by at least their half-width
    assert grains["centres"][:, 1].min() > 0.0


def test_a_lump_is_drawn_as_grains_in_its_ball_turning_with_it():
    volume = 2e-6  # 2 cm^3: 73 grains in a ball of radius 7.8 mm
    lump = two_sphere_lump(7, (0.02, 0.01, -0.01), volume)
    frame = FrameView(lumps=[lump], particle_radius=R)
    g = frame.lump_grains()
    assert len(frame.lump_particles()[0]) == 0  # no spheres
    count = len(g["centres"])
    assert abs(count - volume * PACKING / grain_volume(L, W)) < 1.0
    assert g["length"] == L and g["width"] == W
    np.testing.assert_allclose(np.linalg.norm(g["axes"], axis=1), 1.0, atol=1e-12)
    ball = (3.0 * count * GRAIN_BULK / (4.0 * math.pi)) ** (1.0 / 3.0)
    centre = frame.pan_to_world(lump["pan_positions"].mean(axis=0))[0]
    # the ball's bottom where the particles' bottom is: its centre r - R_ball below theirs
    ball_centre = centre - (R - ball) * frame.orientation[:, 1]
    assert np.linalg.norm(g["centres"] - ball_centre, axis=1).max() <= ball * (1 + 1e-9)
    # the same grains next frame (seeded by the id), and they turn with the lump
    again = FrameView(lumps=[lump], particle_radius=R).lump_grains()
    np.testing.assert_array_equal(again["centres"], g["centres"])
    turn = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # 90 deg about the pan's y
    c = lump["pan_positions"].mean(axis=0)
    turned = dict(lump, pan_positions=(lump["pan_positions"] - c) @ turn.T + c)
    t = FrameView(lumps=[turned], particle_radius=R).lump_grains()
    np.testing.assert_allclose(t["centres"] - ball_centre, (g["centres"] - ball_centre) @ turn.T, atol=1e-12)
    np.testing.assert_allclose(t["axes"], g["axes"] @ turn.T, atol=1e-12)
    # another lump of the same volume has grains of its own
    other = FrameView(lumps=[dict(lump, id=8)], particle_radius=R).lump_grains()
    assert not np.allclose(other["centres"][: min(count, len(other["centres"]))],
                           g["centres"][: min(count, len(other["centres"]))])


def test_a_lump_without_a_volume_is_still_drawn_as_its_spheres():
    lump = two_sphere_lump(1, (0, 0.01, 0), None)
    del lump["volume"]
    frame = FrameView(lumps=[lump], particle_radius=R)
    assert len(frame.lump_particles()[0]) == 2 and frame.lump_grains() is None


@pytest.mark.parametrize("model", ["proposed"])
def test_the_frame_record_of_a_simulation_draws_its_lumps_at_their_volume(model):
    """The frame a run of the tilt-reverse scenario gives the renderer: every lump's rice drawn
    as grains of the config's size, the total within 5 % of the lumps' volume."""
    from chahan import Simulation, load_config
    from chahan.traces import scenario

    sim = Simulation(load_config(), model=model)
    seen = 0
    for k, c in enumerate(scenario("tilt-reverse").controls(sim.config.sim.dt)):
        sim.step(c)
        if k % 20 or not sim.lumps():
            continue
        frame = FrameView.from_simulation(sim)
        held = sum(lump["volume"] for lump in sim.lumps())
        assert frame.grain_length == sim.config.grains.length and frame.packing == sim.config.grains.packing
        assert len(frame.lump_particles()[0]) == 0
        assert abs(drawn_volume(frame) - held) <= max(0.05 * held, len(sim.lumps()) * GRAIN_BULK), (k, held)
        seen += 1
        if seen == 6:
            break
    assert seen >= 3


def test_spilled_rice_at_rest_keeps_its_volume_and_is_drawn_at_it():
    """The spill scenario with spilled lumps leaving the simulation 0.1 s after they come to
    rest: the landed points hold what those lumps held, and the frame draws the spilled rice
    (landed points and the spilled lumps still simulated) at the spilled volume."""
    from chahan import Simulation, load_config
    from chahan.traces import scenario

    sim = Simulation(load_config(overrides={"proposed.landed_lifetime": 0.1}), model="proposed")
    for k, c in enumerate(scenario("spill").controls(sim.config.sim.dt, seconds=3.0)):
        sim.step(c)
    landed = sim.landed_volumes()
    assert len(landed) == len(sim.landed_rice()) > 0
    out = [lump for lump in sim.lumps() if lump["state"] == "spilled"]
    spilled = sim.volumes()["spilled"]
    assert landed.sum() + sum(lump["volume"] for lump in out) == pytest.approx(spilled, rel=1e-9, abs=0.0)
    frame = FrameView.from_simulation(sim)
    drawn_out = drawn_volume(FrameView(lumps=out, landed=frame.landed, landed_volumes=frame.landed_volumes,
                                       particle_radius=frame.particle_radius))
    assert abs(drawn_out - spilled) <= max(0.05 * spilled, GRAIN_BULK * (len(landed) + len(out))), \
        (drawn_out * 1e6, spilled * 1e6)
