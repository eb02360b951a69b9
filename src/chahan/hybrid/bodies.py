"""Bodies the user adds and what a viewer or a report reads of the proposed model's state."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from chahan.errors import UserError
from chahan.hybrid import kernels as K
from chahan.hybrid.state import INGREDIENT, LUMP, HybridParams, HybridState
from chahan.particles.world import safe_dt

__all__ = ["add_ingredient", "add_landed_ingredient", "lump_list", "ingredient_list", "IN_PAN", "FLYING", "SPILLED",
           "ingredient_body"]


def ingredient_body(p: HybridParams, s: HybridState, kind: str, ident: int):
    """The body of ingredient ``ident`` of ``kind`` (issue 21 point 8): its kind's real shape at a
    size drawn in the kind's range and turned at random, by the grains model's seed and draws
    (``grains.seed``, the id), so a piece is the same size in every model; built of spheres of
    ``p.ingredient_sphere`` times its size (``particles.ingredient_sphere_fraction``), at most the
    lumps' radius (:func:`chahan.grains.ingredients.body_shape`). Returns (size [m],
    sphere radius [m], BodyShape or None, quaternion (4,), density [kg/m^3] of its spheres that
    gives the body its real mass: the shape's volume times the kind's density). A kind without a
    shape (another catalogue): its ``cells`` at the lumps' radius, size 0."""
    spec = s.kinds[kind]
    if spec.shape is None:
        return 0.0, p.particle_radius, None, np.array([1.0, 0.0, 0.0, 0.0]), spec.density
    from chahan.grains.ingredients import body_shape

    rng = np.random.default_rng([s.grains_seed, 7919, ident])
    size = float(rng.uniform(*spec.size))
    q = rng.normal(size=4)
    if spec.shape == "ball" and 0.5 * size <= p.particle_radius:  # a pea: one sphere is its shape
        radius = 0.5 * size
        shape = _one_ball(size)
    else:
        radius = min(p.ingredient_sphere * size, p.particle_radius, 0.5 * size)
        shape = body_shape(spec.shape, size, radius)
    sphere_volume = len(shape.rest) * 4.0 / 3.0 * math.pi * radius ** 3
    return size, radius, shape, q / np.linalg.norm(q), spec.density * shape.volume / sphere_volume


def _one_ball(size: float):
    """A ball of diameter ``size`` [m] as one sphere (what body_shape's "ball" draws)."""
    from chahan.grains.ingredients import BodyShape

    return BodyShape(np.zeros((1, 3)), math.pi / 6.0 * size ** 3, size, 0.5 * size, np.zeros(3),
                     math.pi * size ** 2)


def _sub_steps_for(p: HybridParams, s: HybridState, sphere_mass: float) -> None:
    """The World's dt rule from its lightest sphere (``sphere_mass`` [kg] over its contact
    scale): shorter sub-steps when an ingredient's spheres need them (the lumps' own stay where
    there are none, bit for bit). With the contacts scaled by the spheres' mass
    (:func:`add_ingredient`) none does; the rule stays for a caller that scales less."""
    need = max(1, math.ceil(p.dt / (0.95 * safe_dt(sphere_mass, p.k_n, p.k_s, p.eta))))
    if need > s.substeps:
        s.substeps = need
        s.world.set_time_step(p.dt / need)


def _rotation(q) -> np.ndarray:
    from chahan.particles.world import _rotation as rotation

    return rotation(np.asarray(q, dtype=float))

IN_PAN = "in_pan"
FLYING = "flying"  # thrown or over the wall, not yet landed in the pan or counted as spilled
SPILLED = "spilled"


def add_ingredient(p: HybridParams, s: HybridState, kind: str, position=None) -> int:
    """Drop an ingredient of ``kind`` into the pan; returns its id. ``position``: pan-frame
    (x, z) or (x, y, z) [m] of its centre; None: a random spot within 0.7 R (seeded by
    ``noise.seed``), dropped from one particle diameter above the rice. A spot already taken
    stacks it above what is there."""
    if kind not in s.kinds:
        raise UserError(f"ingredient kind {kind!r} is not known; kinds: {', '.join(s.kinds)}")
    spec = s.kinds[kind]
    r = p.particle_radius
    size, radius, shape, q, density = ingredient_body(p, s, kind, s.next_ingredient_id)
    if shape is None:
        body_offsets, radii = spec.offsets(r), None
        offsets = body_offsets
    else:  # the body frame is the drawn mesh's; turned by q in the pan
        body_offsets, radii = shape.rest, np.full(len(shape.rest), radius)
        offsets = body_offsets @ _rotation(q).T
        # its contacts scaled by its spheres' mass over a lump sphere's: every contact lasts as
        # long and is damped as much as two lump spheres' (issue 21 point 8, docs/model.md)
        scale = density * 4.0 / 3.0 * math.pi * radius ** 3 / s.world.params.particle_mass
        _sub_steps_for(p, s, s.world.params.particle_mass)
    existing = s.world.particle_positions()
    for attempt in range(50):
        if position is None:
            rho = 0.7 * s.grid.radius * math.sqrt(s.placement.random())
            phi = 2.0 * math.pi * s.placement.random()
            x, z, y = rho * math.cos(phi), rho * math.sin(phi), None
        else:
            v = [float(c) for c in position]
            if len(v) not in (2, 3) or not all(math.isfinite(c) for c in v):
                raise UserError(f"ingredient position {position!r}: expected finite (x, z) or (x, y, z) [m]")
            x, z = v[0], v[-1]
            y = v[1] if len(v) == 3 else None
        if y is None:
            y = float(s.display_heights[s.grid.nearest_vertices([[x, z]])[0]]) - offsets[:, 1].min() + radius + 2.0 * r
        centre = np.array([x, y, z])
        if K.min_distance(existing, centre + offsets) >= r + radius:
            break
        if position is not None:
            centre[1] += 2.0 * r * (attempt + 1)
            if K.min_distance(existing, centre + offsets) >= r + radius:
                break
    s.add_body(INGREDIENT, body_offsets, centre, density=density, friction=(spec.mu_static, spec.mu_kinetic),
               orientation=q, radii=radii, contact_scale=None if shape is None else scale)
    s.ingredients.append(ingredient_id=s.next_ingredient_id, ingredient_kind=s.kind_keys.index(kind),
                         ingredient_vertex=0, ingredient_size=size, ingredient_radius=radius)
    s.next_ingredient_id += 1
    return int(s.ingredients.ingredient_id[-1])


def add_landed_ingredient(p: HybridParams, s: HybridState, kind: str, world) -> int:
    """An ingredient of ``kind`` at rest on the counter (y = 0) at the world point ``world``
    (3,) [m], as one that spilled and landed there; returns its id."""
    if kind not in s.kinds:
        raise UserError(f"ingredient kind {kind!r} is not known; kinds: {', '.join(s.kinds)}")
    ident = s.next_ingredient_id
    size, radius, shape, q, _ = ingredient_body(p, s, kind, ident)
    offsets = s.kinds[kind].offsets(p.particle_radius) if shape is None else shape.rest @ _rotation(q).T
    centre = np.array([float(world[0]), radius - offsets[:, 1].min(), float(world[-1])])
    members = centre + offsets
    s.flight.append(members=members, flight_role=INGREDIENT, flight_id=ident, flight_volume=0.0, flight_tag=0,
                    flight_kind=s.kind_keys.index(kind), flight_velocity=np.zeros(3), flight_landed=0.0,
                    flight_exit=np.array([float(world[0]), float(world[-1])]), flight_particle_count=len(offsets),
                    flight_radius=radius, flight_size=size, flight_spilled=True)
    s.next_ingredient_id += 1
    return ident


def _placement(p: HybridParams, s: HybridState) -> tuple[np.ndarray, np.ndarray]:
    rot = s.control.orientation if s.control is not None else np.eye(3)
    return rot, s.pan_origin


def _flying(s: HybridState, role: int):
    """(row, particles) of each body of ``role`` that has left the pan, in the order it left."""
    f = s.flight
    start = f.member_start()
    for k in np.nonzero(f.flight_role == role)[0]:
        yield k, f.flight_particles[start[k]:start[k + 1]]


def lump_list(p: HybridParams, s: HybridState) -> list[dict[str, Any]]:
    """Every lump alive: those in the pan (slot order), then those that have left it (``state``
    ``flying`` until it lands in the pan or is outside the rim for good, then ``spilled``)."""
    rot, origin = _placement(p, s)
    t, out = s.lumps, []
    if t.count:
        pan = s.particles_of(LUMP).reshape(t.count, len(p.lump_offsets), 3)
        for k in range(t.count):
            out.append({"id": int(t.lump_id[k]), "positions": pan[k] @ rot.T + origin,
                        "pan_positions": pan[k].copy(), "volume": float(t.lump_volume[k]),
                        "tag": int(t.lump_tag[k]), "state": IN_PAN})
    f = s.flight
    for k, particles in _flying(s, LUMP):
        world = particles.copy()
        out.append({"id": int(f.flight_id[k]), "positions": world, "pan_positions": (world - origin) @ rot,
                    "volume": float(f.flight_volume[k]), "tag": int(f.flight_tag[k]),
                    "state": SPILLED if f.flight_spilled[k] else FLYING})
    return out


def _shape_of(s: HybridState, kind: str, size: float, radius: float):
    """The BodyShape of a piece of ``kind`` at ``size`` [m] of spheres of ``radius`` [m] (cached)."""
    key = (kind, size, radius)
    cache = s.__dict__.setdefault("_shapes", {})
    if key not in cache:
        from chahan.grains.ingredients import body_shape

        shape = s.kinds[kind].shape
        cache[key] = _one_ball(size) if shape == "ball" and radius == 0.5 * size else body_shape(shape, size, radius)
    return cache[key]


def _fitted_rotation(rest: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) that best carries ``rest`` (n, 3, about its mean) onto ``points``
    (n, 3) (Kabsch): a flying piece's pose, which the flight does not keep."""
    h = rest.T @ (points - points.mean(axis=0))
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def ingredient_list(p: HybridParams, s: HybridState) -> list[dict[str, Any]]:
    """Every ingredient, in the pan or spilled, by id: id, kind, positions (world),
    pan_positions, state, colour, ``size`` [m] and ``radius`` [m] of its spheres; one at its
    real size (a kind with a shape) also its pose for drawing it in its shape: ``rotation`` (3,
    3) body -> world, ``centre`` (3,) [m] world (the drawn mesh's origin), ``scale`` [m per unit
    of the kind's mesh], as the grains model gives them."""
    rot, origin = _placement(p, s)
    out = []
    t = s.ingredients
    world = s.world
    ids = world.body_ids()[s.layout()[3]] if t.count else ()
    for k, pan in enumerate(s.particles_by_body(INGREDIENT)):
        kind = s.kind_keys[t.ingredient_kind[k]]
        item = {"id": int(t.ingredient_id[k]), "kind": kind, "positions": pan @ rot.T + origin,
                "pan_positions": pan.copy(), "state": IN_PAN, "colour": s.kinds[kind].colour,
                "size": float(t.ingredient_size[k]), "radius": float(t.ingredient_radius[k])}
        if t.ingredient_size[k] > 0.0:
            shape = _shape_of(s, kind, float(t.ingredient_size[k]), float(t.ingredient_radius[k]))
            body = int(ids[k])
            turn = world.body_rotation(body)
            item.update(rotation=rot @ turn, centre=(world.body_position(body) + turn @ shape.mesh_offset) @ rot.T
                        + origin, scale=shape.mesh_scale)
        out.append(item)
    f = s.flight
    for k, particles in _flying(s, INGREDIENT):
        points = particles.copy()
        kind = s.kind_keys[f.flight_kind[k]]
        item = {"id": int(f.flight_id[k]), "kind": kind, "positions": points,
                "pan_positions": (points - origin) @ rot, "state": SPILLED, "colour": s.kinds[kind].colour,
                "size": float(f.flight_size[k]), "radius": float(f.flight_radius[k])}
        if f.flight_size[k] > 0.0:
            shape = _shape_of(s, kind, float(f.flight_size[k]), float(f.flight_radius[k]))
            turn = _fitted_rotation(shape.rest, points)
            item.update(rotation=turn, centre=points.mean(axis=0) + turn @ shape.mesh_offset, scale=shape.mesh_scale)
        out.append(item)
    return sorted(out, key=lambda i: i["id"])


def ingredient_places(s: HybridState) -> tuple[np.ndarray, ...]:
    """The heat's input, without building dicts: ids (K,), kind indices (K,) into
    ``s.kind_keys``, and pan-frame lowest and highest sphere-centre heights (K,) [m] and centre
    (K, 3) [m] of each ingredient in the pan, then of each that has left it (NaN); each one's
    size (K,) [m] (0: its kind's middle size) and its spheres' radius (K,) [m]."""
    t, f = s.ingredients, s.flight
    flying = np.nonzero(f.flight_role == INGREDIENT)[0]
    counts = s.bodies.body_particle_count[s.bodies.body_role == INGREDIENT]
    k = len(counts)
    low, high, centre = np.full(k + len(flying), np.nan), np.full(k + len(flying), np.nan), \
        np.full((k + len(flying), 3), np.nan)
    if k:
        pan = s.particles_of(INGREDIENT)
        start = np.r_[0, np.cumsum(counts)[:-1]]
        low[:k] = np.minimum.reduceat(pan[:, 1], start)
        high[:k] = np.maximum.reduceat(pan[:, 1], start)
        centre[:k] = np.add.reduceat(pan, start, axis=0) / counts[:, None]
    ids = np.r_[t.ingredient_id[:k], f.flight_id[flying]].astype(np.int64)
    kinds = np.r_[t.ingredient_kind[:k], f.flight_kind[flying]].astype(np.int64)
    sizes = np.r_[t.ingredient_size[:k], f.flight_size[flying]]
    radii = np.r_[t.ingredient_radius[:k], f.flight_radius[flying]]
    return ids, kinds, low, high, centre, sizes, radii


def ingredient_counts(s: HybridState) -> dict[str, dict[str, int]]:
    """{"in_pan": {kind: count}, "spilled": {kind: count}}."""
    in_pan = {k: 0 for k in s.kind_keys}
    for k in s.ingredients.ingredient_kind:
        in_pan[s.kind_keys[k]] += 1
    spilled = {k: 0 for k in s.kind_keys}
    f = s.flight
    for k in f.flight_kind[f.flight_role == INGREDIENT]:
        spilled[s.kind_keys[k]] += 1
    return {"in_pan": in_pan, "spilled": spilled}
