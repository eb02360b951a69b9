"""The particle engine's Python API: parameters, state arrays, and the World.

A :class:`World` holds rigid bodies made of equal spheres of radius ``r`` and
static (kinematic, infinite-mass) particles of the same radius, and advances them
with the penalty contact model of SPEC §3 (thesis §2.2, eqs. 11-39; Tanaka, Sakai
& Koshizuka 2007; Cundall & Strack 1979). See ``docs/particles.md``.

Units: lengths [m], masses [kg], times [s], forces [N], angles [rad].
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass

import numba
import numpy as np

from . import structs
from .contacts import BOX_CAPACITY, SLIDING
from .integrate import refresh_bodies
from .rotation import rotation_from_quaternion
from .step import any_static_moving, renumber_partners, set_statics, step_entry

__all__ = ["ParticleParams", "ParticleState", "World", "safe_dt", "check_dt", "impact_dt"]

_SPHERE_INERTIA = 0.4  # I = (2/5) m r^2 of a solid sphere about its centre


def _finite_float(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def _finite_array(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (-1 = any length), finite, or ValueError."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers of shape {shape}") from None
    if a.ndim != len(shape) or any(s != -1 and s != t for s, t in zip(shape, a.shape)):
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


def _friction(mu_s, mu_k) -> tuple[float, float]:
    """(mu_s, mu_k) as floats, finite and 0 <= mu_k <= mu_s, or a one-line ValueError."""
    mu_s = _finite_float("mu_s", mu_s)
    mu_k = _finite_float("mu_k", mu_k)
    if not 0.0 <= mu_k <= mu_s:
        raise ValueError(f"friction must satisfy 0 <= mu_k <= mu_s, got mu_s={mu_s}, "
                         f"mu_k={mu_k}")
    return mu_s, mu_k


@dataclass(frozen=True)
class ParticleParams:
    """What does not change in time. Validated on construction.

    radius [m]: of every sphere. k_n [N/m], k_s [N/m]: normal and shear springs
    (30)(33). eta [N s/m]: damping on the contact points' relative velocity (38).
    mu_s, mu_k: static and kinetic friction (35), 0 <= mu_k <= mu_s. density
    [kg/m^3]: gives each sphere's mass m = density 4/3 pi r^3. dt [s]: the
    integration step. contact_capacity: contacts remembered per body particle.
    mu_r: rolling resistance (Ai, Chen, Rotter & Ooi 2011, model C): each contact's
    rolling moment is capped at mu_r R_r k_n delta, R_r = r/2; 0 (default) turns it
    off. A sphere on a plane of statics then holds on slopes up to tan = mu_r/2.
    impact_speed [m/s], k_impact [N/m]: a contact that begins closing faster than
    ``impact_speed`` is stiffer by ``k_impact`` while it closes, the soft k_n from its deepest on
    (see :func:`contacts._pair_force`; 0, the default: off). dt is checked against the soft
    spring; :attr:`impact_dt` is the same rule on k_n + k_impact, and impacts latch only in steps
    at a dt that small (:meth:`World.set_time_step`; at a coarser one every contact is soft).
    """

    radius: float
    k_n: float
    k_s: float
    eta: float
    mu_s: float
    mu_k: float
    density: float
    dt: float
    contact_capacity: int = 16
    mu_r: float = 0.0
    impact_speed: float = 0.0
    k_impact: float = 0.0

    def __post_init__(self):
        for name in ("radius", "k_n", "k_s", "eta", "mu_s", "mu_k", "density", "dt", "mu_r",
                     "impact_speed", "k_impact"):
            object.__setattr__(self, name, _finite_float(name, getattr(self, name)))
        for name in ("radius", "k_n", "density", "dt"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("k_s", "eta", "mu_s", "mu_k", "mu_r", "impact_speed", "k_impact"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.mu_k > self.mu_s:
            raise ValueError(f"mu_k must be <= mu_s, got mu_k={self.mu_k} > mu_s={self.mu_s}")
        cap = int(self.contact_capacity)
        if cap != self.contact_capacity or cap < 1:
            raise ValueError(f"contact_capacity must be an integer >= 1, "
                             f"got {self.contact_capacity!r}")
        object.__setattr__(self, "contact_capacity", cap)
        check_dt(self.dt, self.sphere_mass(self.density), self.k_n, self.k_s, self.eta,
                 self.mu_r)

    @property
    def rolling_radius(self) -> float:
        """R_r = r r / (r + r) = r/2 [m]: the effective radius of two equal spheres."""
        return 0.5 * self.radius

    @property
    def rolling_stiffness(self) -> float:
        """k_r = 2.25 k_n mu_r^2 R_r^2 [N m/rad] (Ai et al. 2011, after Iwashita & Oda 1998)."""
        return 2.25 * self.k_n * self.mu_r ** 2 * self.rolling_radius ** 2

    def sphere_mass(self, density: float) -> float:
        """Mass [kg] of one sphere of this radius at ``density`` [kg/m^3]."""
        return density * 4.0 / 3.0 * math.pi * self.radius ** 3

    @property
    def particle_mass(self) -> float:
        """Mass [kg] of one sphere at the default density."""
        return self.sphere_mass(self.density)

    @property
    def contact_time(self) -> float:
        """t_n = pi sqrt(m/k_n) [s]: half-period of one sphere against a static."""
        return math.pi * math.sqrt(self.particle_mass / self.k_n)

    @property
    def safe_dt(self) -> float:
        """Largest dt [s] this engine accepts at the default density (see :func:`safe_dt`)."""
        return safe_dt(self.particle_mass, self.k_n, self.k_s, self.eta, self.mu_r)

    @property
    def impact_dt(self) -> float:
        """:func:`impact_dt` of these springs [s]."""
        return impact_dt(self.particle_mass, self.k_n, self.k_impact, self.k_s, self.eta, self.mu_r)


def safe_dt(mass: float, k_n: float, k_s: float, eta: float, mu_r: float = 0.0) -> float:
    """Largest accepted step [s] for spheres of ``mass`` [kg].

    One sphere against a static particle is two oscillators: normal, mass m,
    half-period t_n = pi sqrt(m/k_n); tangential, a rolling sphere's effective
    mass m_t = m / (1 + m r^2 / I) = 2m/7, half-period t_t = pi sqrt(m_t/k_s).
    The rule is dt <= min(t_n, t_t) / 10 and dt <= m_t / (2 eta): ten steps per
    contact keep the explicit integrator well inside its stability limit (omega
    dt < 2) for a pair (effective mass halved) and for a particle pressed by a
    dozen neighbours, and the damping bound keeps the explicit dashpot
    (eta dt / m_eff < 2) stable for a pair of rolling spheres. With rolling
    resistance ``mu_r`` the rocking oscillator of a pair (inertia 0.2 m r^2, spring
    k_r = 2.25 k_n mu_r^2 (r/2)^2) adds t_r/10, t_r = t_n sqrt(0.2/0.5625)/mu_r,
    which only binds for mu_r > 0.6.
    """
    m_t = 2.0 * mass / 7.0
    t = 0.1 * math.pi * math.sqrt(mass / k_n)
    if mu_r > 0.0:
        t = min(t, 0.1 * math.pi * math.sqrt(mass / k_n) * math.sqrt(0.2 / 0.5625) / mu_r)
    if k_s > 0.0:
        t = min(t, 0.1 * math.pi * math.sqrt(m_t / k_s))
    if eta > 0.0:
        t = min(t, m_t / (2.0 * eta))
    return t


# An impact's stiff spring acts only while the contact closes, a quarter of its period: IMPACT_STEPS
# times safe_dt's step on it still gives 2.5 sub-steps to that quarter (omega dt = 0.63 for a sphere
# on a static), where safe_dt keeps ten to a half period for the lasting contacts of a pile.
IMPACT_STEPS = 2.0


def impact_dt(mass: float, k_n: float, k_impact: float, k_s: float, eta: float, mu_r: float = 0.0) -> float:
    """The largest step [s] at which impacts latch (:func:`contacts._pair_force`): IMPACT_STEPS times
    :func:`safe_dt` on the impact's spring k_n + k_impact, and never above :func:`safe_dt`."""
    return min(safe_dt(mass, k_n, k_s, eta, mu_r),
               IMPACT_STEPS * safe_dt(mass, k_n + k_impact, k_s, eta, mu_r))


def check_dt(dt: float, mass: float, k_n: float, k_s: float, eta: float,
             mu_r: float = 0.0) -> None:
    """ValueError, one line naming the safe dt, when ``dt`` exceeds :func:`safe_dt`."""
    limit = safe_dt(mass, k_n, k_s, eta, mu_r)
    if dt > limit:
        raise ValueError(
            f"dt={dt:.6g} s is unstable for spheres of mass {mass:.6g} kg with k_n={k_n:.6g}, "
            f"k_s={k_s:.6g}, eta={eta:.6g}: the safe dt is {limit:.6g} s "
            f"(min(t_n/10, t_t/10, m_t/(2 eta){', t_r/10' if mu_r > 0 else ''}), t_n = pi sqrt(m/k_n) = "
            f"{math.pi * math.sqrt(mass / k_n):.6g} s)")


def _snapped_top(inertia: np.ndarray) -> np.ndarray:
    """``inertia`` (3, 3), made exactly diagonal and its equal moments exactly equal where
    they are so but for rounding (within 1e-12 of the largest moment): the offsets of a row,
    a flat 2 x 2 or a cube of spheres, recentred on their mean, miss the symmetry by an ulp,
    and a symmetric top's rotation is solved in closed form (integrate._symmetric_axis)."""
    moments = np.diag(inertia).copy()
    scale = 1e-12 * float(np.abs(moments).max())
    if np.abs(inertia - np.diag(moments)).max() > scale:
        return inertia
    for i, j in ((1, 2), (0, 2), (0, 1)):
        if abs(moments[i] - moments[j]) <= scale:
            moments[i] = moments[j] = 0.5 * (moments[i] + moments[j])
    return np.diag(moments)


def _grown(a: np.ndarray, rows: int, fill=0) -> np.ndarray:
    """``a`` with its first axis grown to ``rows``, contents kept."""
    out = np.full((rows,) + a.shape[1:], fill, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


def _grown_axis1(a: np.ndarray, rows: int) -> np.ndarray:
    out = np.zeros((a.shape[0], rows) + a.shape[2:], dtype=a.dtype)
    out[:, : a.shape[1]] = a
    return out


_BODY_FIELDS = {  # name: (trailing shape, dtype, fill)
    "body_id": ((), np.int64, -1),
    "body_mass": ((), np.float64, 1.0),
    "body_sphere_mass": ((), np.float64, 1.0),
    "body_inertia": ((3, 3), np.float64, 0.0),
    "body_inertia_inv": ((3, 3), np.float64, 0.0),
    "body_position": ((3,), np.float64, 0.0),
    "body_momentum": ((3,), np.float64, 0.0),
    "body_angular_momentum": ((3,), np.float64, 0.0),
    "body_orientation": ((4,), np.float64, 0.0),
    "body_velocity": ((3,), np.float64, 0.0),
    "body_angular_velocity": ((3,), np.float64, 0.0),
    "body_mu_s": ((), np.float64, 0.0),
    "body_mu_k": ((), np.float64, 0.0),
    "body_own_friction": ((), np.bool_, False),
}
_PARTICLE_FIELDS = {
    "particle_offset": ((3,), np.float64),
    "particle_body": ((), np.int64),
    "particle_position": ((3,), np.float64),
    "particle_velocity": ((3,), np.float64),
    "particle_force": ((3,), np.float64),
    "particle_torque": ((3,), np.float64),
}
_STATIC_FIELDS = {
    "static_position": ((3,), np.float64),
    "static_velocity": ((3,), np.float64),
    "static_active": ((), np.bool_),
}


_SCRATCH = ("box_buffer",)  # written before it is read in every sub-step: not state
_NO_ITEMS, _NO_VECTORS = np.zeros(0, np.int64), np.zeros((0, 3))  # never written: shared


def _plain(value) -> bool:
    return isinstance(value, (np.ndarray, bool, int, float, np.integer, np.floating, np.bool_))


class ParticleState:
    """The arrays of a :class:`World` (what changes in time), with capacity rows.

    Only the first ``body_count`` / ``particle_count`` / ``static_count`` rows are
    live. Bodies (slot-indexed): ``body_mass`` (B,) [kg], ``body_inertia`` and
    ``body_inertia_inv`` (B, 3, 3) body frame (27) [kg m^2], ``body_position`` (B, 3)
    [m], ``body_momentum`` P (B, 3) [kg m/s], ``body_angular_momentum`` L (B, 3)
    [kg m^2/s] about the centre of mass, ``body_orientation`` q (B, 4), derived
    ``body_velocity`` (B, 3) [m/s] and ``body_angular_velocity`` (B, 3) [rad/s];
    ``body_particle_start`` (B + 1,) so body b owns particles [start[b], start[b+1]);
    friction ``body_mu_s``, ``body_mu_k`` (B,) (the world's unless
    ``body_own_friction``).
    Particles: ``particle_offset`` (P, 3) [m] in the body frame, ``particle_body``
    (P,) slot, derived ``particle_position``/``particle_velocity`` (P, 3), and the
    last sub-step's contact ``particle_force`` (P, 3) [N] and ``particle_torque``
    (P, 3) [N m] about the particle centre. Contact history, double-buffered
    (leading axis 2, ``current`` the live one), stored by row: particle p's list
    is row ``hist_row[c, p]`` (-1: none) of ``hist_count`` (2, P),
    ``hist_partner`` (2, P, C), ``hist_shear`` (2, P, C, 3) [m], ``hist_sliding``
    (2, P, C), with rolling resistance ``hist_roll`` (2, P, C, 3) [N m] (else
    (2, 1, 1, 3), unused); rows follow the grid order of the last sub-step. Statics:
    ``static_position``, ``static_velocity`` (S, 3), ``static_active`` (S,). Contact
    grids (one of the body particles, rebuilt every sub-step; one of the active statics,
    rebuilt when they changed or move): ``*_cell_start``, ``*_grid_shape``,
    ``*_grid_origin``, ``*_source`` and the ``*_sorted_*`` copies in cell order;
    ``body_rank`` (P,) each particle's position in the body grid; ``box_buffer`` the
    contact stage's scratch for the candidates of a body's box (grids._box_items).
    """

    def __init__(self, capacity: int, rolling: bool = False):
        self.capacity = capacity
        self.rolling = rolling
        self.body_count = 0
        self.particle_count = 0
        self.static_count = 0
        self.current = 0
        for name, (shape, dtype, fill) in _BODY_FIELDS.items():
            setattr(self, name, np.full((16,) + shape, fill, dtype=dtype))
        self.body_orientation[:, 0] = 1.0
        self.body_particle_start = np.zeros(17, dtype=np.int64)
        for name, (shape, dtype) in _PARTICLE_FIELDS.items():
            setattr(self, name, np.zeros((64,) + shape, dtype=dtype))
        self.hist_count = np.zeros((2, 64), dtype=np.int32)
        self.hist_row = np.full((2, 64), -1, dtype=np.int64)
        self.hist_partner = np.zeros((2, 64, capacity), dtype=np.int32)
        self.hist_shear = np.zeros((2, 64, capacity, 3))
        self.hist_sliding = np.zeros((2, 64, capacity), dtype=np.uint8)
        self.hist_roll = np.zeros((2, 64 if rolling else 1, capacity if rolling else 1, 3))
        for name, (shape, dtype) in _STATIC_FIELDS.items():
            setattr(self, name, np.zeros((64,) + shape, dtype=dtype))
        self._allocate_grid()
        # per chunk of bodies (contacts.contact_stage), four chunks a thread; its size
        # does not follow the counts, so it is allocated once
        self.box_buffer = np.zeros((4 * numba.config.NUMBA_NUM_THREADS, 4, self.box_capacity),
                                   dtype=np.int64)

    # Verlet list entries per body particle; a particle with more partners within
    # 2r + skin (a dense cluster pressed into a wall of statics) searches its cells
    body_list_capacity = 24
    static_list_capacity = 32
    # candidates a body's box holds per grid, + 1 spare (more: its spheres search their cells)
    box_capacity = BOX_CAPACITY

    def _allocate_grid(self) -> None:
        # 4 cells per item: a settled pile fills about one cell per sphere, so only
        # loose or spread-out configurations reach the cap and wrap
        P = self.particle_offset.shape[0]
        S = self.static_position.shape[0]
        self.body_key = np.zeros(P, dtype=np.int64)
        self.body_item = np.zeros(P, dtype=np.int64)
        self.body_cell_start = np.zeros(max(4 * P, 1 << 15) + 1, dtype=np.int64)
        self.body_grid_shape = np.full(3, 3, dtype=np.int64)
        self.body_grid_origin = np.zeros(3)
        self.body_grid_size = np.zeros(1)  # its cell [m]; 0: none built yet
        self.body_source = np.zeros(P, dtype=np.int64)
        self.body_rank = np.zeros(P, dtype=np.int64)
        self.body_sorted_body = np.zeros(P, dtype=np.int64)
        self.body_sorted_position = np.zeros((P, 3))
        self.body_sorted_velocity = np.zeros((P, 3))
        self.body_sorted_angular_velocity = np.zeros((P, 3))
        # Verlet lists (World(skin > 0)), in grid order: partners' grid positions
        self.body_list = np.zeros((P, self.body_list_capacity), dtype=np.int32)
        self.body_list_count = np.zeros(P, dtype=np.int64)
        self.static_list = np.zeros((P, self.static_list_capacity), dtype=np.int32)
        self.static_list_count = np.zeros(P, dtype=np.int64)
        self.list_position = np.zeros((P, 3))
        self.static_key = np.zeros(S, dtype=np.int64)
        self.static_item = np.zeros(S, dtype=np.int64)
        self.static_cell_start = np.zeros(max(4 * S, 1 << 15) + 1, dtype=np.int64)
        self.static_grid_shape = np.full(3, 3, dtype=np.int64)
        self.static_grid_origin = np.zeros(3)
        self.static_grid_size = np.ones(1)
        self.static_source = np.zeros(S, dtype=np.int64)
        self.static_sorted_position = np.zeros((S, 3))
        self.static_sorted_velocity = np.zeros((S, 3))

    def reserve(self, bodies: int, particles: int, statics: int) -> bool:
        """Grow (by doubling) to hold the given counts; True if any array moved."""
        moved = False
        cap = self.body_mass.shape[0]
        if bodies > cap:
            new = max(bodies, 2 * cap)
            for name, (_, _, fill) in _BODY_FIELDS.items():
                setattr(self, name, _grown(getattr(self, name), new, fill))
            self.body_orientation[self.body_count:, 0] = 1.0
            start = np.full(new + 1, self.particle_count, dtype=np.int64)
            start[: self.body_count + 1] = self.body_particle_start[: self.body_count + 1]
            self.body_particle_start = start
            moved = True
        grid = False
        cap = self.particle_offset.shape[0]
        if particles > cap:
            new = max(particles, 2 * cap)
            for name in _PARTICLE_FIELDS:
                setattr(self, name, _grown(getattr(self, name), new))
            for name in ("hist_count", "hist_row", "hist_partner", "hist_shear", "hist_sliding") \
                    + (("hist_roll",) if self.rolling else ()):
                setattr(self, name, _grown_axis1(getattr(self, name), new))
            grid = True
        cap = self.static_position.shape[0]
        if statics > cap:
            new = max(statics, 2 * cap)
            for name in _STATIC_FIELDS:
                setattr(self, name, _grown(getattr(self, name), new))
            grid = True
        if grid:
            self._allocate_grid()
        return moved or grid


class World:
    """Rigid bodies of equal spheres plus static particles, in one frame.

    Parameters [units]: radius [m], k_n [N/m], k_s [N/m], eta [N s/m], mu_s, mu_k,
    density [kg/m^3], gravity (3,) [m/s^2], dt [s] (one integration step, checked
    against :func:`safe_dt`), contact_capacity (contacts remembered per body
    particle; see :meth:`contact_overflow_count`), parallel (True: ``prange``
    kernels on numba's threads, ``numba.set_num_threads``; False: serial; None:
    parallel from ``World.parallel_threshold`` body particles on), sort_interval
    (sub-steps between :meth:`sort_bodies`; 0: never; None: every
    ``World.default_sort_interval`` from ``World.sort_threshold`` body particles on,
    where sorting pays off: a large pack reads memory in order), skin [m]
    (Verlet lists of the partners within 2r + skin, rebuilt when some pair may have
    closed the skin; None: ``World.default_skin`` radii; 0: search the contact grids
    every sub-step, best when particles cross a good part of a radius per sub-step).

    Determinism: each particle's force and each body's update is computed by one
    thread, in a fixed order, so a run is bitwise identical for any number of
    threads and for ``parallel`` True or False.

    Body ids are ints that stay valid, and keep naming the same body, when other
    bodies are removed or the slots sorted. Bulk accessors return rows in slot order,
    which :meth:`body_ids` gives. Static ids are ints 0..S-1 in the order added.
    """

    parallel_threshold = 8000
    # sort_interval None: sort_bodies every default_sort_interval sub-steps from
    # sort_threshold body particles on (below it the step's arrays fit in cache)
    sort_threshold = 8000
    default_sort_interval = 200
    # skin None: this many radii
    default_skin = 0.2

    def __init__(self, radius, k_n, k_s, eta, mu_s, mu_k, density, gravity=(0.0, -9.81, 0.0),
                 dt=None, contact_capacity=16, parallel=None, mu_r=0.0, sort_interval=None,
                 skin=None, impact_speed=0.0, k_impact=0.0):
        if dt is None:
            raise ValueError("dt must be given: the integration step [s]")
        self.params = ParticleParams(radius=radius, k_n=k_n, k_s=k_s, eta=eta, mu_s=mu_s,
                                     mu_k=mu_k, density=density, dt=dt,
                                     contact_capacity=contact_capacity, mu_r=mu_r,
                                     impact_speed=impact_speed, k_impact=k_impact)
        if parallel not in (None, True, False):
            raise ValueError(f"parallel must be None, True or False, got {parallel!r}")
        self.parallel = parallel
        if sort_interval is not None and (sort_interval.__class__ is bool
                                          or not isinstance(sort_interval, (int, np.integer))
                                          or sort_interval < 0):
            raise ValueError(f"sort_interval must be None or an integer >= 0, "
                             f"got {sort_interval!r}")
        self.sort_interval = sort_interval
        self.skin = 0.0
        self.set_skin(self.default_skin * self.params.radius if skin is None else skin)
        self._steps_since_sort = 1 << 62  # sort at the first step
        self._gravity = np.zeros(3)
        self.set_gravity(gravity)
        self.state = ParticleState(self.params.contact_capacity, self.params.mu_r > 0.0)
        self._next_body_id = 0
        self._slot_of_id = np.full(16, -1, dtype=np.int64)
        # the step's figures, slots named in structs (GRID_ITEMS, CONTACTS, ...)
        self._counters = np.zeros(structs.COUNTER_COUNT, dtype=np.int64)
        self._kargs = None          # the state as the kernels' tuples, and as plain ones
        self._kplain = None
        self._static_dirty = True   # the statics' grid must be rebuilt
        self._lists_valid = False   # the Verlet lists hold for the bodies as they are
        self._static_moving = False  # some static has a non-zero velocity
        self.ran_parallel = False    # the last step ran the prange kernels on numba's threads

    # ------------------------------------------------------------------ counts

    @property
    def body_count(self) -> int:
        return self.state.body_count

    @property
    def particle_count(self) -> int:
        """Body particles P (statics not included)."""
        return self.state.particle_count

    @property
    def static_count(self) -> int:
        return self.state.static_count

    @property
    def time_step(self) -> float:
        """dt [s]."""
        return self.params.dt

    def set_time_step(self, dt) -> None:
        """dt [s] from the next step on, checked as the constructor's (a caller that raises its
        sub-steps while an impact may be met, :attr:`ParticleParams.impact_dt`)."""
        dt = _finite_float("dt", dt)
        if dt == self.params.dt:
            return
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        p, st = self.params, self.state
        lightest = p.particle_mass  # and the lightest body's spheres (their own density)
        if st.body_count:
            lightest = min(lightest, float(st.body_sphere_mass[:st.body_count].min()))
        check_dt(dt, lightest, p.k_n, p.k_s, p.eta, p.mu_r)
        self.params = dataclasses.replace(p, dt=dt)
        self._kargs = None

    # ------------------------------------------------------------------ control

    def set_gravity(self, gravity) -> None:
        """Set gravity (3,) [m/s^2]; in the pan frame, the apparent gravity. Cheap: call
        it every model step."""
        g = np.asarray(gravity, dtype=np.float64)
        if g.shape != (3,):
            raise ValueError(f"gravity must have shape (3,), got {g.shape}")
        if not np.isfinite(g).all():
            raise ValueError("gravity must be finite (no NaN or inf)")
        self._gravity[:] = g

    @property
    def gravity(self) -> np.ndarray:
        """Gravity (3,) [m/s^2] (a copy)."""
        return self._gravity.copy()

    # ------------------------------------------------------------------ bodies

    def add_body(self, offsets, position, velocity=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0),
                 density=None, friction=None) -> int:
        """Add a rigid body of ``len(offsets)`` spheres; returns its id.

        offsets (n, 3) [m]: sphere centres in the body frame, meant relative to the
        centre of mass. If their mean is not zero the engine shifts them by it (all
        spheres weigh the same), so the spheres still land where the caller put
        them, at position + R offsets, and :meth:`body_position` reports the centre
        of mass, not ``position``. position (3,) [m]: where the origin of
        ``offsets`` goes. velocity (3,) [m/s]: of the centre of mass.
        angular_velocity (3,) [rad/s], world frame. orientation (4,): quaternion
        (s, x, y, z) (19)(20), normalised here. density [kg/m^3]: this body's
        spheres (default: the world's); checked against the dt rule. friction:
        ``(mu_s, mu_k)`` of this body, or None for the world's (see
        :meth:`set_body_friction` for how contacts combine them).

        Inertia (27) sums the spheres as point masses plus each sphere's own
        (2/5) m r^2, which keeps I invertible for one sphere or a row of them.
        """
        off = _finite_array("offsets", offsets, (-1, 3))
        if off.shape[0] < 1:
            raise ValueError("offsets must hold at least one sphere")
        pos = _finite_array("position", position, (3,))
        vel = _finite_array("velocity", velocity, (3,))
        omega = _finite_array("angular_velocity", angular_velocity, (3,))
        q = _finite_array("orientation", orientation, (4,))
        qn = float(np.linalg.norm(q))
        if qn < 1e-12:
            raise ValueError("orientation must be a non-zero quaternion (s, x, y, z)")
        q = q / qn
        p = self.params
        m = self._sphere_mass(density)
        own = friction is not None
        mu_s, mu_k = self._body_friction(friction) if own else (p.mu_s, p.mu_k)

        n = off.shape[0]
        centre = off.mean(axis=0)
        off = off - centre
        R = _rotation(q)
        inertia = m * (np.sum(off * off) * np.eye(3) - off.T @ off)
        inertia += n * _SPHERE_INERTIA * m * p.radius ** 2 * np.eye(3)
        inertia = _snapped_top(inertia)
        inertia_inv = np.linalg.inv(inertia)
        inertia_inv = 0.5 * (inertia_inv + inertia_inv.T)

        st = self.state
        b = st.body_count
        p0 = st.particle_count
        if st.reserve(b + 1, p0 + n, st.static_count):
            self._kargs = None
        bid = self._next_body_id
        self._next_body_id += 1
        if bid >= self._slot_of_id.shape[0]:
            self._slot_of_id = _grown(self._slot_of_id, 2 * self._slot_of_id.shape[0], -1)
        self._slot_of_id[bid] = b
        st.body_id[b] = bid
        st.body_mass[b] = n * m
        st.body_sphere_mass[b] = m
        st.body_mu_s[b] = mu_s
        st.body_mu_k[b] = mu_k
        st.body_own_friction[b] = own
        st.body_inertia[b] = inertia
        st.body_inertia_inv[b] = inertia_inv
        st.body_position[b] = pos + R @ centre
        st.body_momentum[b] = n * m * vel
        st.body_orientation[b] = q
        st.body_angular_momentum[b] = R @ inertia @ R.T @ omega
        st.body_particle_start[b] = p0
        st.body_particle_start[b + 1:] = p0 + n
        st.particle_offset[p0:p0 + n] = off
        st.particle_body[p0:p0 + n] = b
        st.hist_row[:, p0:p0 + n] = -1
        st.body_count = b + 1
        st.particle_count = p0 + n
        self._kargs = None
        self._refresh(np.array([b], dtype=np.int64))
        return bid

    def _sphere_mass(self, density) -> float:
        """The mass [kg] of a sphere of ``density`` (None: the world's), checked against the
        dt rule when it is the body's own."""
        p = self.params
        rho = p.density if density is None else _finite_float("density", density)
        if rho <= 0.0:
            raise ValueError(f"density must be > 0, got {rho}")
        m = p.sphere_mass(rho)
        if density is not None:
            check_dt(p.dt, m, p.k_n, p.k_s, p.eta, p.mu_r)
        return m

    @staticmethod
    def _body_friction(friction) -> tuple[float, float]:
        try:
            mu_s, mu_k = friction
        except (TypeError, ValueError):
            raise ValueError(f"friction must be None or (mu_s, mu_k), got {friction!r}") from None
        return _friction(mu_s, mu_k)

    def remove_body(self, body: int) -> None:
        """Remove body ``body``; other ids stay valid. Contacts with it are forgotten."""
        self.remove_bodies([body])

    def remove_bodies(self, bodies) -> None:
        """Remove the bodies of ids ``bodies`` (K,) in one compaction (O(P) numpy)."""
        slots = self._slots(bodies)
        self._lists_valid = False
        st = self.state
        B, P = st.body_count, st.particle_count
        keep_body = np.ones(B, dtype=bool)
        keep_body[slots] = False
        counts = np.diff(st.body_particle_start[: B + 1])
        keep_particle = np.repeat(keep_body, counts)
        nb = int(keep_body.sum())
        np_ = int(keep_particle.sum())
        new_index = np.full(max(P, 1), -1, dtype=np.int64)
        new_index[:P][keep_particle] = np.arange(np_)
        new_slot = np.full(max(B, 1), -1, dtype=np.int64)
        new_slot[:B][keep_body] = np.arange(nb)

        for name in _BODY_FIELDS:
            a = getattr(st, name)
            a[:nb] = a[:B][keep_body]
        st.body_particle_start[: nb + 1] = np.concatenate([[0], np.cumsum(counts[keep_body])])
        st.body_particle_start[nb + 1:] = np_
        for name in _PARTICLE_FIELDS:
            a = getattr(st, name)
            a[:np_] = a[:P][keep_particle]
        st.particle_body[:np_] = new_slot[st.particle_body[:np_]]

        # contact history: drop the removed particles' rows, renumber the partners,
        # forget contacts with removed particles, keep every list packed
        c = st.current
        C = self.params.contact_capacity
        count, partner, shear, sliding, roll = self._history_by_particle()
        count = count[keep_particle]
        partner = partner[keep_particle]
        shear = shear[keep_particle]
        sliding = sliding[keep_particle]
        used = np.arange(C)[None, :] < count[:, None]
        renum = np.where(partner >= 0, new_index[np.clip(partner, 0, max(P - 1, 0))], partner)
        valid = used & ((partner < 0) | (renum >= 0))
        order = np.argsort(~valid, axis=1, kind="stable")
        st.hist_partner[c, :np_] = np.take_along_axis(renum, order, 1).astype(np.int32)
        st.hist_shear[c, :np_] = np.take_along_axis(shear, order[:, :, None], 1)
        st.hist_sliding[c, :np_] = np.take_along_axis(sliding, order, 1)
        if st.rolling:
            st.hist_roll[c, :np_] = np.take_along_axis(roll[keep_particle], order[:, :, None], 1)
        st.hist_count[c, :np_] = valid.sum(axis=1)
        st.hist_row[c, :np_] = np.arange(np_)

        st.body_count = nb
        st.particle_count = np_
        self._slot_of_id[:] = -1
        self._slot_of_id[st.body_id[:nb]] = np.arange(nb)
        self._kargs = None

    def sort_bodies(self) -> None:
        """Renumber the body slots in the order of the contact grid's cells (by the cell
        of each body's centre of mass: x fastest, then y, then z), so that the step's
        particle loops read and write memory in sequence instead of jumping across it.

        Ids, state and contact history are kept; only the slot order changes, and so the
        row order of the bulk accessors (:meth:`body_ids` names the rows). Steps after it
        sum each particle's contact forces in another order, so they agree with an
        unsorted run to rounding, not bitwise. ``World(sort_interval=...)`` says how
        often :meth:`step` calls it.
        """
        st = self.state
        B = st.body_count
        if B < 2:
            return
        x = st.body_position[:B]
        cell = np.floor((x - x.min(axis=0)) / (2.0 * self.params.radius)).astype(np.int64)
        self._permute_bodies(np.lexsort((cell[:, 0], cell[:, 1], cell[:, 2])))

    def _permute_bodies(self, order: np.ndarray) -> None:
        """New slot i is old slot ``order[i]`` (a permutation of the B live slots)."""
        self._lists_valid = False
        st = self.state
        B, P = st.body_count, st.particle_count
        start = st.body_particle_start[: B + 1]
        counts = np.diff(start)
        # old particle index of each new particle, body by body
        new_counts = counts[order]
        new_start = np.concatenate([[0], np.cumsum(new_counts)])
        old_of_new = (np.repeat(start[order] - new_start[:-1], new_counts)
                      + np.arange(P))
        new_of_old = np.empty(P, dtype=np.int64)
        new_of_old[old_of_new] = np.arange(P)
        slot_of_old = np.empty(B, dtype=np.int64)
        slot_of_old[order] = np.arange(B)
        for name in _BODY_FIELDS:
            a = getattr(st, name)
            a[:B] = a[:B][order]
        st.body_particle_start[: B + 1] = new_start
        for name in _PARTICLE_FIELDS:
            a = getattr(st, name)
            a[:P] = a[:P][old_of_new]
        st.particle_body[:P] = slot_of_old[st.particle_body[:P]]
        # the history rows stay where they are (grid order); their owners and the body
        # partners they name are renumbered
        c = st.current
        st.hist_row[c, :P] = st.hist_row[c, :P][old_of_new]
        renumber_partners(st.hist_count[c], st.hist_partner[c], new_of_old)
        self._slot_of_id[st.body_id[:B]] = np.arange(B)

    def _slots(self, bodies) -> np.ndarray:
        if bodies is None:  # every body, in slot order: no id look-up
            B = self.state.body_count
            every = self.__dict__.get("_every_slot")
            if every is None or every.shape[0] != B:
                every = self._every_slot = np.arange(B, dtype=np.int64)
            return every
        ids = np.asarray(bodies)
        if ids.size == 0:
            return np.zeros(0, dtype=np.int64)
        if ids.dtype.kind not in "iu":
            raise ValueError(f"body ids must be integers, got {bodies!r}")
        ids = ids.astype(np.int64).reshape(-1)
        ok = (ids >= 0) & (ids < self._next_body_id)
        slots = np.full(ids.shape, -1, dtype=np.int64)
        slots[ok] = self._slot_of_id[ids[ok]]
        if np.any(slots < 0):
            raise ValueError(f"no body with id {int(ids[slots < 0][0])}")
        return slots

    def _slot(self, body) -> int:
        if not isinstance(body, (int, np.integer)) or body < 0 or body >= self._next_body_id \
                or self._slot_of_id[body] < 0:
            raise ValueError(f"no body with id {body!r}")
        return int(self._slot_of_id[body])

    # ------------------------------------------------------------------ statics

    def add_static(self, points, velocities=None, active=True) -> np.ndarray:
        """Add static particles; returns their ids (n,) int64.

        points (n, 3) [m]; velocities (n, 3) [m/s] or None (at rest); active: a
        bool or an (n,) mask (:meth:`set_static_active`). Statics have infinite
        mass: contacts do not move them. They are kinematic: each sub-step moves
        them by velocity * dt, and their velocity enters the damping and the shear
        spring of their contacts.
        """
        pts = _finite_array("points", points, (-1, 3))
        n = pts.shape[0]
        vel = (np.zeros((n, 3)) if velocities is None
               else _finite_array("velocities", velocities, (n, 3)))
        act = np.broadcast_to(np.asarray(active, dtype=bool), (n,))
        st = self.state
        s0 = st.static_count
        if st.reserve(st.body_count, st.particle_count, s0 + n):
            self._kargs = None
        st.static_position[s0:s0 + n] = pts
        st.static_velocity[s0:s0 + n] = vel
        st.static_active[s0:s0 + n] = act
        st.static_count = s0 + n
        self._kargs = None
        self._static_moving = any_static_moving(st.static_count, st.static_velocity)
        return np.arange(s0, s0 + n, dtype=np.int64)

    def set_static(self, ids, points, velocities=None, active=None) -> None:
        """Set positions (n, 3) [m] and velocities (n, 3) [m/s] (None: zero) of the
        statics ``ids`` (n,) int array, and optionally their active mask (n,).
        One validating numba pass: meant to be called every model step."""
        st = self.state
        idx = ids if (isinstance(ids, np.ndarray) and ids.dtype == np.int64
                      and ids.ndim == 1) else self._static_ids(ids)
        n = idx.shape[0]
        pts = points if (isinstance(points, np.ndarray) and points.dtype == np.float64) \
            else np.asarray(points, dtype=np.float64)
        if pts.shape != (n, 3):
            raise ValueError(f"points must have shape ({n}, 3), got {pts.shape}")
        if velocities is None:
            vel = pts
        else:
            vel = velocities if (isinstance(velocities, np.ndarray)
                                 and velocities.dtype == np.float64) \
                else np.asarray(velocities, dtype=np.float64)
            if vel.shape != (n, 3):
                raise ValueError(f"velocities must have shape ({n}, 3), got {vel.shape}")
        if active is None:
            act = st.static_active[:0]
        else:
            act = np.asarray(active, dtype=np.bool_)
            if act.ndim == 0:
                act = np.full(n, bool(act))
            if act.shape != (n,):
                raise ValueError(f"active must have shape ({n},), got {act.shape}")
        bad = set_statics(idx, pts, vel, velocities is not None, act, active is not None,
                                  st.static_position[: st.static_count],
                                  st.static_velocity[: st.static_count],
                                  st.static_active[: st.static_count])
        if bad:
            raise ValueError({1: "points must be finite (no NaN or inf)",
                              2: "velocities must be finite (no NaN or inf)",
                              3: f"static ids must lie in [0, {st.static_count})"}[bad])
        self._static_dirty = True
        self._static_moving = (velocities is not None or self._static_moving) and \
            any_static_moving(st.static_count, st.static_velocity)

    def set_static_active(self, ids, mask) -> None:
        """Choose which statics ``ids`` (n,) take part in contacts: ``mask`` (n,) or a
        bool. Inactive statics are not put into the contact grid at all (SPEC §4
        step 8, eq. 47); contacts with them are forgotten."""
        idx = self._static_ids(ids)
        self.state.static_active[idx] = np.broadcast_to(np.asarray(mask, dtype=bool), idx.shape)
        self._static_dirty = True

    def _static_ids(self, ids) -> np.ndarray:
        idx = np.asarray(ids)
        if idx.size == 0:
            return np.zeros(0, dtype=np.int64)
        if idx.dtype.kind not in "iu":
            raise ValueError("static ids must be an integer array")
        idx = idx.reshape(-1)
        if idx.min() < 0 or idx.max() >= self.state.static_count:
            raise ValueError(f"static ids must lie in [0, {self.state.static_count})")
        return idx

    def static_positions(self) -> np.ndarray:
        """(S, 3) [m] (copy)."""
        return self.state.static_position[: self.state.static_count].copy()

    def static_velocities(self) -> np.ndarray:
        """(S, 3) [m/s] (copy)."""
        return self.state.static_velocity[: self.state.static_count].copy()

    def static_active(self) -> np.ndarray:
        """(S,) bool: which statics take part in contacts (copy)."""
        return self.state.static_active[: self.state.static_count].copy()

    # ------------------------------------------------------------------ step

    def _kernel_args(self):
        """The state as the kernels' structured tuples (:mod:`structs`), built again only
        when an array moved or a count or parameter changed (``_kargs`` None)."""
        if self._kargs is None:
            self._lists_valid = False
            p, st = self.params, self.state
            # impacts latch only at a dt that resolves their spring: at a coarser one the stiff
            # spring would throw the body back faster than it came (omega dt near 2)
            k_impact = p.k_impact if p.dt <= p.impact_dt * (1.0 + 1e-9) else 0.0
            params = structs.Params(p.dt, p.radius, p.k_n, p.k_s, p.eta, p.mu_s, p.mu_k, p.mu_r,
                                    p.rolling_stiffness, self.skin, self._gravity,
                                    p.impact_speed, k_impact)
            bodies = structs.Bodies(st.body_count, st.body_particle_start, st.body_mass,
                                    st.body_inertia_inv, st.body_mu_s, st.body_mu_k,
                                    st.body_position, st.body_momentum, st.body_angular_momentum,
                                    st.body_orientation, st.body_velocity,
                                    st.body_angular_velocity)
            particles = structs.Particles(st.particle_count, st.particle_body, st.particle_offset,
                                          st.particle_position, st.particle_velocity,
                                          st.particle_force, st.particle_torque)
            statics = structs.Statics(st.static_count, st.static_active, st.static_position,
                                      st.static_velocity)
            body_grid = structs.Grid(st.body_key, st.body_item, st.body_cell_start,
                                     st.body_grid_shape, st.body_grid_origin, st.body_grid_size,
                                     st.body_source, st.body_sorted_position,
                                     st.body_sorted_velocity, st.body_rank, st.body_sorted_body,
                                     st.body_sorted_angular_velocity)
            # the statics' grid has no bodies: empty arrays of the body grid's types
            static_grid = structs.Grid(st.static_key, st.static_item, st.static_cell_start,
                                       st.static_grid_shape, st.static_grid_origin,
                                       st.static_grid_size, st.static_source,
                                       st.static_sorted_position, st.static_sorted_velocity,
                                       _NO_ITEMS, _NO_ITEMS, _NO_VECTORS)
            history = structs.History(st.hist_count, st.hist_row, st.hist_partner, st.hist_shear,
                                      st.hist_sliding, st.hist_roll)
            buffers = structs.Buffers(st.body_list, st.body_list_count, st.static_list,
                                      st.static_list_count, st.list_position, st.box_buffer)
            self._kargs = (params, bodies, particles, statics, body_grid, static_grid, history,
                           buffers)
            self._kplain = structs.plain(self._kargs)
            self._static_dirty = True
        return self._kargs

    def _kernel_state(self) -> tuple:
        """:meth:`_kernel_args` as plain tuples (:func:`structs.plain`), the kernels' calls."""
        if self._kargs is None:
            self._kernel_args()
        return self._kplain

    def step(self, substeps: int = 1) -> None:
        """Advance ``substeps`` integration steps of dt (k dt in all) in one kernel call.

        Each sub-step: contact grid (§2.2.4), contact forces (29)-(39), bodies
        (11)-(28), statics moved by velocity * dt.
        """
        if substeps.__class__ is not int:
            if not isinstance(substeps, (int, np.integer)):
                raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
            substeps = int(substeps)
        if substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        st = self.state
        interval = self.sort_interval
        if interval is None:
            interval = self.default_sort_interval if st.particle_count >= self.sort_threshold \
                else 0
        if interval and self._steps_since_sort >= interval:
            self.sort_bodies()
            self._steps_since_sort = 0
        self._steps_since_sort += substeps
        state = self._kernel_state()
        par = self.parallel
        if par is None:
            par = st.particle_count >= self.parallel_threshold
        self.ran_parallel = par
        rebuild = self._static_dirty or self._static_moving
        threads = 0
        if not par:
            # the kernels are prange loops (see step.step_kernel); serial = one thread
            threads = numba.get_num_threads()
            if threads != 1:
                numba.set_num_threads(1)
        keep = self._lists_valid and not rebuild
        try:
            st.current = step_entry(substeps, rebuild, self._static_moving, keep, st.current,
                                    state, self._counters)
            self._lists_valid = self.skin > 0.0
        finally:
            if threads > 1:
                numba.set_num_threads(threads)
        self._static_dirty = False
        if self._counters[structs.NON_FINITE]:
            raise FloatingPointError("particle state stopped being finite (dt too large for "
                                     "the forces in play?)")

    # ------------------------------------------------------------------ diagnostics

    def contact_count(self) -> int:
        """Contacts (pairs with d <= 2r) in the last sub-step: body-body + body-static."""
        return int(self._counters[structs.CONTACTS])

    def grid_particle_count(self) -> int:
        """Particles put into the contact grid in the last sub-step, body particles plus
        active statics: the thesis's Table 1 "particles in contact tests"."""
        return int(self._counters[structs.GRID_ITEMS])

    def set_skin(self, skin) -> None:
        """Verlet-list skin [m] from the next step on (0: search the grids every sub-step)."""
        skin = _finite_float("skin", skin)
        if skin < 0.0:
            raise ValueError(f"skin must be >= 0, got {skin}")
        self.skin = skin
        self._kargs = None

    def neighbour_list_builds(self) -> int:
        """Verlet list builds so far (0 with ``skin`` 0: the grids are searched every
        sub-step)."""
        return int(self._counters[structs.LIST_BUILDS])

    def contact_overflow_count(self) -> int:
        """Contacts over all sub-steps of the last :meth:`step` that found no free
        history slot (``contact_capacity``): they were pushed apart and damped, but
        their shear spring restarted from zero. 0 in a healthy run."""
        return int(self._counters[structs.HISTORY_OVERFLOW])

    def overflow_counts(self) -> dict:
        """The fallbacks the last :meth:`step` took, over all its sub-steps, by name (all 0 in
        a healthy run, but each keeps the physics exact except ``history``):

        - ``history``: contacts that found no free history slot (:meth:`contact_overflow_count`).
        - ``body_list``, ``static_list``: Verlet lists (``skin`` > 0) built with more partners
          than ``ParticleState.body_list_capacity`` / ``static_list_capacity``; those
          particles search their cells instead.
        - ``box``: bodies whose box held more candidates than ``ParticleState.box_capacity``
          (``skin`` 0), per sub-step; their spheres search their cells instead.
        - ``grid``: grid builds whose cells were capped (particles spread far apart), so
          cell coordinates wrap; far particles share cells with near ones and fail their
          distance tests.
        """
        return {name: int(self._counters[k]) for name, k in structs.OVERFLOWS.items()}

    def kinetic_energy(self) -> float:
        """Sum of (1/2) M v^2 + (1/2) omega . L over bodies [J]."""
        st = self.state
        n = st.body_count
        return float(0.5 * np.sum(st.body_momentum[:n] * st.body_velocity[:n])
                     + 0.5 * np.sum(st.body_angular_momentum[:n] * st.body_angular_velocity[:n]))

    def _history_by_particle(self):
        """The live history in particle order: count (P,), partner (P, C) int64,
        shear (P, C, 3), sliding (P, C), rolling moment (P, C, 3) or None (copies)."""
        st = self.state
        P, c = st.particle_count, st.current
        row = st.hist_row[c, :P]
        has = row >= 0
        r = np.where(has, row, 0)
        count = np.where(has, st.hist_count[c, r], 0)
        return (count, st.hist_partner[c, r].astype(np.int64), st.hist_shear[c, r],
                st.hist_sliding[c, r], st.hist_roll[c, r] if st.rolling else None)

    def contacts(self):
        """The live contact history: (particle (K,), partner (K,), shear (K, 3) [m],
        sliding (K,) bool). ``partner`` >= 0 is a body particle, -(s+1) static ``s``.
        A body-body contact appears once from each side, with opposite shear."""
        C = self.params.contact_capacity
        count, partner, shear, sliding, _ = self._history_by_particle()
        used = np.arange(C)[None, :] < count[:, None]
        particle = np.nonzero(used)[0]
        return particle, partner[used], shear[used], (sliding[used] & SLIDING).astype(bool)

    def rolling_moments(self) -> np.ndarray:
        """Rolling moment M_r (K, 3) [N m] on the particle of each contact, in the order
        of :meth:`contacts` (zeros when ``mu_r`` is 0)."""
        C = self.params.contact_capacity
        count, _, shear, _, roll = self._history_by_particle()
        used = np.arange(C)[None, :] < count[:, None]
        return roll[used] if roll is not None else np.zeros_like(shear[used])

    def particle_forces(self):
        """Contact force (P, 3) [N] on each body particle, and torque (P, 3) [N m] about
        its centre, from the last sub-step (copies)."""
        st = self.state
        P = st.particle_count
        return st.particle_force[:P].copy(), st.particle_torque[:P].copy()

    # ------------------------------------------------------------------ setters

    def _refresh(self, slots: np.ndarray) -> None:
        self._lists_valid = False
        state = self._kernel_state()
        refresh_bodies(slots, state[1], state[2])

    def set_body_positions(self, bodies, positions) -> None:
        """Move the centres of mass of ``bodies`` (K,) ids to ``positions`` (K, 3) [m]."""
        slots = self._slots(bodies)
        self.state.body_position[slots] = _finite_array("positions", positions,
                                                        (slots.shape[0], 3))
        self._refresh(slots)

    def set_body_velocities(self, bodies, velocities) -> None:
        """Set the centre-of-mass velocities (K, 3) [m/s] of ``bodies`` (K,) ids (None:
        every body, rows in slot order as :meth:`body_ids`; the plural setters all take
        None so)."""
        slots = self._slots(bodies)
        v = _finite_array("velocities", velocities, (slots.shape[0], 3))
        self.state.body_momentum[slots] = self.state.body_mass[slots, None] * v
        self._refresh(slots)

    def set_body_angular_velocities(self, bodies, angular_velocities) -> None:
        """Set the world-frame angular velocities (K, 3) [rad/s] of ``bodies`` (K,) ids
        (L = R I(0) R^T omega)."""
        st = self.state
        slots = self._slots(bodies)
        w = _finite_array("angular_velocities", angular_velocities, (slots.shape[0], 3))
        R = _rotations(st.body_orientation[slots])
        wb = np.einsum("kji,kj->ki", R, w)
        Lb = np.einsum("kij,kj->ki", st.body_inertia[slots], wb)
        st.body_angular_momentum[slots] = np.einsum("kij,kj->ki", R, Lb)
        self._refresh(slots)

    def set_body_orientations(self, bodies, orientations) -> None:
        """Set the quaternions (K, 4) (s, x, y, z) of ``bodies`` (K,) ids, normalised
        here. The angular momentum L is kept (so omega follows the new pose)."""
        slots = self._slots(bodies)
        q = _finite_array("orientations", orientations, (slots.shape[0], 4))
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        if np.any(norm < 1e-12):
            raise ValueError("orientations must be non-zero quaternions (s, x, y, z)")
        self.state.body_orientation[slots] = q / norm
        self._refresh(slots)

    def set_body_friction(self, body, mu_s, mu_k) -> None:
        """Give body ``body`` its own static and kinetic friction (finite,
        0 <= mu_k <= mu_s); ``mu_s = mu_k = None`` returns it to the world's.

        A body-body contact uses the smaller mu_s and the smaller mu_k of its two
        bodies; a body-static contact (rice surface, pan) the smaller of the body's
        and the world's. Contacts already sliding keep their state.
        """
        b = self._slot(body)
        st = self.state
        if mu_s is None and mu_k is None:
            st.body_mu_s[b], st.body_mu_k[b] = self.params.mu_s, self.params.mu_k
            st.body_own_friction[b] = False
            return
        st.body_mu_s[b], st.body_mu_k[b] = _friction(mu_s, mu_k)
        st.body_own_friction[b] = True

    def body_friction(self, body) -> tuple[float, float]:
        """(mu_s, mu_k) of body ``body``: its own, or the world's if it has none."""
        b = self._slot(body)
        return float(self.state.body_mu_s[b]), float(self.state.body_mu_k[b])

    def set_body_position(self, body, position) -> None:
        """Move the centre of mass of body ``body`` to ``position`` (3,) [m]."""
        self._slot(body)
        self.set_body_positions([body], [_finite_array("position", position, (3,))])

    def set_body_velocity(self, body, velocity) -> None:
        """Set the centre-of-mass velocity (3,) [m/s] of body ``body``."""
        self._slot(body)
        self.set_body_velocities([body], [_finite_array("velocity", velocity, (3,))])

    def set_body_angular_velocity(self, body, angular_velocity) -> None:
        """Set the world-frame angular velocity (3,) [rad/s] of body ``body``."""
        self._slot(body)
        self.set_body_angular_velocities(
            [body], [_finite_array("angular_velocity", angular_velocity, (3,))])

    def set_body_orientation(self, body, orientation) -> None:
        """Set the quaternion (4,) (s, x, y, z) of body ``body``."""
        self._slot(body)
        self.set_body_orientations([body], [_finite_array("orientation", orientation, (4,))])

    # ------------------------------------------------------------------ accessors, one body

    def body_position(self, body) -> np.ndarray:
        """Centre of mass (3,) [m]."""
        return self.state.body_position[self._slot(body)].copy()

    def body_velocity(self, body) -> np.ndarray:
        """Centre-of-mass velocity (3,) [m/s], v = P/M (11)."""
        return self.state.body_velocity[self._slot(body)].copy()

    def body_orientation(self, body) -> np.ndarray:
        """Quaternion (4,) (s, x, y, z) (19)."""
        return self.state.body_orientation[self._slot(body)].copy()

    def body_angular_velocity(self, body) -> np.ndarray:
        """World-frame angular velocity (3,) [rad/s], omega = I(t)^-1 L (12)(28)."""
        return self.state.body_angular_velocity[self._slot(body)].copy()

    def body_angular_momentum(self, body) -> np.ndarray:
        """Angular momentum L (3,) [kg m^2/s] about the centre of mass, world frame."""
        return self.state.body_angular_momentum[self._slot(body)].copy()

    def body_momentum(self, body) -> np.ndarray:
        """Momentum P (3,) [kg m/s]."""
        return self.state.body_momentum[self._slot(body)].copy()

    def body_mass(self, body) -> float:
        """M [kg]."""
        return float(self.state.body_mass[self._slot(body)])

    def body_inertia(self, body) -> np.ndarray:
        """Inertia tensor I(0) (3, 3) [kg m^2] in the body frame (27)."""
        return self.state.body_inertia[self._slot(body)].copy()

    def body_rotation(self, body) -> np.ndarray:
        """Rotation matrix R (3, 3) of the body (25)."""
        return _rotation(self.state.body_orientation[self._slot(body)])

    def body_particles(self, body) -> np.ndarray:
        """World positions (n, 3) [m] of the body's spheres, p_t = x + R p_0 (18)."""
        st = self.state
        b = self._slot(body)
        return st.particle_position[st.body_particle_start[b]:st.body_particle_start[b + 1]].copy()

    # ------------------------------------------------------------------ accessors, bulk

    def body_ids(self) -> np.ndarray:
        """(B,) ids of the live bodies, in the slot order of the bulk accessors."""
        return self.state.body_id[: self.state.body_count].copy()

    def body_positions(self) -> np.ndarray:
        """(B, 3) [m] centres of mass (copy; rows as :meth:`body_ids`)."""
        return self.state.body_position[: self.state.body_count].copy()

    def body_velocities(self) -> np.ndarray:
        """(B, 3) [m/s] (copy)."""
        return self.state.body_velocity[: self.state.body_count].copy()

    def body_orientations(self) -> np.ndarray:
        """(B, 4) quaternions (s, x, y, z) (copy)."""
        return self.state.body_orientation[: self.state.body_count].copy()

    def body_angular_velocities(self) -> np.ndarray:
        """(B, 3) [rad/s] world frame (copy)."""
        return self.state.body_angular_velocity[: self.state.body_count].copy()

    def body_masses(self) -> np.ndarray:
        """(B,) [kg] (copy)."""
        return self.state.body_mass[: self.state.body_count].copy()

    def particle_positions(self) -> np.ndarray:
        """(P, 3) [m] world positions of all body particles (copy), grouped by body in
        slot order; :meth:`particle_bodies` gives each one's body id."""
        return self.state.particle_position[: self.state.particle_count].copy()

    def particle_velocities(self) -> np.ndarray:
        """(P, 3) [m/s] velocities of all body particles' centres (copy)."""
        return self.state.particle_velocity[: self.state.particle_count].copy()

    def particle_bodies(self) -> np.ndarray:
        """(P,) body id of each body particle."""
        st = self.state
        return st.body_id[st.particle_body[: st.particle_count]]


    # ------------------------------------------------------------------ state files

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Every array and number of the World's state and bookkeeping, by name (copies): what a
        state file needs to resume the World bit for bit. Parameters and caches are left out."""
        out = {f"state.{k}": np.array(v, copy=True) for k, v in vars(self.state).items()
               if _plain(v) and k not in _SCRATCH}
        out.update({f"own.{k}": np.array(v, copy=True) for k, v in vars(self).items() if _plain(v)})
        return out

    def load_state_arrays(self, arrays) -> None:
        """Restore what :meth:`state_arrays` wrote (into a World made with the same parameters)."""
        for prefix, target in (("state.", self.state), ("own.", self)):
            for key, value in arrays.items():
                if not key.startswith(prefix):
                    continue
                name = key[len(prefix):]
                if target is self and name == "_counters":
                    # a file saved before the overflow slots existed holds the first six
                    value = np.concatenate([value, np.zeros(max(0, structs.COUNTER_COUNT - len(value)),
                                                            dtype=np.int64)])[:structs.COUNTER_COUNT]
                old = getattr(target, name, None)
                setattr(target, name, np.array(value) if isinstance(old, np.ndarray) or old is None
                        else type(old)(value.item() if hasattr(value, "item") else value))
        dirty, valid = self._static_dirty, self._lists_valid
        self._kargs = None
        self._kernel_args()  # the kernels' argument tuples point at the loaded arrays
        self._static_dirty, self._lists_valid = dirty, valid

def _rotation(q) -> np.ndarray:
    """R (3, 3) of the unit quaternion q = (s, x, y, z) (eq. 25)."""
    return np.array(rotation_from_quaternion(q[0], q[1], q[2], q[3])).reshape(3, 3)


def _rotations(q: np.ndarray) -> np.ndarray:
    """R (K, 3, 3) of unit quaternions q (K, 4) (eq. 25)."""
    s, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - s * z), 2 * (x * z + s * y),
        2 * (x * y + s * z), 1 - 2 * (x * x + z * z), 2 * (y * z - s * x),
        2 * (x * z - s * y), 2 * (y * z + s * x), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(-1, 3, 3)
