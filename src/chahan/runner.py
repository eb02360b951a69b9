"""Run a simulation over an input trace and collect the report that ``chahan simulate`` writes.

The report (JSON; schema ``chahan.simulate/1``, documented in README.md) holds the effective
config, a sample every ``sample_interval`` seconds of simulated time, totals and timing.
Later models add keys to a sample; none is ever renamed or removed within a schema version.
"""

from __future__ import annotations

import math
import time
from typing import Any, Iterable

import numpy as np
from tqdm import tqdm

from chahan.control import Control
from chahan.metrics import WarpMeter
from chahan.simulation import Simulation
from chahan.traces import Trace

SCHEMA = "chahan.simulate/1"


def sample(sim: Simulation) -> dict[str, Any]:
    """One sample of the report: the state after the last step."""
    grid = sim.grid
    volumes = sim.volumes()
    heights = sim.heights
    display = volumes["display"]
    rim = grid.rim
    rim_volume = float(np.dot(heights[rim], grid.areas[rim]))
    d = sim.diagnostics()
    beta, alpha = sim.control.tilt(sim.config.sim.gravity)
    out: dict[str, Any] = {
        "t": round(sim.time, 9),
        "tilt_deg": [math.degrees(beta), math.degrees(alpha)],
        "centroid": list(sim.centroid()),
        "base_centroid": list(d.centroid),
        "volumes": volumes,
        "rim_fraction": rim_volume / display if display > 0 else 0.0,
        "noise_condition": d.noise_condition,
        "noise_applied": d.noise_applied,
        "travel": d.travel,
        "bump": d.bump,
        "max_height": float(heights.max()),
    }
    out.update(sim.report_extra())
    return out


def run(sim: Simulation, controls: Iterable[Control], steps: int, sample_interval: float = 0.1,
        progress: bool = False, label: str = "simulate") -> dict[str, Any]:
    """Step ``sim`` once per control and return the samples, totals and timing."""
    dt = sim.config.sim.dt
    every = max(1, int(round(sample_interval / dt)))
    initial = sim.config.rice.volume
    warp = WarpMeter(sim)
    samples = [sample(sim) | {"warp": warp.take_window()}]
    worst_error = 0.0
    noise_steps = 0
    stepping = 0.0
    bar = tqdm(total=steps, desc=label, unit="step", disable=not progress, leave=False)
    for k, control in enumerate(controls, start=1):
        t0 = time.perf_counter()
        sim.step(control)
        stepping += time.perf_counter() - t0
        v = sim.volumes()
        worst_error = max(worst_error, abs(v["display"] - (initial - v["spilled"])) / initial,
                          abs(v["base"] - (initial - v["spilled"])) / initial)
        noise_steps += int(sim.diagnostics().noise_condition)
        warp.update(sim)
        if k % every == 0:
            samples.append(sample(sim) | {"warp": warp.take_window()})
        if k % 64 == 0:
            bar.update(64)
    bar.close()
    taken = sim.step_count
    totals = {
        "steps": taken,
        "simulated_seconds": sim.time,
        "volume_error_max": worst_error,
        "noise_condition_steps": noise_steps,
        "final_volumes": sim.volumes(),
        "warp": warp.totals(),
    }
    totals.update(sim.report_totals())
    return {
        "samples": samples,
        "totals": totals,
        "timing": {"step_seconds": stepping, "steps_per_s": taken / stepping if stepping > 0 else None},
    }


# Accelerometer recordings of these controllers replay through the same filter as live.
_FILTERED_DEVICES = ("wiimote", "dualsense", "dualshock4", "joycon", "sdl")


def trace_controls(trace: Trace, dt: float, seconds: float | None = None) -> Iterable[Control]:
    """One Control per model step of ``trace``: pose rows as they are; an accelerometer
    recording whose ``# device:`` is a known controller through the live tilt filter
    (``chahan.imu``), a bare one by the single-reading rule of eq. (51)."""
    if trace.kind == "accelerometer" and trace.header.get("device", "").lower() in _FILTERED_DEVICES:
        from chahan.imu import controls_from_accelerometer

        return controls_from_accelerometer(trace, dt, seconds)
    return trace.controls(dt, seconds)


def simulate_report(sim: Simulation, trace: Trace, seconds: float | None, input_desc: dict[str, Any],
                    progress: bool = False) -> dict[str, Any]:
    dt = sim.config.sim.dt
    seconds = trace.duration if seconds is None else seconds
    steps = max(1, int(round(seconds / dt)))
    body = run(sim, trace_controls(trace, dt, seconds), steps, progress=progress, label=sim.model)
    return {"schema": SCHEMA, "model": sim.model, "input": input_desc, "seconds": seconds, "dt": dt,
            "config": sim.config.to_dict(), **body}
