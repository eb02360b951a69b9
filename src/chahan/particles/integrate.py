"""Integration of the particle engine's rigid bodies (SPEC §3; thesis §2.2, eqs. 11-28).

Each body's update is done by one thread of a ``prange`` over bodies, so the results are
bitwise identical for any thread count. Bodies and particles are the
:mod:`~chahan.particles.structs` tuples, the arrays they write taken by index (see there);
gravity a 3-tuple [m/s^2].
"""

from __future__ import annotations

import math

from numba import njit, prange

from .rotation import apply_inertia_inv, rotate, rotate_back, rotation_from_quaternion, \
    world_angular_velocity
from .structs import BODY_ANGULAR_MOMENTUM, BODY_ANGULAR_VELOCITY, BODY_MOMENTUM, \
    BODY_ORIENTATION, BODY_POSITION, BODY_VELOCITY, PARTICLE_POSITION, PARTICLE_VELOCITY, Bodies, \
    Particles


@njit(cache=True, inline='always')
def refresh_body(b, particle_start, mass, inertia_inv, body_position, momentum,
                 angular_momentum, orientation, body_velocity, body_angular_velocity, offset,
                 position, velocity):
    """Derived state of body slot ``b`` from (M, P, L, q): v (11), omega (12)(28), and its
    particles' positions p_t = x + R p_0 (18) and velocities. Arrays, not the state's
    tuples: inside a ``prange`` each read of a tuple's array pays a reference count."""
    M = mass[b]
    px, py, pz = _row3(momentum, b)
    vx = px / M
    vy = py / M
    vz = pz / M
    _store3(body_velocity, b, vx, vy, vz)
    qs, qx, qy, qz = _row4(orientation, b)
    R = rotation_from_quaternion(qs, qx, qy, qz)
    Lx, Ly, Lz = _row3(angular_momentum, b)
    wx, wy, wz = world_angular_velocity(R, inertia_inv[b], Lx, Ly, Lz)
    _store3(body_angular_velocity, b, wx, wy, wz)
    X, Y, Z = _row3(body_position, b)
    for p in range(particle_start[b], particle_start[b + 1]):
        rx, ry, rz = rotate(R, offset[p, 0], offset[p, 1], offset[p, 2])
        position[p, 0] = X + rx
        position[p, 1] = Y + ry
        position[p, 2] = Z + rz
        velocity[p, 0] = vx + (wy * rz - wz * ry)
        velocity[p, 1] = vy + (wz * rx - wx * rz)
        velocity[p, 2] = vz + (wx * ry - wy * rx)


@njit(cache=True)
def refresh_bodies(slots, plain_bodies, plain_particles):
    """Recompute the derived state of the body slots ``slots`` (K,) after the caller set state;
    the bodies and particles as plain tuples (:func:`~chahan.particles.structs.plain`: the
    World's call, cheaper across into numba than namedtuples)."""
    bodies, particles = Bodies(*plain_bodies), Particles(*plain_particles)
    for i in range(slots.shape[0]):
        refresh_body(slots[i], bodies.particle_start, bodies.mass, bodies.inertia_inv,
                     bodies.position, bodies.momentum, bodies.angular_momentum,
                     bodies.orientation, bodies[BODY_VELOCITY], bodies[BODY_ANGULAR_VELOCITY],
                     particles.offset, particles[PARTICLE_POSITION],
                     particles[PARTICLE_VELOCITY])


@njit(cache=True, inline='always')
def _integrate_sphere(b, dt, gravity, particle_start, mass, inertia_inv, body_position,
                      momentum, angular_momentum, orientation, body_velocity,
                      body_angular_velocity, force, torque, position, velocity):
    """:func:`_integrate_body` for a body of one sphere (offset 0, isotropic inertia):
    the same scheme with nothing to rotate. With I = c^-1 1, omega = c L in any
    frame and the free rotation keeps omega (no gyroscopic term), so the implicit
    midpoint is exact at once; q <- dq_world (x) q (22) with the same half-angle."""
    gx, gy, gz = gravity
    p = particle_start[b]
    M = mass[b]
    Px = momentum[b, 0] + (M * gx + force[p, 0]) * dt
    Py = momentum[b, 1] + (M * gy + force[p, 1]) * dt
    Pz = momentum[b, 2] + (M * gz + force[p, 2]) * dt
    vx = Px / M
    vy = Py / M
    vz = Pz / M
    X = body_position[b, 0] + vx * dt
    Y = body_position[b, 1] + vy * dt
    Z = body_position[b, 2] + vz * dt
    Lx = angular_momentum[b, 0] + torque[p, 0] * dt
    Ly = angular_momentum[b, 1] + torque[p, 1] * dt
    Lz = angular_momentum[b, 2] + torque[p, 2] * dt
    c_inv = inertia_inv[b, 0, 0]
    wx = c_inv * Lx
    wy = c_inv * Ly
    wz = c_inv * Lz
    _store3(momentum, b, Px, Py, Pz)
    _store3(body_position, b, X, Y, Z)
    _store3(angular_momentum, b, Lx, Ly, Lz)
    if wx != 0.0 or wy != 0.0 or wz != 0.0:
        th = 0.5 * dt * math.sqrt(wx * wx + wy * wy + wz * wz)
        c = 1.0 / math.sqrt(1.0 + th * th)
        sc = 0.5 * dt * c
        dx = wx * sc
        dy = wy * sc
        dz = wz * sc
        qs, qx, qy, qz = _row4(orientation, b)
        ns = c * qs - dx * qx - dy * qy - dz * qz
        nxq = c * qx + qs * dx + (dy * qz - dz * qy)
        nyq = c * qy + qs * dy + (dz * qx - dx * qz)
        nzq = c * qz + qs * dz + (dx * qy - dy * qx)
        _store_unit_quaternion(orientation, b, ns, nxq, nyq, nzq)
    _store3(body_velocity, b, vx, vy, vz)
    _store3(body_angular_velocity, b, wx, wy, wz)
    _store3(position, p, X, Y, Z)
    _store3(velocity, p, vx, vy, vz)
    return _non_finite(X + Y + Z, Px + Py + Pz, Lx + Ly + Lz)


@njit(cache=True, inline='always')
def _row3(a, i):
    """Row ``i`` of the (N, 3) array ``a`` as a 3-tuple."""
    return a[i, 0], a[i, 1], a[i, 2]


@njit(cache=True, inline='always')
def _row4(a, i):
    """Row ``i`` of the (N, 4) array ``a`` as a 4-tuple."""
    return a[i, 0], a[i, 1], a[i, 2], a[i, 3]


@njit(cache=True, inline='always')
def _store3(a, i, x, y, z):
    """Row ``i`` of the (N, 3) array ``a`` := (x, y, z)."""
    a[i, 0] = x
    a[i, 1] = y
    a[i, 2] = z


@njit(cache=True, inline='always')
def _store_unit_quaternion(orientation, b, s, x, y, z):
    """Row ``b`` of ``orientation`` (B, 4) := (s, x, y, z) normalised (eq. 24)."""
    inv = 1.0 / math.sqrt(s * s + x * x + y * y + z * z)
    orientation[b, 0] = s * inv
    orientation[b, 1] = x * inv
    orientation[b, 2] = y * inv
    orientation[b, 3] = z * inv


@njit(cache=True, inline='always')
def _non_finite(position_sum, momentum_sum, angular_momentum_sum):
    """1 if any of a body's new position, momentum or angular momentum stopped being finite
    (given as the sums of their components), else 0."""
    if not (math.isfinite(position_sum) and math.isfinite(momentum_sum)
            and math.isfinite(angular_momentum_sum)):
        return 1
    return 0


@njit(cache=True, inline='always')
def _symmetric_axis(Ii):
    """The body axis k (0, 1, 2) about which the body-frame inverse inertia ``Ii`` (3, 3)
    is a symmetric top (diagonal, the other two entries equal: a row of spheres, a flat
    2 x 2, a cube), or -1."""
    if Ii[0, 1] != 0.0 or Ii[0, 2] != 0.0 or Ii[1, 2] != 0.0:
        return -1
    if Ii[1, 1] == Ii[2, 2]:
        return 0
    if Ii[0, 0] == Ii[2, 2]:
        return 1
    if Ii[0, 0] == Ii[1, 1]:
        return 2
    return -1


@njit(cache=True, inline='always')
def _symmetric_top_midpoint(k, Ii, ax, ay, az, dt):
    """The implicit midpoint step of Euler's free rotation, L' = L - dt w_m x L_m
    (L_m = (L + L')/2, w_m = Ii L_m), solved in closed form for a symmetric top about body
    axis ``k``: L_k stays, and the other two components (u, v), cyclic after k, solve
    (1 - gJ) (u', v') = (1 + gJ) (u, v) with J (u, v) = (-v, u) and
    g = dt (c_perp - c_axis) L_k / 2, so (u', v') = ((1 - g^2) (u, v) + 2g J (u, v)) / (1 + g^2):
    a rotation by 2 atan(g), exactly what the fixed-point sweeps converge to (to rounding).
    Returns the body-frame L' (3 components)."""
    if k == 0:
        axial, u, v = ax, ay, az
    elif k == 1:
        axial, u, v = ay, az, ax
    else:
        axial, u, v = az, ax, ay
    perp = Ii[1, 1] if k == 0 else Ii[0, 0]  # an entry off the axis (the two are equal)
    g = 0.5 * dt * (perp - Ii[k, k]) * axial
    scale = 1.0 / (1.0 + g * g)
    nu = ((1.0 - g * g) * u - 2.0 * g * v) * scale
    nv = ((1.0 - g * g) * v + 2.0 * g * u) * scale
    if k == 0:
        return axial, nu, nv
    if k == 1:
        return nv, axial, nu
    return nu, nv, axial



@njit(cache=True, inline='always')
def _net_force_torque(b, gravity, particle_start, mass, body_position, force, torque,
                      position):
    """Force F = M g + sum f (13) [N] and torque tau = sum r_f x f (14)(15) [N m] on body
    ``b``: lever to each particle centre plus the particle's torque about its centre from the
    contact points."""
    gx, gy, gz = gravity
    M = mass[b]
    X, Y, Z = _row3(body_position, b)
    Fx = M * gx
    Fy = M * gy
    Fz = M * gz
    Tx = Ty = Tz = 0.0
    for p in range(particle_start[b], particle_start[b + 1]):
        fx = force[p, 0]
        fy = force[p, 1]
        fz = force[p, 2]
        rx = position[p, 0] - X
        ry = position[p, 1] - Y
        rz = position[p, 2] - Z
        Fx += fx
        Fy += fy
        Fz += fz
        Tx += ry * fz - rz * fy + torque[p, 0]
        Ty += rz * fx - rx * fz + torque[p, 1]
        Tz += rx * fy - ry * fx + torque[p, 2]
    return Fx, Fy, Fz, Tx, Ty, Tz


@njit(cache=True, inline='always')
def _midpoint_angular_velocity(Ii, ax, ay, az, dt):
    """omega_m = I0^-1 L_m [rad/s], body frame, of the implicit midpoint step of the free
    rotation from the body-frame L = (ax, ay, az): L' = L - dt omega_m x L_m,
    L_m = (L + L')/2, in closed form for a symmetric top, else by fixed-point sweeps, each
    contracting by about |omega| dt."""
    top = _symmetric_axis(Ii)
    if top >= 0:
        ex, ey, ez = _symmetric_top_midpoint(top, Ii, ax, ay, az, dt)
        sweeps = 0
    else:
        ex = ax
        ey = ay
        ez = az
        sweeps = 50
    tol = 1e-15 * math.sqrt(ax * ax + ay * ay + az * az)
    for _ in range(sweeps):
        mx = 0.5 * (ax + ex)
        my = 0.5 * (ay + ey)
        mz = 0.5 * (az + ez)
        wx, wy, wz = apply_inertia_inv(Ii, mx, my, mz)
        nx_ = ax - dt * (wy * mz - wz * my)
        ny_ = ay - dt * (wz * mx - wx * mz)
        nz_ = az - dt * (wx * my - wy * mx)
        change = abs(nx_ - ex) + abs(ny_ - ey) + abs(nz_ - ez)
        ex = nx_
        ey = ny_
        ez = nz_
        if change <= tol:
            break
    return apply_inertia_inv(Ii, 0.5 * (ax + ex), 0.5 * (ay + ey), 0.5 * (az + ez))


@njit(cache=True, inline='always')
def _integrate_body(b, dt, gravity, particle_start, mass, inertia_inv, body_position, momentum,
                    angular_momentum, orientation, body_velocity, body_angular_velocity,
                    offset, force, torque, position, velocity):
    """One step of body slot ``b``; returns 0, or 1 if its state stopped being finite.

    Translation: symplectic Euler, P += F dt (13), v = P/M (11), x += v dt.
    Rotation: L += tau dt (14)(15); then the free rotation over dt by the implicit
    midpoint rule on Euler's equations in the body frame, which keeps |L| and the
    rotational kinetic energy of a torque-free body exactly (Simo & Wong 1991).
    It is the quaternion update (21)-(24) with omega taken at mid-step and the
    angle theta = 2 atan(|omega| dt / 2) (= |omega| dt + O(dt^3)). The midpoint
    equation is solved by fixed-point sweeps, or in closed form for a symmetric top
    (:func:`_symmetric_top_midpoint`: the lumps' rows of spheres, a flat 2 x 2, a cube).
    Bodies of one sphere take the fast path :func:`_integrate_sphere`. Arrays, not the
    state's tuples: inside a ``prange`` each read of a tuple's array pays a reference count.
    """
    if particle_start[b + 1] - particle_start[b] == 1:
        return _integrate_sphere(b, dt, gravity, particle_start, mass, inertia_inv,
                                 body_position, momentum, angular_momentum, orientation,
                                 body_velocity, body_angular_velocity, force, torque,
                                 position, velocity)
    Fx, Fy, Fz, Tx, Ty, Tz = _net_force_torque(b, gravity, particle_start, mass,
                                               body_position, force, torque, position)
    M = mass[b]
    X, Y, Z = _row3(body_position, b)
    Px = momentum[b, 0] + Fx * dt
    Py = momentum[b, 1] + Fy * dt
    Pz = momentum[b, 2] + Fz * dt
    _store3(momentum, b, Px, Py, Pz)
    X += Px / M * dt
    Y += Py / M * dt
    Z += Pz / M * dt
    _store3(body_position, b, X, Y, Z)
    Lx = angular_momentum[b, 0] + Tx * dt
    Ly = angular_momentum[b, 1] + Ty * dt
    Lz = angular_momentum[b, 2] + Tz * dt
    _store3(angular_momentum, b, Lx, Ly, Lz)
    qs, qx, qy, qz = _row4(orientation, b)
    R = rotation_from_quaternion(qs, qx, qy, qz)
    ax, ay, az = rotate_back(R, Lx, Ly, Lz)  # L in the body frame
    wx, wy, wz = _midpoint_angular_velocity(inertia_inv[b], ax, ay, az, dt)
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn > 0.0:
        # theta/2 = atan(|omega| dt/2), so cos and sin(theta/2)/|omega| need no trig
        th = 0.5 * wn * dt
        c = 1.0 / math.sqrt(1.0 + th * th)
        sc = 0.5 * dt * c
        dx = wx * sc
        dy = wy * sc
        dz = wz * sc
        # q <- q (x) dq_body, i.e. dq_world (x) q (22) with the axis R omega_m (23)
        ns = qs * c - qx * dx - qy * dy - qz * dz
        nxq = qs * dx + qx * c + qy * dz - qz * dy
        nyq = qs * dy + qy * c + qz * dx - qx * dz
        nzq = qs * dz + qz * c + qx * dy - qy * dx
        _store_unit_quaternion(orientation, b, ns, nxq, nyq, nzq)
    refresh_body(b, particle_start, mass, inertia_inv, body_position, momentum,
                 angular_momentum, orientation, body_velocity, body_angular_velocity, offset,
                 position, velocity)
    return _non_finite(X + Y + Z, Px + Py + Pz, Lx + Ly + Lz)


@njit(cache=True, parallel=True)
def integrate_stage(dt, gravity, bodies, particles):
    """Advance every body by dt [s] under ``gravity`` (3-tuple) [m/s^2], ``prange`` over
    bodies. Returns how many stopped being finite."""
    # every array taken out of its tuple here, those written by index (see structs): inside
    # the prange each read of a tuple's array pays a reference count
    particle_start, mass, inertia_inv = bodies.particle_start, bodies.mass, bodies.inertia_inv
    body_position, momentum = bodies[BODY_POSITION], bodies[BODY_MOMENTUM]
    angular_momentum, orientation = bodies[BODY_ANGULAR_MOMENTUM], bodies[BODY_ORIENTATION]
    body_velocity, body_angular_velocity = bodies[BODY_VELOCITY], bodies[BODY_ANGULAR_VELOCITY]
    offset, force, torque = particles.offset, particles.force, particles.torque
    position, velocity = particles[PARTICLE_POSITION], particles[PARTICLE_VELOCITY]
    bad = 0
    for b in prange(bodies.count):
        bad += _integrate_body(b, dt, gravity, particle_start, mass, inertia_inv, body_position,
                               momentum, angular_momentum, orientation, body_velocity,
                               body_angular_velocity, offset, force, torque, position,
                               velocity)
    return bad


@njit(cache=True, inline="always")
def advance_statics(static_items, dt, statics, static_grid):
    """Kinematic statics: x += v dt, the same arithmetic on the grid's copy of the first
    ``static_items``."""
    static_position = statics.position
    static_velocity = statics.velocity
    sorted_position = static_grid.sorted_position
    sorted_velocity = static_grid.sorted_velocity
    for s in range(statics.count):
        for d in range(3):
            static_position[s, d] += static_velocity[s, d] * dt
    for j in range(static_items):
        for d in range(3):
            sorted_position[j, d] += sorted_velocity[j, d] * dt
