"""``chahan bench table1``: thesis Table 1 (SPEC 6) on this machine.

For each grid of Table 1 (n = 10 ... 20 rings) under the thesis's settings (U = cos(pi/3),
lumps of 2 particles, at most 100 lumps): the vertex count, the surface particles, the mean
particles in contact tests, model steps/s without drawing, and frames/s with each step drawn
headless at 1280x720.
"""

from __future__ import annotations

from dataclasses import dataclass

from tqdm import tqdm

from chahan.bench import thesis
from chahan.bench.timing import Spread
from chahan.bench.workloads import Drawing, drawn_window, scenario_controls, step_window
from chahan.config import load_config

__all__ = ["Table1Plan", "run"]

SCHEMA = "chahan.bench.table1/1"


@dataclass(frozen=True)
class Table1Plan:
    """What a table1 run measures. Times are simulated seconds at the model's dt."""

    rings: tuple[int, ...] = thesis.TABLE1_RINGS
    model: str = "proposed"
    scenario: str = "bench"
    warmup_s: float = 2.4      # the first reversal: the rice gets moving, lumps appear
    window_s: float = 9.6      # timed, and the counts averaged, after the warm-up
    repeats: int = 5           # runs of steps/s
    draw_repeats: int = 3      # runs of frames/s
    draw: bool = True
    width: int = 1280
    height: int = 720
    samples: int = 0           # MSAA, as `chahan play` (llvmpipe pays for every sample)

    @classmethod
    def quick(cls) -> "Table1Plan":
        return cls(window_s=1.2, repeats=2, draw_repeats=2, warmup_s=2.4)

    def as_dict(self) -> dict:
        return {"rings": list(self.rings), "model": self.model, "scenario": self.scenario,
                "warmup_s": self.warmup_s, "window_s": self.window_s, "repeats": self.repeats,
                "draw_repeats": self.draw_repeats if self.draw else 0,
                "frame": {"width": self.width, "height": self.height, "samples": self.samples},
                "overrides": dict(thesis.TABLE1_OVERRIDES)}


def table1_config(rings: int, base: tuple | None = None):
    """The config of one grid: ``base`` = (config file or None, overrides) first, then the
    thesis's Table 1 settings and ``grid.rings``, which win."""
    path, overrides = base or (None, {})
    return load_config(path, {**overrides, **thesis.TABLE1_OVERRIDES, "grid.rings": rings})


def run(plan: Table1Plan, progress: bool = False, base: tuple | None = None) -> dict:
    """Measure every grid of the plan; returns {"schema", "plan", "rows", "goals", "gl_renderer"}."""
    rows = []
    drawing = Drawing(plan.width, plan.height, plan.samples) if plan.draw else None
    total = len(plan.rings) * (plan.repeats + 1 + (plan.draw_repeats if plan.draw else 0))
    bar = tqdm(total=total, desc="table1", unit="run", disable=not progress, leave=False)
    try:
        for n in plan.rings:
            config = table1_config(n, base)
            dt = config.sim.dt
            warm = int(round(plan.warmup_s / dt))
            steps = warm + max(1, int(round(plan.window_s / dt)))
            controls = scenario_controls(plan.scenario, dt, steps)
            bar.set_description(f"table1 n={n} steps/s")
            step_window(config, plan.model, controls[:warm + 30], warm)  # warm-up: JIT cache, memory
            bar.update(1)
            rates, counts = [], None
            for _ in range(plan.repeats):
                rate, counts = step_window(config, plan.model, controls, warm)
                rates.append(rate)
                bar.update(1)
            row = {"rings": n, "vertices": 3 * n * (n + 1) + 1, **counts,
                   "steps_per_s": Spread.of(rates).as_dict()}
            if drawing is not None:
                bar.set_description(f"table1 n={n} drawn")
                fps, frame_ms = [], []
                for _ in range(plan.draw_repeats):
                    f, ms = drawn_window(config, plan.model, controls, warm, drawing, overlap=False)
                    fps.append(f)
                    frame_ms.append(ms)
                    bar.update(1)
                row["fps"] = Spread.of(fps).as_dict()
                row["frame_ms_median"] = Spread.of(frame_ms).median
            ref = thesis.row_for(n)
            row["thesis"] = None if ref is None else {
                "vertices": ref.vertices, "surface_particles": ref.surface_particles,
                "in_contact_test": ref.in_contact_test, "fps": ref.fps}
            rows.append(row)
    finally:
        bar.close()
        gl = drawing.gl_renderer if drawing is not None else None
        if drawing is not None:
            drawing.close()
    return {"schema": SCHEMA, "plan": plan.as_dict(), "rows": rows, "goals": goals(rows), "gl_renderer": gl}


def goals(rows) -> list[dict]:
    """The model issues' goals (thesis.GOALS) against the measured medians, where measured."""
    out = []
    for vertices, target in thesis.GOALS.items():
        row = next((r for r in rows if r["vertices"] == vertices), None)
        if row is not None:
            got = row["steps_per_s"]["median"]
            out.append({"vertices": vertices, "goal_steps_per_s": target, "steps_per_s": got, "met": got >= target})
    return out
