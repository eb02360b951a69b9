"""Every grain of the portion, in the world frame, in a pan that moves.

:class:`GrainParams` is what does not change in time (validated, with units), :class:`GrainState`
the arrays that do, and :class:`GrainSolver` steps one by the other: each model step the caller
gives the pan's pose at the end of the step and its velocity then, and the pan sweeps from its
last pose to that one through the sub-steps (translation: cubic Hermite on the two positions and
velocities, so a pan accelerated within the step moves as it did; rotation: slerp). The grains
feel the pan only through contact, so inertia, sloshing and lift-off are the physics', not an
apparent-gravity rule's.

World frame: y up, the counter the plane y = ``counter_height`` (0); the pan starts where the
caller puts it (from config: its bottom ``pan.height_above_counter`` above the counter).
A grain is two spheres (particles 2g and 2g + 1); its centre is their midpoint and its axis
their difference. Method and parameters: docs/grains.md; the kernels: :mod:`.kernels`.

Ingredients (:meth:`GrainSolver.add_body`) are rigid bodies of spheres of the grains' radius,
two to a slot after the grains' slots (a slot whose id is the grain count or more), so the
partner lists, the renumbering, the colouring and the contact kernels treat them as grains;
the body stages keep each rigid (:mod:`.rigid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from chahan.grains import kernels, rigid
from chahan.grains.pan import PanShape, distance, distances, pan_from_config

__all__ = ["GrainParams", "GrainState", "GrainSolver", "grain_count_for", "grain_volume",
           "poses_through_step", "BODY_ARRAYS"]

# the ingredients' arrays saved with the state (their layout: kernels.BodyTables)
BODY_ARRAYS = ("sphere_body", "body_rest", "body_start", "body_reach", "body_inv_inertia",
               "body_inv_mass", "body_pair_mu", "body_pan_mu", "body_quat", "body_state",
               "body_pan_push", "body_pan_load")


def grain_volume(length: float, width: float) -> float:
    """Volume [m^3] of one grain: an ellipsoid of ``length`` x ``width`` x ``width`` [m]
    (5 x 2.5 x 2.5 mm: 16.4 mm^3; the two spheres of the width, end to end, hold the same
    when the length is twice the width)."""
    return math.pi / 6.0 * length * width * width


def grain_count_for(volume: float, packing: float, length: float, width: float) -> int:
    """Grains in a portion of bulk ``volume`` [m^3] at ``packing``: volume * packing / grain."""
    return max(1, int(round(volume * packing / grain_volume(length, width))))


@dataclass(frozen=True)
class GrainParams:
    """What does not change in time.

    grain_count: grains. radius [m]: of each grain's two spheres (half the width).
    rest_length [m]: distance between their centres (length - width). mu_s, mu_k: grain on
    grain. pan_mu_s, pan_mu_k: grain on pan. substeps, iterations: of the solver a step of
    dt [s] (iterations: Gauss-Seidel passes). gravity (3,) [m/s^2], world.
    stabilise_passes: of pre-stabilisation a sub-step (Macklin et al. 2014 section 4.4). counter_height [m]: the counter plane's y. skin [m]: partner lists hold pairs within
    2r + skin and are rebuilt once some particle has moved half of it. speed_limit [m/s]:
    no particle moves faster (a guard; no cook throws rice at 10 m/s). stack_scale [1/m]:
    shock propagation's k (a particle's inverse mass in the contact shares exp(k h), h its
    height); with a finite rest_speed [m/s], between particles at rest only: a pair of two
    grains' spheres moving faster than that relative to the pan shares half and half
    (kernels.stack_weights; inf, off, by default: 0.02 makes the pile at 25 deg but breaks
    the toss, docs/grains.md). pan: its shape.
    """

    grain_count: int
    radius: float
    rest_length: float
    mu_s: float = 0.5
    mu_k: float = 0.4
    pan_mu_s: float = 0.3
    pan_mu_k: float = 0.25
    substeps: int = 4
    iterations: int = 4
    dt: float = 1.0 / 60.0
    gravity: tuple = (0.0, -9.81, 0.0)
    counter_height: float = 0.0
    skin: float = 0.0
    speed_limit: float = 10.0
    reorder_interval: int = 1
    stack_scale: float = 1600.0
    rest_speed: float = math.inf
    stabilise_passes: int = 1
    pan: PanShape = field(default=None)

    def __post_init__(self):
        if self.grain_count < 1:
            raise ValueError(f"grain_count must be >= 1, got {self.grain_count}")
        if not (self.radius > 0.0 and self.rest_length >= 0.0):
            raise ValueError("radius must be > 0 and rest_length >= 0")
        if self.mu_k > self.mu_s or self.pan_mu_k > self.pan_mu_s:
            raise ValueError("kinetic friction must be <= static friction")
        if self.substeps < 1 or self.iterations < 1:
            raise ValueError("substeps and iterations must be >= 1")
        if self.pan is None:
            raise ValueError("pan must be a PanShape")
        if self.skin <= 0.0:
            object.__setattr__(self, "skin", 0.5 * self.radius)

    @classmethod
    def from_config(cls, config, grain_count: int | None = None) -> "GrainParams":
        """The params of ``config`` (the ``grains`` section, ``rice.mu_*`` for the pan,
        ``pan.shape``, ``sim.*``); ``grain_count`` overrides the portion's count."""
        length, width = config["grains.length"], config["grains.width"]
        if grain_count is None:
            grain_count = grain_count_for(config["rice.volume"], config["grains.packing"], length, width)
        return cls(grain_count=grain_count, radius=0.5 * width, rest_length=length - width,
                   mu_s=config["grains.mu_static"], mu_k=config["grains.mu_kinetic"],
                   pan_mu_s=config["rice.mu_static"], pan_mu_k=config["rice.mu_kinetic"],
                   substeps=config["grains.substeps"], iterations=config["grains.iterations"],
                   dt=config["sim.dt"],
                   gravity=(0.0, -config["sim.gravity"], 0.0), counter_height=0.0,
                   pan=pan_from_config(config))

    @property
    def particle_count(self) -> int:
        return 2 * self.grain_count


class GrainState:
    """The arrays of a run (every one of them saved by :meth:`GrainSolver.state_arrays`).

    particle_position, particle_velocity (P, 3) [m], [m/s], world; grain_state (N,) uint8
    (0 moving, 1 landed); particle_active (P,) uint8 (moving). pan_pose (12,): the pan's
    pose at the end of the last step (R row-major, then its origin [m]); pan_velocity (3,)
    [m/s]. The partner lists and their positions (kept so a resumed run steps bit for bit;
    packed row after row: neighbour (P * kernels.LIST_SLOTS,), row i from neighbour_start[i]
    for neighbour_count[i] slots of its neighbour_room[i], neighbour_start[P] the end of the
    slots in use, :func:`kernels.pack_lists`), each contact's load, push and
    static anchor, one per slot of the lists (contact_anchor (slots, 3) [m]: the
    pair's x_i - x_j where it stuck, world frame; pan_anchor (P, 3) [m]: the particle's
    pan-frame point where it stuck on the pan; NaN: not stuck), counters (6,): [lists valid, list builds, list overflows, non-finite grains, list patches
    since the last build, list patches]; steps.
    """

    def __init__(self, grain_count: int, neighbour_capacity: int = kernels.NEIGHBOUR_CAPACITY):
        # grain_count: slots, the portion's grains and the ingredients' pairs of spheres
        p = 2 * grain_count
        self.particle_position = np.zeros((p, 3))
        self.particle_velocity = np.zeros((p, 3))
        self.grain_id = np.arange(grain_count, dtype=np.int64)
        self.grain_state = np.zeros(grain_count, dtype=np.uint8)
        self.particle_active = np.ones(p, dtype=np.uint8)
        self.pan_pose = np.zeros(12)
        self.pan_velocity = np.zeros(3)
        slots = p * (neighbour_capacity + kernels.LIST_ROOM)
        self.neighbour = np.zeros(slots, dtype=np.int32)
        self.neighbour_start = np.zeros(p + 1, dtype=np.int64)
        self.neighbour_room = np.zeros(p, dtype=np.int32)
        self.neighbour_count = np.zeros(p, dtype=np.int32)
        self.list_position = np.zeros((p, 3))
        # a contact's load and push side by side in memory (views of one array): the
        # contact pass reads both of a slot from one cache line; float32, as the anchors (a
        # push is ~1e-5 m, kept to 1e-12 m: the pass reads 8 bytes less a slot)
        self._contact_slots = np.zeros((slots, 2), dtype=np.float32)
        self.contact_load = self._contact_slots[:, 0]
        self.contact_push = self._contact_slots[:, 1]
        self.pan_load = np.zeros(p)
        self.pan_push = np.zeros(p)
        self.contact_anchor = np.full((slots, 3), np.nan, dtype=np.float32)
        self.pan_anchor = np.full((p, 3), np.nan)
        self.counters = np.zeros(6, dtype=np.int64)
        self.steps = np.zeros(1, dtype=np.int64)

    ARRAYS = ("grain_id", "particle_position", "particle_velocity", "grain_state", "particle_active",
              "pan_pose", "pan_velocity", "neighbour", "neighbour_start", "neighbour_room",
              "neighbour_count",
              "list_position",
              "contact_load", "contact_push", "pan_load", "pan_push", "contact_anchor",
              "pan_anchor", "counters", "steps")


class _Scratch:
    """Work arrays of the step (sized once; the step allocates nothing but the poses)."""

    def __init__(self, particle_count: int):
        p = particle_count
        self.particle_predicted = np.zeros((p, 3))
        # the start (pan frame) and the pan friction applied this sub-step (kernels._pan_contact)
        self.particle_pan_start = np.zeros((p, 6))
        self.particle_contact = np.zeros(p, dtype=np.uint8)
        self.grid_key = np.zeros(p, dtype=np.int64)
        self.grid_item = np.zeros(p, dtype=np.int64)
        self.cell_start = np.zeros(max(8 * p, 4096) + 1, dtype=np.int64)
        self.grid_shape = np.zeros(3, dtype=np.int64)
        self.grid_origin = np.zeros(3)
        self.grid_sorted = np.zeros(p, dtype=np.int64)
        self.sorted_position = np.zeros((p, 3))
        self.grain_order = np.zeros(p // 2, dtype=np.int64)
        self.particle_buffer = np.zeros((p, 6))
        self.grain_buffer = np.zeros(p // 2, dtype=np.int64)
        self.search_neighbour = np.zeros((p, kernels.NEIGHBOUR_CAPACITY), dtype=np.int32)
        self.old_neighbour = np.zeros(p * kernels.LIST_SLOTS, dtype=np.int32)
        self.old_start = np.zeros(p + 1, dtype=np.int64)
        self.old_count = np.zeros(p, dtype=np.int32)
        self.old_load = np.zeros(p * kernels.LIST_SLOTS, dtype=np.float32)
        self.old_anchor = np.zeros((p * kernels.LIST_SLOTS, 3), dtype=np.float32)
        self.particle_weight = np.ones(p)
        self.particle_pan_ref = np.zeros((p, 4))
        self.particle_fast = np.zeros(p, dtype=np.uint8)
        self.fast_list = np.zeros(p, dtype=np.int64)  # the mend's (kernels.patch_lists)
        self.missing_count = np.zeros(p, dtype=np.int32)
        # the pan's pose the clearance references particle_pan_ref hold for (NaN: none)
        self.pan_ref_pose = np.full(12, np.nan)


def _packed_lists(arrays) -> dict:
    """A state saved before the partner lists were packed (``neighbour`` (P, K), loads and
    anchors (P, K) and (P, K, 3); no ``neighbour_start``) in the packed layout: row i at
    slot i K (the same lists; a resumed run steps as it would have)."""
    if "neighbour_start" in arrays or np.asarray(arrays["neighbour"]).ndim != 2:
        return arrays
    out = dict(arrays)
    nb = np.asarray(arrays["neighbour"])
    p, k = nb.shape
    slots = p * kernels.LIST_SLOTS
    flat = np.zeros(slots, dtype=np.int32)
    flat[:p * k] = nb.reshape(-1)
    out["neighbour"] = flat
    out["neighbour_start"] = np.arange(p + 1, dtype=np.int64) * k
    out["neighbour_room"] = np.full(p, k, dtype=np.int32)
    for name in ("contact_load", "contact_push"):
        v = np.zeros(slots)
        v[:p * k] = np.asarray(arrays[name]).reshape(-1)
        out[name] = v
    v = np.full((slots, 3), np.nan, dtype=np.float32)
    v[:p * k] = np.asarray(arrays["contact_anchor"]).reshape(-1, 3)
    out["contact_anchor"] = v
    return out


def _pose(rotation, position) -> np.ndarray:
    out = np.empty(12)
    out[:9] = np.asarray(rotation, dtype=float).reshape(9)
    out[9:] = np.asarray(position, dtype=float).reshape(3)
    return out


def _quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation matrix r (3, 3) (Shepperd's method)."""
    tr = np.trace(r)
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def poses_through_step(start_pose: np.ndarray, start_velocity: np.ndarray, end_pose: np.ndarray,
                       end_velocity: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """The pan's pose (substeps + 1, 12) at the start of the step and the end of each
    sub-step: the origin on the cubic Hermite curve of the two positions and velocities
    [m], [m/s] over dt [s], the rotation slerped between the two."""
    out = np.empty((substeps + 1, 12))
    r0 = start_pose[:9].reshape(3, 3)
    r1 = end_pose[:9].reshape(3, 3)
    same = np.array_equal(r0, r1)
    q0 = q1 = None
    if not same:
        q0, q1 = _quaternion(r0), _quaternion(r1)
        if q0 @ q1 < 0.0:
            q1 = -q1
    p0, p1 = start_pose[9:], end_pose[9:]
    m0, m1 = start_velocity * dt, end_velocity * dt
    for k in range(substeps + 1):
        s = k / substeps
        if k == 0:
            out[k] = start_pose
            continue
        if k == substeps:
            out[k] = end_pose
            continue
        h00 = 2 * s ** 3 - 3 * s ** 2 + 1
        h10 = s ** 3 - 2 * s ** 2 + s
        h01 = -2 * s ** 3 + 3 * s ** 2
        h11 = s ** 3 - s ** 2
        out[k, 9:] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
        if same:
            out[k, :9] = start_pose[:9]
        else:
            c = min(1.0, float(q0 @ q1))
            theta = math.acos(c)
            if theta < 1e-9:
                q = q0
            else:
                q = (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)
            out[k, :9] = _matrix(q / np.linalg.norm(q)).reshape(9)
    return out


class GrainSolver:
    """The grains of one portion and the pan they are in.

    ``GrainSolver(params, rotation, position)``: the pan's starting pose (pan -> world
    rotation (3, 3), its frame's origin [m]); the grains start nowhere (all at the origin)
    until :meth:`fill_pan` or :meth:`place` puts them somewhere.
    """

    def __init__(self, params: GrainParams, rotation=np.eye(3), position=(0.0, 0.15, 0.0),
                 velocity=(0.0, 0.0, 0.0), threads: int | None = None):
        self.params = params
        self.state = GrainState(params.grain_count)
        self.state.pan_pose[:] = _pose(rotation, position)
        self.state.pan_velocity[:] = velocity
        self._scratch = _Scratch(params.particle_count)
        self._pan = params.pan.params
        self._gravity = np.asarray(params.gravity, dtype=float)
        self.threads = threads
        self._body = {"sphere_body": np.zeros(0, np.int64), "body_rest": np.zeros((0, 3)),
                      "body_start": np.zeros(1, np.int64), "body_reach": np.zeros(0),
                      "body_inv_inertia": np.zeros((0, 3, 3)), "body_inv_mass": np.zeros(0),
                      "body_pair_mu": np.zeros((0, 2)), "body_pan_mu": np.zeros((0, 2)),
                      "body_quat": np.zeros((0, 4)), "body_state": np.zeros(0, np.uint8),
                      "body_pan_push": np.zeros(0), "body_pan_load": np.zeros(0)}
        self._tables()

    # ------------------------------------------------------------------ slots and bodies

    @property
    def slot_count(self) -> int:
        """Slots of two spheres: the portion's grains, then the ingredients' spheres in pairs."""
        return self.state.grain_id.size

    @property
    def body_count(self) -> int:
        return self._body["body_state"].size

    def _tables(self) -> None:
        """The kernels' view of the bodies (kernels.BodyTables), rebuilt whenever an array is
        replaced; its per-particle rows from the slots' ids."""
        b, p = self._body, 2 * self.slot_count
        q = b["sphere_body"].size
        self.bodies = kernels.BodyTables(
            body_count=self.body_count, grain_count=self.params.grain_count,
            grain_mu=np.array([self.params.mu_s, self.params.mu_k]),
            sphere_body=b["sphere_body"], body_rest=b["body_rest"],
            body_slot=np.zeros(q, np.int64), body_start=b["body_start"],
            body_reach=b["body_reach"], body_inv_inertia=b["body_inv_inertia"],
            body_inv_mass=b["body_inv_mass"], body_pair_mu=b["body_pair_mu"],
            body_pan_mu=b["body_pan_mu"], body_quat=b["body_quat"], body_state=b["body_state"],
            body_pan_push=b["body_pan_push"], body_pan_load=b["body_pan_load"],
            body_pan_normal=np.zeros((self.body_count, 3)),
            particle_body=np.full(p, -1, np.int64), particle_mu=np.zeros((p, 2)),
            particle_inv_mass=np.ones(p))
        kernels.body_particles(self.slot_count, self.state.grain_id, self.bodies)

    def _resize(self, slot_count: int) -> None:
        """Room for ``slot_count`` slots: every state array's rows kept, new rows empty (out
        of play); the lists rebuilt at the next step."""
        old = self.state
        new = GrainState(slot_count)
        p_old = 2 * old.grain_id.size
        for name in GrainState.ARRAYS:
            a, b = getattr(old, name), getattr(new, name)
            if name == "neighbour_start":  # the new particles' rows: empty, after the others
                b[:p_old + 1] = a
                b[p_old + 1:] = a[p_old]
            elif name in ("neighbour", "contact_load", "contact_push", "contact_anchor"):
                b[:a.shape[0]] = a  # packed lists: the old rows first
            elif a.ndim and a.shape[0] in (old.grain_id.size, p_old) and name not in (
                    "pan_pose", "pan_velocity", "counters", "steps"):
                b[:a.shape[0]] = a
            else:
                b[...] = a
        new.particle_active[2 * old.grain_id.size:] = 0
        new.grain_id[old.grain_id.size:] = np.arange(old.grain_id.size, slot_count)
        self.state = new
        self._scratch = _Scratch(2 * slot_count)
        self._scratch.particle_predicted[:] = new.particle_position
        new.counters[0] = 0

    def add_body(self, rest, centre, rotation, velocity=(0.0, 0.0, 0.0), sphere_inv_mass=1.0,
                 pair_mu=(0.5, 0.4), pan_mu=(0.3, 0.25), landed: bool = False) -> int:
        """A rigid body of spheres of the grains' radius at offsets ``rest`` (Q, 3) [m] (an
        even count; recentred here on their mean), its centre at ``centre`` (3,) [m] and turned
        by ``rotation`` (3, 3) (body -> world), moving at ``velocity`` (3,) [m/s], in play from
        the next step. ``sphere_inv_mass``: a sphere's inverse mass relative to a grain's
        sphere's; ``pair_mu``, ``pan_mu``: (mu_s, mu_k) against rice or bodies (the smaller of
        the two particles' values is used) and against the pan. ``landed``: put at rest where
        it is, landed (as :meth:`land` does for grains). Returns its index."""
        rest = np.asarray(rest, dtype=float).reshape(-1, 3)
        if rest.shape[0] < 2 or rest.shape[0] % 2:
            raise ValueError(f"a body needs an even number of spheres (>= 2), got {rest.shape[0]}")
        rest = rest - rest.mean(axis=0)
        r = np.asarray(rotation, dtype=float).reshape(3, 3)
        pair_mu, pan_mu = np.asarray(pair_mu, float), np.asarray(pan_mu, float)
        if pair_mu[1] > pair_mu[0] or pan_mu[1] > pan_mu[0]:
            raise ValueError("kinetic friction must be <= static friction")
        first = self.slot_count
        pairs = rest.shape[0] // 2
        self._resize(first + pairs)
        b = self._body
        index = self.body_count
        first_id = self.params.grain_count + b["sphere_body"].size // 2
        b["sphere_body"] = np.r_[b["sphere_body"], np.full(rest.shape[0], index, np.int64)]
        b["body_rest"] = np.vstack([b["body_rest"], rest])
        b["body_start"] = np.r_[b["body_start"], b["sphere_body"].size].astype(np.int64)
        b["body_reach"] = np.r_[b["body_reach"], np.linalg.norm(rest, axis=1).max()]
        b["body_inv_inertia"] = np.concatenate([b["body_inv_inertia"],
                                                rigid.body_inertia_inverse(rest)[None]])
        b["body_inv_mass"] = np.r_[b["body_inv_mass"], float(sphere_inv_mass)]
        b["body_pair_mu"] = np.vstack([b["body_pair_mu"], pair_mu])
        b["body_pan_mu"] = np.vstack([b["body_pan_mu"], pan_mu])
        b["body_quat"] = np.vstack([b["body_quat"], _quaternion(r)])
        b["body_state"] = np.r_[b["body_state"], np.uint8(kernels.MOVING)].astype(np.uint8)
        b["body_pan_push"] = np.r_[b["body_pan_push"], 0.0]
        b["body_pan_load"] = np.r_[b["body_pan_load"], 0.0]
        st = self.state
        slots = np.arange(first, first + pairs)
        st.grain_id[slots] = first_id + np.arange(pairs)
        st.grain_state[slots] = kernels.MOVING
        world = np.asarray(centre, dtype=float).reshape(3) + rest @ r.T
        particles = np.arange(2 * first, 2 * (first + pairs))
        st.particle_position[particles] = world
        st.particle_velocity[particles] = np.asarray(velocity, dtype=float).reshape(3)
        st.particle_active[particles] = kernels.BODY
        if landed:
            b["body_state"][index] = kernels.LANDED
            st.grain_state[slots] = kernels.LANDED
            st.particle_active[particles] = 0
            st.particle_velocity[particles] = 0.0
        self._scratch.particle_predicted[particles] = world
        self._tables()
        return index

    def bodies_sphere_body(self) -> np.ndarray:
        """(Q,) the body of each ingredient's sphere, in the order of their ids (sphere 2 (id - N)
        + k is particle k of the slot whose grain id is id)."""
        return self._body["sphere_body"]

    def body_spheres(self, index: int) -> np.ndarray:
        """Particle indices (Q,) of body ``index``'s spheres now, in its rest order."""
        b = self._body["body_start"]
        return self.bodies.body_slot[b[index]:b[index + 1]].copy()

    def body_rest(self, index: int) -> np.ndarray:
        """Body ``index``'s sphere offsets (Q, 3) [m] in its body frame."""
        b = self._body["body_start"]
        return self._body["body_rest"][b[index]:b[index + 1]].copy()

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's rotation (B, 3, 3) (body -> world) and centre (B, 3) [m], world frame:
        the rotation its spheres were last fitted to, the mean of its spheres."""
        q = self._body["body_quat"]
        rot = np.stack([_matrix(v) for v in q]) if len(q) else np.zeros((0, 3, 3))
        x = self.state.particle_position
        starts = self._body["body_start"]
        centres = np.array([x[self.bodies.body_slot[starts[k]:starts[k + 1]]].mean(axis=0)
                            for k in range(self.body_count)]).reshape(-1, 3)
        return rot, centres

    def body_landed(self) -> np.ndarray:
        """(B,) bool: landed on the counter."""
        return self._body["body_state"] == kernels.LANDED

    def body_places(self) -> np.ndarray:
        """Where each body is (B,) int, by the grains' rule at its centre: 0 in the pan, 1 in
        flight, 2 landed."""
        _, centres = self.body_poses()
        place = self._places_of(centres)
        place[self.body_landed()] = 2
        return place

    def _places_of(self, centres) -> np.ndarray:
        shape = self.params.pan
        q = self.to_pan(centres)
        rho = np.hypot(q[:, 0], q[:, 2])
        top = shape.depth + 2.0 * (self.params.rest_length + 2 * self.params.radius)
        in_pan = (rho <= shape.rim_radius) & (q[:, 1] <= top) & (q[:, 1] >= -shape.thickness)
        return np.where(in_pan, 0, 1)

    # ------------------------------------------------------------------ placing grains

    def _slots(self, ids) -> np.ndarray:
        slot_of_id = np.empty(self.slot_count, dtype=np.int64)
        slot_of_id[self.state.grain_id] = np.arange(self.slot_count)
        return slot_of_id[np.asarray(ids, dtype=np.int64)]

    def _drop_contact_anchors(self, particles) -> None:
        """No static contact holds ``particles`` (K,) any more: their rows' anchors voided."""
        st = self.state
        start, room = st.neighbour_start, st.neighbour_room
        for i in np.asarray(particles, dtype=np.int64).reshape(-1):
            st.contact_anchor[start[i]:start[i] + room[i]] = np.nan

    def place(self, centres, axes, velocities=None, ids=None) -> None:
        """Put grains ``ids`` (K,) (default: all, which also renumbers them 0..N-1 in this
        order) at ``centres`` (K, 3) [m] along unit ``axes`` (K, 3), world frame, moving at
        ``velocities`` (K, 3) [m/s] (default at rest), in play from the next step. (With bodies
        added, all means the portion's grains, and they keep their slots.)"""
        p = self.params
        st = self.state
        if ids is None:
            if self.body_count == 0:
                st.grain_id[:] = np.arange(p.grain_count)
            ids = np.arange(p.grain_count)
        slots = self._slots(ids)
        k = slots.size
        c = np.asarray(centres, dtype=float).reshape(k, 3)
        a = np.asarray(axes, dtype=float).reshape(k, 3)
        a = a / np.linalg.norm(a, axis=1, keepdims=True)
        half = 0.5 * p.rest_length * a
        v = np.zeros((k, 3)) if velocities is None else np.asarray(velocities, float).reshape(k, 3)
        for e, sign in ((0, 1.0), (1, -1.0)):
            st.particle_position[2 * slots + e] = c + sign * half
            st.particle_velocity[2 * slots + e] = v
            st.particle_active[2 * slots + e] = 1
            st.pan_anchor[2 * slots + e] = np.nan  # moved: no static contact holds it
            self._drop_contact_anchors(2 * slots + e)
        st.grain_state[slots] = kernels.MOVING
        for e in (0, 1):
            self._scratch.particle_predicted[2 * slots + e] = st.particle_position[2 * slots + e]
        st.counters[0] = 0

    def hold(self, ids) -> None:
        """Take grains ``ids`` out of play (not moved, touching nothing, counted as held)
        until :meth:`place` puts them back: how a test pours a stream."""
        slots = self._slots(ids)
        st = self.state
        st.grain_state[slots] = kernels.HELD
        st.particle_active[2 * slots] = 0
        st.particle_active[2 * slots + 1] = 0
        st.counters[0] = 0

    def land(self, ids) -> None:
        """Put grains ``ids`` at rest where they are, landed (as a grain that reaches the
        counter is left): how a model hands over rice that had already spilled."""
        slots = self._slots(ids)
        st = self.state
        st.grain_state[slots] = kernels.LANDED
        for e in (0, 1):
            st.particle_active[2 * slots + e] = 0
            st.particle_velocity[2 * slots + e] = 0.0
        st.counters[0] = 0

    def fill_pan(self, seed: int = 0) -> None:
        """Grains in loose layers on the pan's bottom (pan frame, then its pose), lowest
        first, each layer's grains along x or z in turn, jittered by ``seed``; let them
        settle with :meth:`settle`."""
        p = self.params
        shape = p.pan
        rng = np.random.default_rng(seed)
        gap = 0.1 * p.radius
        along = p.rest_length + 2 * p.radius + gap
        across = 2 * p.radius + gap
        centres, axes = [], []
        layer = 0
        y = p.radius + gap
        while len(centres) < p.grain_count:
            limit = shape.inner_radius_at(max(0.0, y - p.radius)) if y < shape.depth else shape.rim_radius
            limit -= 0.5 * along + gap
            if limit > 0.0:
                us = np.arange(-limit, limit + 1e-12, along)
                vs = np.arange(-limit, limit + 1e-12, across)
                u, v = np.meshgrid(us, vs, indexing="ij")
                u, v = u.ravel(), v.ravel()
                keep = np.hypot(u, v) <= limit
                u, v = u[keep], v[keep]
                order = rng.permutation(u.size)
                u, v = u[order], v[order]
                if layer % 2 == 0:
                    pts = np.stack([u, np.full_like(u, y), v], axis=1)
                    ax = np.array([1.0, 0.0, 0.0])
                else:
                    pts = np.stack([v, np.full_like(u, y), u], axis=1)
                    ax = np.array([0.0, 0.0, 1.0])
                take = min(len(pts), p.grain_count - len(centres))
                centres.extend(pts[:take])
                axes.extend([ax] * take)
            layer += 1
            y += across
            if y > 3.0 * shape.depth:
                raise ValueError(f"{p.grain_count} grains do not fit in the pan")
        centres = np.asarray(centres)
        centres[:, [0, 2]] += rng.uniform(-0.2 * gap, 0.2 * gap, (len(centres), 2))
        axes = np.asarray(axes)
        r = self.state.pan_pose[:9].reshape(3, 3)
        t = self.state.pan_pose[9:]
        velocity = np.broadcast_to(self.state.pan_velocity, centres.shape)
        self.place(centres @ r.T + t, axes @ r.T, velocity)

    def settle(self, seconds: float) -> None:
        """Step with the pan held where it is for ``seconds`` [s]."""
        r = self.state.pan_pose[:9].reshape(3, 3).copy()
        t = self.state.pan_pose[9:].copy()
        for _ in range(int(round(seconds / self.params.dt))):
            self.step(r, t, np.zeros(3))

    # ------------------------------------------------------------------ the step

    def step(self, rotation, position, velocity=(0.0, 0.0, 0.0)) -> None:
        """One step of dt: the pan moves from its last pose to ``rotation`` (3, 3) (pan ->
        world) and ``position`` (3,) [m], where it has ``velocity`` (3,) [m/s]."""
        p = self.params
        st = self.state
        sc = self._scratch
        end_pose = _pose(rotation, position)
        end_velocity = np.asarray(velocity, dtype=float).reshape(3)
        poses = poses_through_step(st.pan_pose, st.pan_velocity, end_pose, end_velocity, p.dt,
                                   p.substeps)
        sc.particle_contact[:] = 0
        threads = self.threads or numba.get_num_threads()  # the caller's setting (one while drawing)
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            kernels.step_kernel(
                p.substeps, p.iterations, p.dt / p.substeps, self._gravity, p.speed_limit,
                p.radius, p.rest_length, p.skin, p.mu_s, p.mu_k, p.pan_mu_s, p.pan_mu_k,
                p.stack_scale, p.rest_speed, p.counter_height, p.reorder_interval, p.stabilise_passes,
                self._pan, poses,
                self.slot_count, st.grain_id, st.grain_state, st.particle_active,
                st.particle_position, st.particle_velocity,
                sc.particle_predicted, sc.particle_pan_start,
                sc.particle_contact, sc.grid_key, sc.grid_item, sc.cell_start, sc.grid_shape,
                sc.grid_origin, sc.grid_sorted, sc.sorted_position, sc.grain_order,
                sc.particle_buffer, sc.grain_buffer, sc.search_neighbour, st.neighbour,
                st.neighbour_start, st.neighbour_room, st.neighbour_count, st.list_position,
                st._contact_slots, st.contact_load, st.contact_push, st.pan_load, st.pan_push, sc.old_neighbour, sc.old_start,
                sc.old_count, sc.old_load, sc.particle_weight,
                sc.particle_pan_ref, sc.particle_fast, st.contact_anchor, st.pan_anchor,
                sc.old_anchor, st.counters, self.bodies, sc.fast_list, sc.missing_count,
                sc.pan_ref_pose)
        finally:
            numba.set_num_threads(previous)
        st.pan_pose[:] = end_pose
        st.pan_velocity[:] = end_velocity
        st.steps[0] += 1
        self._mend_torn()

    def _mend_torn(self) -> None:
        """Put back together a grain the pan has torn apart: one sphere swept over the rim by a
        fast pan, the other held behind the metal, which neither can pass (the soak found such
        grains stretched to 10 cm, one sphere landed, the other hanging in the pan's wall). The
        sphere clear of the metal stays; the other goes along the metal's normal there (on
        the counter, beside it). Rare: one vectorised test a step."""
        p, st = self.params, self.state
        x = st.particle_position
        sep = np.einsum("ij,ij->i", x[0::2] - x[1::2], x[0::2] - x[1::2])
        # (a slot of an ingredient's spheres is no grain: the body stages keep those together)
        torn = np.flatnonzero((sep > (p.rest_length + 2.0 * p.radius) ** 2) & (st.grain_id < p.grain_count))
        if torn.size == 0:
            return
        r = st.pan_pose[:9].reshape(3, 3)
        for g in torn:
            pair = np.array([2 * g, 2 * g + 1])
            clear = distances(self._pan, np.ascontiguousarray(self.to_pan(x[pair])))
            keep, other = (pair if clear[0] >= clear[1] else pair[::-1])
            if st.grain_state[g] == kernels.LANDED:
                along = x[other] - x[keep]
                along[1] = 0.0
                norm = float(np.linalg.norm(along))
                along = np.array([1.0, 0.0, 0.0]) if norm == 0.0 else along / norm
                x[keep, 1] = x[other, 1] = p.counter_height + p.radius
                x[other] = x[keep] + p.rest_length * along
            else:
                q = self.to_pan(x[keep:keep + 1])[0]
                _, nx, ny, nz = distance(self._pan, q[0], q[1], q[2])
                x[other] = x[keep] + p.rest_length * (r @ np.array([nx, ny, nz]))
                st.particle_velocity[other] = st.particle_velocity[keep]
            self._scratch.particle_predicted[pair] = x[pair]
        st.counters[0] = 0  # the lists were built for where the spheres were

    # ------------------------------------------------------------------ reading

    def _by_id(self, per_slot: np.ndarray) -> np.ndarray:
        """Rows per slot -> the portion's grains' rows in grain id order (the solver renumbers
        its slots; the ingredients' slots are left out)."""
        out = np.empty_like(per_slot)
        out[self.state.grain_id] = per_slot
        return out[:self.params.grain_count]

    def grain_positions(self) -> np.ndarray:
        """Grain centres (N, 3) [m], world frame, by grain id (a new array)."""
        x = self.state.particle_position
        return self._by_id(0.5 * (x[0::2] + x[1::2]))

    def grain_axes(self) -> np.ndarray:
        """Unit grain axes (N, 3), world frame, by grain id."""
        x = self.state.particle_position
        a = x[0::2] - x[1::2]
        return self._by_id(a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-300))

    def grain_velocities(self) -> np.ndarray:
        """Grain centres' velocities (N, 3) [m/s], world frame, by grain id."""
        v = self.state.particle_velocity
        return self._by_id(0.5 * (v[0::2] + v[1::2]))

    def grain_landed(self) -> np.ndarray:
        """(N,) bool by grain id: landed on the counter."""
        return self._by_id(self.state.grain_state == kernels.LANDED)

    def to_pan(self, points: np.ndarray) -> np.ndarray:
        """World points (K, 3) -> the pan's frame now [m]."""
        r = self.state.pan_pose[:9].reshape(3, 3)
        return (np.asarray(points) - self.state.pan_pose[9:]) @ r

    def metal_clearance_at(self, points) -> np.ndarray:
        """The distance [m] of spheres at world ``points`` (K, 3) to the pan's metal less their
        radius (K,): negative inside the metal."""
        q = self.to_pan(np.asarray(points, dtype=float).reshape(-1, 3))
        return distances(self._pan, np.ascontiguousarray(q)) - self.params.radius

    def metal_clearance(self) -> np.ndarray:
        """Each particle's distance [m] to the pan's metal less its radius (P,): negative
        inside the metal."""
        q = self.to_pan(self.state.particle_position)
        return distances(self._pan, np.ascontiguousarray(q)) - self.params.radius

    def grain_places(self) -> np.ndarray:
        """Where each grain is (N,) int, by grain id: 0 in the pan (within the rim's radius and below two
        grain lengths above the rim, pan frame), 1 in flight, 2 landed on the counter, 3 held
        (:meth:`hold`)."""
        place = self._places_of(self.grain_positions())
        place[self.grain_landed()] = 2
        place[self._by_id(self.state.grain_state == kernels.HELD)] = 3
        return place

    def counts(self) -> dict[str, int]:
        """grains, grains_in_pan, grains_in_flight, grains_landed; list builds, overflows
        and non-finite grains since the start."""
        place = self.grain_places()
        c = self.state.counters
        return {"grains": self.params.grain_count,
                "grains_in_pan": int((place == 0).sum()),
                "grains_in_flight": int((place == 1).sum()),
                "grains_landed": int((place == 2).sum()),
                "grains_held": int((place == 3).sum()),
                "list_builds": int(c[1]), "list_patches": int(c[5]), "list_overflows": int(c[2]), "non_finite_grains": int(c[3])}

    def state_arrays(self) -> dict[str, np.ndarray]:
        out = {name: getattr(self.state, name).copy() for name in GrainState.ARRAYS}
        if self.body_count:
            out.update({name: self._body[name].copy() for name in BODY_ARRAYS})
        return out

    def load_state_arrays(self, arrays) -> None:
        """The state saved by :meth:`state_arrays`, its bodies included (the arrays are
        resized to them)."""
        slots = np.asarray(arrays["grain_id"]).size
        if slots != self.slot_count or "body_state" in arrays or self.body_count:
            self._body = {name: np.array(arrays[name]) if name in arrays else v[:0 if name != "body_start" else 1]
                          for name, v in self._body.items()}
            if slots != self.slot_count:
                self.state = GrainState(slots)
                self._scratch = _Scratch(2 * slots)
        arrays = _packed_lists(arrays)
        for name in GrainState.ARRAYS:
            target = getattr(self.state, name)
            value = np.asarray(arrays[name])
            if value.shape != target.shape:
                raise ValueError(f"grains state '{name}' has shape {value.shape}, expected {target.shape}")
            target[...] = value
        # between steps every particle's predicted position is its position (the step ends so;
        # the partner lists read it for particles out of play): so a resumed run steps bit for bit
        self._scratch.particle_predicted[:] = self.state.particle_position
        self._scratch.pan_ref_pose[:] = np.nan  # (the references are void for a new run)
        self._tables()
