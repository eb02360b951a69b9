"""The particle engine's Python API: parameters, state arrays, and the World.

A :class:`World` holds rigid bodies made of equal spheres of radius ``r`` and
static (kinematic, infinite-mass) particles of the same radius, and advances them
with the penalty contact model of SPEC §3 (thesis §2.2, eqs. 11-39; Tanaka, Sakai
& Koshizuka 2007; Cundall & Strack 1979). See ``docs/particles.md``.

Units: lengths [m], masses [kg], times [s], forces [N], angles [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kernels

__all__ = ["ParticleParams", "World"]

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


@dataclass(frozen=True)
class ParticleParams:
    """What does not change in time. Validated on construction.

    radius [m]: of every sphere. k_n [N/m], k_s [N/m]: normal and shear springs
    (30)(33). eta [N s/m]: damping on the contact points' relative velocity (38).
    mu_s, mu_k: static and kinetic friction (35), 0 <= mu_k <= mu_s. density
    [kg/m^3]: gives each sphere's mass m = density 4/3 pi r^3. dt [s]: the
    integration step. contact_capacity: contacts remembered per body particle.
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

    def __post_init__(self):
        for name in ("radius", "k_n", "k_s", "eta", "mu_s", "mu_k", "density", "dt"):
            object.__setattr__(self, name, _finite_float(name, getattr(self, name)))
        for name in ("radius", "k_n", "density", "dt"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("k_s", "eta", "mu_s", "mu_k"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.mu_k > self.mu_s:
            raise ValueError(f"mu_k must be <= mu_s, got mu_k={self.mu_k} > mu_s={self.mu_s}")
        cap = int(self.contact_capacity)
        if cap != self.contact_capacity or cap < 1:
            raise ValueError(f"contact_capacity must be an integer >= 1, "
                             f"got {self.contact_capacity!r}")
        object.__setattr__(self, "contact_capacity", cap)
        check_dt(self.dt, self.sphere_mass(self.density), self.k_n, self.k_s, self.eta)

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
        return safe_dt(self.particle_mass, self.k_n, self.k_s, self.eta)


def safe_dt(mass: float, k_n: float, k_s: float, eta: float) -> float:
    """Largest accepted step [s] for spheres of ``mass`` [kg].

    One sphere against a static particle is two oscillators: normal, mass m,
    half-period t_n = pi sqrt(m/k_n); tangential, a rolling sphere's effective
    mass m_t = m / (1 + m r^2 / I) = 2m/7, half-period t_t = pi sqrt(m_t/k_s).
    The rule is dt <= min(t_n, t_t) / 10 and dt <= m_t / (2 eta): ten steps per
    contact keep the explicit integrator well inside its stability limit (omega
    dt < 2) for a pair (effective mass halved) and for a particle pressed by a
    dozen neighbours, and the damping bound keeps the explicit dashpot
    (eta dt / m_eff < 2) stable for a pair of rolling spheres.
    """
    m_t = 2.0 * mass / 7.0
    t = 0.1 * math.pi * math.sqrt(mass / k_n)
    if k_s > 0.0:
        t = min(t, 0.1 * math.pi * math.sqrt(m_t / k_s))
    if eta > 0.0:
        t = min(t, m_t / (2.0 * eta))
    return t


def check_dt(dt: float, mass: float, k_n: float, k_s: float, eta: float) -> None:
    """ValueError, one line naming the safe dt, when ``dt`` exceeds :func:`safe_dt`."""
    limit = safe_dt(mass, k_n, k_s, eta)
    if dt > limit:
        raise ValueError(
            f"dt={dt:.6g} s is unstable for spheres of mass {mass:.6g} kg with k_n={k_n:.6g}, "
            f"k_s={k_s:.6g}, eta={eta:.6g}: the safe dt is {limit:.6g} s "
            f"(min(t_n/10, t_t/10, m_t/(2 eta)), t_n = pi sqrt(m/k_n) = "
            f"{math.pi * math.sqrt(mass / k_n):.6g} s)")


def _grown(a: np.ndarray, rows: int, fill=0) -> np.ndarray:
    """``a`` with its first axis grown to ``rows``, contents kept."""
    out = np.full((rows,) + a.shape[1:], fill, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


class World:
    """Rigid bodies of equal spheres plus static particles, in one frame.

    Parameters [units]: radius [m], k_n [N/m], k_s [N/m], eta [N s/m], mu_s, mu_k,
    density [kg/m^3], gravity (3,) [m/s^2], dt [s] (one integration step; see
    :func:`safe_dt`), contact_capacity (contacts remembered per body particle;
    more are still pushed apart but get no shear spring that sub-step, and are
    counted by :meth:`contact_overflow_count`), parallel (True: ``prange``
    kernels on numba's threads; False: serial; None: parallel from
    ``parallel_threshold`` grid items on).

    Determinism: every particle's force and every body's update is computed by
    one thread in a fixed order, so a run is bitwise identical for any number of
    threads and for ``parallel`` True or False.

    Body ids are ints that stay valid, and keep naming the same body, when other
    bodies are removed. Static ids are ints 0..S-1 in the order added.
    """

    parallel_threshold = 8000

    def __init__(self, radius, k_n, k_s, eta, mu_s, mu_k, density, gravity=(0.0, -9.81, 0.0),
                 dt=None, contact_capacity=16, parallel=None):
        if dt is None:
            raise ValueError("dt must be given (the integration step [s])")
        self.params = ParticleParams(radius=radius, k_n=k_n, k_s=k_s, eta=eta, mu_s=mu_s,
                                     mu_k=mu_k, density=density, dt=dt,
                                     contact_capacity=contact_capacity)
        if parallel not in (None, True, False):
            raise ValueError(f"parallel must be None, True or False, got {parallel!r}")
        self.parallel = parallel
        self._gravity = np.zeros(3)
        self.set_gravity(gravity)

        self.body_count = 0
        self.particle_count = 0
        self.static_count = 0
        self._next_body_id = 0
        self._slot_of_id = np.full(16, -1, dtype=np.int64)
        self._hist_cur = 0
        self._counters = np.zeros(4, dtype=np.int64)
        self._allocate_bodies(16)
        self._allocate_particles(64)
        self._allocate_statics(64)
        self._allocate_grid()

    # ------------------------------------------------------------------ allocation

    def _allocate_bodies(self, cap: int) -> None:
        old = getattr(self, "body_mass", None)
        if old is None:
            self.body_id = np.full(cap, -1, dtype=np.int64)
            self.body_mass = np.ones(cap)
            self.body_sphere_mass = np.ones(cap)
            self.body_inertia = np.zeros((cap, 3, 3))
            self.body_inertia_inv = np.zeros((cap, 3, 3))
            self.body_particle_start = np.zeros(cap + 1, dtype=np.int64)
            self.body_position = np.zeros((cap, 3))
            self.body_momentum = np.zeros((cap, 3))
            self.body_angular_momentum = np.zeros((cap, 3))
            self.body_orientation = np.zeros((cap, 4))
            self.body_orientation[:, 0] = 1.0
            self.body_velocity = np.zeros((cap, 3))
            self.body_angular_velocity = np.zeros((cap, 3))
        else:
            for name in ("body_id", "body_mass", "body_sphere_mass", "body_inertia",
                         "body_inertia_inv", "body_position", "body_momentum",
                         "body_angular_momentum", "body_orientation", "body_velocity",
                         "body_angular_velocity"):
                fill = -1 if name == "body_id" else (1 if name in ("body_mass", "body_sphere_mass") else 0)
                setattr(self, name, _grown(getattr(self, name), cap, fill))
            start = np.full(cap + 1, self.particle_count, dtype=np.int64)
            start[: self.body_count + 1] = self.body_particle_start[: self.body_count + 1]
            self.body_particle_start = start
        self._kargs = None

    def _allocate_particles(self, cap: int) -> None:
        C = self.params.contact_capacity
        old = getattr(self, "particle_offset", None)
        n = 0 if old is None else self.particle_count
        new = {
            "particle_offset": np.zeros((cap, 3)),
            "particle_body": np.zeros(cap, dtype=np.int64),
            "particle_position": np.zeros((cap, 3)),
            "particle_velocity": np.zeros((cap, 3)),
            "particle_force": np.zeros((cap, 3)),
            "particle_torque": np.zeros((cap, 3)),
        }
        hist = {
            "hist_count": np.zeros((2, cap), dtype=np.int32),
            "hist_partner": np.zeros((2, cap, C), dtype=np.int32),
            "hist_shear": np.zeros((2, cap, C, 3)),
            "hist_sliding": np.zeros((2, cap, C), dtype=np.uint8),
        }
        if old is not None:
            for name, a in new.items():
                a[:n] = getattr(self, name)[:n]
            for name, a in hist.items():
                a[:, :n] = getattr(self, name)[:, :n]
        for name, a in {**new, **hist}.items():
            setattr(self, name, a)
        self._kargs = None

    def _allocate_statics(self, cap: int) -> None:
        old = getattr(self, "static_position", None)
        n = 0 if old is None else self.static_count
        new = {
            "static_position": np.zeros((cap, 3)),
            "static_velocity": np.zeros((cap, 3)),
            "static_active": np.zeros(cap, dtype=np.bool_),
        }
        if old is not None:
            for name, a in new.items():
                a[:n] = getattr(self, name)[:n]
        for name, a in new.items():
            setattr(self, name, a)
        self._kargs = None

    def _allocate_grid(self) -> None:
        items = self.particle_offset.shape[0] + self.static_position.shape[0]
        self.item_key = np.zeros(items, dtype=np.int64)
        # 4 cells per item: a settled pile fills ~1 cell per sphere, so only loose or
        # spread-out configurations reach the cap and wrap
        self.cell_start = np.zeros(max(4 * items, 64) + 1, dtype=np.int64)
        self.grid_shape = np.full(3, 3, dtype=np.int64)
        self.grid_origin = np.zeros(3)
        self.sorted_source = np.zeros(items, dtype=np.int64)
        self.sorted_body = np.zeros(items, dtype=np.int64)
        self.sorted_position = np.zeros((items, 3))
        self.sorted_velocity = np.zeros((items, 3))
        self.sorted_angular_velocity = np.zeros((items, 3))
        self._kargs = None

    def _ensure_capacity(self, bodies: int, particles: int, statics: int) -> None:
        grow_grid = False
        if bodies > self.body_mass.shape[0]:
            self._allocate_bodies(max(bodies, 2 * self.body_mass.shape[0]))
        if particles > self.particle_offset.shape[0]:
            self._allocate_particles(max(particles, 2 * self.particle_offset.shape[0]))
            grow_grid = True
        if statics > self.static_position.shape[0]:
            self._allocate_statics(max(statics, 2 * self.static_position.shape[0]))
            grow_grid = True
        if grow_grid:
            self._allocate_grid()

    # ------------------------------------------------------------------ control

    def set_gravity(self, gravity) -> None:
        """Set the gravity (3,) [m/s^2]; in the pan frame, the apparent gravity."""
        self._gravity[:] = _finite_array("gravity", gravity, (3,))

    @property
    def gravity(self) -> np.ndarray:
        """Gravity (3,) [m/s^2] (a copy)."""
        return self._gravity.copy()

    # ------------------------------------------------------------------ bodies

    def add_body(self, offsets, position, velocity=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0),
                 density=None) -> int:
        """Add a rigid body of ``len(offsets)`` spheres; returns its id.

        offsets (n, 3) [m]: sphere centres in the body frame. The engine puts the
        body frame's origin at the centre of mass: if the mean of ``offsets`` is
        not zero the offsets are shifted by it, so that the spheres still land
        where the caller placed them (at position + R offsets) and
        :meth:`body_position` then reports the centre of mass, not ``position``.
        position (3,) [m]: where the origin of ``offsets`` goes. velocity (3,)
        [m/s]: of the centre of mass. angular_velocity (3,) [rad/s], world frame.
        orientation (4,): quaternion (s, x, y, z), normalised here (19)(20).
        density [kg/m^3]: this body's spheres' density (default: the world's).

        Inertia (27) sums the spheres as point masses plus each sphere's own
        (2/5) m r^2, which keeps I invertible for one sphere and for a row of them.
        """
        off = _finite_array("offsets", offsets, (-1, 3))
        if off.shape[0] < 1:
            raise ValueError("offsets must hold at least one sphere")
        pos = _finite_array("position", position, (3,))
        vel = _finite_array("velocity", velocity, (3,))
        omega = _finite_array("angular_velocity", angular_velocity, (3,))
        q = _finite_array("orientation", orientation, (4,))
        qn = np.linalg.norm(q)
        if qn < 1e-12:
            raise ValueError("orientation must be a non-zero quaternion (s, x, y, z)")
        q = q / qn
        p = self.params
        rho = p.density if density is None else _finite_float("density", density)
        if rho <= 0.0:
            raise ValueError(f"density must be > 0, got {rho}")
        m = p.sphere_mass(rho)
        if density is not None:
            check_dt(p.dt, m, p.k_n, p.k_s, p.eta)

        n = off.shape[0]
        centre = off.mean(axis=0)
        off = off - centre
        R = _rotation(q)
        inertia = m * (np.sum(off * off) * np.eye(3) - off.T @ off)
        inertia += n * _SPHERE_INERTIA * m * p.radius ** 2 * np.eye(3)
        inertia_inv = np.linalg.inv(inertia)
        inertia_inv = 0.5 * (inertia_inv + inertia_inv.T)

        b = self.body_count
        P0 = self.particle_count
        self._ensure_capacity(b + 1, P0 + n, self.static_count)
        bid = self._next_body_id
        self._next_body_id += 1
        if bid >= self._slot_of_id.shape[0]:
            self._slot_of_id = _grown(self._slot_of_id, 2 * self._slot_of_id.shape[0], -1)
        self._slot_of_id[bid] = b
        self.body_id[b] = bid
        self.body_mass[b] = n * m
        self.body_sphere_mass[b] = m
        self.body_inertia[b] = inertia
        self.body_inertia_inv[b] = inertia_inv
        self.body_position[b] = pos + R @ centre
        self.body_momentum[b] = n * m * vel
        self.body_orientation[b] = q
        self.body_angular_momentum[b] = R @ inertia @ R.T @ omega
        self.body_particle_start[b] = P0
        self.body_particle_start[b + 1:] = P0 + n
        self.particle_offset[P0:P0 + n] = off
        self.particle_body[P0:P0 + n] = b
        self.hist_count[:, P0:P0 + n] = 0
        self.body_count = b + 1
        self.particle_count = P0 + n
        self._kargs = None
        self._refresh(np.array([b], dtype=np.int64))
        return bid

    def remove_body(self, body: int) -> None:
        """Remove body ``body``; the other ids stay valid. Contacts with it are forgotten."""
        self.remove_bodies([body])

    def remove_bodies(self, bodies) -> None:
        """Remove the bodies ``bodies`` (K,) of ids at once (one compaction)."""
        slots = self._slots(bodies)
        B, P = self.body_count, self.particle_count
        keep_body = np.ones(B, dtype=bool)
        keep_body[slots] = False
        counts = np.diff(self.body_particle_start[: B + 1])
        keep_particle = np.repeat(keep_body, counts)
        new_index = np.full(P, -1, dtype=np.int64)
        new_index[keep_particle] = np.arange(int(keep_particle.sum()))
        new_slot = np.full(B, -1, dtype=np.int64)
        new_slot[keep_body] = np.arange(int(keep_body.sum()))

        for name in ("body_id", "body_mass", "body_sphere_mass", "body_inertia",
                     "body_inertia_inv", "body_position", "body_momentum",
                     "body_angular_momentum", "body_orientation", "body_velocity",
                     "body_angular_velocity"):
            a = getattr(self, name)
            kept = a[:B][keep_body]
            a[: kept.shape[0]] = kept
        nb = int(keep_body.sum())
        np_ = int(keep_particle.sum())
        start = np.concatenate([[0], np.cumsum(counts[keep_body])])
        self.body_particle_start[: nb + 1] = start
        self.body_particle_start[nb + 1:] = np_
        for name in ("particle_offset", "particle_position", "particle_velocity",
                     "particle_force", "particle_torque"):
            a = getattr(self, name)
            a[:np_] = a[:P][keep_particle]
        self.particle_body[:np_] = new_slot[self.particle_body[:P][keep_particle]]

        # contact history: drop the removed particles' rows, renumber partners,
        # forget contacts with removed particles, keep each list packed
        c = self._hist_cur
        C = self.params.contact_capacity
        count = self.hist_count[c, :P][keep_particle]
        partner = self.hist_partner[c, :P][keep_particle].astype(np.int64)
        shear = self.hist_shear[c, :P][keep_particle]
        sliding = self.hist_sliding[c, :P][keep_particle]
        used = np.arange(C)[None, :] < count[:, None]
        renum = np.where(partner >= 0, new_index[np.clip(partner, 0, P - 1)], partner)
        valid = used & ((partner < 0) | (renum >= 0))
        order = np.argsort(~valid, axis=1, kind="stable")
        self.hist_partner[c, :np_] = np.take_along_axis(renum, order, 1).astype(np.int32)
        self.hist_shear[c, :np_] = np.take_along_axis(shear, order[:, :, None], 1)
        self.hist_sliding[c, :np_] = np.take_along_axis(sliding, order, 1)
        self.hist_count[c, :np_] = valid.sum(axis=1)

        self._slot_of_id[self.body_id[slots_ids := slots]] = -1 if False else self._slot_of_id[self.body_id[slots_ids]]
        removed_ids = self.body_id[:B][~keep_body].copy() if False else None
        self.body_count = nb
        self.particle_count = np_
        self._slot_of_id[:] = -1
        self._slot_of_id[self.body_id[:nb]] = np.arange(nb)
        self._kargs = None

    def _slots(self, bodies) -> np.ndarray:
        ids = np.asarray(bodies)
        if ids.dtype.kind not in "iu":
            raise ValueError(f"body ids must be integers, got {bodies!r}")
        ids = ids.astype(np.int64).reshape(-1)
        bad = (ids < 0) | (ids >= self._next_body_id)
        slots = np.full(ids.shape, -1, dtype=np.int64)
        slots[~bad] = self._slot_of_id[ids[~bad]]
        if np.any(slots < 0):
            raise ValueError(f"no body with id {int(ids[slots < 0][0])}")
        return slots

    def _slot(self, body) -> int:
        b = int(body) if isinstance(body, (int, np.integer)) else -1
        if b < 0 or b >= self._next_body_id or self._slot_of_id[b] < 0:
            raise ValueError(f"no body with id {body!r}")
        return int(self._slot_of_id[b])

    # ------------------------------------------------------------------ statics

    def add_static(self, points, velocities=None, active=True) -> np.ndarray:
        """Add static particles; returns their ids (n,) int64.

        points (n, 3) [m]; velocities (n, 3) [m/s] or None (at rest). Statics have
        infinite mass: contacts do not move them. They are kinematic: each
        sub-step moves them by velocity dt, and the velocity enters the damping and
        shear spring of their contacts. active: bool or (n,) mask, see
        :meth:`set_static_active`.
        """
        pts = _finite_array("points", points, (-1, 3))
        n = pts.shape[0]
        vel = np.zeros((n, 3)) if velocities is None else _finite_array("velocities", velocities, (n, 3))
        act = np.broadcast_to(np.asarray(active, dtype=bool), (n,))
        s0 = self.static_count
        self._ensure_capacity(self.body_count, self.particle_count, s0 + n)
        self.static_position[s0:s0 + n] = pts
        self.static_velocity[s0:s0 + n] = vel
        self.static_active[s0:s0 + n] = act
        self.static_count = s0 + n
        self._kargs = None
        return np.arange(s0, s0 + n, dtype=np.int64)

    def set_static(self, ids, points, velocities=None, active=None) -> None:
        """Set the positions (n, 3) [m], velocities (n, 3) [m/s] (None: zero) and
        optionally the active mask (n,) of the statics ``ids`` (n,) int array."""
        idx = self._static_ids(ids)
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape != (idx.shape[0], 3):
            raise ValueError(f"points must have shape ({idx.shape[0]}, 3), got {pts.shape}")
        if not np.isfinite(pts).all():
            raise ValueError("points must be finite (no NaN or inf)")
        if velocities is None:
            self.static_velocity[idx] = 0.0
        else:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != pts.shape:
                raise ValueError(f"velocities must have shape {pts.shape}, got {vel.shape}")
            if not np.isfinite(vel).all():
                raise ValueError("velocities must be finite (no NaN or inf)")
            self.static_velocity[idx] = vel
        self.static_position[idx] = pts
        if active is not None:
            self.set_static_active(idx, active)

    def set_static_active(self, ids, mask) -> None:
        """Choose which statics ``ids`` (n,) take part in contacts: mask (n,) bool or
        a bool. Inactive statics are not put in the contact grid at all; contacts
        with them are forgotten."""
        idx = self._static_ids(ids)
        self.static_active[idx] = np.broadcast_to(np.asarray(mask, dtype=bool), idx.shape)

    def _static_ids(self, ids) -> np.ndarray:
        idx = np.asarray(ids)
        if idx.dtype.kind not in "iu":
            raise ValueError("static ids must be an integer array")
        idx = idx.reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.static_count):
            raise ValueError(f"static ids must lie in [0, {self.static_count})")
        return idx

    def static_positions(self) -> np.ndarray:
        """(S, 3) [m] static positions (copy)."""
        return self.static_position[: self.static_count].copy()

    def static_velocities(self) -> np.ndarray:
        """(S, 3) [m/s] static velocities (copy)."""
        return self.static_velocity[: self.static_count].copy()

    def static_active_mask(self) -> np.ndarray:
        """(S,) bool: which statics take part in contacts (copy)."""
        return self.static_active[: self.static_count].copy()

    # ------------------------------------------------------------------ step

    def _kernel_args(self):
        if self._kargs is None:
            p = self.params
            self._kargs = (
                p.dt, p.radius, p.k_n, p.k_s, p.eta, p.mu_s, p.mu_k, self._gravity,
                self.body_count, self.particle_count, self.static_count,
                self.particle_offset, self.particle_body, self.body_particle_start,
                self.body_mass, self.body_inertia_inv, self.static_active,
                self.static_velocity, self.item_key, self.cell_start, self.grid_shape,
                self.grid_origin, self.sorted_source, self.sorted_body, self.sorted_position,
                self.sorted_velocity, self.sorted_angular_velocity,
            )
            self._kargs_hist = (self.hist_count, self.hist_partner, self.hist_shear,
                                self.hist_sliding, self.particle_force, self.particle_torque,
                                self.body_position, self.body_momentum,
                                self.body_angular_momentum, self.body_orientation,
                                self.body_velocity, self.body_angular_velocity,
                                self.particle_position, self.particle_velocity,
                                self.static_position, self._counters)
        return self._kargs

    def step(self, substeps: int = 1) -> None:
        """Advance ``substeps`` integration steps of dt, all inside one kernel call.

        Per sub-step: contact grid (§2.2.4), contact forces (29)-(39), body update
        (11)-(28), statics moved by their velocity.
        """
        k = int(substeps)
        if k != substeps or k < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        args = self._kernel_args()
        par = self.parallel
        if par is None:
            par = self.particle_count + self.static_count >= self.parallel_threshold
        self._hist_cur = kernels.step_kernel(par, k, *args, self._hist_cur, *self._kargs_hist)
        if self._counters[3]:
            raise FloatingPointError("particle state stopped being finite; dt too large for "
                                     "the forces in play?")

    # ------------------------------------------------------------------ state setters

    def _refresh(self, slots: np.ndarray) -> None:
        kernels.refresh_bodies(slots, self.body_position, self.body_momentum,
                               self.body_angular_momentum, self.body_orientation,
                               self.body_mass, self.body_inertia_inv, self.body_particle_start,
                               self.particle_offset, self.body_velocity,
                               self.body_angular_velocity, self.particle_position,
                               self.particle_velocity)

    def set_body_positions(self, bodies, positions) -> None:
        """Move the centres of mass of ``bodies`` (K,) to ``positions`` (K, 3) [m]."""
        slots = self._slots(bodies)
        self.body_position[slots] = _finite_array("positions", positions, (slots.shape[0], 3))
        self._refresh(slots)

    def set_body_velocities(self, bodies, velocities) -> None:
        """Set the centre-of-mass velocities (K, 3) [m/s] of ``bodies`` (K,)."""
        slots = self._slots(bodies)
        v = _finite_array("velocities", velocities, (slots.shape[0], 3))
        self.body_momentum[slots] = self.body_mass[slots, None] * v
        self._refresh(slots)

    def set_body_angular_velocities(self, bodies, angular_velocities) -> None:
        """Set the world-frame angular velocities (K, 3) [rad/s] of ``bodies`` (K,)."""
        slots = self._slots(bodies)
        w = _finite_array("angular_velocities", angular_velocities, (slots.shape[0], 3))
        for i, b in enumerate(slots):
            R = _rotation(self.body_orientation[b])
            self.body_angular_momentum[b] = R @ self.body_inertia[b] @ (R.T @ w[i])
        self._refresh(slots)

    def set_body_orientations(self, bodies, orientations) -> None:
        """Set the quaternions (K, 4) (s, x, y, z) of ``bodies`` (K,), normalised here.
        The angular momentum is kept, so the angular velocity follows the new pose."""
        slots = self._slots(bodies)
        q = _finite_array("orientations", orientations, (slots.shape[0], 4))
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        if np.any(norm < 1e-12):
            raise ValueError("orientations must be non-zero quaternions")
        self.body_orientation[slots] = q / norm
        self._refresh(slots)

    def set_body_position(self, body, position) -> None:
        """Move body ``body``'s centre of mass to ``position`` (3,) [m]."""
        self.set_body_positions([self._slot_id(body)], np.reshape(_finite_array("position", position, (3,)), (1, 3)))

    def set_body_velocity(self, body, velocity) -> None:
        """Set body ``body``'s centre-of-mass velocity (3,) [m/s]."""
        self.set_body_velocities([self._slot_id(body)], np.reshape(_finite_array("velocity", velocity, (3,)), (1, 3)))

    def set_body_angular_velocity(self, body, angular_velocity) -> None:
        """Set body ``body``'s world-frame angular velocity (3,) [rad/s]."""
        self.set_body_angular_velocities([self._slot_id(body)], np.reshape(
            _finite_array("angular_velocity", angular_velocity, (3,)), (1, 3)))

    def set_body_orientation(self, body, orientation) -> None:
        """Set body ``body``'s quaternion (4,) (s, x, y, z)."""
        self.set_body_orientations([self._slot_id(body)], np.reshape(
            _finite_array("orientation", orientation, (4,)), (1, 4)))

    def _slot_id(self, body) -> int:
        self._slot(body)
        return int(body)

    # ------------------------------------------------------------------ per-body accessors

    def body_position(self, body) -> np.ndarray:
        """Centre of mass (3,) [m]."""
        return self.body_position_arr(self._slot(body))

    def body_position_arr(self, slot):  # pragma: no cover - replaced below
        raise NotImplementedError


def _rotation(q) -> np.ndarray:
    """R (3, 3) of the unit quaternion q = (s, x, y, z) (eq. 25)."""
    return np.array(kernels.rotation_from_quaternion(q[0], q[1], q[2], q[3])).reshape(3, 3)
