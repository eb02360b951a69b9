"""The clearance references kept from one step to the next (2026-12-18, speed19c) change no
bit: a run that keeps them steps exactly as one that voids them before every step (as every
step did before), through a sloshing, jerked pan and a pan the caller moves between steps.

A reference is a point and a lower bound of the metal's distance there for the pan in one
pose; a step skips the sweep and the pan contact of a particle it proves clear of the metal.
The reference run is the same solver with ``pan_ref_pose`` voided before each step, so every
particle is swept against the pan at the step's start: the two must agree bit for bit at every
step. (A solver that kept them across the caller's move also passed it: the move is a case
the step must get right, not one shown to need the pose check.) 3 000 grains in the frying
pan lie in a few layers (~1 900 cover its bottom), so there are grains on the metal and
grains above it (the two cases a reference decides between).
"""

import math

import numpy as np

from chahan.config import load_config
from chahan.control import rotation_about
from chahan.grains.solver import GrainParams, GrainSolver

REST = np.array([0.0, 0.15, 0.0])


def _pair():
    params = GrainParams.from_config(load_config(), grain_count=3000)
    a = GrainSolver(params, position=REST, threads=1)
    a.fill_pan(0)
    a.settle(0.15)
    b = GrainSolver(params, position=REST, threads=1)
    b.load_state_arrays(a.state_arrays())
    a.load_state_arrays(a.state_arrays())  # both from the same start, references void
    return a, b


def _same(a, b):
    return all(np.array_equal(getattr(a.state, n), getattr(b.state, n), equal_nan=True)
               for n in ("particle_position", "particle_velocity", "contact_anchor", "pan_anchor",
                         "neighbour", "pan_load"))


def test_kept_references_step_bit_for_bit_as_voided_ones():
    a, b = _pair()
    dt = a.params.dt
    kept = 0
    for k in range(60):
        tilt = rotation_about((0.0, 0.0, 1.0), -math.radians(20.0) * math.sin(2 * math.pi * 1.5 * k * dt))
        # a jerk: 5 steps at 0.144 m/s toward +x, 5 back
        v = 0.0024 / dt * (1.0 if 20 <= k < 25 else -1.0 if 25 <= k < 30 else 0.0)
        velocity = np.array([v, 0.0, 0.0])
        if k == 40:  # the caller moves the pan between steps (not by stepping): 1 mm up and
            for s in (a, b):  # 15 mm toward +x: the wall at -x into ~100 grains clear of it
                s.state.pan_pose[9:] += (0.015, 0.001, 0.0)
        position = a.state.pan_pose[9:] + velocity * dt
        kept += bool(np.array_equal(a._scratch.pan_ref_pose, a.state.pan_pose))
        b._scratch.pan_ref_pose[:] = np.nan  # the reference run: every particle swept
        a.step(tilt, position, velocity)
        b.step(tilt, position, velocity)
        assert _same(a, b), f"step {k}"
    assert kept >= 55  # the references were kept (all but the first step and the moved pan's)
    touching = a.metal_clearance() < 1e-4
    assert 0.1 < touching.mean() < 0.7  # grains on the metal and grains above it
