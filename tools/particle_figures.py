"""Print the particle engine's validation figures of docs/particles.md ("Validation").

Run from the repository root: ``python tools/particle_figures.py collision|friction|rotation|rolling|granular``
(``granular [--column] [--seeds N]``; the poured piles take minutes). The experiments are the
tests' own (``tests/particles/``), run longer or over more values; the tests assert the figures,
this prints them.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "particles"))


def collision(args):
    from test_collision import collide

    for zeta in [0.05, 0.1, 0.2, 0.3, 0.4, 0.5]:
        e, t, e_an, t_an = collide(zeta)
        print(f"zeta={zeta:.2f}  e={e:.5f} (analytic {e_an:.5f}, {100 * (e / e_an - 1):+.3f}%)"
              f"  t_c={t * 1e3:.5f} ms (analytic {t_an * 1e3:.5f}, {100 * (t / t_an - 1):+.3f}%)")


def friction(args):
    from test_friction import G, R, slide, slide_and_stick

    accel, moved = slide_and_stick((0.8, 0.7), (0.3, 0.25), (0.6, 0.5), 0.45)
    a_an = G * (math.sin(math.atan(0.45)) - 0.25 * math.cos(math.atan(0.45)))
    print(f"per-body friction, tan 0.45: low block a={accel:.4f} m/s^2, analytic {a_an:.4f} "
          f"({100 * (accel / a_an - 1):+.2f}%); high block moved {moved / R:.2e} r")
    a, a_an, _ = slide(math.atan(0.6))
    print(f"slide: a={a:.5f} m/s^2, analytic {a_an:.5f}, error {100 * (a / a_an - 1):+.2f}%")


def rotation(args):
    from test_rotation import R, SHAPE, free_world

    w = free_world()
    rng = np.random.default_rng(1)
    b = w.add_body(SHAPE + rng.normal(size=SHAPE.shape) * 0.3 * R, [0, 0, 0],
                   angular_velocity=(3.0, -7.0, 5.0), orientation=rng.normal(size=4))
    L0, E0 = w.body_angular_momentum(b), w.kinetic_energy()
    w.step(10000)
    print("10 000 steps: |dL|/|L| =", np.linalg.norm(w.body_angular_momentum(b) - L0)
          / np.linalg.norm(L0), " |dE|/E =", abs(w.kinetic_energy() - E0) / E0)


def rolling(args):
    from test_rolling import G, R, roll

    print("mu_r=0.4, tan 0.15: moved", roll(0.4, 0.15)[1] / R, "r")
    for tt in (0.25, 0.35):
        th = math.atan(tt)
        a = roll(0.4, tt)[0]
        a_an = 5.0 / 7.0 * G * (math.sin(th) - 0.2 * math.cos(th))
        print(f"mu_r=0.4, tan {tt}: a={a:.4f} m/s^2, analytic {a_an:.4f} ({100 * (a / a_an - 1):+.2f}%)")
    a = roll(0.0, 0.15)[0]
    a_an = 5.0 / 7.0 * G * math.sin(math.atan(0.15))
    print(f"mu_r=0, tan 0.15: a={a:.4f}, analytic {a_an:.4f} ({100 * (a / a_an - 1):+.2f}%)")


def granular(args):
    from test_granular import collapsed_heap, poured_box, poured_heap, repose_angle

    if args.column:
        w, _ = poured_box()
        ke = []
        for _ in range(100):
            w.step(100)
            ke.append(w.kinetic_energy())
        print(f"1000 spheres, 1 s: KE peak/final = {max(ke) / ke[-1]:.3g}, "
              f"contacts {w.contact_count()}, grid particles {w.grid_particle_count()}")
        for mu in (0.2, 0.5, 0.8):
            a = [repose_angle(collapsed_heap(mu, seed=s)) for s in range(3)]
            print(f"column of clumps, mu_s={mu}: angle of repose {np.mean(a):.1f} deg "
                  "(seeds 0-2: " + ", ".join(f"{x:.1f}" for x in a) + ")", flush=True)
    for mu_r in (0.0, 0.5):
        for mu in (0.2, 0.5, 0.8):
            a = [repose_angle(poured_heap(mu, mu_r, seed=s)) for s in range(args.seeds)]
            print(f"poured spheres, mu_r={mu_r}, mu_s={mu}: {np.mean(a):.1f} deg, "
                  f"range {np.ptp(a):.1f}, std {np.std(a):.1f} (seeds: "
                  + ", ".join(f"{x:.1f}" for x in a) + ")", flush=True)


if __name__ == "__main__":
    figures = {f.__name__: f for f in (collision, friction, rotation, rolling, granular)}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("figure", choices=figures)
    parser.add_argument("--column", action="store_true", help="granular: also the settled box and the column of clumps")
    parser.add_argument("--seeds", type=int, default=3, help="granular: seeds of each poured pile (default 3)")
    args = parser.parse_args()
    figures[args.figure](args)
