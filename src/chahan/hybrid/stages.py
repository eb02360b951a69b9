"""The stages of the proposed model (SPEC 4, thesis 3), each a function of (params, state).

The base grid F carries the whole mass in the pan and moves by the conventional model. A share
of it travels as *lumps*: rigid bodies of a few particles cut out of the composite grid along a
scan line when the noise condition holds, moved by contacts with each other and with the rice's
surface particles, returned to the grid when the rice has arrived, or spilled over the rim.
What is drawn is the display grid: the composite grid plus a bump of rice around every lump.

    1. input            -> the apparent gravity (done by the Simulation)
       pan motion       the pan's place, velocity and turn this step     (ours, issue 20)
    2. conventional     -> F, G, D, S and the noise condition            (SPEC 2)
       toss             where the pan throws the rice, it leaves         (ours, issue 20)
    3. composite grid   C = ((V - v') / V) F                            (40)
    4. surface particles on C and the pan wall, velocity = height rate  (3.5)
    5. grid -> lumps    along the scan line through G                   (41)(42), 3.6.2
                        and rice above the downhill wall flows over it  (our second condition, 5)
    6. lump motion      contacts, drift, confinement, spill             (43)-(45)
       flight           what has left the pan, in the world frame, the pan its collider;
                        landing in the pan it returns to F, outside the rim it is spilled
    7. lumps -> grid    lowest tag first, carry-over, residue, reset    (46), 3.8
    8. partition        only the downhill surface in contacts           (47)
    9. display grid     C + a bump per lump                             (48)-(50)

Invariant, every step, to rounding: display volume = base volume = initial - spilled.
Ingredients (issue 8) ride in the same World; the conventional model carrying them runs these
stages without 5 and 7.
"""

from __future__ import annotations

import math

import numpy as np

from chahan.control import angular_velocity_between
from chahan.geometry.kernels import nearest_vertex
from chahan.heightfield import kernels as HK
from chahan.hybrid import kernels as K
from chahan.hybrid.state import INGREDIENT, LUMP, STEP_COUNTS, HybridParams, HybridState

__all__ = ["step", "composite_grid", "update_display", "scan_line", "rotation_y", "yaw_quaternion"]

_NO_POINTS = np.zeros((0, 2))
_NO_POINTS.flags.writeable = False
_NO_FLAGS = np.zeros(0, dtype=np.bool_)
_MAX_LANDED_POINTS = 20000
_KITCHEN_FLOOR = -0.9  # [m] below the counter: where an ingredient that misses it comes to rest
_TIE = 1e-9  # cosines this close to a bound are on it (see surface_particles)
_LUMP_REACH = 3.0  # [r] surface_near_lumps: 2r of contact, r to spare


def step(p: HybridParams, s: HybridState, control, gravity, lumps: bool) -> None:
    """One step of SPEC 4 after the conventional stage (2) has moved F; ``gravity`` is the
    apparent gravity (3,) [m/s^2], pan frame. ``lumps`` False: the conventional model
    carrying ingredients (no stage 5 or 7)."""
    s.step_counts = dict.fromkeys(STEP_COUNTS, 0)
    s.control = control
    pan_motion(p, s, control)                             # the pan's place and motion (ours)
    d = s.base.diagnostics()
    if lumps and p.proposed.toss:
        toss(p, s, control, d)                            # the pan throws the rice (ours, issue 20)
    if lumps and p.proposed.overflow:
        overflow(p, s, d, gravity)                        # 5, the thesis's missing spawn condition (ours)
    composite_grid(s)                                     # 3, (40)
    surface_particles(p, s, d.downhill)                   # 4 and 8, (47)
    reset = tag_reset(p, s, d.noise_condition)            # 3.8 last paragraph
    s.generation_points = _NO_POINTS
    if lumps and d.noise_condition and not reset:
        grid_to_lumps(p, s, d)                            # 5, (41)(42)
    fly(p, s, gravity)                                    # 6, the world frame; 8: leaving the space
    lump_motion(p, s, gravity, d)                         # 6, (43)-(45); ingredients too
    if lumps:
        lumps_to_grid(p, s, d)                            # 7, (46)
    update_display(p, s)                                  # 9, (48)-(50)
    s.previous_noise = d.noise_condition


def pan_motion(p: HybridParams, s: HybridState, control) -> None:
    """Where the pan is this step, in the frame the flight is computed in (issue 20): with the
    Control's place, the world's (the pan-bottom centre at rest plus ``position``, moving at
    ``velocity`` or the place's change over the step); without it (an accelerometer gives none)
    the frame that moves with the pan's centre, the pan there at rest and a free body feeling
    g - a_pan in it (``frame_acceleration``), which is the same motion relative to the pan with
    nothing integrated to drift. The turn: the Control's angular velocity, else the pose's
    change; its rate from the change of the Control's since the last step, where both steps give
    one (a pose set without it, as code and live devices set it, turns but never jerks: a
    tilt set at once would otherwise flick the rim at hundreds of rad/s^2 and throw)."""
    dt = p.dt
    rot = control.orientation
    started = s.pan_started
    s.previous_pan_origin, s.previous_pan_orientation = s.pan_origin, s.pan_orientation
    s.previous_pan_velocity = s.pan_velocity
    if control.position is not None:
        origin = p.pan_origin + control.position
        if control.velocity is not None:
            velocity = np.array(control.velocity)
        else:
            velocity = (origin - s.pan_origin) / dt if started else np.zeros(3)
        s.frame_acceleration = np.zeros(3)
    else:
        origin = p.pan_origin.copy()
        velocity = np.zeros(3)
        s.frame_acceleration = np.array(control.acceleration)
    given = control.angular_velocity is not None
    if given:
        omega = np.array(control.angular_velocity)
    else:
        omega = angular_velocity_between(s.pan_orientation, rot, dt) if started else np.zeros(3)
    jerks = given and s.pan_turn_given and started
    s.pan_angular_acceleration = (omega - s.pan_angular_velocity) / dt if jerks else np.zeros(3)
    s.pan_turn_given = given
    s.pan_origin, s.pan_orientation, s.pan_velocity, s.pan_angular_velocity = origin, np.array(rot), velocity, omega
    if not started:  # the first step: the pan was where it is now
        s.previous_pan_origin, s.previous_pan_orientation = origin, np.array(rot)
        s.previous_pan_velocity = velocity
        s.pan_started = True


def pressing(p: HybridParams, s: HybridState, control) -> tuple[float, np.ndarray]:
    """How hard the pan presses the rice onto itself at a pan-frame point r [m]: the pan's
    normal component of a_point - g [m/s^2], a_point = a + alpha x R r + omega x (omega x R r)
    the acceleration of that point of the pan (the Euler and centrifugal terms of a turning pan,
    where the Control gives its turn; a see-saw toss throws the far side first). Affine in r:
    returns (c, b) with the push c + b . r. Negative: the pan leaves the rice behind."""
    rot = control.orientation
    normal = rot[:, 1]
    omega = s.pan_angular_velocity if s.pan_turn_given else np.zeros(3)  # (pan_motion: a turn given)
    alpha = s.pan_angular_acceleration
    # n . (alpha x W) = W . (n x alpha); n . (omega x (omega x W)) = W . ((n . omega) omega - |omega|^2 n)
    b = rot.T @ (np.cross(normal, alpha) + float(normal @ omega) * omega - float(omega @ omega) * normal)
    return float(np.asarray(control.acceleration) @ normal + p.g * normal[1]), b


def toss(p: HybridParams, s: HybridState, control, d) -> None:
    """Issue 20: where the pan presses the rice with less than nothing (:func:`pressing` < 0:
    the pan accelerates away from it faster than gravity pulls it on), the rice there leaves:
    the lumps in the pan there, and all the rice of the base grid F there, cut into lumps of at
    most V_max (42) each, at most ``toss_lumps_per_step`` a step and N_max alive (the rest waits
    in the grid). Each leaves from where it was at the step's start with the velocity of the pan
    surface there, v + omega x r, and flies (stage ``fly``); its rice leaves F (45) until it
    lands. Ours: the thesis's model cannot throw (its §5)."""
    grid, pp = s.grid, p.proposed
    push, b = pressing(p, s, control)
    # the least push anywhere in the pan, below its rim: positive, and nothing is thrown
    if push - grid.radius * math.hypot(b[0], b[2]) - abs(b[1]) * 2.0 * p.wall_height > 0.0:
        return
    lumps = s.bodies.body_role == LUMP
    centres = s.world.body_positions()[lumps] if s.lumps.count else np.zeros((0, 3))
    thrown = (push + grid.positions @ b[[0, 2]] < 0.0) & (s.base.heights > 0.0)
    leaving = push + centres @ b < 0.0
    if not thrown.any() and not leaving.any():
        return
    rot, origin, velocity = s.previous_pan_orientation, s.previous_pan_origin, s.previous_pan_velocity
    if leaving.any():
        rows = np.nonzero(lumps)[0][leaving]
        positions = s.world.body_positions()
        velocities = s.world.body_velocities() - s.bodies.body_drift
        _lumps_leave(p, s, np.nonzero(leaving)[0], rows, positions, velocities, rot, origin, velocity)
        s.remove_bodies(np.isin(np.arange(s.bodies.count), rows))
    room = min(pp.toss_lumps_per_step, pp.max_lumps - s.lumps.count - _flying_lumps(s))
    if room <= 0 or not thrown.any():
        return
    heights, areas, r = s.base.heights, grid.areas, p.particle_radius
    volume = s.base.target_volume
    scale = (volume - float(s.lumps.lump_volume.sum())) / volume if volume > 0 else 0.0
    q = yaw_quaternion((-d.downhill[1], d.downhill[0]))
    offsets = p.lump_offsets @ rotation_y(q).T
    omega = s.pan_angular_velocity
    taken_total = 0.0
    for _ in range(room):
        held = np.where(thrown, heights * areas, 0.0)
        k = int(np.argmax(held))
        if held[k] <= _LEAST_THROWN:
            break
        x, z = grid.positions[k]
        taken, cx, cz, top = K.toss_cut(heights, areas, thrown, float(x), float(z), p.conversion_radius,
                                        pp.lump_volume_max, s.query, s.scratch)
        if taken <= 0.0:
            break
        taken_total += taken
        centre = np.array([cx, scale * top + r, cz])  # on the rice it came from, clear of the wall
        reach = float(np.hypot(centre[0] + offsets[:, 0], centre[2] + offsets[:, 2]).max()) - (grid.radius - r)
        if reach > 0.0:
            centre[[0, 2]] *= max(0.0, 1.0 - (reach + 1e-9) / max(math.hypot(cx, cz), 1e-12))
        arm = rot @ centre
        members = (centre + offsets) @ rot.T + origin
        launch = velocity + np.cross(omega, arm)
        s.flight.append(members=members, flight_role=LUMP, flight_id=s.next_lump_id, flight_volume=taken,
                        flight_tag=pp.max_tag, flight_kind=-1, flight_velocity=launch, flight_landed=-1.0,
                        flight_exit=(cx, cz), flight_spilled=False, flight_particle_count=len(offsets),
                        flight_radius=r, flight_size=0.0)
        s.next_lump_id += 1
        s.step_counts["tossed"] += 1
        s.totals["tossed"] += 1
    s.base.target_volume = max(volume - taken_total, 0.0)


_LEAST_THROWN = 1e-10  # [m^3] (0.1 mm^3) less rice than this at a vertex stays in the grid


def composite_grid(s: HybridState) -> None:
    """Stage 3, eq. (40): C = ((V - v') / V) F, v' the lumps' volume in the pan. C is written
    from F and never back into it; last step's C becomes ``previous_composite``."""
    volume = s.base.target_volume
    in_lumps = float(s.lumps.lump_volume.sum())
    scale = (volume - in_lumps) / volume if volume > 0 else 0.0
    if s.previous_composite is None:
        np.multiply(s.base.heights, max(scale, 0.0), out=s.composite)
        s.previous_composite = s.composite.copy()
        return
    s.previous_composite, s.composite = s.composite, s.previous_composite  # swap buffers: no copy
    np.multiply(s.base.heights, max(scale, 0.0), out=s.composite)


def surface_particles(p: HybridParams, s: HybridState, downhill) -> None:
    """Stages 4 and 8: the vertex particles sit just under C (their tops on the rice surface,
    or on the pan bottom where C = 0) and move at the height's rate of change (SPEC 4.4
    Decision), so a rising pile pushes lumps up; only those with (P/|P|).S >= U take part in
    contacts (47). Ingredients touch all of the surface near the path their velocity takes
    them along in this step, 2r of contact plus 2r to spare for a velocity that turns within
    the step (a fixed reach let a sloshing pile through: docs/model.md)."""
    surface, r = s.surface, p.particle_radius
    n = s.grid.vertex_count
    K.follow_surface(s.previous_composite, s.composite, r, p.dt, surface.points, surface.velocities)
    # within 1e-9 of U counts in: at U = 0.5 a tilt toward a corner of the mesh puts surface
    # particles exactly on the bound, and rounding alone decided a tilt's and its mirror image's
    surface.active = (surface.direction @ np.array(downhill)) >= p.contact_cos - _TIE
    if s.ingredients.count:
        _, start, _, rows, _ = s.layout()
        world = s.world
        K.activate_near(world.particle_positions(), world.particle_velocities(), start, rows, world.body_positions(),
                        4.0 * r, p.dt, (surface.points[n:], surface.wall_per_row), s.grid.radius, s.query, s.scratch,
                        surface.active, s.ingredients.ingredient_vertex)
    s.world.set_static(surface.ids, surface.points, surface.velocities, active=surface.active)


def surface_near_lumps(p: HybridParams, s: HybridState) -> None:
    """Ours (issue 21): the surface particles a lump may touch in this step take part in its
    contacts whatever (47) says, as the ingredients' do (:func:`surface_particles`): within 3r
    (``_LUMP_REACH``) in plan of the path each of its spheres' velocity (the drift (43) included)
    takes it along in the step, and the wall particles within 3r of it. (47) switches the uphill half of the
    surface off, and after a reversal the scan line (41) through G lies there: the lumps cut on
    it fell through the rice they were cut from to the pan bottom (docs/model.md). Called just
    before the World steps, so lumps cut in this step have their surface too."""
    surface, r = s.surface, p.particle_radius
    n = s.grid.vertex_count
    slot, start, _, _, rows = s.layout()
    world = s.world
    velocities = world.particle_velocities() + s.bodies.body_drift[slot]  # the drift: given, not yet integrated
    nearest = np.empty(len(rows), dtype=np.int64)  # (the vertex under each: not needed here)
    K.activate_near(world.particle_positions(), velocities, start, np.ascontiguousarray(rows[:, 0]),
                    world.body_positions(), _LUMP_REACH * r, p.dt, (surface.points[n:], surface.wall_per_row), s.grid.radius,
                    s.query, s.scratch, surface.active, nearest)
    world.set_static(surface.ids, surface.points, surface.velocities, active=surface.active)


def tag_reset(p: HybridParams, s: HybridState, noise_now: bool) -> bool:
    """3.8: noise now after ``quiet_steps`` steps without it: every tag becomes 0, and this
    step makes no lumps."""
    reset = noise_now and s.steps_since_noise >= p.proposed.quiet_steps
    if reset:
        s.lumps.lump_tag[:] = 0
        s.totals["tag_resets"] += 1
        s.spawn_tag = 0
    s.steps_since_noise = 0 if noise_now else s.steps_since_noise + 1
    return reset


def scan_line(grid_radius: float, d) -> tuple[np.ndarray, np.ndarray] | None:
    """(41): the chord through G parallel to the deformation surface's axis (perpendicular
    to S), clipped to the pan's circle; None when it misses it."""
    g = np.array(d.centroid)
    t = np.array([-d.downhill[1], d.downhill[0]])
    b = float(g @ t)
    disc = b * b - float(g @ g) + grid_radius * grid_radius
    if disc <= 0:
        return None
    root = math.sqrt(disc)
    return g + (-b - root) * t, g + (-b + root) * t


def grid_to_lumps(p: HybridParams, s: HybridState, d) -> None:
    """Stage 5 (3.6): at the points dividing the scan line 1 : I-1, 2 : I-2, ... with
    I = floor(L / 2r), cut a lump out of the composite grid by (42)."""
    pp = p.proposed
    s.spawn_tag = min(s.spawn_tag + 1, pp.max_tag) if s.previous_noise else 0
    chord = scan_line(s.grid.radius, d)
    s.scan = chord
    if chord is None:
        s.generation_points = np.zeros((0, 2))
        return
    a, b = chord
    length = float(np.linalg.norm(b - a))
    count = int(length // (2.0 * p.conversion_radius))
    if count < 2:
        s.generation_points = np.zeros((0, 2))
        return
    fractions = np.arange(1, count) / count
    points = a[None, :] + fractions[:, None] * (b - a)[None, :]
    s.generation_points = points
    direction = (b - a) / length
    room = pp.max_lumps - _flying_lumps(s)  # nothing leaves the pan while lumps are cut
    points = points[:max(room - s.lumps.count, 0)]
    taken = np.empty(len(points))
    # the rice surface at each point before the cuts: where this step's surface particles are
    surface = [s.composite[nearest_vertex(float(x), float(z), s.query, s.scratch)] for x, z in points]
    K.extract_lumps(s.composite, s.grid.areas, points, p.conversion_radius, s.grid.spacing, pp.lump_volume_max, 0.0,
                    s.query, s.scratch, s.cut_scratch, taken)
    for point, volume, top in zip(points, taken, surface):
        cut_lump(p, s, point, direction, s.spawn_tag, taken=float(volume), surface=float(top))


def _flying_lumps(s: HybridState) -> int:
    """Lumps in the air: they hold N_max's slots with the lumps in the pan. One at rest on the
    counter is scenery (it waits ``landed_lifetime`` to become landed rice) and holds none: on
    main, 100 landed lumps stalled the spill for their 2 s (issue 21, point 9)."""
    f = s.flight
    return int(((f.flight_role == LUMP) & (f.flight_landed < 0.0)).sum())


def overflow(p: HybridParams, s: HybridState, d, gravity) -> None:
    """The second spawn condition the thesis asks for (5: "an over-full pan does not spill
    until it is tilted"), as a flux (ours, issue 21 point 5): where the composite rice at the
    lip (the rim ring, on the wall) on the downhill arc stands above the wall, it flows over as
    over a weir, the volume flux per unit length of rim

        q = c_w sqrt(g_y) H^(3/2)       [m^2/s], H = C - Y_S the head at the lip,

    g_y the apparent gravity along the pan's normal (the heightfield's "down"), c_w
    ``overflow_coefficient`` ((2/3)^(3/2), the broad-crested weir's); the step's outflow is
    dt sum(q l) over the downhill rim vertices, l the rim's length each stands for, so it does
    not depend on the mesh spacing. It is taken from the rice above the wall on the downhill
    part of the rim band, each vertex in proportion to what it holds there (at most all of it),
    out of F and F's target volume (base = display = the rice in the pan), and flies from just
    outside the lip, outward at the weir's mean speed q / H, as lumps of the existing kind (at
    most ``overflow_lumps_per_step`` a step, each the outflow of a part of the arc); they are
    counted spilled outside the rim (``land_or_spill``). With N_max lumps already in the pan
    and the air, the rice waits in the grid."""
    pp = p.proposed
    g_y = -float(gravity[1])
    volume = s.base.target_volume
    if g_y <= 0.0 or volume <= 0.0 or pp.overflow_lumps_per_step <= 0:
        return
    band, heights = p.rim_band, s.base.heights
    downhill = (p.rim_direction @ np.array(d.downhill)) >= pp.contact_cos - _TIE
    scale = max((volume - float(s.lumps.lump_volume.sum())) / volume, 0.0)
    head = scale * heights[band] - p.wall_height
    over = downhill & (head > 0.0)
    if not over.any():
        return
    room = min(pp.overflow_lumps_per_step, pp.max_lumps - s.lumps.count - _flying_lumps(s))
    if room <= 0:
        s.totals["overflow_waits"] += 1
        return
    # the rate: q at the lip (the rim ring, on the wall), over the rim's length there
    lip_head = np.where(over & p.rim_on_wall, head, 0.0)
    rate = pp.overflow_coefficient * math.sqrt(g_y) * float(lip_head ** 1.5 @ p.rim_length)  # [m^3/s]
    vertices, h = band[over], head[over]
    excess = h * s.grid.areas[vertices] * p.rim_weight[over]  # [m^3] what stands above the wall there
    total = min(rate * p.dt, float(excess.sum()))
    if total <= _LEAST_THROWN:
        return
    leaving = excess * (total / float(excess.sum()))  # [m^3], each in proportion to what it holds above
    heights[vertices] = np.maximum(heights[vertices] - leaving / s.grid.areas[vertices], 0.0)
    s.base.target_volume = max(volume - total, 0.0)
    # carriers: the arc split by angle into parts of equal outflow, one lump each
    direction = p.rim_direction[over]
    angle = np.arctan2(direction[:, 1], direction[:, 0]) - math.atan2(d.downhill[1], d.downhill[0])
    angle = (angle + math.pi) % (2.0 * math.pi) - math.pi
    order = np.argsort(angle, kind="stable")
    count = int(min(room, max(1, math.ceil(total / pp.lump_volume_max)), len(order)))
    part = np.minimum((np.cumsum(leaving[order]) - 0.5 * leaving[order]) * count / total, count - 1).astype(int)
    rot, origin, pan_velocity = s.pan_orientation, s.pan_origin, s.pan_velocity
    r, lip = p.particle_radius, s.grid.radius + p.pan_shape.thickness + p.particle_radius
    first = s.flight.count
    carried = np.bincount(part, weights=leaving[order], minlength=count)  # [m^3] each carrier's
    heads = np.bincount(part, weights=(leaving * h)[order], minlength=count)  # the source's head, for q / H
    for k in range(count):
        v = float(carried[k])
        if v <= 0.0:
            continue
        mine = order[part == k]
        mean = (direction[mine] * leaving[mine, None]).sum(axis=0)
        out = mean / max(math.hypot(mean[0], mean[1]), 1e-12)  # the part's outflow's azimuth
        centre = np.array([lip * out[0], p.wall_height, lip * out[1]])
        offsets = p.lump_offsets @ rotation_y(yaw_quaternion((-out[1], out[0]))).T  # along the lip
        speed = pp.overflow_coefficient * math.sqrt(g_y * float(heads[k]) / v)  # q / H at the part's mean head
        launch = _world_velocities(s, centre[None, :], np.array([[out[0], 0.0, out[1]]]) * speed, rot,
                                   pan_velocity)[0]
        s.flight.append(members=(centre + offsets) @ rot.T + origin, flight_role=LUMP, flight_id=s.next_lump_id,
                        flight_volume=v, flight_tag=pp.max_tag, flight_kind=-1, flight_velocity=launch,
                        flight_landed=-1.0, flight_exit=(centre[0], centre[2]), flight_spilled=False,
                        flight_particle_count=len(offsets), flight_radius=r, flight_size=0.0)
        s.spill_exits = np.concatenate([s.spill_exits, [[centre[0], centre[2]]]])
        s.next_lump_id += 1
        s.step_counts["overflowed"] += 1
        s.totals["overflowed"] += 1
    f = s.flight
    K.clear_pan(f.flight_particles, f.member_start(), f.flight_velocity, first, p.pan_params, rot, origin,
                pan_velocity, s.pan_angular_velocity, p.mu_pan, f.flight_radius)


def cut_lump(p: HybridParams, s: HybridState, point, direction, tag, velocity=(0.0, 0.0, 0.0), floor=0.0,
             taken=None, surface=None) -> None:
    """(42): take up to ``lump_volume_max`` of rice above ``floor`` around ``point`` out of C
    (or, given ``taken`` [m^3], that much already taken there) and make it a lump on the surface
    there, lifted clear of lumps already there by at most two layers; a spot buried deeper keeps
    its rice in the grid (never an overlap, never a tower). The surface is C before the cut
    (``surface`` [m], given when the cut is made already): this step's surface particles stand
    there, and a lump put on the cut rice would start inside them by the cut's depth and be
    thrown out of it (issue 21: up at 0.9 m/s with the impact rule's stiff contacts); it settles onto the cut
    rice as the surface particles follow C next step."""
    grid, r = s.grid, p.particle_radius
    nearest = nearest_vertex(float(point[0]), float(point[1]), s.query, s.scratch)
    if surface is None:
        surface = float(s.composite[nearest])
    if taken is None:
        taken = K.extract_lump(s.composite, grid.areas, float(point[0]), float(point[1]), p.conversion_radius,
                               grid.spacing, p.proposed.lump_volume_max, floor, s.query, s.scratch)
    if taken <= 0.0:
        return
    q = yaw_quaternion(direction)
    rot = rotation_y(q)
    centre = np.array([point[0], surface + r, point[1]])
    existing = s.world.particle_positions()
    for _ in range(3):
        mine = centre + p.lump_offsets @ rot.T
        if K.min_distance(existing, mine) >= 1.98 * r:
            break
        centre[1] += 2.0 * r
    else:
        K.deposit_lump(s.composite, grid.areas, float(point[0]), float(point[1]), p.conversion_radius, taken,
                       s.query, s.scratch)
        return
    s.add_body(LUMP, p.lump_offsets, centre, velocity=velocity, orientation=q)
    s.lumps.append(lump_id=s.next_lump_id, lump_volume=taken, lump_tag=tag)
    s.next_lump_id += 1
    s.step_counts["grid_to_lump"] += 1
    s.totals["grid_to_lump"] += 1


def lump_motion(p: HybridParams, s: HybridState, gravity, d) -> None:
    """Stage 6: contacts give each lump its velocity H_n; lumps within R' also move with the
    bulk, v = H_n + (G_n - G_{n-1}) T_v (43) (a carried velocity that does not build up: it is
    taken off again after the step); the pan bottom and wall keep the lumps in; a lump beyond
    R' and at or above Y_S spills (44), and the pan loses its volume (45). Ingredients move in
    the same World: carried with the bulk only while they lie on rice (they ride on it), held
    by the same bottom and wall, spilled by the same rule."""
    g = d.centroid
    moved = np.zeros(3)
    if s.previous_centroid is not None:
        dx, dz = g[0] - s.previous_centroid[0], g[1] - s.previous_centroid[1]
        moved = np.array([dx, 0.0, dz]) * p.proposed.drift_gain
        speed = float(np.hypot(dx, dz)) / p.dt
        s.still_steps = s.still_steps + 1 if speed < p.proposed.stop_speed else 0
    s.previous_centroid = g
    s.world.set_gravity(gravity)
    if s.bodies.count == 0:
        return
    velocities = s.world.body_velocities()
    rows = s.layout()[3]
    K.add_drift(s.world.body_positions(), velocities, s.bodies.body_drift, moved, p.inner_radius, rows,
                on_rice(p, s) if len(rows) else _NO_FLAGS)
    s.world.set_body_velocities(None, velocities)  # every body, in slot order
    if p.proposed.surface_near_lumps and s.lumps.count:
        surface_near_lumps(p, s)                          # ours: (47) must not drop a lump through the rice
    substeps = s.substeps                                 # the lumps', or an ingredient's shorter ones
    if p.k_impact > 0.0 and impact_ahead(p, s, gravity):
        substeps = max(substeps, p.impact_substeps)       # ours: an impact's sub-steps (issue 21 point 7)
    s.world.set_time_step(p.dt / substeps)
    s.world.step(substeps)
    overflows = s.totals["engine_overflows"]
    for name, count in s.world.overflow_counts().items():
        overflows[name] += count  # the engine's fallbacks, reported with the run's totals
    spill(p, s, confine(p, s, abs(float(gravity[1]))))


def impact_ahead(p: HybridParams, s: HybridState, gravity) -> bool:
    """Whether a body particle and a partner may meet in this step closing faster than the impact
    speed (``particles.impact_trigger``), so that the World must take an impact's sub-steps (ours,
    issue 21 point 7; :func:`kernels.impact_ahead`). An OR over pairs, each tested alike from either
    side: the same for a run and its mirror image."""
    st = s.world.state
    return K.impact_ahead(st.particle_position, st.particle_velocity, st.particle_body, st.particle_count,
                          st.static_position, st.static_velocity, st.static_active, st.static_count,
                          p.particle_radius, p.dt, p.impact_speed, float(np.linalg.norm(gravity)) * p.dt)


def on_rice(p: HybridParams, s: HybridState) -> np.ndarray:
    """(I,) bool: the ingredient's lowest sphere is within a diameter of the rice surface
    under its centre (``ingredient_vertex``, found by stage 4), and there is rice there."""
    _, start, _, rows, _ = s.layout()
    out = np.empty(len(rows), dtype=np.bool_)
    K.ingredients_on_rice(s.world.particle_positions(), start, rows, s.ingredients.ingredient_vertex, s.composite,
                          p.particle_radius, s.world.particle_radii(), out)
    return out


def confine(p: HybridParams, s: HybridState, g_normal: float) -> np.ndarray:
    """Keep every body on the pan bottom (y >= r) and inside the wall below Y_S, with the
    rice's kinetic friction mu' on the bottom (``g_normal`` [m/s^2] the gravity into it): the
    surface particles do this where they take part in contacts (47), this holds where they do
    not. Returns the bodies' positions (B, 3) after it, as the engine holds them."""
    world = s.world
    positions = world.body_positions()
    velocities = world.body_velocities()
    fixed = np.zeros(len(positions), dtype=np.bool_)
    particles = world.particle_positions()
    count = K.confine_bodies(particles, s.layout()[0], positions, velocities, world.particle_radii(),
                             s.grid.radius, p.wall_height, p.mu_bottom, g_normal, p.dt, fixed)
    if s.ingredients.count:
        count += _on_the_rice(p, s, particles, positions, velocities, fixed, g_normal)
    if count:
        ids = world.body_ids()[fixed]
        world.set_body_positions(ids, positions[fixed])
        world.set_body_velocities(ids, velocities[fixed])
    return positions


def _on_the_rice(p: HybridParams, s: HybridState, particles, positions, velocities, fixed, g_normal) -> int:
    """Ours (issue 21 point 8): an ingredient's sphere's centre stays above the surface particles'
    centres, a lump radius under the rice surface (C at the vertex nearest it). The surface
    particles are the lumps' size and a grid spacing apart (6 mm spheres 12 mm apart at n = 10):
    a real-size piece smaller than their gaps (a 5-8 mm carrot dice) fell between them to the pan
    bottom. (A piece resting in a hollow between them has its centres above theirs, and is left
    to them: lifted higher it lost their friction and slid down a 10 degree tilt, 29 mm in 2 s.)
    The body is lifted clear and
    its velocity into the rice removed and its sliding slowed by the rice's kinetic friction
    (``particles.mu_kinetic``, ``g_normal`` into it), as :func:`confine` does at the bottom;
    where there is no rice (C < r/2) the bottom holds it. ``particles`` (P, 3), ``positions``, ``velocities`` (B,
    3) and ``fixed`` (B,) as :func:`confine` has them, in place. Returns how many it lifted."""
    slot, _, role, _, _ = s.layout()
    mine = np.nonzero(role == INGREDIENT)[0]
    spheres = particles[mine]
    heights = s.composite[s.grid.nearest_vertices(spheres[:, [0, 2]])]
    r = p.particle_radius
    under = np.where(heights > 0.5 * r, heights - r - spheres[:, 1], 0.0)
    lift = np.zeros(len(positions))
    np.maximum.at(lift, slot[mine], under)
    lifted = lift > 0.0
    positions[lifted, 1] += lift[lifted]
    velocities[lifted, 1] = np.maximum(velocities[lifted, 1], 0.0)
    speed = np.hypot(velocities[lifted, 0], velocities[lifted, 2])
    keep = np.maximum(0.0, 1.0 - p.particles.mu_kinetic * g_normal * p.dt / np.maximum(speed, 1e-300))
    velocities[lifted, 0] *= keep
    velocities[lifted, 2] *= keep
    newly = lifted & ~fixed
    fixed |= lifted
    return int(newly.sum())


def spill(p: HybridParams, s: HybridState, positions: np.ndarray) -> None:
    """(44): r' > R' and height >= Y_S -> the body leaves the pan into the flight table; for a
    lump (45) V' = V - v_i, applied to F by a uniform rescale (an ingredient carries no rice).
    positions: (B, 3) the bodies' centres."""
    out = np.empty(len(positions), dtype=np.bool_)
    if not K.beyond_rim(positions, p.inner_radius, p.wall_height, out):
        return
    rot, origin, pan_velocity = s.pan_orientation, s.pan_origin, s.pan_velocity
    velocities = s.world.body_velocities() - s.bodies.body_drift
    role = s.bodies.body_role
    lumps = role == LUMP
    first = s.flight.count
    leaving = np.nonzero(out[lumps])[0]
    if len(leaving):
        rows = np.nonzero(lumps)[0][leaving]
        s.spill_exits = np.concatenate([s.spill_exits, positions[rows][:, [0, 2]]])
        _lumps_leave(p, s, leaving, rows, positions, velocities, rot, origin, pan_velocity)
    ings = role == INGREDIENT
    going = np.nonzero(out[ings])[0]
    if len(going):
        rows = np.nonzero(ings)[0][going]
        particles = s.particles_by_body(INGREDIENT)
        t = s.ingredients
        world = _world_velocities(s, positions[rows], velocities[rows], rot, pan_velocity)
        for k, row, v in zip(going, rows, world):
            s.flight.append(members=particles[k] @ rot.T + origin, flight_role=INGREDIENT,
                            flight_id=t.ingredient_id[k], flight_volume=0.0, flight_tag=0,
                            flight_kind=t.ingredient_kind[k], flight_velocity=v,
                            flight_landed=-1.0, flight_exit=positions[row, [0, 2]], flight_spilled=True,
                            flight_particle_count=len(particles[k]), flight_radius=t.ingredient_radius[k],
                            flight_size=t.ingredient_size[k])
    s.remove_bodies(out)
    f = s.flight  # the World's wall ends at Y_S; what leaves over it may overlap the rim's lip
    K.clear_pan(f.flight_particles, f.member_start(), f.flight_velocity, first, p.pan_params, rot, origin,
                pan_velocity, s.pan_angular_velocity, p.mu_pan, f.flight_radius)


def _world_velocities(s, positions, velocities, rot, pan_velocity) -> np.ndarray:
    """(B, 3) world velocities [m/s] of bodies at pan-frame ``positions`` (B, 3) moving at
    ``velocities`` (B, 3) in the pan: their own, turned, plus the pan's there, v + omega x r."""
    arms = positions @ rot.T
    return velocities @ rot.T + pan_velocity[None, :] + np.cross(s.pan_angular_velocity, arms)


def _lumps_leave(p, s, leaving, pan_rows, positions, velocities, rot, origin, pan_velocity) -> None:
    """The lumps ``leaving`` (rows of the lumps table; ``pan_rows`` their body rows) leave the
    pan for the flight table, at the pan's pose ``rot``, ``origin`` and its velocity: their rice
    leaves F (45, a uniform rescale, as (40) spreads it), flying, not yet spilled (``fly``
    decides). The caller removes their bodies."""
    t = s.lumps
    k = len(p.lump_offsets)
    particles = s.particles_of(LUMP).reshape(t.count, k, 3)
    volume = float(t.lump_volume[leaving].sum())
    count = len(leaving)
    s.flight.append(rows=count, members=particles[leaving] @ rot.T + origin, flight_role=np.full(count, LUMP),
                    flight_id=t.lump_id[leaving], flight_volume=t.lump_volume[leaving],
                    flight_tag=t.lump_tag[leaving], flight_kind=np.full(count, -1),
                    flight_velocity=_world_velocities(s, positions[pan_rows], velocities[pan_rows], rot,
                                                      pan_velocity),
                    flight_landed=np.full(count, -1.0), flight_exit=positions[pan_rows][:, [0, 2]],
                    flight_spilled=np.zeros(count, dtype=bool), flight_particle_count=np.full(count, k),
                    flight_radius=np.full(count, p.particle_radius), flight_size=np.zeros(count))
    old = s.base.target_volume
    new = max(old - volume, 0.0)
    s.base.target_volume = new
    s.base.heights *= (new / old) if old > 0 else 0.0


def fly(p: HybridParams, s: HybridState, apparent) -> None:
    """What has left the pan flies under gravity in the world frame (``pan_motion``'s frame)
    from the pan's last pose to this one, the pan's metal its collider (the thesis's cylinder
    as a PanShape, exact distance, in sub-steps of at most half a radius relative to it). A
    lump not yet counted as spilled that comes down onto the rice inside the rim lands: its rice
    returns to F (46's spread, volume exact) and it is gone; one whose centre is outside the
    wall and below the rim, or that lands anywhere else, is spilled (45's volume: counted now).
    Spilled rice lands on the counter (y = 0, within ``counter_half_size``) and rests there
    ``landed_lifetime`` before it is removed, as is one that leaves the simulated space (its rice
    stays in the spilled volume, and landed rice stays drawn). An ingredient stays where it lands,
    on the counter or on the kitchen floor 0.9 m below it: it is never lost from the report.
    ``apparent``: the step's apparent gravity (3,), pan frame, that rice landing heaps under."""
    f = s.flight
    if f.count == 0:
        return
    gone = np.empty(f.count, dtype=np.bool_)
    keeps = f.flight_role == INGREDIENT
    free = (f.flight_role == LUMP) & ~f.flight_spilled
    gravity = np.tile(np.array([0.0, -p.g, 0.0]), (f.count, 1))
    gravity[free] -= s.frame_acceleration  # may still land in the pan: its frame's (pan_motion)
    if K.fly(f.flight_particles, f.member_start(), f.flight_velocity, f.flight_landed, keeps, gravity, p.dt,
             f.flight_radius, (p.counter_half_size, p.landed_lifetime, _KITCHEN_FLOOR), _pan_path(p, s, gravity),
             gone):
        free_gone = gone & free
        if free_gone.any():
            _count_spilled(s, free_gone)
        rested = gone & (f.flight_landed >= 0)
        if rested.any():
            at_rest = np.repeat(rested, f.flight_particle_count)
            s.landed_rice = np.concatenate([s.landed_rice, f.flight_particles[at_rest]])
            s.landed_rice = s.landed_rice[-_MAX_LANDED_POINTS:]
            share = np.repeat(f.flight_volume / np.maximum(f.flight_particle_count, 1), f.flight_particle_count)
            s.landed_volume = np.concatenate([s.landed_volume, share[at_rest]])[-_MAX_LANDED_POINTS:]
        f.remove(gone)
    if ((f.flight_role == LUMP) & ~f.flight_spilled).any():
        land_or_spill(p, s, apparent)


def _pan_path(p: HybridParams, s: HybridState, gravity: np.ndarray):
    """The pan through this step for :func:`chahan.hybrid.kernels.fly`: (params, rotations
    (K, 3, 3), origins (K, 3), velocities (K, 3), omega (3,), mu) at the end of each of K
    sub-steps, K enough that nothing moves more than half its radius against the pan in one.
    ``gravity`` (F, 3) [m/s^2]: what the flying bodies fall under through the step; a body's
    speed is bounded by its speed at the step's start plus |gravity| dt (issue 21's soak: a
    lump tossed at rest under 8 g fell 12 mm in one sub-step, through the 3 mm wall). The
    count is held below :data:`_MAX_FLIGHT_SUBSTEPS` only as a guard against a runaway input;
    every turn a pose can make (pi in a step) and a body at tens of m/s stay well under it."""
    f, dt = s.flight, p.dt
    rot0, rot1 = s.previous_pan_orientation, s.pan_orientation
    turn = angular_velocity_between(rot0, rot1, 1.0)  # the rotation vector over the step
    angle = float(np.linalg.norm(turn))
    omega = turn / dt
    up = f.flight_landed < 0
    speed = (float(np.abs(f.flight_velocity[up]).max(initial=0.0)) * math.sqrt(3.0)
             + float(np.sqrt((gravity[up] ** 2).sum(axis=1)).max(initial=0.0)) * dt
             + float(np.linalg.norm(s.pan_velocity)) + float(np.linalg.norm(s.previous_pan_velocity))
             + angle / dt * 2.0 * s.grid.radius)
    # half the smallest flying sphere's radius (an ingredient's are smaller than a lump's)
    radius = min(p.particle_radius, float(f.flight_radius[up].min(initial=p.particle_radius)))
    count = int(min(max(math.ceil(speed * dt / (0.5 * radius)), 1), _MAX_FLIGHT_SUBSTEPS))
    t = (np.arange(count) + 1.0) / count
    if angle > 0.0:  # Rodrigues' rotation by angle t about the step's axis, then the last pose
        u = turn / angle
        cross = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        a = angle * t
        turns = (np.eye(3)[None] + np.sin(a)[:, None, None] * cross[None]
                 + (1.0 - np.cos(a))[:, None, None] * (cross @ cross)[None])
        rotations = turns @ rot0
    else:
        rotations = np.repeat(rot1[None], count, axis=0)
    origins = s.previous_pan_origin[None, :] + t[:, None] * (s.pan_origin - s.previous_pan_origin)[None, :]
    velocities = s.previous_pan_velocity[None, :] + t[:, None] * (s.pan_velocity - s.previous_pan_velocity)[None, :]
    return p.pan_params, rotations, origins, velocities, omega, p.mu_pan


# A guard against a runaway input, not a budget: the sub-steps a step needs are whatever keeps
# each one under half a radius. At 64 (until issue 21's seed-24 soak) a snap turning the pan
# 113 deg in a step (the wall sweeping at ~28 m/s) with lumps flying at up to 14 m/s was held to
# 64 where it needed ~300, the wall moved ~8 mm against a lump in one, past its 7.5 mm to the
# metal's mid-surface, and the push-out left a sphere 6.8 mm in the metal. 4096 covers a turn of
# pi at R = 0.12 m (251 at r = 6 mm) plus bodies at up to ~700 m/s against the pan, and spheres
# down to 1 mm radius (the smallest an ingredient may have) at the turns and speeds the soak makes.
_MAX_FLIGHT_SUBSTEPS = 4096
_LANDING_SLACK = 1e-6  # [r]


def land_or_spill(p: HybridParams, s: HybridState, gravity) -> None:
    """The lumps in flight not yet counted, at the pan's pose now: one inside the rim, its
    lowest sphere at or under the rice surface (the composite grid, or the bottom) and not
    moving away from the pan, has landed: its rice returns to F and C around it (46's spread,
    so display = base, exactly), and it is gone. One whose centre is beyond the wall's outside
    and below the rim can no longer fall in: it is spilled. Rice that lands heaps at its angle
    of repose within the step, on its own, under ``gravity``: flying lumps do not meet one
    another, so a portion tossed together comes down on one spot (the soak, seed 27: 84 lumps,
    234 cm^3, on a 7 x 3 cm patch, a column 295 mm high), and the conventional stage's collapse,
    bounded to an avalanche's speed, took five steps to bring it down."""
    f, grid, r = s.flight, s.grid, p.particle_radius
    rot, origin = s.pan_orientation, s.pan_origin
    free = np.nonzero((f.flight_role == LUMP) & ~f.flight_spilled)[0]
    start = f.member_start()
    landed = np.zeros(f.count, dtype=bool)
    outside = np.zeros(f.count, dtype=bool)
    rim = grid.radius
    thickness = p.pan_shape.thickness
    deposit = None  # the rice landing this step, heaped on its own before it joins F and C
    for k in free:
        pan = (f.flight_particles[start[k]:start[k + 1]] - origin) @ rot
        centre = pan.mean(axis=0)
        rho = math.hypot(centre[0], centre[2])
        if rho < rim and centre[1] > 0.0 and f.flight_landed[k] < 0:
            metal = s.pan_velocity + np.cross(s.pan_angular_velocity, centre @ rot.T)
            away = float(((f.flight_velocity[k] - metal) @ rot)[1])
            vertex = nearest_vertex(float(centre[0]), float(centre[2]), s.query, s.scratch)
            # within _LANDING_SLACK of the surface: the pan's metal puts a sphere resting on the bare
            # bottom at r plus rounding, and such a lump never landed (the spill scenario kept
            # 264 cm^3 in flight on the bottom for good)
            landed[k] = away <= 0.0 and pan[:, 1].min() - r <= s.composite[vertex] + _LANDING_SLACK * r
        else:  # beside the pan below its rim, under its bottom, or come to rest on the counter
            outside[k] = ((rho > rim + thickness and centre[1] < p.wall_height) or centre[1] < -thickness
                          or f.flight_landed[k] >= 0)
        if landed[k]:
            volume = float(f.flight_volume[k])
            if deposit is None:
                deposit = np.zeros(grid.vertex_count)
            K.deposit_lump(deposit, grid.areas, float(centre[0]), float(centre[2]), p.conversion_radius, volume,
                           s.query, s.scratch)
            s.base.target_volume += volume
    if outside.any():
        _count_spilled(s, outside)
        f.flight_spilled[outside] = True
    if landed.any():
        n = int(landed.sum())
        s.step_counts["caught"] += n
        s.totals["caught"] += n
        f.remove(landed)
        if p.settle_passes > 0:
            # the landed rice alone: the rest keeps the collapse's avalanche speed, so a toss's
            # jerk does not reshape the whole pile within the step (docs/model.md)
            c = p.conventional
            HK.collapse_under(deposit, grid.areas, *grid.edge_arrays(), float(gravity[0]), float(gravity[1]),
                              float(gravity[2]), c.packed, p.settle_passes, c.scratch, c.moves, c.before)
        s.base.heights += deposit
        s.composite += deposit


def _count_spilled(s: HybridState, rows) -> None:
    """The lumps of flight ``rows`` (bool (F,)) are spilled now: their rice counts."""
    f = s.flight
    n = int(rows.sum())
    s.spilled_volume += float(f.flight_volume[rows].sum())
    s.spilled_lumps += n
    s.step_counts["spilled"] += n
    s.totals["spilled"] += n


def rice_has_arrived(p: HybridParams, s: HybridState, d) -> bool:
    """3.8's trigger: the deformation surface has left the pan (|D| > R) or, SPEC's Decision,
    the base centroid has been still for ``stop_steps`` steps."""
    return math.hypot(*d.surface_centre) > s.grid.radius or s.still_steps >= p.proposed.stop_steps


def lumps_to_grid(p: HybridParams, s: HybridState, d) -> None:
    """Stage 7 (3.8): of the lumps with tag < t only those with the lowest tag are tested; one
    converts when the base grid holds more than its volume within r of it (sum y_j A_j > v_i),
    adding v_i over the composite vertices there (46); one that fails gets tag + 1 (at most
    T_tag). Lumps with tag >= t stay: the material for spills."""
    t = s.lumps
    if t.count == 0 or not rice_has_arrived(p, s, d):
        return
    pp = p.proposed
    candidates = t.lump_tag < pp.residual_tag
    if not candidates.any():
        return
    lowest = t.lump_tag[candidates].min()
    tested = np.nonzero(candidates & (t.lump_tag == lowest))[0]
    positions = s.world.body_positions()[s.bodies.body_role == LUMP]
    grid = s.grid
    convert = np.zeros(t.count, dtype=bool)
    for k in tested:
        x, z = float(positions[k, 0]), float(positions[k, 2])
        held = K.volume_within(s.base.heights, grid.areas, x, z, p.conversion_radius, s.query, s.scratch)
        if held > t.lump_volume[k]:
            K.deposit_lump(s.composite, grid.areas, x, z, p.conversion_radius, float(t.lump_volume[k]), s.query,
                           s.scratch)
            convert[k] = True
        else:
            t.lump_tag[k] = min(t.lump_tag[k] + 1, pp.max_tag)
    if convert.any():
        s.remove_lumps(convert)
        n = int(convert.sum())
        s.step_counts["lump_to_grid"] += n
        s.totals["lump_to_grid"] += n


def update_display(p: HybridParams, s: HybridState) -> None:
    """Stage 9, (48)-(50): the display grid is C plus a bump of each lump's volume."""
    grid = s.grid
    np.copyto(s.display_heights, s.composite)
    if s.lumps.count:
        xz = s.world.body_positions()[s.layout()[4], [0, 2]]  # (L, 2), contiguous
        K.add_lump_display(s.display_heights, grid.areas, xz, s.lumps.lump_volume, p.conversion_radius,
                           grid.spacing, s.query, s.scratch)


def yaw_quaternion(direction_xz) -> tuple[float, float, float, float]:
    """Quaternion (s, x, y, z) turning the body x axis onto (dx, 0, dz)."""
    phi = math.atan2(-direction_xz[1], direction_xz[0])
    return (math.cos(0.5 * phi), 0.0, math.sin(0.5 * phi), 0.0)


def rotation_y(q) -> np.ndarray:
    s, y = q[0], q[2]
    c = 1.0 - 2.0 * y * y
    sn = 2.0 * s * y
    return np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
