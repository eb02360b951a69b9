"""Static meshes built once on the CPU: the pan (bottom, wall, rim, handle), a sphere and a grain.

Every mesh is a float32 array (V, 7) of triangle-list vertices: position (3) [m], normal (3)
and a material id (1) the scene shader reads (see ``MATERIAL_*``). The pan is built in the
pan frame (origin at the centre of the bottom, ``y`` along the normal, handle toward +z).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pan_mesh", "shape_pan_mesh", "grain_mesh", "simplify_curve", "sphere_mesh", "indexed", "MATERIAL_PAN_INSIDE", "MATERIAL_PAN_OUTSIDE", "MATERIAL_HANDLE",
           "MATERIAL_RIVET"]

MATERIAL_PAN_INSIDE = 0.0
MATERIAL_PAN_OUTSIDE = 1.0
MATERIAL_HANDLE = 2.0
MATERIAL_RIVET = 3.0


def _surface(points: np.ndarray, normals: np.ndarray, material: float, flip: bool = False) -> np.ndarray:
    """Triangles of a (rows, cols) grid of points and normals (rows, cols, 3), rows open, cols open."""
    r, c = points.shape[:2]
    i, j = np.meshgrid(np.arange(r - 1), np.arange(c - 1), indexing="ij")
    a, b, d, e = (i * c + j), (i * c + j + 1), ((i + 1) * c + j), ((i + 1) * c + j + 1)
    quads = np.stack([a, d, b, b, d, e], axis=-1).reshape(-1, 3)
    if flip:
        quads = quads[:, [0, 2, 1]]
    idx = quads.reshape(-1)
    p = points.reshape(-1, 3)[idx]
    n = normals.reshape(-1, 3)[idx]
    return np.c_[p, n, np.full(len(idx), material)].astype(np.float32)


def _revolve(profile: np.ndarray, profile_normals: np.ndarray, segments: int, material: float,
             flip: bool = False) -> np.ndarray:
    """Surface of revolution about y of a profile (K, 2) of (radius, y) with normals (K, 2)."""
    t = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    ct, st = np.cos(t)[None, :], np.sin(t)[None, :]
    r, y = profile[:, 0:1], profile[:, 1:2]
    nr, ny = profile_normals[:, 0:1], profile_normals[:, 1:2]
    pts = np.stack([r * ct, np.broadcast_to(y, (len(r), len(t))), r * st], axis=-1)
    nrm = np.stack([nr * ct, np.broadcast_to(ny, (len(r), len(t))), nr * st], axis=-1)
    return _surface(pts, nrm, material, flip)


def pan_mesh(radius: float, wall_height: float, segments: int = 96, thickness: float = 0.004,
             flare: float = 0.0, handle_length: float = 0.20) -> np.ndarray:
    """The frying pan in its own frame: inside (bottom and wall), outside, rolled rim and handle.

    The inside wall stands at ``radius`` (where the model's rim is) and flares out by ``flare``
    [m] at the top; a rounded corner joins it to the bottom. Returns (V, 7) float32.
    """
    parts = []
    corner = min(0.004, 0.3 * wall_height)
    # Inside: bottom disc, then a quarter-round corner, then the wall, all one profile.
    prof, nrm = [], []
    # Flat and straight parts need no rows between their ends (the shaders work per pixel):
    # every triangle costs vertex work and set-up on llvmpipe.
    for r in (0.0, radius - corner):
        prof.append((r, 0.0)); nrm.append((0.0, 1.0))
    for a in np.linspace(0.0, math.pi / 2, 4)[1:]:
        prof.append((radius - corner + corner * math.sin(a), corner - corner * math.cos(a)))
        nrm.append((-math.sin(a), math.cos(a)))
    for y in np.linspace(corner, wall_height, 2 if flare == 0.0 else 6)[1:]:
        prof.append((radius + flare * (y / wall_height), y)); nrm.append((-1.0, 0.0))
    parts.append(_revolve(np.array(prof), np.array(nrm), segments, MATERIAL_PAN_INSIDE, flip=False))
    # Rolled rim: a half torus from the inside face over the top to the outside face.
    rim_r = thickness / 2
    prof, nrm = [], []
    for a in np.linspace(math.pi, 0.0, 5):
        prof.append((radius + flare + rim_r + rim_r * math.cos(a), wall_height + rim_r * math.sin(a)))
        nrm.append((math.cos(a), math.sin(a)))
    parts.append(_revolve(np.array(prof), np.array(nrm), segments, MATERIAL_PAN_INSIDE, flip=False))
    # Outside: wall down to the underside, then the underside disc.
    out_r = radius + thickness
    prof, nrm = [], []
    for y in np.linspace(wall_height, corner - thickness, 2 if flare == 0.0 else 6):
        prof.append((out_r + flare * max(0.0, y) / wall_height, y)); nrm.append((1.0, 0.0))
    for a in np.linspace(0.0, math.pi / 2, 4)[1:]:
        c = corner
        prof.append((out_r - c + c * math.cos(a), -thickness + c - c * math.sin(a) - 0.0 * a))
        nrm.append((math.cos(a), -math.sin(a)))
    for r in (0.0,):
        prof.append((r, -thickness)); nrm.append((0.0, -1.0))
    parts.append(_revolve(np.array(prof), np.array(nrm), segments, MATERIAL_PAN_OUTSIDE, flip=False))
    parts.append(_handle(out_r, wall_height, handle_length))
    mesh = np.concatenate(parts)
    return _orient_outward(mesh)


def simplify_curve(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the points (K, 2) of a polyline that keep it within ``tolerance`` [m]
    (Douglas-Peucker): straight pieces need only their ends, arcs as many rows as they bend."""
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        d = b - a
        seg = points[i + 1:j] - a
        off = np.abs(seg[:, 0] * d[1] - seg[:, 1] * d[0]) / max(float(np.hypot(*d)), 1e-30)
        k = int(np.argmax(off))
        if off[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(keep)


def shape_pan_mesh(shape, segments: int = 96, handle_length: float = 0.20, tolerance: float = 5e-5) -> np.ndarray:
    """A :class:`chahan.grains.pan.PanShape` lathed: the inner (cooking) surface, the rounded
    lip, the outer wall and the underside, each the mid-curve offset by half the thickness,
    and today's handle. Pan frame (origin at the inner bottom's centre). Returns (V, 7) float32.

    The mid-curve is simplified to ``tolerance`` (its straight pieces to their ends) but the
    normals are the exact curve's, so the shading is as smooth as the curve.
    """
    mid = np.asarray(shape.mid_curve(), dtype=float)
    mid = mid[np.r_[True, np.hypot(*np.diff(mid, axis=0).T) > 1e-12]]  # the pieces share their ends
    tangent = np.gradient(mid, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.c_[-tangent[:, 1], tangent[:, 0]]  # toward the cooking side: up on the bottom, inward on the wall
    keep = simplify_curve(mid, tolerance)
    mid, tangent, normal = mid[keep], tangent[keep], normal[keep]
    h = 0.5 * shape.thickness
    parts = [_revolve(mid + h * normal, normal, segments, MATERIAL_PAN_INSIDE)]
    # The lip: a half circle about the curve's end, from the inner face over to the outer one.
    a = np.linspace(0.0, math.pi, 7)[:, None]
    lip_n = normal[-1] * np.cos(a) + tangent[-1] * np.sin(a)
    parts.append(_revolve(mid[-1] + h * lip_n, lip_n, segments, MATERIAL_PAN_INSIDE))
    outer = (mid - h * normal)[::-1]
    parts.append(_revolve(outer, -normal[::-1], segments, MATERIAL_PAN_OUTSIDE))
    # The handle's bracket meets the outer wall at 55 % of the depth (as on today's pan).
    y = 0.55 * shape.depth
    order = np.argsort(outer[:, 1])
    start = float(np.interp(y, outer[order, 1], outer[order, 0]))
    parts.append(_handle(start, shape.depth, handle_length, base_height=y))
    return _orient_outward(np.concatenate(parts))


def grain_mesh(around: int = 6, rings: int = 3) -> np.ndarray:
    """A unit sphere, low-poly, lathed about x (the grain's long axis): ``rings`` rings of
    ``around`` vertices between two poles, as a triangle list (V, 7), normal = position.
    The instancing shader stretches it to the grain's ellipsoid and shades with its exact normal."""
    t = np.linspace(0.0, math.pi, rings + 2)
    u = np.linspace(0.0, 2.0 * math.pi, around + 1)
    pts = np.stack([np.broadcast_to(np.cos(t)[:, None], (len(t), len(u))),
                    np.sin(t)[:, None] * np.cos(u)[None, :], np.sin(t)[:, None] * np.sin(u)[None, :]], axis=-1)
    mesh = _surface(pts, pts, MATERIAL_PAN_INSIDE)
    tri = mesh.reshape(-1, 3, 7)
    area = np.linalg.norm(np.cross(tri[:, 1, :3] - tri[:, 0, :3], tri[:, 2, :3] - tri[:, 0, :3]), axis=1)
    return _orient_outward(tri[area > 1e-9].reshape(-1, 7))


def _handle(start_radius: float, wall_height: float, length: float, base_height: float | None = None) -> np.ndarray:
    """A wooden handle along +z, rising 12 degrees, on a steel bracket with two rivets."""
    rise = math.radians(12.0)
    axis = np.array([0.0, math.sin(rise), math.cos(rise)])
    side = np.array([1.0, 0.0, 0.0])
    up = np.cross(axis, side)
    parts = []

    def tube(p0, length, r0, r1, half_w, material, caps=True):
        seg, rows = 16, 2  # a tapered tube is a truncated cone: its two end rings are exact
        s = np.linspace(0.0, 1.0, rows)
        t = np.linspace(0.0, 2.0 * math.pi, seg + 1)
        radius = r0 + (r1 - r0) * s
        pts = np.zeros((rows, seg + 1, 3))
        nrm = np.zeros_like(pts)
        for i in range(rows):
            centre = p0 + axis * length * s[i]
            for j in range(seg + 1):
                c, sn = math.cos(t[j]), math.sin(t[j])
                pts[i, j] = centre + side * c * radius[i] * half_w + up * sn * radius[i]
                n = side * c / half_w + up * sn
                nrm[i, j] = n / np.linalg.norm(n)
        out = [_surface(pts, nrm, material, flip=True)]
        if caps:
            for i, sign in ((0, -1.0), (rows - 1, 1.0)):
                centre = p0 + axis * length * s[i]
                ring = pts[i]
                tris = []
                for j in range(seg):
                    a, b = (ring[j], ring[j + 1]) if sign > 0 else (ring[j + 1], ring[j])
                    tris += [centre, a, b]
                tris = np.array(tris)
                out.append(np.c_[tris, np.tile(axis * sign, (len(tris), 1)),
                                 np.full(len(tris), material)].astype(np.float32))
        return np.concatenate(out)

    base = np.array([0.0, 0.55 * wall_height if base_height is None else base_height, start_radius - 0.004])
    parts.append(tube(base, 0.05, 0.0075, 0.0065, 1.5, MATERIAL_PAN_OUTSIDE))
    grip0 = base + axis * 0.045
    parts.append(tube(grip0, length - 0.045, 0.0105, 0.0125, 1.35, MATERIAL_HANDLE))
    for k in (0.012, 0.032):
        p = base + axis * k + up * 0.0068
        parts.append(_rivet(p, up))
    return np.concatenate(parts)


def _rivet(centre: np.ndarray, up: np.ndarray) -> np.ndarray:
    s = sphere_mesh(1)
    p = s[:, :3] * 0.0022
    p[:, 1] *= 0.6
    return np.c_[p + centre, s[:, 3:6], np.full(len(s), MATERIAL_RIVET)].astype(np.float32)


def _orient_outward(mesh: np.ndarray) -> np.ndarray:
    """Reorder each triangle so its winding agrees with its vertex normals (for back-face culling)."""
    tri = mesh.reshape(-1, 3, 7)
    a, b, c = tri[:, 0, :3], tri[:, 1, :3], tri[:, 2, :3]
    face = np.cross(b - a, c - a)
    n = tri[:, :, 3:6].sum(axis=1)
    flip = (face * n).sum(axis=1) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri.reshape(-1, 7)


def sphere_mesh(subdivisions: int = 2) -> np.ndarray:
    """A unit icosphere as a triangle list (V, 7): position = normal, material 0."""
    t = (1.0 + 5 ** 0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
             (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, dtype=float) / np.linalg.norm(p) for p in verts]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = v[i] + v[j]
                v.append(m / np.linalg.norm(m))
                cache[key] = len(v) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    pts = np.array(v)[np.array(faces).reshape(-1)]
    return _orient_outward(np.c_[pts, pts, np.zeros(len(pts))].astype(np.float32))


def indexed(mesh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A triangle list (V, 7) as unique vertices (U, 7) float32 and indices (V,) int32: llvmpipe
    shades each index once per draw instead of every corner of every triangle."""
    vertices, inverse = np.unique(np.round(mesh, 7), axis=0, return_inverse=True)
    return vertices.astype(np.float32), inverse.reshape(-1).astype(np.int32)
