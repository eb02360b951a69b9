"""The proposed model's state as flat named arrays, and back: for state files and resume.

Everything that changes in time is written, so a run loaded at step k and stepped to N is the
same, bit for bit, as one stepped straight to N: the grids, every table, the surface
particles, the World (bodies, contact history, grids), the conditions of 3.6.2 and 3.8, the
tallies, the placement generator and the last Control.
"""

from __future__ import annotations

import json

import numpy as np

from chahan.control import Control
from chahan.hybrid.state import STEP_COUNTS, HybridState
from chahan.particles.structs import OVERFLOWS

__all__ = ["hybrid_state_arrays", "load_hybrid_state"]

_GRIDS = ("composite", "display_heights", "landed_rice", "spill_exits", "generation_points")
_NUMBERS = ("next_lump_id", "next_ingredient_id", "spilled_volume", "spilled_lumps", "previous_noise",
            "spawn_tag", "steps_since_noise", "still_steps")
_TABLES = ("bodies", "lumps", "ingredients", "flight")
_PAN = ("pan_origin", "pan_orientation", "pan_velocity", "pan_angular_velocity", "pan_angular_acceleration",
        "frame_acceleration", "previous_pan_origin", "previous_pan_orientation", "previous_pan_velocity")


def hybrid_state_arrays(s: HybridState) -> dict[str, np.ndarray]:
    out = {f"hybrid.{name}": np.array(getattr(s, name), copy=True) for name in _GRIDS + _NUMBERS + _PAN}
    out["hybrid.landed_volume"] = s.landed_volume.copy()
    out["hybrid.pan_started"] = np.array(s.pan_started)
    out["hybrid.pan_turn_given"] = np.array(s.pan_turn_given)
    out["hybrid.previous_composite"] = (np.zeros(0) if s.previous_composite is None
                                        else s.previous_composite.copy())
    out["hybrid.has_previous_composite"] = np.array(s.previous_composite is not None)
    out["hybrid.previous_centroid"] = np.array(s.previous_centroid if s.previous_centroid is not None else [])
    out["hybrid.scan"] = np.zeros((0, 2)) if s.scan is None else np.array(s.scan)
    out["hybrid.counters"] = np.array(json.dumps({"step_counts": s.step_counts, "totals": s.totals}))
    out["hybrid.placement"] = np.array(json.dumps(s.placement.bit_generator.state))
    out["hybrid.substeps"] = np.array(s.substeps)
    for name in _TABLES:
        out.update({f"table.{k}": v for k, v in getattr(s, name).arrays().items()})
    surface = s.surface
    out.update({"surface.points": surface.points.copy(), "surface.velocities": surface.velocities.copy(),
                "surface.active": surface.active.copy()})
    if s.control is not None:
        out.update(s.control.state_arrays("hybrid.control"))
    out.update({f"world.{k}": v for k, v in s.world.state_arrays().items()})
    return out


def load_hybrid_state(s: HybridState, arrays) -> None:
    """Restore ``s`` (built for the same config) from :func:`hybrid_state_arrays`'s arrays."""
    for name in _GRIDS:
        setattr(s, name, np.array(arrays[f"hybrid.{name}"]))
    # the rice at each landed point; a file from before it was kept: the spilled volume in equal shares
    k = len(s.landed_rice)
    s.landed_volume = (np.array(arrays["hybrid.landed_volume"]) if "hybrid.landed_volume" in arrays
                       else np.full(k, float(arrays["hybrid.spilled_volume"]) / max(k, 1)))
    for name in _NUMBERS:
        setattr(s, name, type(getattr(s, name))(arrays[f"hybrid.{name}"]))
    if "hybrid.pan_started" in arrays:  # a file from before the pan's motion was kept starts afresh
        for name in _PAN:
            setattr(s, name, np.array(arrays[f"hybrid.{name}"], dtype=float))
        s.pan_started = bool(arrays["hybrid.pan_started"])
        s.pan_turn_given = bool(arrays["hybrid.pan_turn_given"])
    s.previous_composite = (np.array(arrays["hybrid.previous_composite"])
                            if bool(arrays["hybrid.has_previous_composite"]) else None)
    centroid = arrays["hybrid.previous_centroid"]
    s.previous_centroid = (float(centroid[0]), float(centroid[1])) if len(centroid) else None
    scan = arrays["hybrid.scan"]
    s.scan = (scan[0].copy(), scan[1].copy()) if len(scan) else None
    counters = json.loads(str(arrays["hybrid.counters"]))
    s.step_counts, s.totals = counters["step_counts"], counters["totals"]
    s.totals.setdefault("engine_overflows", dict.fromkeys(OVERFLOWS, 0))  # a file from before they were kept
    s.totals.setdefault("overflow_waits", 0)  # ... or before the overflow was a flux (issue 21)
    for name in STEP_COUNTS:  # ... or before the toss
        s.step_counts.setdefault(name, 0)
        s.totals.setdefault(name, 0)
    s.placement.bit_generator.state = json.loads(str(arrays["hybrid.placement"]))
    # a file from before ingredients had their real size: the lumps' sub-steps, bodies of cells
    s.substeps = int(arrays["hybrid.substeps"]) if "hybrid.substeps" in arrays else s.substeps
    r = float(s.world.params.radius)
    for name in _TABLES:
        table = getattr(s, name)
        saved = {k: arrays[f"table.{k}"] for k in table.names if f"table.{k}" in arrays}
        if name == "flight" and "flight_spilled" not in saved:  # before the toss everything out was spilled
            saved["flight_spilled"] = np.ones(len(saved["flight_role"]), dtype=bool)
        rows = len(next(iter(saved.values()))) if saved else 0
        for key, fill in (("flight_radius", r), ("flight_size", 0.0), ("ingredient_radius", r),
                          ("ingredient_size", 0.0)):
            if key in table.names and key not in saved:
                saved[key] = np.full(rows, fill)
        table.load(saved)
    s.surface.points[:] = arrays["surface.points"]
    s.surface.velocities[:] = arrays["surface.velocities"]
    s.surface.active = np.array(arrays["surface.active"])
    s.control = (Control.from_state_arrays(arrays, "hybrid.control")
                 if "hybrid.control.orientation" in arrays else None)
    s.world.load_state_arrays({k[len("world."):]: arrays[k] for k in arrays if k.startswith("world.")})
