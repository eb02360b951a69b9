"""The thesis's models' ingredients at their real size (issue 21 point 8): what each sphere size
gives, to choose ``particles.ingredient_sphere_fraction``.

    python tools/ingredient_spheres.py [--fractions 0.25 0.167 0.125] [--rings 10 20]

For each fraction f (a sphere's radius over the piece's size, at most the lumps' radius r), each
grid and each kind at the middle of its size range: the spheres its body holds
(chahan.grains.ingredients.body_shape) and the sub-steps a step the engine's dt rule asks for its
lightest sphere (each sphere's mass its share of the body's real mass; the lumps' alone ask
``p.substeps``); and the fidelity of a flat face (the diced egg's): how far a rice surface
particle of radius r sinks below the true face into the hollow between four of its spheres,
(r + r_i) - sqrt((r + r_i)^2 - s^2 / 2) at the face's spacing s. The speed of each:
``python benchmarks/bench_ingredients.py --ab --spheres F ...``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from chahan import load_config
from chahan import heightfield
from chahan.geometry import RingGrid
from chahan.grains.ingredients import _lattice, body_shape
from chahan.hybrid.ingredients import catalogue
from chahan.hybrid.state import HybridParams
from chahan.particles.world import safe_dt

KINDS = ("egg", "pea", "shrimp", "carrot", "onion")


def params(rings: int) -> HybridParams:
    config = load_config(overrides={"grid.rings": rings})
    grid = RingGrid.build(config.pan.radius, rings)
    return HybridParams.from_config(config, grid, heightfield.ConventionalParams.from_config(config, grid))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.25, 1.0 / 6.0, 0.125])
    ap.add_argument("--rings", type=int, nargs="+", default=[10, 20])
    a = ap.parse_args()
    kinds = catalogue()
    for n in a.rings:
        p = params(n)
        print(f"n = {n}: r = {p.particle_radius * 1e3:.1f} mm, the lumps' {p.substeps} sub-steps a step; "
              f"each kind: spheres, sub-steps its spheres ask")
        print(f"{'f':>6} " + " ".join(f"{k:>13}" for k in KINDS) + f" {'egg dip mm':>10}")
        for f in a.fractions:
            row = f"{f:6.3f} "
            for k in KINDS:
                spec = kinds[k]
                size = 0.5 * (spec.size[0] + spec.size[1])
                r_i = min(f * size, p.particle_radius, 0.5 * size)
                shape = body_shape(spec.shape, size, r_i)
                share = spec.density * shape.volume / len(shape.rest)
                need = max(p.substeps, math.ceil(p.dt / (0.95 * safe_dt(share, p.k_n, p.k_s, p.eta))))
                row += f" {len(shape.rest):5d} {need:7d}"
            egg = kinds["egg"]
            size = 0.5 * (egg.size[0] + egg.size[1])
            r_i = min(f * size, p.particle_radius)
            ticks = _lattice(size, r_i)
            spacing = float(np.diff(ticks).max()) if len(ticks) > 1 else 0.0
            reach = p.particle_radius + r_i
            dip = reach - math.sqrt(max(reach ** 2 - 0.5 * spacing ** 2, 0.0))
            print(row + f" {dip * 1e3:10.3f}")


if __name__ == "__main__":
    main()
