"""The proposed model (SPEC 4, thesis 3): the heightfield plus particle lumps cut out of it.

The base grid F carries the whole mass in the pan and moves by the conventional model. A
share of it travels as *lumps*: rigid bodies of a few particles (the engine of
``chahan.particles``), cut out of the composite grid along a scan line when the noise
condition holds, moved by contacts with each other and with the rice's surface particles,
returned to the grid when the rice has arrived, or spilled over the rim. What is drawn is the
display grid: the composite grid plus a bump of rice around every lump in the pan.

:meth:`HybridModel.step` runs SPEC 4's stages in order, one method a stage:

    1. input            -> the apparent gravity (done by the Simulation)
    2. conventional     -> F, G, D, S and the noise condition            (SPEC 2)
    3. composite grid   C = ((V - v') / V) F                            (40)
    4. surface particles on C and the pan wall, velocity = height rate  (3.5)
    5. grid -> lumps    along the scan line through G                   (41)(42), 3.6.2
                        and where rice stands above the downhill wall   (our second condition, 5)
    6. lump motion      contacts, drift, confinement, spill             (43)-(45)
    7. lumps -> grid    lowest tag first, carry-over, residue, reset    (46), 3.8
    8. partition        only the downhill surface in contacts           (47)
    9. display grid     C + a bump per lump                             (48)-(50)

Invariant, every step, to rounding: display volume = base volume = initial - spilled.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from chahan.config import Config
from chahan.errors import UserError
from chahan.geometry import RingGrid
from chahan.geometry.kernels import nearest_vertex, nearest_vertices
from chahan import heightfield
from chahan.hybrid import kernels as K
from chahan.hybrid.ingredients import catalogue as ingredient_catalogue
from chahan.particles import World
from chahan.particles.world import safe_dt

__all__ = ["HybridModel", "lump_offsets"]

IN_PAN = "in_pan"
SPILLED = "spilled"
LUMP = 0
INGREDIENT = 1
_MAX_LANDED_POINTS = 20000
_PARALLEL_FROM = 32  # body particles from which the engine runs on numba's threads
_NO_POINTS = np.zeros((0, 2))
_NO_POINTS.flags.writeable = False
_NO_FLAGS = np.zeros(0, dtype=np.bool_)


def lump_offsets(count: int, radius: float) -> np.ndarray:
    """Particle centres (count, 3) [m] of a lump, touching spheres about their centroid:
    a row of up to 3 (the thesis's 'rectangle of 2 particles'), 2x2, 2x3, 2x2x2."""
    d = 2.0 * radius
    layouts = {
        1: [(0, 0, 0)], 2: [(0, 0, 0), (1, 0, 0)], 3: [(0, 0, 0), (1, 0, 0), (2, 0, 0)],
        4: [(0, 0, 0), (1, 0, 0), (0, 0, 1), (1, 0, 1)],
        5: [(0, 0, 0), (1, 0, 0), (0, 0, 1), (1, 0, 1), (0.5, 0.8, 0.5)],
        6: [(i, 0, j) for j in range(2) for i in range(3)],
        7: [(i, 0, j) for j in range(2) for i in range(3)] + [(1, 0.8, 0.5)],
        8: [(i, k, j) for k in range(2) for j in range(2) for i in range(2)],
    }
    p = np.array(layouts[count], dtype=float) * d
    return p - p.mean(axis=0)


def _yaw_quaternion(direction_xz) -> tuple[float, float, float, float]:
    """Quaternion (s, x, y, z) turning the body x axis onto (dx, 0, dz)."""
    phi = math.atan2(-direction_xz[1], direction_xz[0])
    return (math.cos(0.5 * phi), 0.0, math.sin(0.5 * phi), 0.0)


class HybridModel:
    """State and stages of the proposed model for one pan (pan frame, SI units).

    Lumps and ingredients in the pan live in ``world`` (a :class:`chahan.particles.World`);
    ``_role`` tells them apart in the engine's slot order, and their metadata arrays
    (``lump_id``, ``lump_volume`` [m^3], ``lump_tag``; ``ing_id``, ``ing_kind``) are kept in
    that order. Spilled lumps fly in the world frame (``spill_*`` arrays), spilled ingredients
    in ``spilled_ingredients``. With ``lumps=False`` (the conventional model carrying
    ingredients) no lumps are made and the display is the base grid.
    """

    def __init__(self, config: Config, grid: RingGrid, params: heightfield.ConventionalParams,
                 base: heightfield.Heightfield, noise: bool, lumps: bool = True):
        self.config = config
        self.lumps_enabled = bool(lumps)
        self.grid = grid
        self.params = params
        self.base = base
        self.noise = bool(noise)
        c, pc, pp = config, config.particles, config.proposed
        self.dt = c.sim.dt
        self.g = c.sim.gravity
        r = pc.radius_factor * grid.spacing
        self.particle_radius = r
        mass = c.rice.density * 4.0 / 3.0 * math.pi * r**3
        k_n = pc.stiffness * mass * self.g / r
        k_s = pc.shear_stiffness_ratio * k_n
        eta = 2.0 * pc.damping_ratio * math.sqrt(k_n * mass / 2.0)
        limit = safe_dt(mass, k_n, k_s, eta)
        self.substeps = max(1, math.ceil(self.dt / (0.95 * limit)))
        self.world = World(radius=r, k_n=k_n, k_s=k_s, eta=eta, mu_s=pc.mu_static, mu_k=pc.mu_kinetic,
                           density=c.rice.density, gravity=(0.0, -self.g, 0.0), dt=self.dt / self.substeps,
                           parallel=None, sort_interval=0, skin=0.0)
        # On numba's threads from a few dozen body particles on, not the engine's general
        # 8 000: a call here is long (11-32 sub-steps, the statics' grid
        # and all), so two threads pay off early; measured on 2 cores, bench scenario,
        # steps/s serial -> parallel: n = 5 (~55 particles) 1665 -> 1749, n = 20 (~185)
        # 740 -> 801, n = 20 with 100 ingredients (~660) 236 -> 340. Results are bitwise
        # the same either way (the engine's kernels are deterministic in any thread count).
        self.world.parallel_threshold = _PARALLEL_FROM
        # (slot order: the tables below follow it. No Verlet lists: the surface moves, so
        # its statics' grid and the lists go stale every sub-step or two; measured no faster)
        self.conversion_radius = pp.conversion_radius
        self.inner_radius = pp.inner_radius_fraction * grid.radius
        self.wall_height = c.pan.wall_height
        # read every step: a Config lookup is two Python-level getattrs (the config is read-only)
        self._contact_cos = pp.contact_cos
        self._overflow = pp.overflow
        self._drift_gain = pp.drift_gain
        self._stop_speed = pp.stop_speed
        self._mu_bottom = c.rice.mu_kinetic
        self._offsets = lump_offsets(pp.lump_particles, r)
        self._scratch = np.empty(max(grid.max_in_disc(max(self.conversion_radius, c.metrics.warp_distance)), 64),
                                 dtype=np.int64)
        self._query = grid.query_buffers()
        self._build_surface_particles()
        n = grid.vertex_count
        self.composite = np.zeros(n)
        self._previous_composite = None
        self.display_heights = np.zeros(n)
        # every body of the world, in the engine's slot order: its role, particle count and
        # the carried (drift) velocity it was given for this step
        self._role = np.zeros(0, dtype=np.int8)
        self._count = np.zeros(0, dtype=np.int64)
        self._drift = np.zeros((0, 3))
        self._layout_cache = None  # see _layout
        # lumps in the pan, in slot order
        self.lump_body = np.zeros(0, dtype=np.int64)
        self.lump_id = np.zeros(0, dtype=np.int64)
        self.lump_volume = np.zeros(0)
        self.lump_tag = np.zeros(0, dtype=np.int64)
        # ingredients in the pan, in slot order, and spilled ones (world frame)
        self.kinds = ingredient_catalogue()
        self._kind_keys = list(self.kinds)
        self.ing_body = np.zeros(0, dtype=np.int64)
        self._ingredient_vertex = np.zeros(0, dtype=np.int64)  # see _on_rice
        self.ing_id = np.zeros(0, dtype=np.int64)
        self.ing_kind = np.zeros(0, dtype=np.int64)
        self.spilled_ingredients: list[dict[str, Any]] = []
        self._next_ingredient_id = 0
        self._placement = np.random.default_rng(config.noise.seed + 0x1D)
        # spilled lumps, world frame
        self.spill_id = np.zeros(0, dtype=np.int64)
        self.spill_volume = np.zeros(0)
        self.spill_tag = np.zeros(0, dtype=np.int64)
        self.spill_particles = np.zeros((0, len(self._offsets), 3))
        self.spill_velocity = np.zeros((0, 3))
        self.spill_landed = np.zeros(0)  # seconds resting on the counter; < 0 flying
        self.landed_rice = np.zeros((0, 3))
        self.spill_exits = np.zeros((0, 2))  # pan-frame (x, z) where each spilled lump left, for reports
        self._next_lump_id = 0
        self.spilled_volume = 0.0
        self.spilled_lumps = 0
        # tags and conditions (3.6.2, 3.8)
        self._previous_noise = False
        self._spawn_tag = 0
        self._steps_since_noise = 10**9
        self._still_steps = 0
        self._previous_centroid = None
        self._scan = None
        self._generation_points = np.zeros((0, 2))
        self.step_counts = {"grid_to_lump": 0, "lump_to_grid": 0, "spilled": 0}
        self.totals = {"grid_to_lump": 0, "lump_to_grid": 0, "spilled": 0, "tag_resets": 0}
        self.composite_grid()
        self.update_display()

    # ------------------------------------------------------------------ setup
    def _build_surface_particles(self) -> None:
        """One static particle per vertex on the composite surface, plus rings of them on the
        pan wall up to Y_S (3.5): the vertices' follow the rice, the wall's stay put."""
        grid, r = self.grid, self.particle_radius
        n = grid.vertex_count
        rows = max(1, int(round(self.wall_height / (2.0 * r))))
        ring_radius = grid.radius + r
        per_row = max(6, int(math.ceil(2.0 * math.pi * ring_radius / (2.0 * r))))
        wall = []
        for k in range(rows):
            y = min(r + 2.0 * r * k, self.wall_height - r) if rows > 1 else self.wall_height / 2
            phase = 0.5 * (k % 2)
            angles = 2.0 * math.pi * (np.arange(per_row) + phase) / per_row
            wall.append(np.column_stack([ring_radius * np.cos(angles), np.full(per_row, y),
                                         ring_radius * np.sin(angles)]))
        wall = np.concatenate(wall)
        points = np.zeros((n + len(wall), 3))
        points[:n, 0] = grid.positions[:, 0]
        points[:n, 2] = grid.positions[:, 1]
        points[:n, 1] = -r
        points[n:] = wall
        self.surface_points = points
        self.surface_velocities = np.zeros_like(points)
        xz = points[:, [0, 2]]
        norm = np.hypot(xz[:, 0], xz[:, 1])
        self._surface_direction = np.where(norm[:, None] > 0, xz / np.maximum(norm, 1e-300)[:, None], 0.0)
        self.surface_active = np.zeros(len(points), dtype=bool)
        self.surface_ids = self.world.add_static(points, self.surface_velocities, active=False)
        self.wall_count = len(wall)
        self._wall_per_row = per_row  # rows of evenly spaced angles, counter-clockwise (K.activate_near)

    # ------------------------------------------------------------------ the step
    def step(self, control, gravity) -> None:
        """One step of SPEC 4; ``gravity`` is the apparent gravity (3,) [m/s^2], pan frame."""
        self.step_counts = {"grid_to_lump": 0, "lump_to_grid": 0, "spilled": 0}
        self.control = control
        self.conventional_step(gravity)                      # 2
        d = self.base.diagnostics()
        self.composite_grid()                                # 3, (40)
        self.surface_particles(d.downhill)                   # 4 and 8, (47)
        reset = self.tag_reset(d.noise_condition)            # 3.8 last paragraph
        self._generation_points = _NO_POINTS
        if self.lumps_enabled and d.noise_condition and not reset:
            self.grid_to_lumps(d)                            # 5, (41)(42)
        if self.lumps_enabled and self._overflow:
            self.overflow_to_lumps(d)                        # 5, the thesis's missing spawn condition
        self.lump_motion(gravity, d)                         # 6, (43)-(45); ingredients too
        self.move_spilled(control)                           # 6, the world frame; 8: leaving the space
        if self.lumps_enabled:
            self.lumps_to_grid(d)                            # 7, (46)
        self.update_display()                                # 9, (48)-(50)
        self._previous_noise = d.noise_condition

    def conventional_step(self, gravity) -> None:
        """Stage 2: the conventional model on the base grid F (SPEC 2), this model's noise."""
        heightfield.step(self.params, self.grid, self.base, gravity, noise_enabled=self.noise)

    def composite_grid(self) -> None:
        """Stage 3, eq. (40): C = ((V - v') / V) F, v' the lumps' volume in the pan. C is
        written from F and never back into it."""
        volume = self.base.target_volume
        in_lumps = float(self.lump_volume.sum())
        scale = (volume - in_lumps) / volume if volume > 0 else 0.0
        if self._previous_composite is None:
            np.multiply(self.base.heights, max(scale, 0.0), out=self.composite)
            self._previous_composite = self.composite.copy()
            return
        # last step's C becomes the previous one and its buffer takes the new C: no copy
        self._previous_composite, self.composite = self.composite, self._previous_composite
        np.multiply(self.base.heights, max(scale, 0.0), out=self.composite)

    def surface_particles(self, downhill) -> None:
        """Stages 4 and 8: the vertex particles sit just under C (their tops on the rice
        surface, or on the pan bottom where C = 0) and move at the height's rate of change
        (SPEC 4.4 Decision), so a rising pile pushes lumps up; only those with
        (P/|P|).S >= U take part in contacts (47)."""
        n = self.grid.vertex_count
        r = self.particle_radius
        K.follow_surface(self._previous_composite, self.composite, r, self.dt, self.surface_points,
                         self.surface_velocities)
        s = np.array(downhill)
        self.surface_active = (self._surface_direction @ s) >= self._contact_cos
        if len(self.ing_body):
            # Ingredients touch the whole rice surface near them, not only its downhill part:
            # all of it near the path their velocity now takes them along in this step (a
            # sloshing pile outran a fixed reach of 3r), within 2r of contact and 2r to spare
            # for a velocity that turns within the step (measured on the bench scenario at
            # n = 20, the surface particles a sphere overlapped and that had not been made
            # active: a spare of r left 17 in 6 s, 0.9r deep; 2r, 2, 0.3r deep).
            layout = self._layout()
            self._ingredient_vertex = np.empty(len(layout[3]), dtype=np.int64)
            K.activate_near(self.world.particle_positions(), self.world.particle_velocities(), layout[1], layout[3],
                            self.world.body_positions(), 4.0 * r, self.dt, self.surface_points[n:],
                            self._wall_per_row, self.grid.radius, *self._query, self._scratch, self.surface_active,
                            self._ingredient_vertex)
        self.world.set_static(self.surface_ids, self.surface_points, self.surface_velocities,
                              active=self.surface_active)

    def tag_reset(self, noise_now: bool) -> bool:
        """3.8: noise now after ``quiet_steps`` steps without it: every tag becomes 0, and this
        step makes no lumps."""
        reset = noise_now and self._steps_since_noise >= self.config.proposed.quiet_steps
        if reset:
            self.lump_tag[:] = 0
            self.totals["tag_resets"] += 1
            self._spawn_tag = 0
        self._steps_since_noise = 0 if noise_now else self._steps_since_noise + 1
        return reset

    def scan_line(self, d) -> tuple[np.ndarray, np.ndarray] | None:
        """(41): the chord through G parallel to the deformation surface's axis (perpendicular
        to S), clipped to the pan's circle; None when it misses it."""
        g = np.array(d.centroid)
        t = np.array([-d.downhill[1], d.downhill[0]])
        radius = self.grid.radius
        b = float(g @ t)
        disc = b * b - float(g @ g) + radius * radius
        if disc <= 0:
            return None
        root = math.sqrt(disc)
        return g + (-b - root) * t, g + (-b + root) * t

    def grid_to_lumps(self, d) -> None:
        """Stage 5 (3.6): at the points dividing the scan line 1 : I-1, 2 : I-2, ... with
        I = floor(L / 2r), cut a lump out of the composite grid by (42)."""
        pp = self.config.proposed
        self._spawn_tag = min(self._spawn_tag + 1, pp.max_tag) if self._previous_noise else 0
        chord = self.scan_line(d)
        self._scan = chord
        if chord is None:
            self._generation_points = np.zeros((0, 2))
            return
        a, b = chord
        length = float(np.linalg.norm(b - a))
        count = int(length // (2.0 * self.conversion_radius))
        if count < 2:
            self._generation_points = np.zeros((0, 2))
            return
        fractions = np.arange(1, count) / count
        points = a[None, :] + fractions[:, None] * (b - a)[None, :]
        self._generation_points = points
        direction = (b - a) / length
        for p in points:
            if len(self.lump_id) + len(self.spill_id) >= pp.max_lumps:
                break
            self._cut_lump(p, direction, self._spawn_tag)

    def overflow_to_lumps(self, d) -> None:
        """The second spawn condition the thesis asks for (5: "an over-full pan does not spill
        until it is tilted"): where the composite rice on the downhill part of the rim band
        stands above the wall (C > Y_S), cut lumps there by (42) from the rice above the wall
        only, highest first, with the
        largest tag (material for spills, never returned), moving downhill at
        ``overflow_speed``. They then leave by the spill rule (44) like any lump."""
        pp = self.config.proposed
        band = self.params.rim_band
        downhill = (self.params.rim_direction @ np.array(d.downhill)) >= pp.contact_cos
        heights = self.composite[band]
        over = np.nonzero(downhill & (heights > self.wall_height))[0]
        if len(over) == 0:
            return
        order = over[np.argsort(-heights[over])][:pp.overflow_lumps_per_step]
        s = np.array(d.downhill)
        velocity = np.array([s[0], 0.0, s[1]]) * pp.overflow_speed
        for k in order:
            if len(self.lump_id) + len(self.spill_id) >= pp.max_lumps:
                break
            vertex = band[k]
            if self.composite[vertex] <= self.wall_height:
                continue  # an earlier cut this step took it
            self._cut_lump(self.grid.positions[vertex], (-s[1], s[0]), pp.max_tag, velocity, floor=self.wall_height)

    def _cut_lump(self, point, direction, tag, velocity=(0.0, 0.0, 0.0), floor=0.0) -> None:
        grid, r = self.grid, self.particle_radius
        taken = K.extract_lump(self.composite, grid.areas, float(point[0]), float(point[1]), self.conversion_radius,
                               grid.spacing, self.config.proposed.lump_volume_max, floor, *self._query,
                               self._scratch)
        if taken <= 0.0:
            return
        nearest = nearest_vertex(float(point[0]), float(point[1]), *self._query, self._scratch)
        q = _yaw_quaternion(direction)
        rot = _rotation_y(q)
        centre = np.array([point[0], self.composite[nearest] + r, point[1]])
        # Lift the new lump clear of lumps already there, by at most two layers; a spot
        # buried deeper keeps its rice in the grid (never an overlap, never a tower).
        existing = self.world.particle_positions()
        for _ in range(3):
            mine = centre + self._offsets @ rot.T
            if K.min_distance(existing, mine) >= 1.98 * r:
                break
            centre[1] += 2.0 * r
        else:
            K.deposit_lump(self.composite, grid.areas, float(point[0]), float(point[1]), self.conversion_radius,
                           taken, *self._query, self._scratch)
            return
        body = self._add_body(LUMP, self._offsets, centre, velocity=velocity, orientation=q)
        self.lump_body = np.append(self.lump_body, body)
        self.lump_id = np.append(self.lump_id, self._next_lump_id)
        self._next_lump_id += 1
        self.lump_volume = np.append(self.lump_volume, taken)
        self.lump_tag = np.append(self.lump_tag, tag)
        self.step_counts["grid_to_lump"] += 1
        self.totals["grid_to_lump"] += 1

    def lump_motion(self, gravity, d) -> None:
        """Stage 6: contacts give each lump its velocity H_n; lumps within R' also move with
        the bulk, v = H_n + (G_n - G_{n-1}) T_v (43) (a carried velocity that does not build
        up: it is taken off again after the step); the pan bottom and wall keep the lumps in;
        a lump beyond R' and at or above Y_S spills (44), and the pan loses its volume (45).
        Ingredients move in the same world: carried with the bulk only while they lie on
        rice (they ride on it), held by the same bottom and wall, spilled by the same rule."""
        g = d.centroid
        moved = np.zeros(3)
        if self._previous_centroid is not None:
            dx, dz = g[0] - self._previous_centroid[0], g[1] - self._previous_centroid[1]
            moved = np.array([dx, 0.0, dz]) * self._drift_gain
            speed = float(np.hypot(dx, dz)) / self.dt
            self._still_steps = self._still_steps + 1 if speed < self._stop_speed else 0
        self._previous_centroid = g
        self.world.set_gravity(gravity)
        if len(self._role) == 0:
            return
        velocities = self.world.body_velocities()
        rows = self._layout()[3]
        K.add_drift(self.world.body_positions(), velocities, self._drift, moved, self.inner_radius, rows,
                    self._on_rice() if len(rows) else _NO_FLAGS)
        self.world.set_body_velocities(None, velocities)  # every body, in slot order
        self.world.step(self.substeps)
        self._spill(self._confine(abs(float(gravity[1]))))

    def _on_rice(self) -> np.ndarray:
        """(I,) bool: the ingredient's lowest sphere is within a diameter of the rice surface
        under its centre, and there is rice there. The vertex under each centre is the one
        stage 4 found (``_ingredient_vertex``): nothing moves or reorders the ingredients
        between it and stage 6."""
        _, start, _, rows, _ = self._layout()
        out = np.empty(len(rows), dtype=np.bool_)
        K.ingredients_on_rice(self.world.particle_positions(), start, rows, self._ingredient_vertex, self.composite,
                              self.particle_radius, out)
        return out

    def _nearest_vertices(self, xz: np.ndarray) -> np.ndarray:
        out = np.empty(len(xz), dtype=np.int64)
        nearest_vertices(np.ascontiguousarray(xz, dtype=np.float64), *self._query, self._scratch, out)
        return out

    def _confine(self, g_normal: float) -> np.ndarray:
        """Keep every body on the pan bottom (y >= r) and inside the wall below Y_S, with the
        rice's kinetic friction mu' on the bottom (``g_normal`` [m/s^2] the gravity into it):
        the surface particles do this where they take part in contacts (47), this holds where
        they do not. Returns the bodies' positions (B, 3) after it, as the engine holds them."""
        positions = self.world.body_positions()
        velocities = self.world.body_velocities()
        fixed = np.zeros(len(positions), dtype=np.bool_)
        count = K.confine_bodies(self.world.particle_positions(), self._layout()[0], positions, velocities,
                                 self.particle_radius, self.grid.radius, self.wall_height,
                                 self._mu_bottom, g_normal, self.dt, fixed)
        if count:
            ids = self.world.body_ids()[fixed]
            self.world.set_body_positions(ids, positions[fixed])
            self.world.set_body_velocities(ids, velocities[fixed])
        return positions

    def _spill(self, positions: np.ndarray) -> None:
        """(44): r' > R' and height >= Y_S -> the body leaves the pan; for a lump (45)
        V' = V - v_i, applied to F by a uniform rescale (an ingredient carries no rice).
        positions: (B, 3) the bodies' centres."""
        out = np.empty(len(positions), dtype=np.bool_)
        if not K.beyond_rim(positions, self.inner_radius, self.wall_height, out):
            return
        rot = self.control.orientation
        origin = np.array([0.0, self.config.pan.height_above_counter, 0.0])
        velocities = self.world.body_velocities() - self._drift
        lumps = self._role == LUMP
        leaving = np.nonzero(out[lumps])[0]
        if len(leaving):
            pan_rows = np.nonzero(lumps)[0][leaving]
            particles = self._particles_of(LUMP).reshape(len(self.lump_body), len(self._offsets), 3)
            volume = float(self.lump_volume[leaving].sum())
            self.spill_id = np.append(self.spill_id, self.lump_id[leaving])
            self.spill_volume = np.append(self.spill_volume, self.lump_volume[leaving])
            self.spill_tag = np.append(self.spill_tag, self.lump_tag[leaving])
            self.spill_particles = np.concatenate([self.spill_particles, particles[leaving] @ rot.T + origin])
            self.spill_velocity = np.concatenate([self.spill_velocity, velocities[pan_rows] @ rot.T])
            self.spill_landed = np.append(self.spill_landed, np.full(len(leaving), -1.0))
            self.spill_exits = np.concatenate([self.spill_exits, positions[pan_rows][:, [0, 2]]])
            self.spilled_volume += volume
            self.spilled_lumps += len(leaving)
            self.step_counts["spilled"] += len(leaving)
            self.totals["spilled"] += len(leaving)
            old = self.base.target_volume
            new = max(old - volume, 0.0)
            self.base.target_volume = new
            self.base.heights *= (new / old) if old > 0 else 0.0
        ings = self._role == INGREDIENT
        going = np.nonzero(out[ings])[0]
        if len(going):
            rows = np.nonzero(ings)[0][going]
            particles = self._particles_by_body(INGREDIENT)
            for k, row in zip(going, rows):
                self.spilled_ingredients.append({
                    "id": int(self.ing_id[k]), "kind": self._kind_keys[self.ing_kind[k]],
                    "particles": particles[k] @ rot.T + origin, "velocity": velocities[row] @ rot.T,
                    "exit": positions[row, [0, 2]].copy(), "landed": False})
        self._remove_slots(out)

    # ------------------------------------------------------------------ bodies
    def _add_body(self, role: int, offsets, centre, velocity=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0),
                  density=None, friction=None) -> int:
        body = self.world.add_body(offsets, centre, velocity=velocity, orientation=orientation, density=density,
                                   friction=friction)
        self._role = np.append(self._role, np.int8(role))
        self._count = np.append(self._count, len(offsets))
        self._drift = np.vstack([self._drift, np.zeros((1, 3))])
        self._layout_cache = None
        return body

    def _remove_slots(self, mask) -> None:
        """Remove the bodies of the slot rows ``mask`` (B,) from the world and every table."""
        if not mask.any():
            return
        self.world.remove_bodies(self.world.body_ids()[mask])
        lumps = ~mask[self._role == LUMP]
        self.lump_body, self.lump_id = self.lump_body[lumps], self.lump_id[lumps]
        self.lump_volume, self.lump_tag = self.lump_volume[lumps], self.lump_tag[lumps]
        ings = ~mask[self._role == INGREDIENT]
        self.ing_body, self.ing_id, self.ing_kind = self.ing_body[ings], self.ing_id[ings], self.ing_kind[ings]
        keep = ~mask
        self._role, self._count, self._drift = self._role[keep], self._count[keep], self._drift[keep]
        self._layout_cache = None

    def _layout(self) -> tuple[np.ndarray, ...]:
        """Where each body's particles lie in the engine's particle order, from ``_role`` and
        ``_count``: (slot (P,) the body row of each particle, start (B+1,) the first particle
        of each body row, role (P,) each particle's body's role, ingredient rows (I,), lump
        rows (L, 1)). Several stages need it every step; it changes only when bodies come or go."""
        if self._layout_cache is None:
            rows = np.arange(len(self._role))
            start = np.zeros(len(self._role) + 1, dtype=np.int64)
            np.cumsum(self._count, out=start[1:])
            self._layout_cache = (np.repeat(rows, self._count), start,
                                  np.repeat(self._role, self._count),
                                  rows[self._role == INGREDIENT], rows[self._role == LUMP, None])
        return self._layout_cache

    def _remove_pan_lumps(self, mask) -> None:
        """Remove the lumps of ``mask`` (L,) (rows of the lump tables)."""
        rows = np.zeros(len(self._role), dtype=bool)
        rows[np.nonzero(self._role == LUMP)[0][mask]] = True
        self._remove_slots(rows)

    def _particles_of(self, role: int) -> np.ndarray:
        """(P_role, 3) pan-frame positions of the particles of every body of this role."""
        return self.world.particle_positions()[self._layout()[2] == role]

    def _particles_by_body(self, role: int) -> list[np.ndarray]:
        counts = self._count[self._role == role]
        return np.split(self._particles_of(role), np.cumsum(counts)[:-1]) if len(counts) else []

    def move_spilled(self, control) -> None:
        """Spilled lumps fly under gravity in the world frame, land on the counter plane
        (y = 0, within ``counter_half_size``) and rest there; one that has rested
        ``landed_lifetime`` or has left the simulated space is removed (its rice stays in
        the spilled volume, and landed rice stays drawn). Spilled ingredients fly the same way
        and stay where they land (on the counter, or on the kitchen floor 0.9 m below it):
        they are never lost from the report."""
        self._move_spilled_ingredients()
        if len(self.spill_id) == 0:
            return
        pp = self.config.proposed
        gone = np.empty(len(self.spill_id), dtype=np.bool_)
        if K.fly_spilled(self.spill_particles, self.spill_velocity, self.spill_landed, self.g, self.dt,
                         self.particle_radius, pp.counter_half_size, pp.landed_lifetime, gone):
            rested = gone & (self.spill_landed >= 0)
            if rested.any():
                self.landed_rice = np.concatenate([self.landed_rice, self.spill_particles[rested].reshape(-1, 3)])
                self.landed_rice = self.landed_rice[-_MAX_LANDED_POINTS:]
            keep = ~gone
            for name in ("spill_id", "spill_volume", "spill_tag", "spill_particles", "spill_velocity",
                         "spill_landed"):
                setattr(self, name, getattr(self, name)[keep])

    def _move_spilled_ingredients(self) -> None:
        if not self.spilled_ingredients:
            return
        r, dt, half = self.particle_radius, self.dt, self.config.proposed.counter_half_size
        for item in self.spilled_ingredients:
            if item["landed"]:
                continue
            item["velocity"][1] -= self.g * dt
            item["particles"] += item["velocity"] * dt
            centre = item["particles"].mean(axis=0)
            floor = 0.0 if abs(centre[0]) <= half and abs(centre[2]) <= half else -0.9
            lowest = float(item["particles"][:, 1].min())
            if lowest < floor + r:
                item["particles"][:, 1] += floor + r - lowest
                item["velocity"][:] = 0.0
                item["landed"] = True

    def rice_has_arrived(self, d) -> bool:
        """3.8's trigger: the deformation surface has left the pan (|D| > R) or, SPEC's
        Decision, the base centroid has been still for ``stop_steps`` steps."""
        return math.hypot(*d.surface_centre) > self.grid.radius or \
            self._still_steps >= self.config.proposed.stop_steps

    def lumps_to_grid(self, d) -> None:
        """Stage 7 (3.8): of the lumps with tag < t only those with the lowest tag are tested;
        one converts when the base grid holds more than its volume within r of it
        (sum y_j A_j > v_i), adding v_i over the composite vertices there (46); one that fails
        gets tag + 1 (at most T_tag). Lumps with tag >= t stay: the material for spills."""
        if len(self.lump_body) == 0 or not self.rice_has_arrived(d):
            return
        pp = self.config.proposed
        candidates = self.lump_tag < pp.residual_tag
        if not candidates.any():
            return
        lowest = self.lump_tag[candidates].min()
        tested = np.nonzero(candidates & (self.lump_tag == lowest))[0]
        positions = self.world.body_positions()[self._role == LUMP]
        grid = self.grid
        convert = np.zeros(len(self.lump_body), dtype=bool)
        for k in tested:
            x, z = float(positions[k, 0]), float(positions[k, 2])
            held = K.volume_within(self.base.heights, grid.areas, x, z, self.conversion_radius, *self._query,
                                   self._scratch)
            if held > self.lump_volume[k]:
                K.deposit_lump(self.composite, grid.areas, x, z, self.conversion_radius, float(self.lump_volume[k]),
                               *self._query, self._scratch)
                convert[k] = True
            else:
                self.lump_tag[k] = min(self.lump_tag[k] + 1, pp.max_tag)
        if convert.any():
            self._remove_pan_lumps(convert)
            n = int(convert.sum())
            self.step_counts["lump_to_grid"] += n
            self.totals["lump_to_grid"] += n

    def update_display(self) -> None:
        """Stage 9, (48)-(50): the display grid is C plus a bump of each lump's volume."""
        grid = self.grid
        np.copyto(self.display_heights, self.composite)
        if len(self.lump_body):
            xz = self.world.body_positions()[self._layout()[4], [0, 2]]  # (L, 2), contiguous
            K.add_lump_display(self.display_heights, grid.areas, xz, self.lump_volume, self.conversion_radius,
                               grid.spacing, *self._query, self._scratch)

    # ------------------------------------------------------------------ switching
    def set_noise(self, noise: bool) -> None:
        self.noise = bool(noise)

    def dissolve_into_base(self) -> None:
        """Leaving the proposed model: F already holds the lumps' rice, so the lumps simply go
        (the display becomes F) and spilled lumps in flight stay spilled."""
        if len(self.lump_body):
            self._remove_pan_lumps(np.ones(len(self.lump_body), dtype=bool))

    # ------------------------------------------------------------------ reading
    def volumes(self, base: float) -> dict[str, float]:
        areas = self.grid.areas
        return {
            "base": base,
            "display": float(self.display_heights @ areas),
            "composite": float(self.composite @ areas),
            "lumps": float(self.lump_volume.sum()),
            "spilled": self.config.rice.volume - self.base.target_volume,
            "spilled_in_flight": float(self.spill_volume.sum()),
            "initial": self.config.rice.volume,
        }

    def lumps(self) -> list[dict[str, Any]]:
        rot = self.control.orientation if hasattr(self, "control") else np.eye(3)
        origin = np.array([0.0, self.config.pan.height_above_counter, 0.0])
        out = []
        if len(self.lump_body):
            pan = self._particles_of(LUMP).reshape(len(self.lump_body), len(self._offsets), 3)
            for k in range(len(self.lump_body)):
                out.append({"id": int(self.lump_id[k]), "positions": pan[k] @ rot.T + origin,
                            "pan_positions": pan[k].copy(), "volume": float(self.lump_volume[k]),
                            "tag": int(self.lump_tag[k]), "state": IN_PAN})
        for k in range(len(self.spill_id)):
            world = self.spill_particles[k].copy()
            out.append({"id": int(self.spill_id[k]), "positions": world, "pan_positions": (world - origin) @ rot,
                        "volume": float(self.spill_volume[k]), "tag": int(self.spill_tag[k]), "state": SPILLED})
        return out

    # ------------------------------------------------------------------ ingredients
    def add_ingredient(self, kind: str, position=None) -> int:
        """Drop an ingredient of ``kind`` into the pan; returns its id. ``position``: pan-frame
        (x, z) or (x, y, z) [m] of its centre; None: a random spot within 0.7 R (seeded by
        ``noise.seed``), dropped from one particle diameter above the rice."""
        if kind not in self.kinds:
            raise UserError(f"ingredient kind {kind!r} is not known; kinds: {', '.join(self.kinds)}")
        spec = self.kinds[kind]
        r = self.particle_radius
        offsets = spec.offsets(r)
        existing = self.world.particle_positions()
        for attempt in range(50):
            if position is None:
                rho = 0.7 * self.grid.radius * math.sqrt(self._placement.random())
                phi = 2.0 * math.pi * self._placement.random()
                x, z, y = rho * math.cos(phi), rho * math.sin(phi), None
            else:
                p = [float(v) for v in position]
                if len(p) not in (2, 3) or not all(math.isfinite(v) for v in p):
                    raise UserError(f"ingredient position {position!r}: expected finite (x, z) or (x, y, z) [m]")
                x, z = p[0], p[-1]
                y = p[1] if len(p) == 3 else None
            if y is None:
                surface = float(self.display_heights[self._nearest_vertices(np.array([[x, z]]))[0]])
                y = surface - offsets[:, 1].min() + 3.0 * r
            centre = np.array([x, y, z])
            mine = centre + offsets
            if K.min_distance(existing, mine) >= 2.0 * r:
                break
            if position is not None:
                centre[1] += 2.0 * r * (attempt + 1)  # a given spot: stack above what is there
                if K.min_distance(existing, centre + offsets) >= 2.0 * r:
                    break
        body = self._add_body(INGREDIENT, offsets, centre, density=spec.density,
                              friction=(spec.mu_static, spec.mu_kinetic))
        self.ing_body = np.append(self.ing_body, body)
        self.ing_id = np.append(self.ing_id, self._next_ingredient_id)
        self.ing_kind = np.append(self.ing_kind, self._kind_keys.index(kind))
        self._next_ingredient_id += 1
        return int(self.ing_id[-1])

    def ingredients(self) -> list[dict[str, Any]]:
        """Every ingredient, in the pan or spilled: id, kind, positions (world), pan_positions,
        state, colour."""
        rot = self.control.orientation if hasattr(self, "control") else np.eye(3)
        origin = np.array([0.0, self.config.pan.height_above_counter, 0.0])
        out = []
        for k, pan in enumerate(self._particles_by_body(INGREDIENT)):
            kind = self._kind_keys[self.ing_kind[k]]
            out.append({"id": int(self.ing_id[k]), "kind": kind, "positions": pan @ rot.T + origin,
                        "pan_positions": pan.copy(), "state": IN_PAN, "colour": self.kinds[kind].colour})
        for item in self.spilled_ingredients:
            world = item["particles"].copy()
            out.append({"id": item["id"], "kind": item["kind"], "positions": world,
                        "pan_positions": (world - origin) @ rot, "state": SPILLED,
                        "colour": self.kinds[item["kind"]].colour})
        return sorted(out, key=lambda i: i["id"])

    def counts(self) -> dict[str, int]:
        return {
            "surface_particles": len(self.surface_points),
            "surface_particles_in_contact_tests": int(self.surface_active.sum()),
            "particles_in_contact_tests": self.world.grid_particle_count(),
            "lumps": len(self.lump_body),
            "lumps_spilled": len(self.spill_id),
            "grid_to_lump": self.step_counts["grid_to_lump"],
            "lump_to_grid": self.step_counts["lump_to_grid"],
            "spilled_this_step": self.step_counts["spilled"],
            "ingredients": len(self.ing_body),
            "ingredients_spilled": len(self.spilled_ingredients),
        }

    def overlay(self) -> dict[str, Any]:
        scan = self._scan
        return {
            "surface_particles": self.surface_points.copy(),
            "surface_active": self.surface_active.copy(),
            "scan_line": None if scan is None else (tuple(scan[0]), tuple(scan[1])),
            "generation_points": self._generation_points.copy(),
            "landed_rice": self.landed_rice.copy(),
            "particle_radius": self.particle_radius,
        }

    def report_sample(self) -> dict[str, Any]:
        tags = np.bincount(self.lump_tag, minlength=1) if len(self.lump_tag) else np.zeros(1, dtype=np.int64)
        counts = self.counts()
        return {
            "lumps": {"in_pan": counts["lumps"], "spilled_in_flight": counts["lumps_spilled"],
                      "volume": float(self.lump_volume.sum()), "tags": [int(t) for t in tags]},
            "spilled": {"volume": self.spilled_volume, "lumps": self.spilled_lumps},
            "surface_particles": {"total": counts["surface_particles"],
                                  "in_contact_tests": counts["surface_particles_in_contact_tests"],
                                  "all_particles_in_contact_tests": counts["particles_in_contact_tests"]},
            "conversions_total": {"grid_to_lump": self.totals["grid_to_lump"],
                                  "lump_to_grid": self.totals["lump_to_grid"]},
            "ingredients": self._ingredient_counts(),
        }

    def _ingredient_counts(self) -> dict[str, dict[str, int]]:
        """{"in_pan": {kind: count}, "spilled": {kind: count}}."""
        in_pan = {k: 0 for k in self._kind_keys}
        for k in self.ing_kind:
            in_pan[self._kind_keys[k]] += 1
        spilled = {k: 0 for k in self._kind_keys}
        for item in self.spilled_ingredients:
            spilled[item["kind"]] += 1
        return {"in_pan": in_pan, "spilled": spilled}

    def report_totals(self) -> dict[str, Any]:
        return {"lumps_created": self.totals["grid_to_lump"], "lumps_returned": self.totals["lump_to_grid"],
                "lumps_spilled": self.totals["spilled"], "tag_resets": self.totals["tag_resets"],
                "spilled_volume": self.spilled_volume, "substeps": self.substeps,
                "particle_radius": self.particle_radius, "ingredients": self._ingredient_counts()}

    def summary_lines(self) -> list[str]:
        lines = []
        if len(self.ing_body) or self.spilled_ingredients:
            c = self._ingredient_counts()
            lines.append("ingredients in the pan: " + ", ".join(f"{k} {v}" for k, v in c["in_pan"].items() if v)
                         + "; spilled: " + (", ".join(f"{k} {v}" for k, v in c["spilled"].items() if v) or "none"))
        if not self.lumps_enabled:
            return lines
        return lines + [f"lumps: {self.totals['grid_to_lump']} made, {self.totals['lump_to_grid']} returned, "
                f"{self.totals['spilled']} spilled, {len(self.lump_body)} in the pan now; "
                f"{self.substeps} particle sub-steps a step, r = {self.particle_radius * 1e3:.1f} mm"]

    def state_arrays(self) -> dict[str, np.ndarray]:
        spilled = self.spilled_ingredients
        return {"lump_id": self.lump_id.copy(), "lump_volume": self.lump_volume.copy(),
                "lump_tag": self.lump_tag.copy(), "lump_particles": self._particles_of(LUMP),
                "spill_id": self.spill_id.copy(), "spill_particles": self.spill_particles.copy(),
                "composite_heights": self.composite.copy(),
                "ingredient_id": self.ing_id.copy(), "ingredient_kind": self.ing_kind.copy(),
                "ingredient_particles": self._particles_of(INGREDIENT),
                "spilled_ingredient_id": np.array([i["id"] for i in spilled], dtype=np.int64),
                "spilled_ingredient_particles": (np.concatenate([i["particles"] for i in spilled])
                                                 if spilled else np.zeros((0, 3)))}

    def has_ingredients(self) -> bool:
        return bool(len(self.ing_body) or self.spilled_ingredients)

    def set_lumps(self, enabled: bool) -> None:
        """Lumps on (the proposed models) or off (the conventional model carrying ingredients):
        off, the lumps in the pan go back to the grid (F already holds their rice)."""
        self.lumps_enabled = bool(enabled)
        if not enabled:
            self.dissolve_into_base()
            self.composite_grid()
            self.update_display()


def _rotation_y(q) -> np.ndarray:
    s, y = q[0], q[2]
    c = 1.0 - 2.0 * y * y
    sn = 2.0 * s * y
    return np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
