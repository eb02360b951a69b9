"""Two versions of the particle engine in one process, stepped in turn on the same state: the
ratio of their step times with the machine's noise shared between them.

    python benchmarks/engine_ab.py OLD_CHECKOUT NEW_CHECKOUT [--rings 10] [--ingredients 0] [--rounds 40]

Each checkout's ``src/chahan/particles`` (it imports nothing else of chahan) is copied under a name
of its own into a scratch folder (kept, so numba's cache there spares the next run the minutes of
compiling) and imported from there, so both compile and run side by side.
The state is the proposed model's World after ``--warm`` steps of the bench scenario, built by
the chahan this process imports; each round loads it into both Worlds and times 4 model steps of
sub-steps on one numba thread (CPU time), alternating which goes first. Prints the medians, the
ratio new/old, and whether both ended bitwise the same. Separate processes timed in turn on a
shared machine differ by 10-30 % run to run; this ratio repeats within about 1 %.
"""

import argparse
import hashlib
import importlib
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import chahan
from chahan.traces import scenario


def engine_copy(checkout: Path, name: str, scratch: Path):
    src = checkout / "src" / "chahan" / "particles"
    if not (src / "world.py").is_file():
        raise SystemExit(f"engine_ab: {src} holds no particle engine (world.py)")
    target = scratch / name
    stamp = hashlib.sha256(b"".join(f.read_bytes() for f in sorted(src.glob("*.py")))).hexdigest()
    if not (target / "STAMP").is_file() or (target / "STAMP").read_text() != stamp:
        # any file changed: compile all again (numba's cache misses edits in inlined modules)
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(src, target, ignore=shutil.ignore_patterns("__pycache__"))
        (target / "STAMP").write_text(stamp)
    return importlib.import_module(f"{name}.world")


def start_state(rings: int, ingredients: int, warm: int):
    sim = chahan.Simulation(chahan.load_config(overrides={"grid.rings": rings}), model="proposed")
    if ingredients:
        q = max(1, ingredients // 4)
        sim.add_ingredients(f"egg:{q},shrimp:{q},pea:{q},carrot:{q}")
    for control in list(scenario("bench").controls(sim.config.sim.dt))[:warm]:
        sim.step(control)
    world = sim.engine.bodies.state.world
    p = world.params
    settings = dict(radius=p.radius, k_n=p.k_n, k_s=p.k_s, eta=p.eta, mu_s=p.mu_s, mu_k=p.mu_k,
                    density=p.density, gravity=tuple(world.gravity), dt=p.dt,
                    contact_capacity=p.contact_capacity, parallel=False, mu_r=p.mu_r,
                    sort_interval=world.sort_interval, skin=world.skin)
    return world, settings, sim.engine.bodies.params.substeps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rings", type=int, default=10)
    ap.add_argument("--ingredients", type=int, default=0)
    ap.add_argument("--warm", type=int, default=150, help="model steps before the state is taken")
    ap.add_argument("--rounds", type=int, default=40)
    args = ap.parse_args()
    numba.set_num_threads(1)
    scratch = Path(tempfile.gettempdir()) / "chahan_engine_ab"
    scratch.mkdir(exist_ok=True)
    sys.path.insert(0, str(scratch))
    modules = {"old": engine_copy(args.old, "engine_old", scratch),
               "new": engine_copy(args.new, "engine_new", scratch)}
    source, settings, substeps = start_state(args.rings, args.ingredients, args.warm)
    saved = source.state_arrays()
    worlds = {}
    for name, module in modules.items():
        world = module.World(**settings)
        world.load_state_arrays(saved)
        world.step(substeps)  # compiles (minutes the first time)
        worlds[name] = world
    times = {"old": [], "new": []}
    ends = {}
    for k in range(args.rounds):
        for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
            world = worlds[name]
            world.load_state_arrays(saved)
            t = time.process_time()
            for _ in range(4):
                world.step(substeps)
            times[name].append((time.process_time() - t) / 4)
            ends[name] = world.state.body_position[: world.state.body_count].copy()
    old, new = statistics.median(times["old"]), statistics.median(times["new"])
    st = source.state
    print(f"n = {args.rings}, {args.ingredients} ingredients: {st.body_count} bodies, {st.particle_count} "
          f"body particles, {substeps} sub-steps a step; old {old * 1e6:.0f} us, new {new * 1e6:.0f} us a step "
          f"(medians of {args.rounds}), new/old {new / old:.3f} (of the minima "
          f"{min(times['new']) / min(times['old']):.3f}); bitwise the same end: "
          f"{np.array_equal(ends['old'], ends['new'])}")


if __name__ == "__main__":
    main()
