"""What the proposed model holds: its parameters (fixed) and its state (tables and grids).

``HybridParams`` is what does not change in time (from the config and the grid). ``HybridState``
is what does: the composite and display grids, the surface particles, the particle World that
moves the bodies in the pan, and one :class:`~chahan.tables.Table` per kind of body:

- ``bodies``: every body of the World, in the engine's slot order (``body_role``,
  ``body_particle_count``, ``body_drift``: the carried velocity (43) it was given this step);
- ``lumps``: the lumps in the pan, in slot order (``lump_id``, ``lump_volume`` [m^3], ``lump_tag``);
- ``ingredients``: the ingredients in the pan, in slot order (``ingredient_id``,
  ``ingredient_kind``, ``ingredient_vertex``: the vertex under each, found by stage 4, read by 6);
- ``flight``: what has left the pan, lumps and ingredients alike, in the world frame, with
  their particles as members.

A body in the pan is a row of ``bodies`` and a row of ``lumps`` or ``ingredients``; they
come and go together through :meth:`HybridState.add_body` and :meth:`HybridState.remove_bodies`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from chahan.config import Config
from chahan.geometry import RingGrid
from chahan import heightfield
from chahan.hybrid.ingredients import catalogue as ingredient_catalogue
from chahan.particles import World
from chahan.particles.structs import OVERFLOWS
from chahan.particles.world import impact_dt, safe_dt
from chahan.tables import Table

__all__ = ["HybridParams", "HybridState", "lump_offsets", "LUMP", "INGREDIENT", "STEP_COUNTS"]

LUMP = 0
INGREDIENT = 1
STEP_COUNTS = ("grid_to_lump", "lump_to_grid", "spilled", "tossed", "caught", "overflowed")
PARALLEL_FROM = 32  # body particles from which the engine runs on numba's threads (docs/bench.md)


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


@dataclass(frozen=True, eq=False)
class HybridParams:
    """Constants of the proposed model [SI]: the particle engine's, the lumps', the pan's."""

    dt: float
    g: float
    particle_radius: float
    substeps: int                # sub-steps a step (the soft spring's dt rule) ...
    impact_substeps: int         # ... and in a step where an impact may begin (its spring's)
    k_n: float
    impact_speed: float          # [m/s] a contact that begins closing faster is an impact ...
    k_impact: float              # [N/m] ... stiffer by this while it closes (0: off)
    k_s: float
    eta: float
    conversion_radius: float
    inner_radius: float          # R'
    wall_height: float           # Y_S
    pan_origin: np.ndarray       # (3,) world position of the pan-bottom centre
    lump_offsets: np.ndarray     # (k, 3) a lump's particles about its centre
    contact_cos: float           # U of (47)
    mu_bottom: float             # the rice's kinetic friction on the pan bottom
    proposed: Any                # config.proposed (tags, caps, drift, overflow...)
    particles: Any               # config.particles
    counter_half_size: float
    landed_lifetime: float
    scratch_size: int
    rim_band: np.ndarray         # (M,) the conventional model's rim band and
    rim_direction: np.ndarray    # (M, 2) its unit directions (overflow spawning)
    rim_weight: np.ndarray       # (M,) the share of each one's cell inside the band
    rim_on_wall: np.ndarray      # (M,) bool: the band's vertices on the wall (ring n), where the overflow's head is
    rim_length: np.ndarray       # (M,) [m] the rim's length each of those stands for (0 off the wall)
    pan_shape: Any               # the thesis's pan as a chahan.grains.pan.PanShape: the flying bodies' collider
    pan_params: np.ndarray       # its packed form for chahan.grains.pan.distance
    mu_pan: float                # kinetic friction of a flying body sliding on the pan's metal
    ingredient_sphere: float     # the spheres an ingredient's real shape is built of: radius / its size
    conventional: Any            # the conventional stage's ConventionalParams (its collapse settles landed rice)
    settle_passes: int           # the collapse's passes for rice landing from a toss (0: the collapse is off)

    @classmethod
    def from_config(cls, config: Config, grid: RingGrid,
                    conventional: heightfield.ConventionalParams) -> "HybridParams":
        c, pc, pp = config, config.particles, config.proposed
        g = c.sim.gravity
        r = pc.radius_factor * grid.spacing
        mass = c.rice.density * 4.0 / 3.0 * math.pi * r**3
        k_n = pc.stiffness * mass * g / r
        k_s = pc.shear_stiffness_ratio * k_n
        eta = 2.0 * pc.damping_ratio * math.sqrt(k_n * mass / 2.0)
        k_impact = impact_stiffness(pp.lump_particles * mass, k_n, pc.impact_speed, pc.impact_overlap * r)
        substeps = max(1, math.ceil(c.sim.dt / (0.95 * safe_dt(mass, k_n, k_s, eta))))
        impact_substeps = max(substeps, math.ceil(c.sim.dt / (0.95 * impact_dt(mass, k_n, k_impact, k_s, eta))))
        origin = np.array([0.0, c.pan.height_above_counter, 0.0])
        origin.flags.writeable = False
        scratch = max(grid.max_in_disc(max(pp.conversion_radius, c.metrics.warp_distance)), 64)
        from chahan.grains.pan import thesis_pan

        shape = thesis_pan(c.pan.radius, c.pan.wall_height, c.pan.thickness)
        on_wall = grid.radii[conventional.rim_band] >= grid.radius * (1.0 - 1e-12)
        pan_params = shape.params
        pan_params.flags.writeable = False
        return cls(dt=c.sim.dt, g=g, particle_radius=r, substeps=substeps, impact_substeps=impact_substeps, k_n=k_n,
                   impact_speed=pc.impact_trigger, k_impact=k_impact, k_s=k_s, eta=eta,
                   conversion_radius=pp.conversion_radius, inner_radius=pp.inner_radius_fraction * grid.radius,
                   wall_height=c.pan.wall_height, pan_origin=origin, lump_offsets=lump_offsets(pp.lump_particles, r),
                   contact_cos=pp.contact_cos, mu_bottom=c.rice.mu_kinetic, proposed=pp, particles=pc,
                   counter_half_size=pp.counter_half_size, landed_lifetime=pp.landed_lifetime,
                   scratch_size=scratch, rim_band=conventional.rim_band,
                   rim_direction=conventional.rim_direction,
                   rim_weight=conventional.rim_weight, rim_on_wall=on_wall,
                   rim_length=np.where(on_wall, 2.0 * grid.radius * math.sin(math.pi / (6 * grid.rings)), 0.0),
                   pan_shape=shape, pan_params=pan_params,
                   mu_pan=c.rice.mu_kinetic, ingredient_sphere=pc.ingredient_sphere_fraction,
                   conventional=conventional,
                   settle_passes=c.conventional.collapse_passes if c.conventional.collapse else 0)


def impact_stiffness(mass: float, k_n: float, speed: float, overlap: float) -> float:
    """k_impact [N/m]: what an impact's spring k_n + k_impact needs to stop a body of ``mass``
    [kg] meeting a still particle at ``speed`` [m/s] within ``overlap`` [m] from first contact,
    undamped: M v^2 = (k_n + k_impact) f^2 (the damping takes some off); 0 where the soft spring
    holds it, or at speed 0 (issue 21 point 7; docs/model.md, "Contacts that hold flying rice")."""
    return max(0.0, mass * (speed / overlap) ** 2 - k_n)


def _body_table() -> Table:
    return Table({"body_role": ((), np.int8), "body_particle_count": ((), np.int64), "body_drift": ((3,), np.float64)})


def _lump_table() -> Table:
    return Table({"lump_id": ((), np.int64), "lump_volume": ((), np.float64), "lump_tag": ((), np.int64)})


def _ingredient_table() -> Table:
    """``ingredient_size`` [m]: its real size (as data/ingredients.toml means it; 0: a body of its
    kind's ``cells`` at the lumps' radius, a kind without a shape); ``ingredient_radius`` [m]: its
    spheres'."""
    return Table({"ingredient_id": ((), np.int64), "ingredient_kind": ((), np.int64),
                  "ingredient_vertex": ((), np.int64), "ingredient_size": ((), np.float64),
                  "ingredient_radius": ((), np.float64)})


def _flight_table() -> Table:
    """What has left the pan: ``flight_role`` (LUMP or INGREDIENT), ``flight_id``, the rice
    ``flight_volume`` it carries [m^3] (0 for an ingredient), ``flight_tag``, ``flight_kind``
    (the ingredient kind, -1 for a lump), ``flight_velocity`` (3,) [m/s], ``flight_landed``
    (< 0 flying, else seconds at rest), ``flight_exit`` (2,) pan-frame (x, z) where it left,
    ``flight_spilled`` (counted as spilled: it is outside the rim for good; a lump not yet
    counted may still land in the pan, its rice ``in_flight``), and its ``flight_particles``
    (world frame [m]), ``flight_particle_count`` a body, of radius ``flight_radius`` [m]; an
    ingredient's ``flight_size`` [m] (as ``ingredient_size``; 0 for a lump)."""
    return Table({"flight_role": ((), np.int8), "flight_id": ((), np.int64), "flight_volume": ((), np.float64),
                  "flight_tag": ((), np.int64), "flight_kind": ((), np.int64), "flight_velocity": ((3,), np.float64),
                  "flight_landed": ((), np.float64), "flight_exit": ((2,), np.float64),
                  "flight_spilled": ((), np.bool_), "flight_particle_count": ((), np.int64),
                  "flight_radius": ((), np.float64), "flight_size": ((), np.float64)},
                 members=("flight_particles", (3,), "flight_particle_count"))


class SurfaceParticles:
    """The surface particles of 3.5: one static particle per vertex on the composite
    surface (the first N rows), then rings of them on the pan wall up to Y_S.

    points, velocities: (S, 3) pan frame [m], [m/s]; direction: (S, 2) unit (x, z) from the
    axis (0 at the centre); active: (S,) in contact tests this step; ids: the World's static
    ids; wall_count, wall_per_row: the wall's particles, in rows of evenly spaced angles."""

    def __init__(self, grid: RingGrid, radius: float, wall_height: float):
        n = grid.vertex_count
        r = radius
        rows = max(1, int(round(wall_height / (2.0 * r))))
        ring_radius = grid.radius + r
        per_row = max(6, int(math.ceil(2.0 * math.pi * ring_radius / (2.0 * r))))
        wall = []
        for k in range(rows):
            y = min(r + 2.0 * r * k, wall_height - r) if rows > 1 else wall_height / 2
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
        self.points = points
        self.velocities = np.zeros_like(points)
        xz = points[:, [0, 2]]
        norm = np.hypot(xz[:, 0], xz[:, 1])
        self.direction = np.where(norm[:, None] > 0, xz / np.maximum(norm, 1e-300)[:, None], 0.0)
        self.active = np.zeros(len(points), dtype=bool)
        self.ids = np.zeros(0, dtype=np.int64)
        self.wall_count = len(wall)
        self.wall_per_row = per_row


class HybridState:
    """Everything of the proposed model that changes in time (pan frame unless said).

    base: the conventional model's :class:`~chahan.heightfield.Heightfield` (F), shared with
    the Simulation. composite, previous_composite, display_heights: (N,) [m]. world: the
    particle World of the bodies in the pan (statics: the surface particles). Tables: see the
    module. Conditions of 3.6.2 and 3.8: previous_noise, spawn_tag, steps_since_noise,
    still_steps, previous_centroid. Tallies: step_counts (this step), totals, spilled_volume
    [m^3] and spilled_lumps (since the start), spill_exits (L, 2) where each lump left.
    """

    def __init__(self, params: HybridParams, config: Config, grid: RingGrid, base: heightfield.Heightfield):
        p, pc = params, params.particles
        self.grid = grid
        self.base = base
        self.world = World(radius=p.particle_radius, k_n=p.k_n, k_s=p.k_s, eta=p.eta, mu_s=pc.mu_static,
                           mu_k=pc.mu_kinetic, density=config.rice.density, gravity=(0.0, -p.g, 0.0),
                           dt=p.dt / p.substeps, parallel=None, sort_interval=0, skin=0.0,
                           impact_speed=p.impact_speed, k_impact=p.k_impact)
        # Results are bitwise the same on any thread count; two threads pay off from a few
        # dozen body particles, as a call here is long (docs/bench.md, "parallel threshold").
        # No Verlet lists (skin 0): the surface moves, so the statics' lists go stale every sub-step.
        self.world.parallel_threshold = PARALLEL_FROM
        # the World's sub-steps a model step: the lumps' (p.substeps) until an ingredient of
        # lighter spheres needs shorter ones (bodies.add_ingredient)
        self.substeps = p.substeps
        self.scratch = np.empty(p.scratch_size, dtype=np.int64)
        # (2, N): what the scan line's cuts ask of each vertex, and the share of it they get
        self.cut_scratch = np.empty((2, grid.vertex_count))
        self.query = grid.query_buffers()
        self.surface = SurfaceParticles(grid, p.particle_radius, p.wall_height)
        s = self.surface
        s.ids = self.world.add_static(s.points, s.velocities, active=False)
        n = grid.vertex_count
        self.composite = np.zeros(n)
        self.previous_composite: np.ndarray | None = None
        self.display_heights = np.zeros(n)
        self.bodies, self.lumps = _body_table(), _lump_table()
        self.ingredients, self.flight = _ingredient_table(), _flight_table()
        self.kinds = ingredient_catalogue()
        self.kind_keys = list(self.kinds)
        self.placement = np.random.default_rng(config.noise.seed + 0x1D)
        self.grains_seed = int(config.grains.seed)  # an ingredient's size and turn: as the grains model draws them
        self.landed_rice = np.zeros((0, 3))
        self.landed_volume = np.zeros(0)  # (K,) [m^3] the rice at each landed point (its lump's share)
        self.spill_exits = np.zeros((0, 2))
        self.next_lump_id = 0
        self.next_ingredient_id = 0
        self.spilled_volume = 0.0
        self.spilled_lumps = 0
        self.previous_noise = False
        self.spawn_tag = 0
        self.steps_since_noise = 10**9
        self.still_steps = 0
        self.previous_centroid: tuple[float, float] | None = None
        self.scan: tuple[np.ndarray, np.ndarray] | None = None
        self.generation_points = np.zeros((0, 2))
        self.step_counts = dict.fromkeys(STEP_COUNTS, 0)
        self.totals = dict.fromkeys(STEP_COUNTS, 0) | {"tag_resets": 0, "overflow_waits": 0, "engine_overflows": dict.fromkeys(OVERFLOWS, 0)}
        self.control = None  # this step's Control (world placement of what is in the pan)
        # The pan's place this step and the last (stage "pan motion"): origin (3,) [m] and
        # rotation (3, 3) in the flight's frame, velocity (3,) [m/s], angular velocity (3,)
        # [rad/s] and its rate (3,) [rad/s^2], and the frame's own acceleration (3,) [m/s^2].
        self.pan_origin = p.pan_origin.copy()
        self.pan_orientation = np.eye(3)
        self.pan_velocity = np.zeros(3)
        self.pan_angular_velocity = np.zeros(3)
        self.pan_angular_acceleration = np.zeros(3)
        self.frame_acceleration = np.zeros(3)
        self.previous_pan_origin = self.pan_origin.copy()
        self.previous_pan_orientation = np.eye(3)
        self.previous_pan_velocity = np.zeros(3)
        self.pan_started = False
        self.pan_turn_given = False  # this step's Control gave the angular velocity
        self._layout_cache: tuple[int, tuple[np.ndarray, ...]] | None = None

    # ------------------------------------------------------------------ bodies in the pan
    def add_body(self, role: int, offsets, centre, velocity=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0),
                 density=None, friction=None, radii=None, contact_scale=None) -> int:
        """Add a body to the World and the ``bodies`` table; the caller appends its row of
        ``lumps`` or ``ingredients``. Returns the World's body id."""
        body = self.world.add_body(offsets, centre, velocity=velocity, orientation=orientation, density=density,
                                   friction=friction, radii=radii, contact_scale=contact_scale)
        self.bodies.append(body_role=role, body_particle_count=len(offsets), body_drift=np.zeros(3))
        return body

    def remove_bodies(self, mask) -> None:
        """Remove the bodies of the slot rows ``mask`` (B,) from the World and every table."""
        if not mask.any():
            return
        self.world.remove_bodies(self.world.body_ids()[mask])
        role = self.bodies.body_role
        self.lumps.remove(mask[role == LUMP])
        self.ingredients.remove(mask[role == INGREDIENT])
        self.bodies.remove(mask)

    def remove_lumps(self, mask) -> None:
        """Remove the lumps of ``mask`` (L,) (rows of the lumps table)."""
        rows = np.zeros(self.bodies.count, dtype=bool)
        rows[np.nonzero(self.bodies.body_role == LUMP)[0][mask]] = True
        self.remove_bodies(rows)

    def layout(self) -> tuple[np.ndarray, ...]:
        """Where each body's particles lie in the engine's particle order: (slot (P,) the body
        row of each particle, start (B+1,) the first particle of each body row, role (P,) each
        particle's body's role, ingredient rows (I,), lump rows (L, 1)). Cached until bodies
        come or go."""
        b = self.bodies
        if self._layout_cache is None or self._layout_cache[0] != b.version:
            rows = np.arange(b.count)
            start = np.zeros(b.count + 1, dtype=np.int64)
            np.cumsum(b.body_particle_count, out=start[1:])
            self._layout_cache = (b.version, (np.repeat(rows, b.body_particle_count), start,
                                              np.repeat(b.body_role, b.body_particle_count),
                                              rows[b.body_role == INGREDIENT], rows[b.body_role == LUMP, None]))
        return self._layout_cache[1]

    def particles_of(self, role: int) -> np.ndarray:
        """(P_role, 3) pan-frame positions of the particles of every body of this role."""
        return self.world.particle_positions()[self.layout()[2] == role]

    def particles_by_body(self, role: int) -> list[np.ndarray]:
        counts = self.bodies.body_particle_count[self.bodies.body_role == role]
        return np.split(self.particles_of(role), np.cumsum(counts)[:-1]) if len(counts) else []

    def in_flight_volume(self) -> float:
        """[m^3] the rice of lumps that have left the pan and are not counted as spilled."""
        f = self.flight
        return float(f.flight_volume[(f.flight_role == LUMP) & ~f.flight_spilled].sum())

    def has_ingredients(self) -> bool:
        return bool(self.ingredients.count or (self.flight.flight_role == INGREDIENT).any())
