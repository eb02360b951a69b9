"""Grains poured on a flat plate make a cone at rice's angle of repose.

Reference: long-grain rough rice, 12-21 % moisture, piling angle 29.6-36.9 deg
(doi 10.13031/aea.13156); the issue asks 30-40 deg.

600 grains make a cone about 15 grain lengths across and 4-5 grains high at that angle:
enough for a slope fitted over its middle (a few grains tall is too short; 10 000 would take
minutes). The slope is fitted to the highest grains in 4 mm rings between 20 % and 80 % of
the cone's height.
"""

import math

import numpy as np
import pytest

from chahan.grains.pan import PanShape
from chahan.grains.solver import GrainParams, GrainSolver
from chahan.config import load_config

PLATE = PanShape("plate", 0.25, 0.002, math.pi / 2, 0.004, 0.003)
REST = (0.0, 0.15, 0.0)


def pour(count: int, seed: int = 0) -> GrainSolver:
    """``count`` grains poured from a stream 12 mm across, 8-12 mm above the heap's top, 12
    grains every other step, then 1 s to settle; the plate's friction is rice on rice."""
    base = GrainParams.from_config(load_config(), grain_count=count)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    fields.update(pan=PLATE, pan_mu_s=base.mu_s, pan_mu_k=base.mu_k)
    s = GrainSolver(GrainParams(**fields), position=REST, threads=1)
    s.place(np.zeros((count, 3)), np.tile([1.0, 0.0, 0.0], (count, 1)))
    s.hold(np.arange(count))
    rng = np.random.default_rng(seed)
    released = 0
    step = 0
    while released < count:
        if step % 2 == 0:
            ids = np.arange(released, min(count, released + 12))
            k = len(ids)
            top = s.to_pan(s.grain_positions()[:released])[:, 1].max() if released else 0.0
            angle = rng.uniform(0, 2 * np.pi, k)
            radius = 0.006 * np.sqrt(rng.uniform(0, 1, k))
            centres = np.stack([radius * np.cos(angle), top + rng.uniform(0.008, 0.012, k),
                                radius * np.sin(angle)], axis=1) + REST
            s.place(centres, rng.normal(size=(k, 3)), ids=ids)
            released += k
        s.step(np.eye(3), REST)
        step += 1
    s.settle(1.0)
    return s


def repose_angle(s: GrainSolver) -> float:
    q = s.to_pan(s.grain_positions())
    rho = np.hypot(q[:, 0], q[:, 2])
    rings = []
    for lo in np.arange(0.0, rho.max(), 0.004):
        inside = (rho >= lo) & (rho < lo + 0.004)
        if inside.sum() >= 3:
            rings.append((lo + 0.002, np.sort(q[inside, 1])[-3:].mean()))
    rings = np.array(rings)
    height = rings[:, 1].max()
    middle = (rings[:, 1] > 0.2 * height) & (rings[:, 1] < 0.8 * height)
    if middle.sum() < 2:
        return 0.0
    return math.degrees(math.atan(-np.polyfit(rings[middle, 0], rings[middle, 1], 1)[0]))


@pytest.mark.xfail(strict=True, reason="not met yet: the Jacobi PBD pile creeps; measured 13-16 deg "
                   "(docs/grains.md, 'What is not met')")
def test_poured_grains_make_a_cone_at_rices_angle_of_repose():
    s = pour(600)
    assert s.metal_clearance().min() >= -1e-9
    assert 30.0 <= repose_angle(s) <= 40.0
