"""The engine's state as numba structured tuples: each a ``namedtuple`` of arrays (and the
counts), so a kernel takes a handful of them, not dozens of positional arrays.

numba passes a namedtuple as a heterogeneous tuple and reads a field as cheaply as a local;
the kernels unpack the fields they use before their ``prange`` loops. The classes live here,
at module level, so the compiled kernels' cache finds them again in a new process.
``World`` builds them once from its :class:`~chahan.particles.world.ParticleState` and again
only when an array moves (growth) or a count changes.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

# What does not change within a step call: dt [s], radius [m], k_n, k_s [N/m], eta [N s/m],
# mu_s, mu_k, mu_r, k_r [N m/rad] (rolling stiffness), skin [m] (Verlet lists; 0: none),
# gravity (3,) [m/s^2], impact_speed [m/s] and k_impact [N/m] (a contact that begins closing
# faster is stiffer by k_impact while it closes; 0: never).
Params = namedtuple("Params", "dt radius k_n k_s eta mu_s mu_k mu_r k_r skin gravity impact_speed "
                              "k_impact")

# Rigid bodies, slots 0..count-1: particle_start (B + 1,), mass (B,) [kg], inertia_inv
# (B, 3, 3) body frame, friction mu_s, mu_k (B,), position (B, 3) [m], momentum P (B, 3),
# angular_momentum L (B, 3), orientation q (B, 4), derived velocity and angular_velocity (B, 3).
Bodies = namedtuple("Bodies", "count particle_start mass inertia_inv mu_s mu_k position "
                              "momentum angular_momentum orientation velocity angular_velocity")

# Body particles: body (P,) slot, offset (P, 3) body frame [m], derived position and velocity
# (P, 3), and the last sub-step's contact force (P, 3) [N] and torque (P, 3) [N m].
Particles = namedtuple("Particles", "count body offset position velocity force torque")

# Kinematic statics: active (S,), position (S, 3) [m], velocity (S, 3) [m/s].
Statics = namedtuple("Statics", "count active position velocity")

# A contact grid (one of the body particles, one of the active statics): key, item (N,)
# scratch, cell_start (cells + 1,), shape (3,), origin (3,) [m], size (1,) its cell [m],
# source (N,) the item at each grid position, sorted_position and sorted_velocity (N, 3) the
# items' state in grid order; body grid only (the statics' are empty): rank (P,) each
# particle's grid position, sorted_body (P,), sorted_angular_velocity (P, 3).
Grid = namedtuple("Grid", "key item cell_start shape origin size source sorted_position "
                          "sorted_velocity rank sorted_body sorted_angular_velocity")

# Contact history, double-buffered (leading axis 2): count (2, P), row (2, P), partner
# (2, P, C), shear (2, P, C, 3) [m], sliding (2, P, C), roll (2, P, C, 3) [N m].
History = namedtuple("History", "count row partner shear sliding roll")

# The neighbour buffers, fixed capacity, allocated by the World: Verlet lists in grid order
# (body_list (P, Kb), body_list_count (P,), static_list (P, Ks), static_list_count (P,)), the
# particles' positions when they were built (list_position (P, 3)), and box (chunks, 4, K)
# the contact stage's scratch for the candidates of a body's box.
Buffers = namedtuple("Buffers", "body_list body_list_count static_list static_list_count "
                                "list_position box")

KINDS = (Params, Bodies, Particles, Statics, Grid, Grid, History, Buffers)


def plain(state) -> tuple:
    """The state's eight namedtuples (in the order of :data:`KINDS`) as plain tuples: numba's
    dispatcher types a plain tuple of arrays in C and a namedtuple in Python, 15 us more each
    call of the step; :func:`named` makes them namedtuples again inside the kernel."""
    return tuple(tuple(t) for t in state)


@njit(cache=True)
def named(state):
    """The eight namedtuples of a :func:`plain` state (nothing is copied)."""
    p, b, pa, s, bg, sg, h, bu = state
    return (Params(*p), Bodies(*b), Particles(*pa), Statics(*s), Grid(*bg), Grid(*sg),
            History(*h), Buffers(*bu))


# Counters (World._counters), int64; what each slot holds after a step call.
GRID_ITEMS, CONTACTS, HISTORY_OVERFLOW, NON_FINITE, STATIC_ITEMS, LIST_BUILDS, \
    BODY_LIST_OVERFLOW, STATIC_LIST_OVERFLOW, BOX_OVERFLOW, GRID_OVERFLOW = range(10)
COUNTER_COUNT = 10

# name -> counter slot of World.overflow_counts(): each a fallback the engine took
OVERFLOWS = {
    "history": HISTORY_OVERFLOW,        # contacts that found no free history slot
    "body_list": BODY_LIST_OVERFLOW,    # particle sub-steps whose body list overflowed
    "static_list": STATIC_LIST_OVERFLOW,  # ... whose statics' list overflowed
    "box": BOX_OVERFLOW,                # body sub-steps whose box buffer overflowed
    "grid": GRID_OVERFLOW,              # grid builds that wrapped into capped cells
}

# Inside a prange loop (and the functions inlined into one) an array the loop writes is taken
# from its tuple by index, ``bodies[BODY_MOMENTUM]``, not by name, ``bodies.momentum``: numba's
# parfor alias analysis does not follow a namedtuple's getattr, takes the array for one of the
# loop's own and drops the writes as dead code. Reads by name are fine.
BODY_POSITION = Bodies._fields.index("position")
BODY_MOMENTUM = Bodies._fields.index("momentum")
BODY_ANGULAR_MOMENTUM = Bodies._fields.index("angular_momentum")
BODY_ORIENTATION = Bodies._fields.index("orientation")
BODY_VELOCITY = Bodies._fields.index("velocity")
BODY_ANGULAR_VELOCITY = Bodies._fields.index("angular_velocity")
PARTICLE_POSITION = Particles._fields.index("position")
PARTICLE_VELOCITY = Particles._fields.index("velocity")
PARTICLE_FORCE = Particles._fields.index("force")
PARTICLE_TORQUE = Particles._fields.index("torque")
HISTORY_COUNT = History._fields.index("count")
HISTORY_ROW = History._fields.index("row")
HISTORY_PARTNER = History._fields.index("partner")
HISTORY_SHEAR = History._fields.index("shear")
HISTORY_SLIDING = History._fields.index("sliding")
HISTORY_ROLL = History._fields.index("roll")
