"""One frame's worth of what the simulation shows: a snapshot the renderer draws.

The renderer reads only a :class:`FrameView`, never the simulation itself, so tests can
draw known states (a hand-made heightfield, fake lumps) without running a model.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

__all__ = ["FrameView", "DEFAULT_PARTICLE_RADIUS", "GRAIN_LENGTH", "GRAIN_WIDTH", "GRAIN_PACKING", "INGREDIENT_GLOSS", "RICE_WHITE", "grain_colours", "fried_rice_colours", "ShapedBodies"]

DEFAULT_PARTICLE_RADIUS = 0.006  # [m] until Simulation.particle_radius exists
# How wet and shiny each kind of ingredient looks (0 matt .. 1 glossy); other kinds get the default.
INGREDIENT_GLOSS = {"egg": 0.45, "shrimp": 0.85, "pea": 0.95, "peas": 0.95, "carrot": 0.7, "default": 0.7}
RICE_WHITE = (0.96, 0.94, 0.88)  # cooked short-grain rice: ivory, not paper white
# The grains a lump's rice is drawn as, until a simulation gives its config's (grains.length,
# grains.width, grains.packing: the grains model's, chahan.config).
GRAIN_LENGTH, GRAIN_WIDTH, GRAIN_PACKING = 0.005, 0.0025, 0.6


def grain_colours(count: int, indices: np.ndarray | None = None) -> np.ndarray:
    """Default grain colours (count, 3) in 0..1: :data:`RICE_WHITE`, each grain a little lighter
    or darker and warmer or cooler, from its index alone (``indices`` (count,), default 0..count-1),
    so a grain keeps its shade frame to frame."""
    i = np.arange(count, dtype=np.float64) if indices is None else np.asarray(indices, dtype=np.float64)
    k = (i * 0.6180339887) % 1.0
    w = (i * 0.7548776662 + 0.31) % 1.0
    c = np.asarray(RICE_WHITE) * (0.93 + 0.10 * k)[:, None]
    c[:, 2] *= 0.96 + 0.06 * w
    return np.clip(c, 0.0, 1.0)


# The heightfield's rice (shaders.GRAIN_BAKE_FS): fried rice, soy- and egg-tinted, a few grains
# soy-browned. A lump's grains are drawn in it, so the rice cut from the surface looks the same.
FRIED_RICE, SOY_BROWNED, SOY_SHARE = (0.95, 0.84, 0.60), (0.72, 0.50, 0.28), 0.035


def fried_rice_colours(indices: np.ndarray) -> np.ndarray:
    """Colours (G, 3) in 0..1 of grains of the heightfield's rice, each from its index ``indices``
    (G,): :data:`FRIED_RICE` x (0.90 + 0.16 k), k in [0, 1) from the index, and a share
    :data:`SOY_SHARE` of them soy-browned, as the surface's grain texture has them."""
    i = np.asarray(indices, dtype=np.float64)
    k = (i * 0.6180339887 + 0.5) % 1.0
    w = (i * 0.7548776662 + 0.31) % 1.0
    c = np.asarray(FRIED_RICE) * (0.90 + 0.16 * k)[:, None]
    c[w < SOY_SHARE] = SOY_BROWNED
    return np.clip(c, 0.0, 1.0)


# Doneness (browning 0..1, chahan.grains.heat) -> the grain's colour: ivory, golden at a half,
# dark brown when fully browned; a burnt grain is near black.
DONENESS_COLOURS = np.array([RICE_WHITE, (0.93, 0.72, 0.36), (0.46, 0.26, 0.11)])
BURNT_COLOUR = (0.13, 0.10, 0.08)


def doneness_colours(doneness: np.ndarray, burnt: np.ndarray | None = None) -> np.ndarray:
    """Colours (G, 3) of grains whose browning is ``doneness`` (G,) in [0, 1] (and ``burnt``
    (G,) bool): :func:`grain_colours`' shades carried from ivory through golden to dark."""
    b = np.clip(np.asarray(doneness, dtype=np.float64), 0.0, 1.0)
    u = 2.0 * b
    lo = np.minimum(u.astype(np.int64), 1)
    f = (u - lo)[:, None]
    base = DONENESS_COLOURS[lo] * (1.0 - f) + DONENESS_COLOURS[lo + 1] * f
    if burnt is not None:
        base[np.asarray(burnt, dtype=bool)] = BURNT_COLOUR
    return np.clip(base * (grain_colours(len(b)) / np.asarray(RICE_WHITE)), 0.0, 1.0)


@dataclass
class ShapedBodies:
    """The ingredients of one kind drawn in its shape: world pose of each body (positions =
    cells * r @ rotations.T + centres), its colour and a seed for its own irregularity;
    ``scales`` (B,) [m per mesh unit] where a body is drawn at its own size (the grains
    model's real-size ingredients), else None: the particle radius."""

    rotations: np.ndarray   # (B, 3, 3) body -> world
    centres: np.ndarray     # (B, 3) world [m]
    colours: np.ndarray     # (B, 3) 0..1
    seeds: np.ndarray       # (B,) 0..1, from the body's id
    scales: np.ndarray | None = None


@dataclass
class FrameView:
    """What to draw.

    heights: (N,) display heights [m] on the grid the renderer was built for (ignored, and may be
        None, when ``grains`` is given).
    orientation: (3, 3) pan-local -> world rotation.
    pan_origin: (3,) world position of the pan-bottom centre [m].
    lumps: dicts with ``pan_positions`` (P, 3) pan frame, ``positions`` (P, 3) world [m],
        ``state`` ("in_pan", "flying" or "spilled") and optionally ``id``, ``tag``, ``volume``
        [m^3]. A lump with a ``volume`` is drawn as the grains that rice holds
        (:meth:`lump_grains`); one without (a hand-made frame) as its particles' spheres.
    ingredients: ``Simulation.ingredients()``: dicts as lumps, plus ``kind`` ("egg", "shrimp",
        "pea", "carrot", ...) and ``colour`` (r, g, b) in 0..1; made of spheres of ``particle_radius``,
        the built-in kinds' cells (drawn in their shape, :meth:`ingredient_shapes`); or, with
        ``rotation`` (3, 3) world, ``centre`` (3,) world [m] and ``scale`` [m per mesh unit]
        (the grains model's, at their real size), drawn in their shape at that pose.
    particle_radius: [m] of a lump particle.
    overlay: :meth:`Simulation.overlay` (pan frame), or None.
    grains: None, or every grain (the grains model): a dict with ``centres`` (G, 3) world [m],
        ``axes`` (G, 3) unit, world, ``length`` and ``width`` [m], optionally ``colours``
        (G, 3) in 0..1 (default :func:`grain_colours`). Drawn instead of the rice surface;
        landed grains are in the same arrays.
    pan_shape: None (the cylindrical pan of ``pan.radius`` and ``pan.wall_height``), or a
        :class:`chahan.grains.pan.PanShape` to draw instead (pan frame origin: the inner
        bottom's centre).
    ghost: None, or a second pan of the same shape drawn translucent at (rotation (3, 3),
        origin (3,) world [m]): a teacher's pan replaying a trace beside the learner's.
    landed: (L, 3) world [m] spilled rice at rest below the pan, a point a particle of the lump
        it was; ``landed_volumes`` (L,) [m^3] the rice at each (drawn as grains), or None
        (drawn as spheres of ``particle_radius``).
    grain_length, grain_width [m], packing: the grains a lump's rice is drawn as
        (``grains.length``, ``grains.width``, ``grains.packing``).
    """

    heights: np.ndarray | None = None
    orientation: np.ndarray = field(default_factory=lambda: np.eye(3))
    pan_origin: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.15, 0.0]))
    lumps: list[dict[str, Any]] = field(default_factory=list)
    particle_radius: float = DEFAULT_PARTICLE_RADIUS
    overlay: dict[str, Any] | None = None
    landed: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (L, 3) world [m] rice at rest below
    ingredients: list[dict[str, Any]] = field(default_factory=list)
    grains: dict[str, Any] | None = None
    pan_shape: Any = None
    ghost: tuple[np.ndarray, np.ndarray] | None = None  # a second, translucent pan: (rotation, origin)
    landed_volumes: np.ndarray | None = None  # (L,) [m^3] the rice at each landed point
    grain_length: float = GRAIN_LENGTH
    grain_width: float = GRAIN_WIDTH
    packing: float = GRAIN_PACKING

    @classmethod
    def from_simulation(cls, sim, pan_offset=None, overlay: bool = False) -> "FrameView":
        """Snapshot ``sim``; ``pan_offset`` (3,) [m] shifts the drawn pan (a device's push) unless
        the model moves its pan itself (``sim.pan_moves``).

        A model that simulates every grain gives them as ``sim.drawn_grains()`` (the ``grains``
        dict, or None); ``sim.pan_shape`` is the pan drawn (a stand-in without one: the cylinder)."""
        origin = np.asarray(sim.pan_origin, dtype=float)
        g = sim.config.grains
        landed_volumes = sim.landed_volumes() if hasattr(sim, "landed_volumes") else None
        if pan_offset is not None and not getattr(sim, "pan_moves", False):
            origin = origin + np.asarray(pan_offset, dtype=float)
        grains = sim.drawn_grains() if hasattr(sim, "drawn_grains") else None
        # Every grain drawn: no rice surface, so no heights to bin (3 ms at 11 000 grains),
        # unless the overlay stands its marks on them.
        heights = None if grains is not None and not overlay else np.asarray(sim.heights, dtype=float)
        return cls(
            heights=heights,
            orientation=np.asarray(sim.control.orientation, dtype=float),
            pan_origin=origin,
            lumps=sim.lumps(),
            particle_radius=float(sim.particle_radius),
            overlay=sim.overlay() if overlay else None,
            landed=np.asarray(sim.landed_rice(), dtype=float).reshape(-1, 3),
            ingredients=sim.ingredients(),
            grains=grains,
            pan_shape=getattr(sim, "pan_shape", None),
            landed_volumes=None if landed_volumes is None else np.asarray(landed_volumes, dtype=float),
            grain_length=float(g.length), grain_width=float(g.width), packing=float(g.packing),
        )

    def detached(self) -> "FrameView":
        """A copy that shares no array with the simulation it was taken from, so the
        simulation may step while it is drawn (chahan.app.pipeline)."""
        def copy(value):
            if isinstance(value, np.ndarray):
                return value.copy()
            if isinstance(value, dict):
                return {k: copy(v) for k, v in value.items()}
            if isinstance(value, (list, tuple)):
                return type(value)(copy(v) for v in value)
            return value

        return replace(self, **{f: copy(getattr(self, f)) for f in self.__dataclass_fields__})

    def model_matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = self.orientation
        m[:3, 3] = self.pan_origin
        return m

    def pan_to_world(self, points) -> np.ndarray:
        """Pan-frame points (K, 3) [m] to world (K, 3)."""
        return np.asarray(points, dtype=float).reshape(-1, 3) @ self.orientation.T + self.pan_origin

    def _place(self, body: dict) -> tuple[np.ndarray, bool]:
        """World centres (P, 3) of one lump's or ingredient's spheres, and whether it is spilled."""
        if body.get("state") == "spilled":
            p = np.array(body["positions"], dtype=float).reshape(-1, 3)
            p[:, 1] = np.maximum(p[:, 1], self.particle_radius)
            return p, True
        return self.pan_to_world(body["pan_positions"]), False

    def ingredient_particles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World centres (P, 3) of every ingredient sphere, its colour (P, 3) and gloss (P,).

        Placed as lumps are: in the pan from the pan-frame positions, spilled ones from the
        world positions, kept above the counter.
        """
        centres, colours, gloss = [], [], []
        for body in self.ingredients:
            p, _ = self._place(body)
            centres.append(p)
            colours.append(np.tile(np.clip(np.asarray(body.get("colour", (0.9, 0.5, 0.3)), dtype=float)[:3], 0, 1),
                                   (len(p), 1)))
            g = INGREDIENT_GLOSS.get(str(body.get("kind", "")).lower(), INGREDIENT_GLOSS["default"])
            gloss.append(np.full(len(p), g))
        if not centres:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        return np.concatenate(centres), np.concatenate(colours), np.concatenate(gloss)

    def ingredient_shapes(self) -> tuple[dict[str, ShapedBodies], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The ingredients to draw in their shape, by kind (``ingredient_meshes.SHAPES``), and
        the spheres of the rest (as :meth:`ingredient_particles` gives them) to draw as balls.

        Each body's pose is fitted to its spheres (Kabsch): in the pan to the pan-frame
        positions, then carried by the drawn pan; spilled to the world positions, lifted whole
        so that no sphere is below the counter. A body whose spheres do not fit its kind's cells
        (another catalogue, a hand-made list) is drawn as balls.
        """
        from chahan.render.ingredient_meshes import SHAPES, body_cells, fit_poses

        r = self.particle_radius
        groups: dict[str, list[tuple[np.ndarray, dict]]] = {}
        rest = []
        posed: dict[str, list[dict]] = {}
        for body in self.ingredients:
            kind = str(body.get("kind", "")).lower()
            if "rotation" in body and kind in SHAPES:  # posed by its model, at its own size
                posed.setdefault(kind, []).append(body)
                continue
            cells = body_cells(kind) if kind in SHAPES else None
            spilled = body.get("state") == "spilled"
            p = np.asarray(body["positions"] if spilled else body["pan_positions"], dtype=float).reshape(-1, 3)
            if cells is None or len(cells) != len(p):
                rest.append(body)
                continue
            groups.setdefault(kind, []).append((p, body))
        shapes = {}
        for kind, members in groups.items():
            cells = body_cells(kind) * r
            rot, t, residual = fit_poses(cells, np.stack([p for p, _ in members]))
            ok = residual <= 0.05 * r
            spilled = np.array([b.get("state") == "spilled" for _, b in members])
            world_rot = np.where(spilled[:, None, None], rot, np.einsum("ij,bjk->bik", self.orientation, rot))
            world_t = np.where(spilled[:, None], t, t @ self.orientation.T + self.pan_origin)
            low = np.array([p[:, 1].min() for p, _ in members])
            world_t[:, 1] += np.where(spilled, np.maximum(0.0, r - low), 0.0)
            rest += [b for (_, b), good in zip(members, ok) if not good]
            if not ok.any():
                continue
            colours = np.array([np.clip(np.asarray(b.get("colour", (0.9, 0.5, 0.3)), dtype=float)[:3], 0, 1)
                                for _, b in members])
            ids = np.array([float(b.get("id", k)) for k, (_, b) in enumerate(members)])
            shapes[kind] = ShapedBodies(world_rot[ok], world_t[ok], colours[ok], ((ids * 0.6180339887 + 0.13) % 1.0)[ok])
        for kind, members in posed.items():
            ids = np.array([float(b.get("id", k)) for k, b in enumerate(members)])
            shapes[kind] = ShapedBodies(
                np.stack([np.asarray(b["rotation"], dtype=float) for b in members]),
                np.stack([np.asarray(b["centre"], dtype=float) for b in members]),
                np.array([np.clip(np.asarray(b.get("colour", (0.9, 0.5, 0.3)), dtype=float)[:3], 0, 1)
                          for b in members]),
                (ids * 0.6180339887 + 0.13) % 1.0,
                np.array([float(b["scale"]) for b in members]))
        return shapes, replace(self, ingredients=rest).ingredient_particles()

    def lump_particles(self) -> tuple[np.ndarray, np.ndarray]:
        """World centres (P, 3) of the lump particles drawn as spheres, and whether each is
        spilled (P,) bool: the lumps without a ``volume`` (a hand-made frame), and the landed
        rice when ``landed_volumes`` is None; the rest is drawn as grains (:meth:`lump_grains`).

        Lumps in the pan are placed from their pan-frame positions, so they move with the
        drawn pan; spilled lumps use their world positions, kept above the counter (y >= r).
        """
        centres, spilled = [], []
        for lump in self.lumps:
            if lump.get("volume") is not None:
                continue
            p, out = self._place(lump)
            centres.append(p)
            spilled.append(np.full(len(p), out, dtype=bool))
        if len(self.landed) and self.landed_volumes is None:
            p = self.landed.copy()
            p[:, 1] = np.maximum(p[:, 1], self.particle_radius)
            centres.append(p)
            spilled.append(np.ones(len(p), dtype=bool))
        if not centres:
            return np.zeros((0, 3)), np.zeros(0, dtype=bool)
        return np.concatenate(centres), np.concatenate(spilled)

    def lump_grains(self) -> dict[str, Any] | None:
        """The rice of the lumps (those with a ``volume``) and of the landed points (with
        ``landed_volumes``) as grains (:mod:`chahan.render.lump_grains`): a dict as
        :attr:`grains` (``centres``, ``axes`` (G, 3) world, ``length``, ``width``, ``colours``: the
        heightfield's rice, :func:`fried_rice_colours`),
        plus ``volume`` [m^3] the bulk they are drawn as (grains x grain volume / packing) and
        ``rice_volume`` [m^3] what the lumps and points hold; None when there are none."""
        from chahan.render.lump_grains import lumps_as_grains, position_keys

        r = self.particle_radius
        world_up, pan_up = np.array([0.0, 1.0, 0.0]), self.orientation[:, 1]
        groups: dict[int, list] = {}  # particles a lump -> (key, volume, world points, up)
        held = 0.0
        for k, lump in enumerate(self.lumps):
            volume = lump.get("volume")
            if volume is None:
                continue
            held += float(volume)
            p, out = self._place(lump)
            groups.setdefault(len(p), []).append((int(lump.get("id", k)), float(volume), p,
                                                   world_up if out else pan_up))
        parts = []
        if len(self.landed) and self.landed_volumes is not None:  # one a particle: no frame to turn
            v = np.asarray(self.landed_volumes, dtype=float).reshape(-1)
            held += float(v.sum())
            p = self.landed.copy()
            p[:, 1] = np.maximum(p[:, 1], r)
            parts.append(lumps_as_grains(position_keys(p), v, p[:, None], np.tile(world_up, (len(p), 1)), r,
                                         self.packing, self.grain_length, self.grain_width))
        if not groups and not parts:
            return None
        parts += [lumps_as_grains([m[0] for m in members], [m[1] for m in members], np.stack([m[2] for m in members]),
                                 np.stack([m[3] for m in members]), r, self.packing, self.grain_length,
                                 self.grain_width) for members in groups.values()]
        centres, axes, shades = (np.concatenate([part[i] for part in parts]) for i in range(3))
        from chahan.grains.solver import grain_volume

        return {"centres": centres, "axes": axes, "length": self.grain_length, "width": self.grain_width,
                "colours": fried_rice_colours(shades),
                "volume": len(centres) * grain_volume(self.grain_length, self.grain_width) / self.packing,
                "rice_volume": held}

    def drawn_grains(self) -> dict[str, Any] | None:
        """Every grain to draw: :attr:`grains` (the grains model's) and the lumps' rice
        (:meth:`lump_grains`) in one dict, or None when there are none."""
        lumps = self.lump_grains()
        if lumps is None:
            return self.grains
        if self.grains is None or not len(self.grains["centres"]):
            return lumps
        g = self.grains
        colours = g.get("colours")
        if colours is None:
            colours = (doneness_colours(g["doneness"], g.get("burnt")) if g.get("doneness") is not None
                       else grain_colours(len(g["centres"])))
        return {"centres": np.concatenate([np.asarray(g["centres"]).reshape(-1, 3), lumps["centres"]]),
                "axes": np.concatenate([np.asarray(g["axes"]).reshape(-1, 3), lumps["axes"]]),
                "length": g["length"], "width": g["width"],
                "colours": np.concatenate([np.asarray(colours).reshape(-1, 3), lumps["colours"]])}
