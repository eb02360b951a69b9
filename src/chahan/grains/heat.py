"""Heat, water and browning of every grain (issue 23, point 1; docs/heat.md).

Each grain is one lumped body (its temperature uniform: a 2.5 mm grain's Biot number at
300 W/m^2K and ~0.4 W/mK is ~0.5, so this is the coarse end; said in docs/heat.md) of mass
``rice.density * rice.volume / grains`` (the bulk volume it stands for) and specific heat
``heat.specific_heat``. A step, explicitly (the fastest time constant, a grain on the metal,
is ~15 s against a step of 1/60 s):

- a grain touching the pan's metal (a sphere within ``CONTACT_GAP`` of it) takes
  ``h_pan * A_pan * (T_pan - T)`` through its footprint ``A_pan = length * width`` [W];
- grains in contact exchange ``G * (T_j - T_i)``, with the conductance of a contact
  ``G = k_bed * width`` (a bed of spheres of diameter d conducts k ~ G / d), each pair once,
  so the exchange sums to zero exactly;
- every grain loses ``h_air * A * f * (T - T_air)`` to the air, ``A`` its surface and ``f`` the
  part of it not covered by neighbours: ``1 - min(1, contacts / FULL_CONTACTS)`` (a grain in
  flight or alone on top is all air; one inside the pile none);
- the water: while a grain holds free water (``moisture > heat.bound_moisture``) it does not
  rise above 100 C; the heat that would take it higher evaporates water instead
  (``LATENT_HEAT``);
- browning ``B`` in [0, 1] grows above ``BROWNING_ONSET`` at ``2^((T - 160) / 10) /
  heat.browning_time`` a second (full in ``browning_time`` at 160 C, twice as fast every 10 C);
- ``burn`` adds up the seconds above ``heat.burn_temperature``; a grain is burnt past
  ``heat.burn_time``.

Energies are booked every step (``HeatState.energy``: in from the pan, out to the air, into
evaporation [J]) so a test can close the balance. The state is by grain id.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from chahan.grains.pan import distance

__all__ = ["HeatState", "HeatParams", "heat_step", "LATENT_HEAT", "BROWNING_ONSET", "FULL_CONTACTS",
           "CONTACT_GAP"]

LATENT_HEAT = 2.257e6  # [J/kg] water's latent heat of evaporation at 100 C
BROWNING_ONSET = 140.0  # [C] Maillard browning is negligible below, fast at 140-165 C (shared/reference)
FULL_CONTACTS = 6.0  # a grain with this many neighbours in contact has no surface left to the air (ours)
CONTACT_GAP = 0.1  # a sphere within this fraction of its radius of the metal or of another touches it


class HeatParams:
    """The ``heat.*`` config keys with the grain's size, as one tuple the kernel reads."""

    def __init__(self, config, grain_count: int):
        h, g, r = config.heat, config.grains, config.rice
        self.pan_temperature = float(h.pan_temperature)
        self.air_temperature = float(h.air_temperature)
        self.initial_temperature = float(h.initial_temperature)
        self.initial_moisture = float(h.initial_moisture)
        self.bound_moisture = float(h.bound_moisture)
        self.grain_mass = r.density * r.volume / grain_count  # [kg] the bulk it stands for
        self.specific_heat = float(h.specific_heat)
        self.pan_area = g.length * g.width  # [m^2] a grain's footprint on the metal
        # a prolate spheroid's surface, l x w x w
        a, b = 0.5 * g.length, 0.5 * g.width
        e = np.sqrt(1.0 - (b / a) ** 2) if a > b else 0.0
        self.surface = 2.0 * np.pi * b * b * (1.0 + (a / (b * e)) * np.arcsin(e)) if e > 0 else 4.0 * np.pi * b * b
        self.pan_coefficient = float(h.pan_coefficient)
        self.air_coefficient = float(h.air_coefficient)
        self.contact_conductance = float(h.bed_conductivity) * g.width  # [W/K]
        self.browning_time = float(h.browning_time)
        self.burn_temperature = float(h.burn_temperature)
        self.burn_time = float(h.burn_time)
        self.radius = 0.5 * g.width

    def as_array(self) -> np.ndarray:
        return np.array([self.pan_temperature, self.air_temperature, self.bound_moisture, self.grain_mass,
                         self.specific_heat, self.pan_area, self.surface, self.pan_coefficient,
                         self.air_coefficient, self.contact_conductance, self.browning_time,
                         self.burn_temperature, self.radius])


class HeatState:
    """By grain id: temperature (N,) [C], moisture (N,) [kg water / kg grain], browning (N,)
    in [0, 1], burn (N,) [s above the burn temperature]; energy (3,) [J] since the start: in
    from the pan, out to the air, into evaporation. Scratch per grain: the step's heat [W].

    By ingredient (the solver's body index, B of them; :meth:`add_body`): body_temperature (B,)
    [C], body_water (B,) [kg] of water left to boil, body_capacity (B,) [J/K], body_patch (B,)
    [m^2] of the body's surface each of its spheres stands for."""

    ARRAYS = ("temperature", "moisture", "browning", "burn", "energy")
    BODY_ARRAYS = ("body_temperature", "body_water", "body_capacity", "body_patch")

    def __init__(self, params: HeatParams, grain_count: int):
        self.temperature = np.full(grain_count, params.initial_temperature)
        self.moisture = np.full(grain_count, params.initial_moisture)
        self.browning = np.zeros(grain_count)
        self.burn = np.zeros(grain_count)
        self.energy = np.zeros(3)
        self.power = np.zeros(grain_count)
        self.contacts = np.zeros(grain_count)
        for name in self.BODY_ARRAYS:
            setattr(self, name, np.zeros(0))
        self.body_power = np.zeros(0)
        self.sphere_touch = np.zeros(0)

    def add_body(self, temperature: float, capacity: float, water: float, patch: float, spheres: int) -> None:
        """An ingredient at ``temperature`` [C] of heat ``capacity`` [J/K] holding ``water`` [kg],
        each of its ``spheres`` standing for ``patch`` [m^2] of its surface."""
        for name, value in zip(self.BODY_ARRAYS, (temperature, water, capacity, patch)):
            setattr(self, name, np.r_[getattr(self, name), float(value)])
        self.body_power = np.zeros(self.body_temperature.size)
        self.sphere_touch = np.zeros(self.sphere_touch.size + int(spheres))

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name).copy() for name in self.ARRAYS + self.BODY_ARRAYS}

    def load_state_arrays(self, arrays, spheres: int = 0) -> None:
        """``spheres``: the ingredients' sphere count (the solver's), for the scratch."""
        for name in self.ARRAYS:
            getattr(self, name)[...] = arrays[name]
        for name in self.BODY_ARRAYS:  # a state saved before ingredients heated has none
            setattr(self, name, np.array(arrays.get(name, np.zeros(0)), dtype=float))
        self.body_power = np.zeros(self.body_temperature.size)
        self.sphere_touch = np.zeros(spheres if self.body_temperature.size else 0)


@njit(cache=True, inline="always")
def boil_and_brown(t, before, capacity, free_water, browning, burn, browning_time, burn_temperature, dt):
    """A body (a grain, or a column per m^2) that a step took from ``before`` to ``t`` [C]: the
    heat above 100 C boils its free water first (capacity [J/K], free_water [kg], or both per
    m^2), then browning and burning run at the temperature it ends at. Returns (t, boiled [kg],
    browning, burn)."""
    boiled = 0.0
    if t > 100.0 and free_water > 0.0:
        excess = (t - max(100.0, before)) * capacity
        boiled = min(free_water, excess / LATENT_HEAT)
        t -= boiled * LATENT_HEAT / capacity
    if t > BROWNING_ONSET:
        browning = min(1.0, browning + dt * 2.0 ** ((t - 160.0) / 10.0) / browning_time)
    if t > burn_temperature:
        burn += dt
    return t, boiled, browning, burn


@njit(cache=True, nogil=True)  # chahan play steps it on a worker while a frame is drawn
def heat_step(p, pan, pan_pose, position, grain_id, neighbour, neighbour_start, neighbour_count, active,
              temperature, moisture, browning, burn, energy, power, contacts, dt,
              sphere_body, body_temperature, body_water, body_capacity, body_patch, body_power, sphere_touch):
    """One step of the module docstring's balance. p: HeatParams.as_array(); pan: the pan's
    distance params; pan_pose (12,): rotation pan -> world (row-major) and the origin [m];
    position (P, 3) [m] particle slots (grain slot s holds particles 2s, 2s + 1 and grain id
    grain_id[s]; ids from temperature's length on are ingredients' spheres: sphere
    2 (id - N) + k of body sphere_body[...]); the partner lists, each pair once, packed
    (:func:`chahan.grains.kernels.pack_lists`): particle i's partners are
    neighbour[neighbour_start[i] + m], m < neighbour_count[i]; active (P,). The ingredients
    (HeatState's body arrays; body_power (B,) and sphere_touch (Q,) scratch): each a lumped
    body (docs/heat.md), a sphere of it on the metal taking h_pan * min(patch, 4 r^2) *
    (T_pan - T) and one touching nothing losing h_air * patch * (T - T_air); it exchanges G
    with every grain or other body's sphere it touches and holds at 100 C while it has water."""
    t_pan, t_air, bound, mass, cp, a_pan, surface = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    h_pan, h_air, g_contact, t_brown, t_burn, radius = p[7], p[8], p[9], p[10], p[11], p[12]
    n = grain_id.shape[0]
    count = temperature.shape[0]  # the portion's grains; slots past them hold ingredients' spheres
    power[:] = 0.0
    contacts[:] = 0.0
    body_power[:] = 0.0
    sphere_touch[:] = 0.0
    touch = (2.0 + CONTACT_GAP) * radius
    touch2 = touch * touch
    foot = 4.0 * radius * radius  # a sphere's footprint on the metal, as a grain's l w is two of them
    from_pan = 0.0
    for s in range(n):
        g = grain_id[s]
        on_metal = False
        for k in range(2):
            i = 2 * s + k
            if active[i] == 0:
                continue
            # the pan's frame: q = R^T (x - o)
            dx = position[i, 0] - pan_pose[9]
            dy = position[i, 1] - pan_pose[10]
            dz = position[i, 2] - pan_pose[11]
            qx = pan_pose[0] * dx + pan_pose[3] * dy + pan_pose[6] * dz
            qy = pan_pose[1] * dx + pan_pose[4] * dy + pan_pose[7] * dz
            qz = pan_pose[2] * dx + pan_pose[5] * dy + pan_pose[8] * dz
            d, _, _, _ = distance(pan, qx, qy, qz)
            metal = d < (1.0 + CONTACT_GAP) * radius
            sphere = 2 * (g - count) + k  # an ingredient's sphere, when g >= count
            b = sphere_body[sphere] if g >= count else -1
            if metal:
                if b < 0:
                    on_metal = True
                else:
                    q = h_pan * min(body_patch[b], foot) * (t_pan - body_temperature[b])
                    body_power[b] += q
                    from_pan += q
                    sphere_touch[sphere] = 1.0
            for m in range(neighbour_start[i], neighbour_start[i] + neighbour_count[i]):
                j = neighbour[m]
                if j // 2 == s or active[j] == 0:
                    continue
                ex = position[i, 0] - position[j, 0]
                ey = position[i, 1] - position[j, 1]
                ez = position[i, 2] - position[j, 2]
                if ex * ex + ey * ey + ez * ez >= touch2:
                    continue
                other = grain_id[j // 2]
                other_sphere = 2 * (other - count) + j % 2
                c = sphere_body[other_sphere] if other >= count else -1
                if b >= 0 and b == c:
                    continue  # two spheres of one body
                t_i = temperature[g] if b < 0 else body_temperature[b]
                t_j = temperature[other] if c < 0 else body_temperature[c]
                q = g_contact * (t_j - t_i)
                if b < 0:
                    power[g] += q
                    contacts[g] += 1.0
                else:
                    body_power[b] += q
                    sphere_touch[sphere] = 1.0
                if c < 0:
                    power[other] -= q
                    contacts[other] += 1.0
                else:
                    body_power[c] -= q
                    sphere_touch[other_sphere] = 1.0
        if on_metal:
            q = h_pan * a_pan * (t_pan - temperature[g])
            power[g] += q
            from_pan += q
    to_air = 0.0
    to_water = 0.0
    capacity = mass * cp
    for g in range(count):
        exposed = 1.0 - min(1.0, contacts[g] / FULL_CONTACTS)
        loss = h_air * surface * exposed * (temperature[g] - t_air)
        to_air += loss
        t = temperature[g] + (power[g] - loss) * dt / capacity
        t, boiled, browning[g], burn[g] = boil_and_brown(t, temperature[g], capacity, (moisture[g] - bound) * mass,
                                                          browning[g], burn[g], t_brown, t_burn, dt)
        moisture[g] -= boiled / mass
        to_water += boiled * LATENT_HEAT
        temperature[g] = t
    for sphere in range(sphere_touch.shape[0]):
        b = sphere_body[sphere]
        if sphere_touch[sphere] == 0.0:
            loss = h_air * body_patch[b] * (body_temperature[b] - t_air)
            body_power[b] -= loss
            to_air += loss
    for b in range(body_temperature.shape[0]):
        t = body_temperature[b] + body_power[b] * dt / body_capacity[b]
        t, boiled, _, _ = boil_and_brown(t, body_temperature[b], body_capacity[b], body_water[b], 0.0, 0.0,
                                         t_brown, t_burn, dt)
        body_water[b] -= boiled
        to_water += boiled * LATENT_HEAT
        body_temperature[b] = t
    energy[0] += from_pan * dt
    energy[1] += to_air * dt
    energy[2] += to_water
