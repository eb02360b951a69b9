"""A soak: every model, with ingredients, through random violent input, checked at every step.

    python tools/soak.py --seconds 3600 --json soak.json     # the hour of docs/soak.md
    python tools/soak.py --seconds 20                        # a quick look
    python tools/soak.py --ingredients '' --steps 10000 --volume 1e-4   # with the grains model
    python tools/soak.py --models conventional,proposed --steps 1000000 --seconds 1e9 \
        --progress 50000 --json soak/million.json                   # issue 21's 10^6 steps, in chunks

Input comes in episodes drawn from a seeded generator: tilts up to 90 degrees (held, swung,
snapped), shakes up to 8 g, tosses (an upward shove, then the pan pulled down from under the
rice), drops (the pan pulled down faster than g on a tilt, so the apparent gravity points off
the bottom: the gamepad's full left trigger), and rest. Between episodes the model is switched live, the state saved and loaded back
(``Simulation.load_state``: the loaded one must equal the saved one array for array and step on
identically), and a pan that has lost most of its rice is refilled with a fresh one.

After every step it checks (``check_step``):

- the volume ledger: display and base volume == initial - spilled, within 1e-9 of the portion;
- every height and every body's position finite; heights >= 0 and at most the whole portion
  on the smallest vertex;
- for the thesis's models, no vertex higher than the wall plus the heap a slope at the angle of
  repose makes across the pan's diameter, ``Y_S + 2 R tan(theta_r)`` (218 mm: issue 21's
  acceptance, "no vertex higher than the wall plus the pile a 35 deg slope allows");
- every lump and ingredient in the pan inside its metal (every sphere above the bottom, y >= r, and
  below the wall's top inside the wall, radius <= R - r; above the top it may hang over the rim),
  or accounted as spilled;
- for the grains model (run without ingredients, ``--ingredients ''``): every grain counted once,
  in the pan, flying or landed; finite; none more than 0.1 mm into the pan's metal; a landed
  grain lying on the counter;

and every second or so the process's resident memory, which after the warm-up (the first
third of the run) must not grow by more than ``--rss-growth-mib``. A failed check is recorded,
its state saved beside the ``--json`` figures, and the soak goes on with a fresh pan (up to
``--max-failures``); the summary says what failed and the exit status is 1. The budget (``--seconds`` of wall time) starts after each model has been
stepped once, so compiling the kernels is not counted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from chahan import load_config
from chahan.control import Control
from chahan.runner import ledger_error
from chahan.models import MODELS, THESIS_MODELS
from chahan.simulation import Simulation

G = 9.81
MAX_ACCELERATION = 8 * G  # [m/s^2] the widest controller range: 8 g
LEDGER_TOLERANCE = 1e-9  # of the portion
METAL_TOLERANCE = 1e-4  # [m] a grain sphere may sink into the metal within a step (the solver projects it out)
DEFAULT_INGREDIENTS = "egg:4,shrimp:2,pea:6,carrot:3"
EPISODE_KINDS = ("tilt", "swing", "snap", "shake", "toss", "drop", "rest")


class SoakFailure(Exception):
    """A check that did not hold: ``check`` names it, ``value`` is what was found."""

    def __init__(self, check: str, message: str, value: float | None = None):
        super().__init__(f"{check}: {message}")
        self.check, self.value = check, value


def rss_mib() -> float:
    """This process's resident memory [MiB] (Linux /proc; elsewhere the peak, from resource)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


# --- input ------------------------------------------------------------------------------
def _clamp(a: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(a))
    return a if norm <= MAX_ACCELERATION else a * (MAX_ACCELERATION / norm)


def episode(rng: np.random.Generator, kind: str, dt: float) -> list[Control]:
    """One episode's Controls (0.5 to 3 s of simulated time)."""
    steps = int(rng.integers(int(0.5 / dt), int(3.0 / dt)))
    t = dt * np.arange(1, steps + 1)
    zero = np.zeros(3)
    out = []
    if kind == "tilt":  # ramp to a pose up to 90 degrees and hold it
        roll, pitch = rng.uniform(-math.pi / 2, math.pi / 2, 2)
        ramp = np.minimum(1.0, t / rng.uniform(0.05, 1.0))
        out = [Control.from_roll_pitch(roll * r, pitch * r, zero) for r in ramp]
    elif kind == "swing":  # back and forth between two poses, up to 90 degrees
        amp = rng.uniform(0.2, math.pi / 2)
        freq = rng.uniform(0.3, 3.0)
        axis = rng.uniform(0, 2 * math.pi)
        out = [Control.from_roll_pitch(amp * math.sin(2 * math.pi * freq * s) * math.cos(axis),
                                       amp * math.sin(2 * math.pi * freq * s) * math.sin(axis), zero) for s in t]
    elif kind == "snap":  # jump between random poses, a new one every few steps
        hold = int(rng.integers(1, 10))
        poses = rng.uniform(-math.pi / 2, math.pi / 2, (steps // hold + 1, 2))
        out = [Control.from_roll_pitch(*poses[k // hold], zero) for k in range(steps)]
    elif kind == "shake":  # up to 8 g along a random direction, 2 to 12 Hz, on a random tilt
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        peak = rng.uniform(1.0, 8.0) * G
        freq = rng.uniform(2.0, 12.0)
        roll, pitch = rng.uniform(-math.pi / 4, math.pi / 4, 2)
        out = [Control.from_roll_pitch(roll, pitch, _clamp(direction * peak * math.sin(2 * math.pi * freq * s)))
               for s in t]
    elif kind == "toss":  # shove up and forward, then pull the pan down from under the rice
        forward = rng.normal(size=3) * np.array([1.0, 0.0, 1.0])
        forward /= max(float(np.linalg.norm(forward)), 1e-9)
        up, down = rng.uniform(2.0, 6.0) * G, rng.uniform(1.0, 3.0) * G
        shove = int(rng.integers(3, 12))
        for k in range(steps):
            if k < shove:
                a = np.array([0.0, up, 0.0]) + forward * rng.uniform(0, 3 * G)
            elif k < 2 * shove:
                a = np.array([0.0, -down, 0.0])
            else:
                a = zero
            out.append(Control.from_roll_pitch(0.0, rng.uniform(-0.3, 0.3), _clamp(a)))
    elif kind == "drop":  # the pan pulled down faster than g on a tilt: the apparent gravity leaves the bottom
        roll, pitch = rng.uniform(-math.pi / 4, math.pi / 4, 2)
        side = rng.normal(size=3) * np.array([1.0, 0.0, 1.0])
        a = _clamp(np.array([0.0, -rng.uniform(1.05, 3.0) * G, 0.0]) + side * rng.uniform(0.0, 0.1 * G))
        out = [Control.from_roll_pitch(roll, pitch, a) for _ in range(steps)]
    else:
        out = [Control.rest()] * steps
    return out


# --- checks -----------------------------------------------------------------------------
def check_step(sim: Simulation) -> dict[str, float]:
    """Raise SoakFailure if an invariant does not hold; return the step's figures."""
    error = ledger_error(sim.volumes())
    if not error <= LEDGER_TOLERANCE:
        raise SoakFailure("ledger", f"volume ledger off by {error:.3e} of the portion (allowed {LEDGER_TOLERANCE:g})",
                          error)
    radius = sim.config.pan.radius
    # No vertex can hold more than the whole portion: the bound a runaway height would cross.
    ceiling = sim.config.rice.volume / float(sim.grid.areas.min())
    for name, h in (("display heights", sim.heights), ("base heights", sim.base_heights)):
        if not np.isfinite(h).all():
            raise SoakFailure("finite", f"{name}: {int((~np.isfinite(h)).sum())} not finite")
        low, high = float(h.min()), float(h.max())
        if low < -1e-12 or high > ceiling:
            raise SoakFailure("heights", f"{name} in [{low:.3e}, {high:.3e}] m, allowed [0, {ceiling:.3f}] "
                              "(the portion on one vertex)", max(-low, high))
    if sim.model != "grains":
        pile = pile_bound(sim.config)
        high = float(sim.heights.max())
        if high > pile:
            raise SoakFailure("pile", f"a vertex {high * 1e3:.1f} mm high, above the wall plus the heap a "
                              f"{sim.config.conventional.repose_angle_deg:g} deg slope makes across the pan "
                              f"({pile * 1e3:.1f} mm)", high)
    r, wall = sim.particle_radius, sim.config.pan.wall_height
    for what, bodies in (("lump", sim.lumps()), ("ingredient", sim.ingredients())):
        for body in bodies:
            p = np.asarray(body["pan_positions"])
            if not (np.isfinite(p).all() and np.isfinite(np.asarray(body["positions"])).all()):
                raise SoakFailure("finite", f"{what} {body['id']}: a position is not finite")
            if body["state"] == "in_pan":
                # The pan's metal: no sphere below the bottom, none below the wall's top outside
                # it; above the top a body may hang over the rim (it spills when its centre does).
                # An ingredient's spheres have their own radius (issue 21 point 8).
                r = float(body.get("radius", sim.particle_radius))
                low = p[:, 1] < wall
                reach = float(np.hypot(p[low, 0], p[low, 2]).max()) if low.any() else 0.0
                y = float(p[:, 1].min())
                if reach > radius - r + 1e-9 or y < r - 1e-9:
                    raise SoakFailure("bodies", f"{what} {body['id']} is in the pan by its state but a sphere below "
                                      f"the wall's top is at radius {reach:.4f} m (inside is <= R - r = "
                                      f"{radius - r:.4f}) or the lowest at {y:.4f} m (>= r = {r:.4f})",
                                      max(reach, -y))
            elif body["state"] == "flying":
                # thrown from the pan (the proposed model's toss): never in the pan's metal
                from chahan.grains.pan import distances

                d = distances(sim.pan_shape.params, np.ascontiguousarray(p, dtype=float))
                if float(d.min()) < r - 1e-6:
                    raise SoakFailure("bodies", f"{what} {body['id']} is flying but a sphere is {r - float(d.min()):.2e} m "
                                      "into the pan's metal", r - float(d.min()))
            elif body["state"] != "spilled":
                raise SoakFailure("bodies", f"{what} {body['id']}: state {body['state']!r} is neither in_pan, flying "
                                  "nor spilled")
    if sim.model == "grains":
        _check_grains(sim)
    return {"ledger_error": error, "max_height": float(sim.heights.max())}


def pile_bound(config) -> float:
    """[m] The highest a vertex of the thesis's models may stand: the wall Y_S plus the heap a
    slope at the angle of repose theta_r makes across the pan's diameter, Y_S + 2 R tan(theta_r)."""
    return config.pan.wall_height + 2 * config.pan.radius * math.tan(
        math.radians(config.conventional.repose_angle_deg))


def _check_grains(sim: Simulation) -> None:
    """Every grain counted once (in the pan, flying or landed), finite, none in the pan's metal."""
    c = sim.counts()
    if c["grains_in_pan"] + c["grains_in_flight"] + c["grains_landed"] != c["grains"]:
        raise SoakFailure("grains", f"grains in pan {c['grains_in_pan']} + flying {c['grains_in_flight']} + landed "
                          f"{c['grains_landed']} != the portion's {c['grains']}")
    if not np.isfinite(sim.grain_positions()).all():
        raise SoakFailure("finite", "a grain's position is not finite")
    st = sim.engine.solver.state
    landed = np.repeat(st.grain_state == 1, 2).reshape(-1, 2)
    low = st.particle_position[:, 1].reshape(-1, 2).min(axis=1) - sim.engine.solver.params.radius
    off = np.abs(low[landed[:, 0]] - sim.engine.solver.params.counter_height)
    if off.size and off.max() > 1e-6:
        raise SoakFailure("grains", f"a grain counted as landed is {off.max() * 1e3:.2f} mm off the counter", off.max())
    clearance = float(sim.engine.solver.metal_clearance().min())
    if clearance < -METAL_TOLERANCE:
        raise SoakFailure("grains", f"a grain is {-clearance * 1e3:.2f} mm inside the pan's metal "
                          f"(allowed {METAL_TOLERANCE * 1e3:g} mm)", -clearance)


def save_and_load(sim: Simulation, folder: Path, rng: np.random.Generator) -> Simulation | None:
    """Save ``sim``, load it back, check it is the same and steps on the same; the loaded one
    (None where ``Simulation.load_state`` is not there)."""
    if not hasattr(Simulation, "load_state"):
        return None
    path = folder / "soak-state.npz"
    sim.save_state(path)
    loaded = Simulation.load_state(path)
    _same_state(sim, loaded, "loaded")
    probe = episode(rng, "shake", sim.config.sim.dt)[:5]
    for control in probe:  # stepped on together, the two must not part
        sim.step(control)
        loaded.step(control)
    _same_state(sim, loaded, "loaded, then stepped 5 times")
    return loaded


def _same_state(a: Simulation, b: Simulation, when: str) -> None:
    x, y = a.state_arrays(), b.state_arrays()
    if set(x) != set(y):
        raise SoakFailure("save/load", f"{when}: arrays {sorted(set(x) ^ set(y))} differ in presence")
    for key in x:
        a, b = np.asarray(x[key]), np.asarray(y[key])
        if not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):  # the grains' NaN: no anchor
            raise SoakFailure("save/load", f"{when}: array {key!r} differs from the saved simulation's")


# --- the soak ---------------------------------------------------------------------------
def fresh(config, model: str, ingredients: str) -> Simulation:
    sim = Simulation(config, model=model)
    if ingredients:
        sim.add_ingredients(ingredients)
    return sim


def soak(seconds: float, seed: int = 1, rings: int = 10, ingredients: str = DEFAULT_INGREDIENTS,
         max_steps: int | None = None, rss_growth_mib: float = 64.0, failure_dir: Path | None = None,
         max_failures: int = 20, volume: float | None = None, only: tuple[str, ...] | None = None,
         progress_every: int | None = None, on_progress=None) -> dict:
    """Run the soak for ``seconds`` of wall time (or ``max_steps``); returns the figures.

    The models: all four without ingredients; with them the thesis's three (the checks of the
    ingredients read their tables; the grains model's are shaken in tests/grains); ``only``:
    these of them. ``volume`` [m^3]: the portion (default ``rice.volume``'s).

    A failed check is recorded (with the state, in ``failure_dir``) and the soak goes on with
    a fresh pan, up to ``max_failures``: an hour's run reports every kind of failure it met.

    ``on_progress(figures, failures, wall_seconds)`` is called after every ``progress_every``
    steps (a chunk), so a run of 10^6 steps reports as it goes.
    """
    rng = np.random.default_rng(seed)
    config = load_config(None, {"grid.rings": rings, "noise.seed": seed,
                                **({"rice.volume": volume} if volume else {})})
    models = THESIS_MODELS if ingredients else MODELS
    if only:
        unknown = sorted(set(only) - set(models))
        if unknown:
            raise ValueError(f"models {unknown} are not among this soak's {models}")
        models = tuple(m for m in models if m in only)
    dt = config.sim.dt
    for model in models:  # compile every kernel before the clock starts
        warm = fresh(config, model, ingredients)
        for control in episode(rng, "shake", dt)[:2]:
            warm.step(control)
    del warm
    sim = fresh(config, models[int(rng.integers(len(models)))], ingredients)
    figures = {"steps": 0, "simulated_seconds": 0.0, "steps_by_model": {m: 0 for m in models},
               "episodes": {k: 0 for k in EPISODE_KINDS}, "switches": 0, "save_loads": 0, "refills": 0,
               "max_ledger_error": 0.0, "max_height": 0.0, "lumps_max": 0, "spilled_bodies_max": 0}
    save_load = hasattr(Simulation, "load_state")
    failures: list[dict] = []
    rss_trace: list[tuple[float, float]] = []
    warmed_rss = None
    memory_failed = False
    next_rss = 0.0
    folder = Path(tempfile.mkdtemp(prefix="chahan-soak-"))
    start = time.perf_counter()

    def elapsed() -> float:
        return time.perf_counter() - start

    def over() -> bool:
        return (elapsed() >= seconds or (max_steps is not None and figures["steps"] >= max_steps)
                or len(failures) >= max_failures)

    def took(model: str, count: int = 1) -> None:
        before = figures["steps"]
        figures["steps"] += count
        figures["simulated_seconds"] += count * dt
        figures["steps_by_model"][model] += count
        if progress_every and on_progress and before // progress_every != figures["steps"] // progress_every:
            on_progress(figures, failures, elapsed())

    try:
        while not over():
            try:
                kind = EPISODE_KINDS[int(rng.integers(len(EPISODE_KINDS)))]
                figures["episodes"][kind] += 1
                for control in episode(rng, kind, dt):
                    sim.step(control)
                    took(sim.model)
                    step = check_step(sim)
                    figures["max_ledger_error"] = max(figures["max_ledger_error"], step["ledger_error"])
                    figures["max_height"] = max(figures["max_height"], step["max_height"])
                    figures["lumps_max"] = max(figures["lumps_max"], sim.counts().get("lumps", 0))
                    if elapsed() >= next_rss:
                        rss_trace.append((round(elapsed(), 1), round(rss_mib(), 1)))
                        next_rss = elapsed() + max(1.0, seconds / 200)
                        if warmed_rss is None and elapsed() >= seconds / 3:
                            warmed_rss = rss_trace[-1][1]
                        if (not memory_failed and warmed_rss is not None
                                and rss_trace[-1][1] - warmed_rss > rss_growth_mib):
                            memory_failed = True
                            raise SoakFailure("memory", f"resident memory grew from {warmed_rss:.0f} MiB after the "
                                              f"warm-up to {rss_trace[-1][1]:.0f} MiB", rss_trace[-1][1] - warmed_rss)
                    if over():
                        break
                spilled = sum(1 for b in sim.ingredients() if b["state"] == "spilled")
                figures["spilled_bodies_max"] = max(figures["spilled_bodies_max"], spilled)
                draw = rng.random()
                if draw < 0.3 and len(models) > 1:
                    others = [m for m in models if m != sim.model]
                    sim.set_model(others[int(rng.integers(len(others)))])
                    figures["switches"] += 1
                    check_step(sim)
                elif draw < 0.45 and save_load:
                    loaded = save_and_load(sim, folder, rng)
                    took(sim.model, 5)  # the probe steps of save_and_load
                    sim = loaded
                    figures["save_loads"] += 1
                    check_step(sim)
                v = sim.volumes()
                if v["spilled"] > 0.5 * v["initial"]:  # most of the rice is on the stove: a fresh pan
                    sim = fresh(config, models[int(rng.integers(len(models)))], ingredients)
                    figures["refills"] += 1
            except SoakFailure as err:
                failure = {"check": err.check, "message": str(err), "value": err.value, "model": sim.model,
                           "step": figures["steps"], "time": round(sim.time, 6), "episode": kind}
                if failure_dir is not None and err.check != "memory":
                    path = failure_dir / f"soak-failure-seed{seed}-step{figures['steps']}.npz"
                    sim.save_state(path)
                    failure["state"] = str(path)
                failures.append(failure)
                if err.check != "memory":  # the state is suspect: go on with a fresh pan
                    sim = fresh(config, models[int(rng.integers(len(models)))], ingredients)
                    figures["refills"] += 1
    finally:
        for leftover in folder.iterdir():
            leftover.unlink()
        folder.rmdir()
    rss_trace.append((round(elapsed(), 1), round(rss_mib(), 1)))
    rss_values = [r for _, r in rss_trace]
    after = [r for t, r in rss_trace if t >= seconds / 3] if warmed_rss is not None else []
    counts: dict[str, int] = {}
    for f in failures:
        counts[f["check"]] = counts.get(f["check"], 0) + 1
    figures.update({
        "seed": seed, "rings": rings, "ingredients": ingredients, "volume": config.rice.volume,
        "wall_seconds": round(elapsed(), 1),
        "save_load": "Simulation.load_state" if save_load else "skipped: Simulation.load_state is not there",
        "rss_max_mib": max(rss_values), "rss_after_warmup_mib": warmed_rss,
        "rss_growth_after_warmup_mib": (max(after) - warmed_rss) if after else None,
        "rss_mib": rss_trace, "failure_counts": counts, "failures": failures, "ok": not failures,
    })
    return figures


def summary_lines(f: dict) -> list[str]:
    by_model = ", ".join(f"{m} {n}" for m, n in f["steps_by_model"].items())
    growth = f["rss_growth_after_warmup_mib"]
    lines = [
        f"soak seed {f['seed']}, n = {f['rings']}, ingredients {f['ingredients'] or 'none'}: "
        f"{f['steps']} steps ({f['simulated_seconds']:.0f} s simulated) in {f['wall_seconds']:.0f} s",
        f"  steps by model: {by_model}",
        "  episodes: " + ", ".join(f"{k} {n}" for k, n in f["episodes"].items()),
        f"  model switches {f['switches']}, save/loads {f['save_loads']} ({f['save_load']}), refills {f['refills']}",
        f"  max ledger error {f['max_ledger_error']:.2e} of the portion (allowed {LEDGER_TOLERANCE:g}); "
        f"max height {f['max_height'] * 1e3:.1f} mm; most lumps {f['lumps_max']}",
        f"  RSS max {f['rss_max_mib']:.0f} MiB" + (f", after warm-up {f['rss_after_warmup_mib']:.0f} MiB, grew "
                                                  f"{growth:.1f} MiB" if growth is not None else ""),
    ]
    for failure in f["failures"][:5]:
        lines.append(f"  FAILED at step {failure['step']} ({failure['model']}, {failure['episode']}): "
                     f"{failure['message']}" + (f"; state in {failure['state']}" if "state" in failure else ""))
    if f["failures"]:
        lines.append("  failures by check: " + ", ".join(f"{k} {n}" for k, n in f["failure_counts"].items()))
    else:
        lines.append("  every check held")
    return lines


def report(out: Path | None, figures: dict, failures: list[dict], wall: float) -> None:
    """A chunk's line (and the figures so far in ``out``)."""
    print(f"{figures['steps']} steps in {wall:.0f} s ({figures['steps'] / max(wall, 1e-9):.0f}/s): "
          f"max ledger error {figures['max_ledger_error']:.2e}, max height {figures['max_height'] * 1e3:.1f} mm, "
          f"{len(failures)} failed checks", flush=True)
    if out is not None:
        out.write_text(json.dumps(dict(figures, failures=failures, partial=True, wall_seconds=round(wall, 1)),
                                  indent=1))


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and status 2, as chahan's commands say bad input
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    p = _Parser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=60.0, help="wall-clock budget (default 60)")
    p.add_argument("--steps", type=int, default=None, help="stop after this many steps, whichever comes first")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rings", type=int, default=10, help="grid.rings (default 10)")
    p.add_argument("--ingredients", default=DEFAULT_INGREDIENTS, help=f"(default {DEFAULT_INGREDIENTS}; '' for none)")
    p.add_argument("--models", default=None, help="comma-separated: only these models (default: all the soak runs)")
    p.add_argument("--volume", type=float, default=None, help="the portion [m^3] (default rice.volume's)")
    p.add_argument("--rss-growth-mib", type=float, default=64.0,
                   help="resident memory allowed to grow after the warm-up (default 64 MiB)")
    p.add_argument("--max-failures", type=int, default=20, help="stop after this many failed checks (default 20)")
    p.add_argument("--progress", type=int, default=None, metavar="STEPS",
                   help="after every STEPS steps print a line and rewrite --json with the figures so far")
    p.add_argument("--json", metavar="OUT", help="write the figures here (a failure's state goes beside it)")
    args = p.parse_args(argv)
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        p.error(f"--seconds {args.seconds:g} must be a number > 0")
    for name, value in (("--steps", args.steps), ("--max-failures", args.max_failures), ("--progress", args.progress)):
        if value is not None and value < 1:
            p.error(f"{name} {value} must be an integer >= 1")
    if not (math.isfinite(args.rss_growth_mib) and args.rss_growth_mib >= 0):
        p.error(f"--rss-growth-mib {args.rss_growth_mib:g} must be a number >= 0")
    from chahan.commands.outputs import output_file
    from chahan.errors import UserError
    from chahan.hybrid.ingredients import parse_spec

    # Every bad value is one line before the first step, as in chahan's commands.
    try:
        load_config(None, {"grid.rings": args.rings})
        if args.ingredients:
            parse_spec(args.ingredients)
        out = output_file(args.json, "--json") if args.json else None
    except UserError as err:
        p.error(str(err).replace("--set: config key 'grid.rings'", "--rings"))
    figures = soak(args.seconds, args.seed, args.rings, args.ingredients, args.steps, args.rss_growth_mib,
                   failure_dir=out.parent if out else None, max_failures=args.max_failures, volume=args.volume,
                   only=tuple(args.models.split(",")) if args.models else None,
                   progress_every=args.progress, on_progress=lambda f, fails, wall: report(out, f, fails, wall))
    print("\n".join(summary_lines(figures)))
    if out is not None:
        out.write_text(json.dumps(figures, indent=1))
        print(f"figures: {out}")
    return 0 if figures["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
