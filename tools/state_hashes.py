"""Hash the whole state of every model after every step, to prove a refactor changed nothing.

    python tools/state_hashes.py --out before.json          # on the old code
    python tools/state_hashes.py --check before.json        # on the new code: exit 1 on a difference

Runs every built-in scenario under every model, with and without ingredients, and once more
switching models live every 100 steps; after each step it hashes (SHA-256, bitwise) the
heightfield grids, every body's and particle's position, velocity, orientation and angular
velocity, the contact history, the statics, the lumps in and out of the pan, the ingredients,
the landed rice, the counts and the diagnostics. A run's digest chains its steps' digests, so
equal digests mean equal states at every step. With ``--arrays`` (and ``--only``) the file keeps
every array's digest, and ``--check`` then names the arrays where a run first differs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

import chahan
from chahan.traces import scenario, scenario_names

MODELS = ("conventional", "proposed", "proposed+noise")
INGREDIENTS = "egg:2,shrimp:2,pea:3,carrot:2"
SWITCH_EVERY = 100
SWITCH_ORDER = ("conventional", "proposed", "proposed+noise", "conventional", "proposed+noise", "proposed")


def engine_world(sim):
    """The particle World behind a simulation, or None (no bodies in the pan). Knows the layout
    before issue 18 (``sim._hybrid``) and after it (``sim.engine.bodies``)."""
    if hasattr(sim, "_hybrid"):
        return sim._hybrid.world if sim._hybrid is not None else None
    bodies = sim.engine.bodies
    return bodies.state.world if bodies is not None else None


def _items(prefix: str, value):
    """(name, array) pairs for a value of the public API: arrays, numbers, dicts, lists."""
    if isinstance(value, dict):
        for key in sorted(value):
            yield from _items(f"{prefix}.{key}", value[key])
    elif isinstance(value, (list, tuple)) and value and not np.isscalar(value[0]):
        for k, v in enumerate(value):
            yield from _items(f"{prefix}[{k}]", v)
    elif value is None:
        yield prefix, np.zeros(0)
    elif isinstance(value, str):
        yield prefix, np.frombuffer(value.encode(), dtype=np.uint8)
    else:
        yield prefix, np.ascontiguousarray(np.asarray(value))


def state_items(sim):
    """Every array of the state, by name."""
    yield "base_heights", sim.base_heights
    yield "heights", sim.heights
    yield from _items("volumes", sim.volumes())
    yield from _items("lumps", sim.lumps())
    yield from _items("ingredients", sim.ingredients())
    yield from _items("counts", sim.counts())
    yield from _items("diagnostics", vars(sim.diagnostics()))
    overlay = sim.overlay()
    for key in ("surface_particles", "surface_active", "landed_rice", "generation_points", "scan_line"):
        if key in overlay:
            yield from _items(f"overlay.{key}", overlay[key])
    world = engine_world(sim)
    if world is not None:
        for name in ("body_ids", "body_positions", "body_velocities", "body_orientations",
                     "body_angular_velocities", "particle_positions", "particle_velocities",
                     "static_positions", "static_velocities", "static_active"):
            yield f"world.{name}", getattr(world, name)()
        yield from _items("world.contacts", world.contacts())
        yield from _items("world.forces", world.particle_forces())


def digest_items(items) -> dict[str, str]:
    out = {}
    for name, a in items:
        a = np.ascontiguousarray(a)
        h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
        out[name] = h.hexdigest()[:16]
    return out


def runs():
    for name in scenario_names():
        for model in MODELS:
            for ingredients in ("", INGREDIENTS):
                yield f"{name}/{model}/{'ingredients' if ingredients else 'plain'}", name, model, ingredients, False
        yield f"{name}/switching/ingredients", name, "conventional", INGREDIENTS, True


def run_one(name, model, ingredients, switching, detail=False):
    config = chahan.load_config()
    sim = chahan.Simulation(config, model=model)
    if ingredients:
        sim.add_ingredients(ingredients)
    trace = scenario(name)
    chain = hashlib.sha256()
    steps = []
    for k, control in enumerate(trace.controls(config.sim.dt), start=1):
        if switching and k % SWITCH_EVERY == 0:
            sim.set_model(SWITCH_ORDER[(k // SWITCH_EVERY) % len(SWITCH_ORDER)])
        sim.step(control)
        arrays = digest_items(state_items(sim))
        step = hashlib.sha256(json.dumps(arrays, sort_keys=True).encode()).hexdigest()[:16]
        chain.update(step.encode())
        steps.append(arrays if detail else step)
    return chain.hexdigest()[:32], steps


def first_difference(old_steps, new_steps) -> str:
    """Where two runs' step digests part: the step, and the arrays when both kept them."""
    for k, (a, b) in enumerate(zip(old_steps, new_steps)):
        if a != b:
            if isinstance(a, dict) and isinstance(b, dict):
                names = sorted(n for n in set(a) | set(b) if a.get(n) != b.get(n))
                return f"step {k + 1}: {', '.join(names)}"
            return f"step {k + 1}"
    return "in the step count" if len(old_steps) != len(new_steps) else "nowhere"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="write the digests of every run here (JSON)")
    ap.add_argument("--check", help="compare with digests written by --out; exit 1 on a difference")
    ap.add_argument("--only", help="run only the runs whose name contains this")
    ap.add_argument("--arrays", action="store_true",
                    help="keep every array's digest at every step (large: use with --only), so --check "
                         "names the arrays that differ")
    args = ap.parse_args(argv)
    before = json.load(open(args.check))["runs"] if args.check else {}
    result, differ = {}, []
    t0 = time.perf_counter()
    for run_name, name, model, ingredients, switching in runs():
        if args.only and args.only not in run_name:
            continue
        digest, steps = run_one(name, model, ingredients, switching, detail=args.arrays)
        result[run_name] = {"digest": digest, "steps": len(steps), "step_digests": steps}
        verdict = ""
        if args.check:
            old = before.get(run_name)
            if old is None or old["digest"] != digest:
                differ.append(run_name)
                where = first_difference(old["step_digests"], steps) if old else "not in the file"
                verdict = f"  DIFFERS ({where})"
            else:
                verdict = "  same"
        print(f"{run_name:45s} {len(steps):5d} steps  {digest}{verdict}", flush=True)
    print(f"{len(result)} runs in {time.perf_counter() - t0:.0f} s")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"runs": result}, f)
    if args.check:
        print(f"{len(result) - len(differ)} of {len(result)} runs bitwise the same"
              + (f"; differ: {', '.join(differ)}" if differ else ""))
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
