"""Grains poured on a flat plate make a cone at rice's angle of repose.

Reference: long-grain rough rice, 12-21 % moisture, piling angle 29.6-36.9 deg
(doi 10.13031/aea.13156); the issue asks 30-40 deg.

1000 grains make a cone about 60 mm across and 30 mm (12 grain widths) high at that angle:
enough for a slope fitted over its middle (a few grains tall is too short; 10 000 would take
minutes), measured 2 s and 5 s after the pour (the mean of four pours: at rest, it keeps
its angle). The slope is fitted to the cone's surface (:func:`repose_angle`).
"""

import math

import numpy as np

from chahan.grains.pan import PanShape
from chahan.grains.solver import GrainParams, GrainSolver
from chahan.config import load_config

PLATE = PanShape("plate", 0.25, 0.002, math.pi / 2, 0.004, 0.003)
REST = (0.0, 0.15, 0.0)


def pour(count: int, seed: int = 0, settle: float = 1.0) -> GrainSolver:
    """``count`` grains poured from a stream 12 mm across, 8-20 mm above the heap's top (the
    highest grain at rest), up to 6 grains a step, each placed a grain length clear of every
    grain already poured (grains placed overlapping would be pushed apart and thrown), then
    ``settle`` [s] to come to rest; the plate's friction is rice on rice."""
    base = GrainParams.from_config(load_config(), grain_count=count)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    fields.update(pan=PLATE, pan_mu_s=base.mu_s, pan_mu_k=base.mu_k)
    s = GrainSolver(GrainParams(**fields), position=REST, threads=1)
    s.place(np.zeros((count, 3)), np.tile([1.0, 0.0, 0.0], (count, 1)))
    s.hold(np.arange(count))
    rng = np.random.default_rng(seed)
    clear = s.params.rest_length + 2 * s.params.radius
    released = 0
    while released < count:
        q = s.to_pan(s.grain_positions()[:released])
        resting = np.linalg.norm(s.grain_velocities()[:released], axis=1) < 0.05
        top = q[resting, 1].max() if resting.any() else 0.0
        batch = []
        for _ in range(6 * 4):
            if len(batch) == min(6, count - released):
                break
            angle = rng.uniform(0, 2 * np.pi)
            radius = 0.006 * math.sqrt(rng.uniform(0, 1))
            c = np.array([radius * math.cos(angle), top + rng.uniform(0.008, 0.020),
                          radius * math.sin(angle)])
            others = np.concatenate([q, np.array(batch).reshape(-1, 3)])
            if len(others) == 0 or np.min(np.linalg.norm(others - c, axis=1)) >= clear:
                batch.append(c)
        if batch:
            ids = np.arange(released, released + len(batch))
            s.place(np.array(batch) + REST, rng.normal(size=(len(batch), 3)), ids=ids)
            released += len(batch)
        s.step(np.eye(3), REST)
    s.settle(settle)
    return s


def repose_angle(s: GrainSolver) -> float:
    """The cone's slope [deg], fitted to its whole surface: the top of the highest grain in
    each cell of 3 mm rings x 12 sectors about the heap's axis (its grains' mean x, z), the
    cells between 20 % and 80 % of the heap's height, one straight line height(radius)
    through all of them (so no one grain sets the angle)."""
    q = s.to_pan(s.grain_positions())
    q = q[q[:, 1] < 0.2]                       # on the plate, not in flight
    x = q[:, 0] - q[:, 0].mean()
    z = q[:, 2] - q[:, 2].mean()
    rho = np.hypot(x, z)
    ring = (rho / 0.003).astype(int)
    sector = ((np.arctan2(z, x) + np.pi) / (2 * np.pi) * 12).astype(int) % 12
    cell = ring * 12 + sector
    top = np.full(cell.max() + 1, -np.inf)
    np.maximum.at(top, cell, q[:, 1] + s.params.radius)
    used = np.flatnonzero(np.isfinite(top))
    r_cell = (used // 12 + 0.5) * 0.003
    h_cell = top[used]
    height = h_cell.max()
    middle = (h_cell > 0.2 * height) & (h_cell < 0.8 * height)
    if middle.sum() < 4:
        return 0.0
    return math.degrees(math.atan(-np.polyfit(r_cell[middle], h_cell[middle], 1)[0]))


def test_poured_grains_make_a_cone_at_rices_angle_of_repose():
    # four pours, the mean angle: one pour's angle scatters by +-5 deg (measured 28-38 deg,
    # docs/grains.md), as a real heap's does between trials; the reference is a mean too
    angles = []
    for seed in range(4):
        s = pour(1000, seed, settle=2.0)
        assert s.metal_clearance().min() >= -1e-9
        angles.append(repose_angle(s))
    assert 30.0 <= np.mean(angles) <= 40.0, angles
    assert min(angles) >= 25.0 and max(angles) <= 45.0, angles


def test_the_cone_keeps_its_angle_at_rest():
    # a real heap, once poured, does not flow: 5 s later it keeps rice's angle (static
    # contacts are anchored where they stuck, so a pile no longer creeps; the mean of four
    # pours, as above: measured 33.0, 38.4, 38.7, 35.2 deg, docs/grains.md)
    angles = [repose_angle(pour(1000, seed, settle=5.0)) for seed in range(4)]
    assert 30.0 <= np.mean(angles) <= 40.0, angles
    assert min(angles) >= 25.0 and max(angles) <= 45.0, angles
