"""The pan as an analytic surface of revolution: a signed distance to its metal, and the normal.

Pan frame: y along the pan's axis (up when the pan is level), x and z across it; the origin is
the centre of the bottom's inner (cooking) surface. The metal is a shell of ``thickness`` about
a *mid-curve* in the meridian half-plane (rho = sqrt(x^2 + z^2), y), swept about the y axis.
Every pan is the same three pieces of mid-curve, any of which may be empty:

1. the flat bottom, y = -t/2 for rho in [0, bottom_radius];
2. a circular arc, centre (bottom_radius, arc_radius) and radius arc_radius + t/2, turning
   from straight down (the bottom's tangent) through ``wall_angle`` [rad];
3. a straight wall leaving the arc's end at ``wall_angle`` above the horizontal, up to the
   rim at ``depth`` (the inner surface's height there).

A frying pan is all three (flat bottom, a fillet, a flared wall); a wok is the arc alone
(bottom_radius 0: a partial sphere). The shell ends at the rim in a rounded lip (the distance
to the mid-curve's end point). The distance to the metal is the distance to the mid-curve less
t/2, so a sphere of radius r is inside the metal when ``distance < r``.

:func:`distance` is the one kernel the solver calls; ``PanShape.params`` packs a shape for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["PanShape", "frying_pan", "wok", "thesis_pan", "pan_from_config", "distance", "distances", "PARAM_COUNT"]

# params layout (float64 array) read by the kernels
_BOTTOM, _ARC_R, _WALL_ANGLE, _WALL_LENGTH, _HALF_T, _DEPTH, _RIM_RHO, _SIN, _COS = range(9)
PARAM_COUNT = 9


@dataclass(frozen=True)
class PanShape:
    """Dimensions of a pan [m] (angles [rad]); see the module docstring for the pieces.

    bottom_radius: radius of the flat bottom's inner surface (0: none). arc_radius: radius of
    the inner surface of the arc (the fillet of a frying pan, the sphere of a wok).
    wall_angle: the wall's angle above the horizontal where the arc ends. depth: height of the
    rim's inner edge above the bottom. thickness: of the metal.
    """

    name: str
    bottom_radius: float
    arc_radius: float
    wall_angle: float
    depth: float
    thickness: float

    def __post_init__(self):
        for key in ("bottom_radius", "arc_radius", "wall_angle", "depth", "thickness"):
            value = getattr(self, key)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"pan {key} must be finite and >= 0, got {value!r}")
        if self.thickness <= 0.0 or self.depth <= 0.0:
            raise ValueError("pan thickness and depth must be > 0")
        if not 0.0 < self.wall_angle < math.pi / 2 + 1e-12:
            raise ValueError(f"pan wall_angle must be in (0, pi/2], got {self.wall_angle!r}")
        if self.arc_rise > self.depth * (1.0 + 1e-12):
            raise ValueError("pan arc rises above the rim: lower wall_angle or arc_radius")

    @property
    def arc_rise(self) -> float:
        """Height [m] of the inner surface where the arc ends."""
        return self.arc_radius * (1.0 - math.cos(self.wall_angle))

    @property
    def wall_length(self) -> float:
        """Length [m] of the straight wall from the arc's end to the rim."""
        return max(0.0, self.depth - self.arc_rise) / math.sin(self.wall_angle)

    @property
    def rim_radius(self) -> float:
        """Radius [m] of the rim's inner edge (half the inner diameter across the top)."""
        return (self.bottom_radius + self.arc_radius * math.sin(self.wall_angle)
                + self.wall_length * math.cos(self.wall_angle))

    def inner_radius_at(self, y: float) -> float:
        """Radius [m] of the inner surface at height y in [0, depth] [m] (pan frame)."""
        y = min(max(y, 0.0), self.depth)
        if y <= self.arc_rise:
            a = self.arc_radius
            return self.bottom_radius + math.sqrt(max(0.0, a * a - (a - y) ** 2))
        return (self.bottom_radius + self.arc_radius * math.sin(self.wall_angle)
                + (y - self.arc_rise) / math.tan(self.wall_angle))

    def cavity_volume(self) -> float:
        """Volume [m^3] inside the inner surface below the rim (numerical, 2000 slices)."""
        ys = np.linspace(0.0, self.depth, 2001)
        radii = np.array([self.inner_radius_at(y) for y in ys])
        return float(np.trapezoid(math.pi * radii ** 2, ys))

    @property
    def params(self) -> np.ndarray:
        """The shape packed for :func:`distance` (PARAM_COUNT,)."""
        p = np.zeros(PARAM_COUNT)
        p[_BOTTOM] = self.bottom_radius
        p[_ARC_R] = self.arc_radius
        p[_WALL_ANGLE] = self.wall_angle
        p[_WALL_LENGTH] = self.wall_length
        p[_HALF_T] = 0.5 * self.thickness
        p[_DEPTH] = self.depth
        p[_RIM_RHO] = self.rim_radius
        p[_SIN] = math.sin(self.wall_angle)
        p[_COS] = math.cos(self.wall_angle)
        return p

    def mid_curve(self, samples: int = 2000) -> np.ndarray:
        """Dense points (K, 2) (rho, y) [m] along the metal's mid-curve: the brute-force
        reference of :func:`distance` (tests) and the outline a renderer can lathe."""
        h = 0.5 * self.thickness
        out = []
        if self.bottom_radius > 0.0:
            rho = np.linspace(0.0, self.bottom_radius, samples)
            out.append(np.stack([rho, np.full_like(rho, -h)], axis=1))
        a = self.arc_radius + h
        psi = np.linspace(0.0, self.wall_angle, samples)
        out.append(np.stack([self.bottom_radius + a * np.sin(psi), self.arc_radius - a * np.cos(psi)], axis=1))
        end = out[-1][-1]
        if self.wall_length > 0.0:
            s = np.linspace(0.0, self.wall_length, samples)
            out.append(np.stack([end[0] + s * math.cos(self.wall_angle), end[1] + s * math.sin(self.wall_angle)],
                                axis=1))
        return np.concatenate(out)


def frying_pan(thickness: float = 0.003) -> PanShape:
    """A 25 cm frying pan: flat bottom 17.5 cm across, a 2 cm fillet, the wall flared at 60
    degrees up to the rim 4.5 cm above the bottom, 25 cm across the top (inner)."""
    depth, angle, fillet, top = 0.045, math.radians(60.0), 0.02, 0.125
    rise = fillet * (1.0 - math.cos(angle))
    bottom = top - fillet * math.sin(angle) - (depth - rise) / math.tan(angle)
    return PanShape("frying", bottom, fillet, angle, depth, thickness)


def wok(thickness: float = 0.002) -> PanShape:
    """A home wok: a partial sphere 34 cm across the top and 10 cm deep (sphere radius 19.45 cm)."""
    depth, top = 0.10, 0.17
    radius = (top * top + depth * depth) / (2.0 * depth)
    angle = math.acos((radius - depth) / radius)
    return PanShape("wok", 0.0, radius, angle, depth, thickness)


def thesis_pan(radius: float, wall_height: float, thickness: float = 0.003) -> PanShape:
    """The thesis's pan (SPEC 1): a flat bottom of ``radius`` [m] and a vertical wall of
    ``wall_height`` [m], the inner corner rounded by 4 mm (less on a low wall), as drawn."""
    corner = min(0.004, 0.3 * wall_height, 0.5 * radius)
    return PanShape("thesis", radius - corner, corner, 0.5 * math.pi, wall_height, thickness)


def pan_from_config(config) -> PanShape:
    """The pan of ``config`` (``pan.shape``, ``pan.thickness``; the thesis's from ``pan.radius``
    and ``pan.wall_height``)."""
    if config["pan.shape"] == "thesis":
        return thesis_pan(config["pan.radius"], config["pan.wall_height"], config["pan.thickness"])
    maker = {"frying": frying_pan, "wok": wok}[config["pan.shape"]]
    return maker(config["pan.thickness"])


@njit(cache=True, inline="always")
def _closer(best, fr, fy, rho, y, cr, cy):
    """(best squared distance, foot) updated with the candidate foot (cr, cy)."""
    d2 = (rho - cr) ** 2 + (y - cy) ** 2
    if d2 < best:
        return d2, cr, cy
    return best, fr, fy


@njit(cache=True)
def distance(params, x, y, z):
    """Signed distance [m] from the point (x, y, z) (pan frame) [m] to the pan's metal
    (negative inside it), and the unit normal (nx, ny, nz) pointing away from the metal:
    ``(d, nx, ny, nz)``. Exact for the shapes of :class:`PanShape`."""
    bottom = params[0]
    arc_r = params[1]
    wall_len = params[3]
    h = params[4]
    rho = math.sqrt(x * x + z * z)
    best = np.inf
    fr = 0.0
    fy = 0.0
    # 1. the bottom: the segment (0, -h) .. (bottom, -h)
    cr = min(max(rho, 0.0), bottom)
    best, fr, fy = _closer(best, fr, fy, rho, y, cr, -h)
    # 2. the arc: centre (bottom, arc_r), radius arc_r + h, from straight down through angle
    a = arc_r + h
    wr = rho - bottom
    wy = y - arc_r
    s = params[7]  # sin and cos of the wall angle
    c = params[8]
    er = bottom + a * s  # the arc's end
    ey = arc_r - a * c
    if wr >= 0.0 and -wr * c - wy * s >= 0.0:
        w = math.sqrt(wr * wr + wy * wy)
        if w > 0.0:
            best, fr, fy = _closer(best, fr, fy, rho, y, bottom + a * wr / w, arc_r + a * wy / w)
        else:
            best, fr, fy = _closer(best, fr, fy, rho, y, bottom, arc_r - a)
    else:
        best, fr, fy = _closer(best, fr, fy, rho, y, er, ey)
    # 3. the wall: from the arc's end along (cos, sin) for wall_len (0: the rim is the end)
    t = min(max((rho - er) * c + (y - ey) * s, 0.0), wall_len)
    best, fr, fy = _closer(best, fr, fy, rho, y, er + t * c, ey + t * s)
    dist = math.sqrt(best)
    if dist > 1e-12:
        nr = (rho - fr) / dist
        ny = (y - fy) / dist
    else:  # on the mid-surface: push to the cooking side (the bottom's up, the wall's inward)
        if fy <= -h + 1e-12 and fr < bottom:
            nr, ny = 0.0, 1.0
        else:
            nr, ny = -s, c
    if rho > 1e-12:
        ux = x / rho
        uz = z / rho
    else:
        ux, uz = 1.0, 0.0
    return dist - h, nr * ux, ny, nr * uz


@njit(cache=True)
def distances(params, points):
    """:func:`distance` of every row of ``points`` (K, 3) (pan frame) [m]: (K,) [m]."""
    out = np.empty(points.shape[0])
    for k in range(points.shape[0]):
        out[k] = distance(params, points[k, 0], points[k, 1], points[k, 2])[0]
    return out
