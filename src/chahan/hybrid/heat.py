"""The ingredients' heat in the thesis's models (issue 23: "ingredients heat too"; docs/heat.md).

Each ingredient is one lumped body of its real mass (``density`` times the volume of its shape
at its own size, drawn in its kind's range as the grains model draws it; the middle of the range
for a piece without one) and a specific heat
from its water fraction (:attr:`chahan.hybrid.ingredients.IngredientKind.specific_heat`). Its
surface ``A`` is its real shape's, split three ways each step:

- on the metal, when its lowest sphere is within 10 % of its radius (its own spheres') of the pan's bottom: the
  footprint ``A_foot`` the grains model's body has on its flattest side (its lowest layer of
  spheres, each ``min(patch, 4 r^2)``), at ``heat.pan_coefficient``;
- in the rice: the part of the rest below the rice's surface at its nearest vertex (base grid
  F; the fraction of its height span that is under it), at ``h_rice = heat.bed_conductivity /
  grains.width`` (the grains' contact conductance ``k_bed w`` per footprint ``w^2``) against
  that column's temperature; the heat it takes or gives is the column's, so energy is kept;
- in the air: what is left, at ``heat.air_coefficient``; an ingredient that has left the pan
  is all in the air.

With the three conductances fixed over a step the body relaxes exactly toward their weighted
temperature (so a small onion ring on a hot pan is as stable as an egg), and holds at 100 C
while it has water, as a grain does. Every joule is booked (``energy``: in from the pan, out to
the air, into the water, and given to the rice) so a test can close the books.
"""

from __future__ import annotations

import numpy as np

from chahan.grains.heat import CONTACT_GAP, LATENT_HEAT

__all__ = ["IngredientHeat"]


class IngredientHeat:
    """By ingredient id (K,): ``temperature`` [C], ``water`` [kg] left to boil; ``energy`` (4,)
    [J] since the start: in from the pan, out to the air, into the water, given to the rice."""

    ARRAYS = ("temperature", "water", "energy")

    def __init__(self, config):
        h = config.heat
        self.config = config
        self.temperature = np.zeros(0)
        self.water = np.zeros(0)
        self.energy = np.zeros(4)
        self._kinds: dict[tuple[str, float], tuple[float, float, float, float]] = {}
        self._h_rice = float(h.bed_conductivity) / float(config.grains.width)

    def kind_heat(self, spec, size: float = 0.0) -> tuple[float, float, float, float]:
        """(mass [kg], capacity [J/K], surface [m^2], footprint on the metal [m^2]) of a piece of
        ``spec`` (an IngredientKind with a shape) of ``size`` [m] (0: the middle of its range)."""
        if size <= 0.0:
            size = 0.5 * (spec.size[0] + spec.size[1])
        key = (spec.key, float(size))
        if key not in self._kinds:
            from chahan.grains.ingredients import body_shape

            radius = 0.5 * float(self.config.grains.width)
            shape = body_shape(spec.shape, size, radius)
            patch = shape.surface / len(shape.rest)
            lowest = int(np.sum(shape.rest[:, 1] - shape.rest[:, 1].min() < 1e-9))
            mass = spec.density * shape.volume
            self._kinds[key] = (mass, mass * spec.specific_heat, shape.surface,
                                min(shape.surface, lowest * min(patch, 4.0 * radius * radius)))
        return self._kinds[key]

    def _grow(self, ids: np.ndarray, kinds: np.ndarray, specs, sizes: np.ndarray) -> None:
        """Room for ingredients ``ids``: new ones start at ``heat.initial_temperature`` with all
        their kind's water."""
        top = int(ids.max()) + 1 if ids.size else 0
        if top > self.temperature.size:
            grow = top - self.temperature.size
            self.temperature = np.r_[self.temperature, np.full(grow, float(self.config.heat.initial_temperature))]
            self.water = np.r_[self.water, np.full(grow, np.nan)]
        fresh = np.isnan(self.water[ids])
        for i, k, size in zip(ids[fresh], kinds[fresh], sizes[fresh]):
            spec = specs[k]
            self.water[i] = self.kind_heat(spec, size)[0] * spec.water

    def cook(self, specs, rice, places, particle_radius: float, dt: float) -> None:
        """One step of ``dt`` [s]. ``specs``: the IngredientKinds by kind index; ``places``:
        (ids, kind indices, lowest and highest sphere-centre heights, centres, and optionally
        sizes and sphere radii) as :func:`chahan.hybrid.bodies.ingredient_places` gives them (pan
        frame [m]; NaN: it has left the pan; without sizes each piece is its kind's middle size,
        without radii its spheres are ``particle_radius`` [m]). ``rice``: the model's Rice (its
        base grid F's heights and its columns' heat, which the exchange changes)."""
        ids, kinds, low, high, centre = places[:5]
        if not ids.size:
            return
        sizes = places[5] if len(places) > 5 else np.zeros(ids.size)
        r = places[6] if len(places) > 6 else np.full(ids.size, float(particle_radius))
        self._grow(ids, kinds, specs, sizes)
        h = self.config.heat
        mass, capacity, surface, foot = np.array([self.kind_heat(specs[k], z) for k, z in zip(kinds, sizes)]).T
        in_pan = ~np.isnan(low)
        col, grid = rice.heat, rice.grid
        heights = rice.base.heights
        vertex = np.zeros(ids.size, dtype=np.int64)
        if in_pan.any():
            vertex[in_pan] = grid.nearest_vertices(centre[in_pan][:, [0, 2]])
        column_capacity = self.config.rice.density * float(h.specific_heat) * heights[vertex] * grid.areas[vertex]
        bottom, top = low - r, high + r
        a_pan = np.where(in_pan & (bottom < CONTACT_GAP * r), foot, 0.0)
        under = np.clip((heights[vertex] - bottom) / np.maximum(top - bottom, 1e-12), 0.0, 1.0)
        a_rice = np.where(in_pan & (column_capacity > 0.0), under, 0.0) * (surface - a_pan)
        a_air = surface - a_pan - a_rice
        t_rice = np.where(in_pan, col.temperature[vertex], 0.0)
        k_pan, k_rice, k_air = h.pan_coefficient * a_pan, self._h_rice * a_rice, h.air_coefficient * a_air
        conductance = k_pan + k_rice + k_air
        t = self.temperature[ids]
        t_inf = (k_pan * h.pan_temperature + k_rice * t_rice + k_air * h.air_temperature) / conductance
        x = conductance * dt / capacity
        mean = t_inf + (t - t_inf) * (-np.expm1(-x)) / x  # the step's time-mean temperature
        t_new = t_inf + (t - t_inf) * np.exp(-x)
        to_rice = k_rice * (mean - t_rice) * dt
        self.energy[0] += float(np.sum(k_pan * (h.pan_temperature - mean))) * dt
        self.energy[1] += float(np.sum(k_air * (mean - h.air_temperature))) * dt
        self.energy[3] += float(to_rice.sum())
        gives = to_rice != 0.0
        np.add.at(col.temperature, vertex[gives], to_rice[gives] / column_capacity[gives])
        water = self.water[ids]
        boiled = np.where((t_new > 100.0) & (water > 0.0),
                          np.minimum(water, (t_new - np.maximum(100.0, t)) * capacity / LATENT_HEAT), 0.0)
        boiled = np.maximum(boiled, 0.0)
        self.water[ids] = water - boiled
        self.energy[2] += float(boiled.sum()) * LATENT_HEAT
        self.temperature[ids] = t_new - boiled * LATENT_HEAT / capacity

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {f"ingredient_heat.{k}": getattr(self, k).copy() for k in self.ARRAYS}

    def load_state_arrays(self, arrays) -> None:
        for k in self.ARRAYS:  # a state saved before ingredients heated has none
            key = f"ingredient_heat.{k}"
            if key in arrays:
                setattr(self, k, np.array(arrays[key], dtype=float))
