"""``chahan bench grains``: the grains model's steps/s against the portion, and its drawn FPS.

Each portion is a fraction of ``rice.volume`` (the thesis's 300 cm³ by default; the grain count
follows from it, ``grains.packing`` and the grain's size): a fresh Simulation on the scenario,
``warmup`` untimed steps, then a timed window of model steps without drawing (workloads.step_window),
repeated. Real time is 1/dt steps a second (60). The largest portion that keeps it is read off
a power-law fit of a step's cost against the grain count through the measured portions. The
drawn FPS is one step and one 1280x720 frame (drawn and read back) a frame, as ``chahan play``
runs them (the model on one thread, its step on a worker while the frame is drawn,
app/pipeline.py); and the same one after the other (``drawn_sequential``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from chahan.bench.timing import Spread, fit_power_law
from chahan.bench.workloads import Drawing, drawn_window, scenario_controls, step_window
from chahan.config import load_config
from chahan.grains.solver import grain_count_for

__all__ = ["GrainsPlan", "portion_config", "run", "text"]

SCHEMA = "chahan.bench.grains/1"


@dataclass(frozen=True)
class GrainsPlan:
    fractions: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0)
    scenario: str = "bench"
    warmup_s: float = 0.5
    window_s: float = 2.0
    repeats: int = 3
    draw: bool = True
    draw_window_s: float = 2.0

    @classmethod
    def quick(cls) -> "GrainsPlan":
        return cls(fractions=(0.25, 1.0), window_s=0.5, repeats=1, draw_window_s=0.5)


def portion_config(base, fraction: float):
    """The config of ``base`` (path or None, overrides) with ``fraction`` of its portion."""
    path, overrides = base if base is not None else (None, {})
    config = load_config(path, overrides)
    return load_config(path, {**overrides, "rice.volume": config.rice.volume * fraction})


def run(plan: GrainsPlan, progress: bool = False, base: tuple | None = None) -> dict:
    """The rows (one a portion), the fit and the largest real-time portion; with ``plan.draw``
    the drawn FPS at the default portion. ``base``: (config path or None, overrides)."""
    rows = []
    drawing = None
    for fraction in plan.fractions:
        config = portion_config(base, fraction)
        g = config.grains
        count = grain_count_for(config.rice.volume, g.packing, g.length, g.width)
        warm = int(round(plan.warmup_s / config.sim.dt))
        controls = scenario_controls(plan.scenario, config.sim.dt, warm + int(round(plan.window_s / config.sim.dt)))
        runs = [step_window(config, "grains", controls, warm)[0] for _ in range(plan.repeats)]
        row = {"fraction": fraction, "volume_cm3": config.rice.volume * 1e6, "grains": count,
               "steps_per_s": Spread.of(runs).as_dict(), "real_time": min(runs) >= 1.0 / config.sim.dt}
        if plan.draw and fraction == 1.0:
            drawing = drawing or Drawing()
            frames = controls[:warm] + scenario_controls(plan.scenario, config.sim.dt,
                                                         int(round(plan.draw_window_s / config.sim.dt)))
            fps, median_ms = drawn_window(config, "grains", frames, warm, drawing)
            row["drawn"] = {"fps": fps, "median_frame_ms": median_ms, "size": [1280, 720],
                            "gl_renderer": drawing.gl_renderer, "overlap": True}
            fps, median_ms = drawn_window(config, "grains", frames, warm, drawing, overlap=False)
            row["drawn_sequential"] = {"fps": fps, "median_frame_ms": median_ms}
        rows.append(row)
        if progress:
            print(text_row(row), flush=True)
    if drawing is not None:
        drawing.close()
    real_time = 1.0 / portion_config(base, 1.0).sim.dt
    fit = fit_power_law([r["grains"] for r in rows], [1.0 / r["steps_per_s"]["median"] for r in rows])
    largest = None
    if fit is not None and fit.exponent > 0:
        largest = int((1.0 / real_time / fit.coefficient) ** (1.0 / fit.exponent))
    return {"schema": SCHEMA, "scenario": plan.scenario, "rows": rows, "real_time_steps_per_s": real_time,
            "fit": None if fit is None else fit.as_dict(), "largest_real_time_grains": largest}


def text_row(row: dict) -> str:
    s = row["steps_per_s"]
    line = (f"{row['fraction']:5.2f} x  {row['volume_cm3']:6.0f} cm3  {row['grains']:7d} grains  "
            f"{s['median']:7.1f} steps/s ({s['min']:.1f}-{s['max']:.1f})  "
            + ("real time" if row["real_time"] else "slower than real time"))
    if "drawn" in row:
        line += f"; drawn {row['drawn']['fps']:.1f} FPS ({row['drawn']['median_frame_ms']:.1f} ms a frame"
        if "drawn_sequential" in row:
            seq = row["drawn_sequential"]
            line += f"; step then draw {seq['fps']:.1f} FPS, {seq['median_frame_ms']:.1f} ms"
        line += ")"
    return line


def text(result: dict) -> str:
    lines = ["portion          grains     steps/s of 1/60 s, no drawing (median, min-max)"]
    lines += [text_row(r) for r in result["rows"]]
    largest = result["largest_real_time_grains"]
    fit = result["fit"]
    if largest is not None:
        lines.append(f"real time ({result['real_time_steps_per_s']:.0f} steps/s) up to ~{largest} grains "
                     f"(a step's cost ~ grains^{fit['exponent']:.2f}, fitted through the portions above)")
    if not math.isfinite(result["real_time_steps_per_s"]):
        lines.append("no real-time figure")
    return "\n".join(lines)
