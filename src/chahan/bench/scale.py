"""``chahan bench scale``: the three models from n = 10 to n = 100 rings (331 ... 30 301
vertices) and the particle engine alone at 1 000, 10 000 and 100 000 spheres, with a power-law
fit of the cost of a step against size (cost ~ size**exponent; 1 is linear)."""

from __future__ import annotations

from dataclasses import dataclass

import numba
from tqdm import tqdm

from chahan.bench.table1 import table1_config
from chahan.bench.timing import Spread, fit_power_law
from chahan.bench.workloads import engine_steps_per_s, scenario_controls, settled_box, step_window
from chahan.models import THESIS_MODELS

__all__ = ["ScalePlan", "run"]

SCHEMA = "chahan.bench.scale/1"
LARGE_VERTICES = 1261  # the "large" fit uses n >= 20, past the fixed cost of a step


@dataclass(frozen=True)
class ScalePlan:
    models: tuple[str, ...] = THESIS_MODELS  # Table 1's; the grains model has chahan bench grains
    rings: tuple[int, ...] = (10, 15, 20, 30, 40, 50, 70, 100)
    scenario: str = "bench"
    warmup_s: float = 2.4
    window_s: float = 4.8
    repeats: int = 3
    engine_sizes: tuple[int, ...] = (1000, 10000, 100000)
    engine_threads: tuple[int, ...] = (1,)
    engine_repeats: int = 3
    engine_work: float = 2e6   # sphere-steps timed a repeat (steps = work / spheres, at least 5)
    engine_relax: tuple[int, int] = (200, 20)  # steps to settle below / from 100 000 spheres

    @classmethod
    def quick(cls, engine_threads=(1,)) -> "ScalePlan":
        return cls(rings=(10, 20, 30), window_s=0.6, repeats=2, engine_sizes=(1000, 10000),
                   engine_threads=engine_threads, engine_repeats=2, engine_work=2e5, engine_relax=(20, 5))

    def as_dict(self) -> dict:
        return {"models": list(self.models), "rings": list(self.rings), "scenario": self.scenario,
                "warmup_s": self.warmup_s, "window_s": self.window_s, "repeats": self.repeats,
                "engine": {"sizes": list(self.engine_sizes), "threads": list(self.engine_threads),
                           "repeats": self.engine_repeats, "work": self.engine_work,
                           "relax_steps": list(self.engine_relax)}}


def run(plan: ScalePlan, progress: bool = False, base: tuple | None = None) -> dict:
    """Returns {"schema", "plan", "models": rows, "engine": rows, "fits"}."""
    total = len(plan.models) * len(plan.rings) * (plan.repeats + 1) + \
        len(plan.engine_sizes) * len(plan.engine_threads) * (plan.engine_repeats + 1)
    bar = tqdm(total=total, desc="scale", unit="run", disable=not progress, leave=False)
    model_rows, engine_rows = [], []
    try:
        for n in plan.rings:
            config = table1_config(n, base)
            dt = config.sim.dt
            warm = int(round(plan.warmup_s / dt))
            controls = scenario_controls(plan.scenario, dt, warm + max(1, int(round(plan.window_s / dt))))
            for model in plan.models:
                bar.set_description(f"scale {model} n={n}")
                step_window(config, model, controls[:warm + 30], warm)
                bar.update(1)
                rates = []
                for _ in range(plan.repeats):
                    rate, counts = step_window(config, model, controls, warm)
                    rates.append(rate)
                    bar.update(1)
                model_rows.append({"model": model, "rings": n, "vertices": 3 * n * (n + 1) + 1,
                                   "steps_per_s": Spread.of(rates).as_dict(),
                                   "lumps_mean": counts["lumps_mean"],
                                   "particles_in_contact_tests_mean": counts["particles_in_contact_tests_mean"]})
        before = numba.get_num_threads()
        try:
            for size in plan.engine_sizes:
                for threads in plan.engine_threads:
                    bar.set_description(f"scale engine {size} spheres, {threads} thread(s)")
                    numba.set_num_threads(threads)
                    world = settled_box(size, parallel=threads > 1)
                    world.step(plan.engine_relax[0] if size < 100000 else plan.engine_relax[1])
                    steps = max(5, int(plan.engine_work / size))
                    engine_steps_per_s(world, max(1, steps // 4))  # warm-up
                    bar.update(1)
                    rates = []
                    for _ in range(plan.engine_repeats):
                        rates.append(engine_steps_per_s(world, steps))
                        bar.update(1)
                    engine_rows.append({"spheres": world.particle_count, "requested": size, "threads": threads,
                                        "parallel": threads > 1, "statics": world.static_count,
                                        "contacts": world.contact_count(), "steps_timed": steps,
                                        "steps_per_s": Spread.of(rates).as_dict()})
        finally:
            numba.set_num_threads(before)
    finally:
        bar.close()
    return {"schema": SCHEMA, "plan": plan.as_dict(), "models": model_rows, "engine": engine_rows,
            "fits": fits(model_rows, engine_rows)}


def fits(model_rows, engine_rows) -> dict:
    """Power laws of the cost of a step [s] against size: per model over all sizes and over
    vertices >= LARGE_VERTICES; the engine per thread count against spheres."""
    out = {"models": {}, "engine": {}}
    for model in dict.fromkeys(r["model"] for r in model_rows):
        rows = [r for r in model_rows if r["model"] == model]
        entry = {}
        for name, sel in (("all", rows), ("large", [r for r in rows if r["vertices"] >= LARGE_VERTICES])):
            fit = fit_power_law([r["vertices"] for r in sel], [1.0 / r["steps_per_s"]["median"] for r in sel])
            entry[name] = None if fit is None else fit.as_dict()
        out["models"][model] = entry
    for threads in dict.fromkeys(r["threads"] for r in engine_rows):
        rows = [r for r in engine_rows if r["threads"] == threads]
        fit = fit_power_law([r["spheres"] for r in rows], [1.0 / r["steps_per_s"]["median"] for r in rows])
        out["engine"][str(threads)] = None if fit is None else fit.as_dict()
    return out
