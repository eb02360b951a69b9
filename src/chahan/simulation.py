"""The simulation facade: one object that runs any of the three models on the same rice.

    sim = Simulation(load_config(), model="conventional")
    sim.step(Control.from_tilt(math.radians(20), 0.0))
    sim.heights            # (N,) display heights [m] on sim.grid
    sim.volumes()          # {"base", "display", "lumps", "spilled", "initial", ...} [m^3]

The models (SPEC 0): ``conventional`` (heightfield only, SPEC 2), ``proposed`` (heightfield +
particle lumps, SPEC 4, noise off) and ``proposed+noise``. ``set_model`` switches live; the
rice carries over. The simulation never imports a viewer, a device or the CLI.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from chahan.config import Config, default_config
from chahan.control import Control
from chahan.errors import UserError
from chahan.geometry import RingGrid
from chahan import heightfield

__all__ = ["Simulation", "MODELS"]

MODELS = ("conventional", "proposed", "proposed+noise")


def check_model(name: str) -> str:
    if name not in MODELS:
        raise UserError(f"model {name!r} is not known; it must be one of {', '.join(MODELS)}")
    return name


class Simulation:
    """Rice in a pan under one of the three models, advanced by fixed steps of ``config.sim.dt``.

    Attributes:
        config: the effective :class:`~chahan.config.Config`.
        grid: the :class:`~chahan.geometry.RingGrid` the heights live on.
        model: the model's name (one of ``MODELS``).
        time: simulated time [s];  step_count: steps taken.
        control: the last step's :class:`~chahan.control.Control`.
    """

    def __init__(self, config: Config | None = None, model: str = "conventional"):
        self.config = config if config is not None else default_config()
        self._gravity, self._dt = self.config.sim.gravity, self.config.sim.dt  # read every step
        self.model = check_model(model)
        self.grid = RingGrid.build(self.config.pan.radius, self.config.grid.rings)
        self._params = heightfield.ConventionalParams.from_config(self.config, self.grid)
        self._base = heightfield.Heightfield(
            heightfield.initial_heights(self.config, self.grid), self.config.rice.volume, self.config.noise.seed
        )
        self._hybrid = None
        self.time = 0.0
        self.step_count = 0
        self.control = Control.rest()
        if self.model != "conventional":
            self._start_hybrid()

    # --- stepping --------------------------------------------------------------------
    def step(self, control: Control) -> None:
        """Advance one fixed step ``dt`` with this step's pan pose and acceleration."""
        gravity = control.apparent_gravity(self._gravity)
        if self._hybrid is None:
            heightfield.step(self._params, self.grid, self._base, gravity)
        else:
            self._hybrid.step(control, gravity)
        self.control = control
        self.step_count += 1
        self.time = self.step_count * self._dt

    def run(self, controls) -> None:
        """Step once for each Control of an iterable."""
        for control in controls:
            self.step(control)

    def set_model(self, model: str) -> None:
        """Switch the model live; the rice stays where it is and its volume is exact. Leaving
        the proposed models, the lumps in the pan return to the grid (F already holds their
        rice); ingredients stay, riding on the conventional model's rice."""
        check_model(model)
        if model == self.model:
            return
        self.model = model
        if model == "conventional":
            if self._hybrid is not None:
                if self._hybrid.has_ingredients():
                    self._hybrid.set_lumps(False)
                    self._hybrid.set_noise(self.config.noise.enabled)
                else:
                    self._hybrid.dissolve_into_base()
                    self._hybrid = None
        elif self._hybrid is None:
            self._start_hybrid()
        else:
            self._hybrid.set_lumps(True)
            self._hybrid.set_noise(model == "proposed+noise")

    def _start_hybrid(self) -> None:
        from chahan.hybrid import HybridModel

        lumps = self.model != "conventional"
        noise = self.model == "proposed+noise" if lumps else self.config.noise.enabled
        self._hybrid = HybridModel(self.config, self.grid, self._params, self._base, noise=noise, lumps=lumps)

    # --- ingredients (issue 8) -------------------------------------------------------
    def add_ingredient(self, kind: str, position=None) -> int:
        """Drop an ingredient (``egg``, ``shrimp``, ``pea``, ``carrot``: see
        ``chahan/data/ingredients.toml``) into the pan; returns its id. ``position``: pan-frame
        (x, z) or (x, y, z) [m]; None: a random spot, seeded by ``noise.seed``. Ingredients
        are particle rigid bodies; under the conventional model they ride its heightfield."""
        if self._hybrid is None:
            self._start_hybrid()
        return self._hybrid.add_ingredient(kind, position)

    def add_ingredients(self, spec: str) -> list[int]:
        """``"egg:12,shrimp:4,pea:20"`` (the ``--ingredients`` option); returns the ids."""
        from chahan.hybrid.ingredients import parse_spec

        return [self.add_ingredient(kind) for kind, count in parse_spec(spec) for _ in range(count)]

    def ingredients(self) -> list[dict[str, Any]]:
        """Every ingredient, in the pan or spilled: ``id``, ``kind``, particle ``positions``
        (world frame) and ``pan_positions``, ``state`` (``in_pan`` | ``spilled``), ``colour``."""
        return [] if self._hybrid is None else self._hybrid.ingredients()

    @property
    def particle_radius(self) -> float:
        """Radius [m] of every particle: lumps, surface particles, ingredients."""
        return self.config.particles.radius_factor * self.grid.spacing

    # --- what a viewer or a report reads ---------------------------------------------
    @property
    def pan_origin(self) -> np.ndarray:
        """World position (3,) [m] of the pan-bottom centre: above the counter plane y = 0."""
        return np.array([0.0, self.config.pan.height_above_counter, 0.0])

    @property
    def base_heights(self) -> np.ndarray:
        """(N,) heights of the base grid F [m] (the whole mass in the pan, SPEC 2)."""
        return self._base.heights

    @property
    def heights(self) -> np.ndarray:
        """(N,) display heights [m]: what is drawn (SPEC 4.9; the base grid when conventional)."""
        if self._hybrid is None:
            return self._base.heights
        return self._hybrid.display_heights

    def diagnostics(self) -> heightfield.Diagnostics:
        """The last step's centroid G, travel a, bump b, D, S, tilt and noise condition."""
        return self._base.diagnostics()

    def volumes(self) -> dict[str, float]:
        """Volumes [m^3]: ``base`` (rice in the pan, the base grid), ``display`` (what is drawn),
        ``composite``, ``lumps`` (in lumps in the pan), ``spilled`` and ``initial``."""
        areas = self.grid.areas
        base = float(np.dot(self._base.heights, areas))
        if self._hybrid is None:
            return {"base": base, "display": base, "composite": base, "lumps": 0.0,
                    "spilled": self.config.rice.volume - self._base.target_volume,
                    "initial": self.config.rice.volume}
        return self._hybrid.volumes(base)

    def lumps(self) -> list[dict[str, Any]]:
        """Every lump alive, in or out of the pan (none are made by the conventional model)."""
        return [] if self._hybrid is None else self._hybrid.lumps()

    def counts(self) -> dict[str, int]:
        """Surface particles (total, in contact tests), lumps, conversions this step."""
        if self._hybrid is None:
            return {"surface_particles": 0, "surface_particles_in_contact_tests": 0, "lumps": 0,
                    "lumps_spilled": 0, "grid_to_lump": 0, "lump_to_grid": 0}
        return self._hybrid.counts()

    def overlay(self) -> dict[str, Any]:
        """What the thesis's missing figures showed, for drawing the model at work (pan frame):
        centroid G, the deformation surface (centre D, direction S, half-width a, height b)."""
        d = self.diagnostics()
        out: dict[str, Any] = {
            "centroid": d.centroid, "surface_centre": d.surface_centre, "downhill": d.downhill,
            "travel": d.travel, "bump": d.bump, "noise_condition": d.noise_condition,
        }
        if self._hybrid is not None:
            out.update(self._hybrid.overlay())
        return out

    def report_extra(self) -> dict[str, Any]:
        """Keys the model adds to each report sample (lumps, spill, surface particles...)."""
        return {} if self._hybrid is None else self._hybrid.report_sample()

    def report_totals(self) -> dict[str, Any]:
        return {} if self._hybrid is None else self._hybrid.report_totals()

    def summary_lines(self) -> list[str]:
        return [] if self._hybrid is None else self._hybrid.summary_lines()

    def centroid(self) -> tuple[float, float]:
        """Volume-weighted centroid of the displayed rice (x, z) [m], pan frame."""
        h = self.heights
        w = h * self.grid.areas
        total = float(w.sum())
        if total <= 0.0:
            return (0.0, 0.0)
        return (float(w @ self.grid.positions[:, 0]) / total, float(w @ self.grid.positions[:, 1]) / total)

    # --- state files -----------------------------------------------------------------
    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to compare or resume a run, as arrays (``--save-state``)."""
        out = {
            "model": np.array(self.model), "time": np.array(self.time), "step_count": np.array(self.step_count),
            "base_heights": self._base.heights.copy(), "display_heights": np.array(self.heights, copy=True),
            "target_volume": np.array(self._base.target_volume), "rng_state": self._base.rng_state.copy(),
            "config_toml": np.array(self.config.to_toml()),
        }
        if self._hybrid is not None:
            out.update(self._hybrid.state_arrays())
        return out

    def save_state(self, path) -> None:
        np.savez_compressed(path, **self.state_arrays())


def pan_to_world(control: Control, points: np.ndarray, pan_origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Pan-frame points (K, 3) [m] to the world frame under this control's orientation."""
    return np.asarray(points) @ control.orientation.T + np.asarray(pan_origin)


def tilt_degrees(control: Control, g: float = 9.81) -> tuple[float, float]:
    beta, alpha = control.tilt(g)
    return math.degrees(beta), math.degrees(alpha)
