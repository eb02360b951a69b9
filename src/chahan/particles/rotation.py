"""Rotations of the particle engine: R from a quaternion (eq. 25), R v, R^T v, I^-1 v.

Scalars in, scalars out, ``inline='always'``: the kernels that use them compile them into
their own loops, with the caller's floating-point flags, so each product is the same three
multiplies and two adds, in the same order, wherever it is written.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def rotation_from_quaternion(s, x, y, z):
    """Rotation matrix R of the unit quaternion (s, x, y, z), row-major 9-tuple (eq. 25)."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - s * z), 2.0 * (x * z + s * y),
        2.0 * (x * y + s * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - s * x),
        2.0 * (x * z - s * y), 2.0 * (y * z + s * x), 1.0 - 2.0 * (x * x + y * y),
    )


@njit(cache=True, inline='always')
def rotate(R, x, y, z):
    """R v of the row-major 9-tuple ``R`` and v = (x, y, z): body frame to world frame."""
    return (R[0] * x + R[1] * y + R[2] * z,
            R[3] * x + R[4] * y + R[5] * z,
            R[6] * x + R[7] * y + R[8] * z)


@njit(cache=True, inline='always')
def rotate_back(R, x, y, z):
    """R^T v: world frame to body frame."""
    return (R[0] * x + R[3] * y + R[6] * z,
            R[1] * x + R[4] * y + R[7] * z,
            R[2] * x + R[5] * y + R[8] * z)


@njit(cache=True, inline='always')
def apply_inertia_inv(Ii, x, y, z):
    """I^-1 v of a body-frame inverse inertia ``Ii`` (3, 3) [1/(kg m^2)]: omega from L (12)."""
    return (Ii[0, 0] * x + Ii[0, 1] * y + Ii[0, 2] * z,
            Ii[1, 0] * x + Ii[1, 1] * y + Ii[1, 2] * z,
            Ii[2, 0] * x + Ii[2, 1] * y + Ii[2, 2] * z)


@njit(cache=True, inline='always')
def world_angular_velocity(R, Ii, Lx, Ly, Lz):
    """omega = R I(0)^-1 R^T L (eqs. 12, 28) [rad/s] of a body of rotation R, body-frame
    inverse inertia ``Ii`` (3, 3) and angular momentum L [kg m^2/s]."""
    bx, by, bz = rotate_back(R, Lx, Ly, Lz)
    wx, wy, wz = apply_inertia_inv(Ii, bx, by, bz)
    return rotate(R, wx, wy, wz)
