"""The scene: sky, counter and hob, the pan, the rice surface or every grain, the lumps and the
model overlay.

One :class:`Renderer` per GL context and grid. Static meshes are uploaded once (a
:class:`~chahan.grains.pan.PanShape`'s the first time a frame shows it); each frame uploads
only what changes: the rice heights and normals (one dynamic VBO each, N vertices), or the
grains (instances), the lump particles and the ingredients' poses (instances) and, when shown,
the overlay's points and lines.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from chahan.render import shaders
from chahan.render.camera import OrbitCamera
from chahan.render.frame import INGREDIENT_GLOSS, FrameView, doneness_colours, grain_colours
from chahan.render.grain_cull import buried_grains
from chahan.render.ingredient_meshes import SHAPES, ingredient_mesh
from chahan.render.meshes import grain_mesh, indexed, pan_mesh, shape_pan_mesh
from chahan.render.overlay import (C_ACTIVE, C_CENTROID, C_DEFORMATION, C_GENERATION, C_SCAN, C_SURFACE,
                                   overlay_geometry)
from chahan.render.settings import RenderSettings
from chahan.render.textures import COUNTER_EXTENT, counter_albedo

__all__ = ["Renderer", "surface_normals", "OVERLAY_LEGEND"]

LIGHT_DIR = np.array([-0.45, 0.85, 0.35]) / np.linalg.norm([-0.45, 0.85, 0.35])
_MAX_INSTANCES = 4096
_MAX_SPRITES = 16384
_MAX_LINE_VERTICES = 8192
GL_SAMPLE_ALPHA_TO_COVERAGE = 0x809E
GHOST_OPACITY = 0.4  # the teacher's pan (FrameView.ghost)
GRAIN_CELLS = 64    # grains a side of the grain texture's tile (it repeats every 64 grain lengths)
GRAIN_TEXELS = 8    # texels a grain length (a grain is ~5 pixels long at the default view)

# Overlay colours (RGBA) and the legend the HUD shows for them.
OVERLAY_LEGEND = [
    ("surface particles", C_SURFACE), ("in contact tests", C_ACTIVE), ("centroid G, downhill S", C_CENTROID),
    ("deformation surface (D)", C_DEFORMATION), ("scan line", C_SCAN), ("generation points", C_GENERATION),
]


def surface_normals(grid, heights: np.ndarray) -> np.ndarray:
    """Per-vertex normals (N, 3) of the surface y = heights on the grid: area-weighted face normals."""
    tri = grid.triangles
    p = np.empty((len(heights), 3))
    p[:, 0] = grid.positions[:, 0]
    p[:, 1] = heights
    p[:, 2] = grid.positions[:, 1]
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    face = np.cross(b - a, c - a)  # (b-a)x(c-a) points +y: triangles are CCW seen from +y
    n = np.zeros((len(heights), 3))
    for k in range(3):
        for j in range(3):
            n[:, j] += np.bincount(tri[:, k], weights=face[:, j], minlength=len(heights))
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return n


class Renderer:
    """Draws a :class:`FrameView` into the bound framebuffer's viewport."""

    def __init__(self, ctx: moderngl.Context, grid, pan_radius: float, wall_height: float,
                 settings: RenderSettings | None = None):
        self.ctx = ctx
        self.grid = grid
        self.pan_radius = float(pan_radius)
        self.wall_height = float(wall_height)
        self.settings = settings or RenderSettings()
        ctx.enable(moderngl.PROGRAM_POINT_SIZE)
        prog = ctx.program
        self.sky = prog(vertex_shader=shaders.SKY_VS, fragment_shader=shaders.SKY_FS)
        self.sky_vao = ctx.vertex_array(self.sky, [])
        self.counter = prog(vertex_shader=shaders.COUNTER_VS, fragment_shader=shaders.COUNTER_FS)
        s = self.settings.counter_size / 2
        quad = np.array([[-s, 0, -s], [s, 0, -s], [-s, 0, s], [s, 0, s]], dtype="f4")
        self.counter_vbo = ctx.buffer(quad.tobytes())
        self.counter_vao = ctx.vertex_array(self.counter, [(self.counter_vbo, "3f", "in_position")])
        img = counter_albedo()
        self.counter_tex = ctx.texture((img.shape[1], img.shape[0]), 3, img.tobytes())
        self.counter_tex.build_mipmaps()
        self.counter_tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self.counter["extent"].value = COUNTER_EXTENT
        self.counter["albedo_map"].value = 0
        # The pan.
        self.pan = prog(vertex_shader=shaders.PAN_VS, fragment_shader=shaders.PAN_FS)
        mesh = pan_mesh(self.pan_radius, self.wall_height, self.settings.pan_segments)
        vertices, indices = indexed(mesh)
        self.pan_vbo = ctx.buffer(vertices.tobytes())
        self.pan_ibo = ctx.buffer(indices.tobytes())
        self.pan_vao = ctx.vertex_array(self.pan, [(self.pan_vbo, "3f 3f 1f", "in_position", "in_normal",
                                                    "in_material")], self.pan_ibo)
        self.pan_triangle_count = len(mesh) // 3
        # The rice surface: static (x, z) and indices, dynamic heights and normals.
        self.rice = prog(vertex_shader=shaders.RICE_VS, fragment_shader=shaders.RICE_FS)
        n = grid.vertex_count
        self.xz_vbo = ctx.buffer(grid.positions.astype("f4").tobytes())
        self.height_vbo = ctx.buffer(reserve=4 * n, dynamic=True)
        self.normal_vbo = ctx.buffer(reserve=12 * n, dynamic=True)
        self.rice_ibo = ctx.buffer(grid.triangles.astype("i4").tobytes())
        self.rice_vao = ctx.vertex_array(self.rice, [(self.xz_vbo, "2f", "in_xz"), (self.height_vbo, "1f", "in_height"),
                                                     (self.normal_vbo, "3f", "in_normal")], self.rice_ibo)
        self.grain_tex = self._bake_grains(GRAIN_CELLS, GRAIN_TEXELS)
        self.rice["grain_map"].value = 1
        self.rice["grain_tile"].value = GRAIN_CELLS * self.settings.grain_length
        self.rice["grain_length"].value = self.settings.grain_length
        # Lump particles: an instanced icosphere.
        self.sphere = prog(vertex_shader=shaders.SPHERE_VS, fragment_shader=shaders.SPHERE_FS)
        # Impostors (shaders.SPHERE_VS): a square a particle, the sphere ray-cast per pixel.
        self.sphere_triangles = 2
        corners = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype="f4")
        self.sphere_vbo = ctx.buffer(corners.tobytes())
        self.sphere_ibo = ctx.buffer(np.array([0, 1, 2, 2, 1, 3], dtype="i4").tobytes())
        self.instance_vbo = ctx.buffer(reserve=32 * _MAX_INSTANCES, dynamic=True)
        self.sphere_vao = ctx.vertex_array(self.sphere, [
            (self.sphere_vbo, "2f", "in_corner"),
            (self.instance_vbo, "4f 4f/i", "in_centre", "in_color")], self.sphere_ibo)
        # Ingredients of a kind without a shape: the same spheres, their own colour, glossier.
        self.ingredient = prog(vertex_shader=shaders.SPHERE_VS, fragment_shader=shaders.INGREDIENT_FS)
        self.ingredient_vbo = ctx.buffer(reserve=32 * _MAX_INSTANCES, dynamic=True)
        self.ingredient_vao = ctx.vertex_array(self.ingredient, [
            (self.sphere_vbo, "2f", "in_corner"),
            (self.ingredient_vbo, "4f 4f/i", "in_centre", "in_color")], self.sphere_ibo)
        # Ingredients in their shape (egg, carrot, pea, shrimp): a mesh a kind, instanced, posed
        # from each body's spheres; built the first time a kind is drawn.
        self.shaped = prog(vertex_shader=shaders.INGREDIENT_MESH_VS, fragment_shader=shaders.INGREDIENT_MESH_FS)
        self._shape_meshes: dict = {}   # kind -> (vao, triangles, vbo, ibo, capacity, instance buffer)
        # Overlay: sprites and lines.
        self.sprite = prog(vertex_shader=shaders.SPRITE_VS, fragment_shader=shaders.SPRITE_FS)
        self.sprite_vbo = ctx.buffer(reserve=32 * _MAX_SPRITES, dynamic=True)
        self.sprite_vao = ctx.vertex_array(self.sprite, [(self.sprite_vbo, "3f 4f 1f", "in_position", "in_color",
                                                          "in_size")])
        self.line = prog(vertex_shader=shaders.LINE_VS, fragment_shader=shaders.LINE_FS)
        self.line_vbo = ctx.buffer(reserve=28 * _MAX_LINE_VERTICES, dynamic=True)
        self.line_vao = ctx.vertex_array(self.line, [(self.line_vbo, "3f 4f", "in_position", "in_color")])
        self.shadow = prog(vertex_shader=shaders.SHADOW_VS, fragment_shader=shaders.SHADOW_FS)
        # A disc, not a square: its corners would cost fill for nothing (the blob is round).
        ring = np.linspace(0.0, 2.0 * math.pi, 49)
        disc = np.r_[[0.0, 0.0], np.c_[np.cos(ring), -np.sin(ring)].reshape(-1)].astype("f4")
        self.shadow_vbo = ctx.buffer(disc.tobytes())
        self.shadow_vao = ctx.vertex_array(self.shadow, [(self.shadow_vbo, "2f", "in_position")])
        # Every grain (FrameView.grains): impostors, or the low-poly mesh (settings.grain_draw).
        # One plain draw, not instanced: each grain's vertices carry its data (the corner, or the
        # mesh's vertex, from gl_VertexID); measured no slower than instancing on llvmpipe, where
        # the pass's cost is the pixels and the triangles (docs/render.md, every grain).
        unit, unit_tris = indexed(grain_mesh())
        mesh_vs = shaders.GRAIN_MESH_VS.replace("MESH_VERTICES", str(len(unit)))
        self.grain_styles = {
            "impostor": (prog(vertex_shader=shaders.GRAIN_IMPOSTOR_VS, fragment_shader=shaders.GRAIN_IMPOSTOR_FS),
                         4, np.array([0, 1, 2, 2, 1, 3], dtype=np.int64)),
            "mesh": (prog(vertex_shader=mesh_vs, fragment_shader=shaders.GRAIN_MESH_FS), len(unit),
                     unit_tris.astype(np.int64))}
        mesh_prog = self.grain_styles["mesh"][0]
        mesh_prog["unit"].write(np.ascontiguousarray(unit[:, :3]).tobytes())
        mesh_prog["mesh_vertices"].value = len(unit)
        self._grain_buffers: dict = {}   # style -> (capacity, vbo, ibo, vao)
        self._grain_colours = np.zeros((0, 3), dtype="f4")
        self._pan_shapes: dict = {}
        self.blit = prog(vertex_shader=shaders.BLIT_VS, fragment_shader=shaders.BLIT_FS)
        self.blit_vao = ctx.vertex_array(self.blit, [])
        self._backgrounds: dict = {}
        self.background_renders = 0
        for p in (self.counter, self.pan, self.rice, self.sphere, self.ingredient, self.shaped,
                  *(style[0] for style in self.grain_styles.values())):
            p["light_dir"].value = tuple(LIGHT_DIR)
        self.last_triangle_count = 0
        self.last_grain_count = 0   # grains the last frame drew (the buried left out)
        self.pass_hook = None  # profiling: called with each pass's name after it is issued

    def _pass(self, name: str) -> None:
        if self.pass_hook is not None:
            self.pass_hook(name)

    # --- one frame -------------------------------------------------------------------
    def draw(self, frame: FrameView, camera: OrbitCamera, viewport: tuple[int, int, int, int],
             overlay: bool = False) -> None:
        """Draw the scene into ``viewport`` (x, y, w, h) of the bound framebuffer."""
        ctx = self.ctx
        x, y, w, h = viewport
        target = ctx.fbo
        vp = camera.view_projection(w / h)
        vp_t = tuple(vp.T.astype("f4").reshape(-1))
        eye = tuple(camera.eye)
        # The counter and the room do not move: drawn once per camera into a texture, copied after.
        bg_tex, bg_fbo = self._background(camera, vp, vp_t, eye, (w, h))
        target.use()
        ctx.viewport = viewport
        ctx.disable(moderngl.DEPTH_TEST)
        if (x, y) == (0, 0) and (w, h) == tuple(target.size):
            ctx.copy_framebuffer(target, bg_fbo)  # a blit: far cheaper on llvmpipe than a textured quad
            target.use()
            ctx.viewport = viewport
        else:
            bg_tex.use(0)
            self.blit["offset"].value = (x, y)
            self.blit_vao.render(moderngl.TRIANGLES, vertices=3)
        # Depth only: the colour is the background just copied (clearing it too costs llvmpipe a pass).
        mask = target.color_mask
        target.color_mask = (False, False, False, False)
        ctx.scissor = viewport
        ctx.clear(depth=1.0)
        ctx.scissor = None
        target.color_mask = mask
        target.use()  # moderngl applies an fbo's masks when it is bound
        ctx.viewport = viewport
        self._pass("background")
        model = frame.model_matrix()
        model_t = tuple(model.T.astype("f4").reshape(-1))
        triangles = 0
        # Front to back, so that llvmpipe (which tests depth before it shades, discard or not)
        # never shades what is hidden: the lumps and ingredients lie on the rice, the rice on
        # the pan bottom, and the pan hides most of its own shadow.
        ctx.enable(moderngl.DEPTH_TEST)
        if target.samples > 1:  # smooth impostor silhouettes under MSAA
            ctx.enable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
        centres, spilled = frame.lump_particles()
        if len(centres):
            triangles += self._draw_lumps(centres, spilled, frame.particle_radius, vp_t, eye)
        self._pass("lumps")
        if frame.ingredients:
            shapes, (ing_centres, ing_colours, ing_gloss) = frame.ingredient_shapes()
            if shapes:
                triangles += self._draw_shaped(shapes, frame.particle_radius, vp_t, eye)
            if len(ing_centres):
                triangles += self._draw_ingredients(ing_centres, ing_colours, ing_gloss, frame.particle_radius,
                                                    vp_t, eye)
            self._pass("ingredients")
        grains = frame.drawn_grains()  # the grains model's and the lumps' rice (issue 21 point 8)
        if grains is not None:
            triangles += self._draw_grains(grains, vp_t, camera, vp, (w, h))
            self._pass("grains")
        if target.samples > 1:
            ctx.disable_direct(GL_SAMPLE_ALPHA_TO_COVERAGE)
        if frame.grains is None:
            triangles += self._draw_rice(frame, model_t, vp_t, eye)
        # The pan, after the rice: the rice's depth spares the pan bottom's shading under it.
        p = self.pan
        p["model"].value = model_t
        p["view_projection"].value = vp_t
        p["eye"].value = eye
        ctx.enable(moderngl.CULL_FACE)
        p["opacity"].value = 1.0
        triangles += self._render_pan(frame)
        ctx.disable(moderngl.CULL_FACE)
        self._pass("pan")
        if frame.ghost is not None:
            triangles += self._draw_ghost(frame)
            self._pass("ghost")
        self._draw_shadow(frame, vp_t)
        self._pass("shadow")
        if overlay and frame.overlay is not None:
            self._draw_overlay(frame, camera, vp_t, h)
        self.last_triangle_count = triangles

    def _render_pan(self, frame: FrameView) -> int:
        if frame.pan_shape is None:
            self.pan_vao.render(moderngl.TRIANGLES)
            return self.pan_triangle_count
        vao, count = self._shape_pan(frame.pan_shape)
        vao.render(moderngl.TRIANGLES)
        return count

    def _draw_ghost(self, frame: FrameView) -> int:
        """The teacher's pan: the same pan, translucent and tinted, at its own pose; it writes no
        depth, so it never hides the learner's."""
        ctx, p = self.ctx, self.pan
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = frame.ghost[0], frame.ghost[1]
        p["model"].value = tuple(m.T.astype("f4").reshape(-1))
        p["opacity"].value = GHOST_OPACITY
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        target = ctx.fbo
        target.depth_mask = False
        target.use()  # moderngl applies an fbo's masks when it is bound
        count = self._render_pan(frame)
        target.depth_mask = True
        target.use()
        ctx.disable(moderngl.BLEND)
        p["opacity"].value = 1.0
        return count

    def _draw_rice(self, frame: FrameView, model_t, vp_t, eye) -> int:
        """The heightfield's rice surface; returns its triangle count."""
        heights = np.asarray(frame.heights, dtype=float)
        if heights.shape != (self.grid.vertex_count,):
            raise ValueError(f"heights have shape {heights.shape}; the grid has {self.grid.vertex_count} vertices")
        self.height_vbo.write(heights.astype("f4").tobytes())
        self.normal_vbo.write(surface_normals(self.grid, heights).astype("f4").tobytes())
        self._pass("upload")
        r = self.rice
        r["model"].value = model_t
        r["view_projection"].value = vp_t
        r["eye"].value = eye
        r["pan_rotation"].value = tuple(frame.orientation.T.astype("f4").reshape(-1))
        r["lift"].value = self.settings.rice_lift
        r["min_height"].value = self.settings.rice_min_height
        r["sparse_height"].value = max(self.settings.rice_sparse_height, self.settings.rice_min_height)
        r["tint"].value = self.settings.rice_tint
        self.grain_tex.use(1)
        self.rice_vao.render(moderngl.TRIANGLES)
        self._pass("rice")
        return len(self.grid.triangles)

    def _shape_pan(self, shape):
        """The VAO and triangle count of a PanShape's mesh, built the first time it is drawn."""
        cached = self._pan_shapes.get(shape)
        if cached is None:
            vertices, indices = indexed(shape_pan_mesh(shape, self.settings.pan_segments))
            vbo, ibo = self.ctx.buffer(vertices.tobytes()), self.ctx.buffer(indices.tobytes())
            vao = self.ctx.vertex_array(self.pan, [(vbo, "3f 3f 1f", "in_position", "in_normal", "in_material")], ibo)
            cached = self._pan_shapes[shape] = (vao, len(indices) // 3, vbo, ibo)
        return cached[0], cached[1]

    def _draw_grains(self, grains: dict, vp_t, camera: OrbitCamera, vp: np.ndarray, size) -> int:
        """Every grain an ellipsoid of length x width x width, nearest the eye first (so
        llvmpipe's early depth test spares the shading of the grains under them), less those
        buried under nearer ones (render/grain_cull.py); returns the triangles."""
        eye = camera.eye
        centres = np.asarray(grains["centres"], dtype="f4").reshape(-1, 3)
        count = len(centres)
        if count == 0:
            return 0
        length, width = float(grains["length"]), float(grains["width"])
        colours = grains.get("colours")
        if colours is None and grains.get("doneness") is not None and np.any(grains["doneness"] > 0):
            colours = doneness_colours(grains["doneness"], grains.get("burnt"))
        if colours is None:
            if len(self._grain_colours) < count:
                self._grain_colours = grain_colours(max(count, 2 * len(self._grain_colours))).astype("f4")
            colours = self._grain_colours[:count]
        d = centres - np.asarray(eye, dtype="f4")
        distance = np.sqrt(np.einsum("ij,ij->i", d, d))
        order = np.argsort(distance)
        if self.settings.grain_cull and count > 1:
            order = order[~self._buried(centres[order], distance[order], width, camera, vp, size)]
        count = self.last_grain_count = len(order)
        inst = np.empty((count, 9), dtype="f4")
        inst[:, 0:3] = centres[order]
        inst[:, 3:6] = np.asarray(grains["axes"], dtype="f4").reshape(-1, 3)[order]
        inst[:, 6:9] = np.asarray(colours, dtype="f4").reshape(-1, 3)[order]
        style = self.settings.grain_draw
        prog, per_grain, tris = self.grain_styles[style]
        capacity, vbo, ibo, vao = self._grain_buffers.get(style, (0, None, None, None))
        if count > capacity:  # grow (rarely): bigger buffers, a new VAO
            for obj in (vao, vbo, ibo):
                if obj is not None:
                    obj.release()
            capacity = max(count, 2 * capacity, 4096)
            vbo = self.ctx.buffer(reserve=36 * per_grain * capacity, dynamic=True)
            index = (np.arange(capacity, dtype=np.int64)[:, None] * per_grain + tris[None, :]).astype("i4")
            ibo = self.ctx.buffer(index.tobytes())
            vao = self.ctx.vertex_array(prog, [(vbo, "3f 3f 3f", "in_centre", "in_axis", "in_color")], ibo)
            self._grain_buffers[style] = (capacity, vbo, ibo, vao)
        vbo.write(np.repeat(inst, per_grain, axis=0).tobytes())
        prog["view_projection"].value = vp_t
        prog["eye"].value = eye
        prog["semi"].value = (0.5 * length, 0.5 * width)
        if style == "impostor":
            prog["inv_semi2"].value = (4.0 / length ** 2, 4.0 / width ** 2)
            prog["smooth_edges"].value = self.ctx.fbo.samples > 1
        vao.render(moderngl.TRIANGLES, vertices=count * len(tris))
        return count * len(tris) // 3

    def _buried(self, centres, distance, width: float, camera: OrbitCamera, vp: np.ndarray, size) -> np.ndarray:
        """(G,) bool: the grains (nearest first) buried under nearer ones (grain_cull), on
        cells a grain's width on the screen at the nearest grain's distance, so no farther than
        its own."""
        w, h = size
        clip = centres.astype(np.float64) @ vp[:, :3].T + vp[:, 3]
        ahead = clip[:, 3] > 1e-6
        buried = np.zeros(len(centres), dtype=bool)
        if not ahead.any():
            return buried
        pixels = (clip[ahead, :2] / clip[ahead, 3:4] + 1.0) * (0.5 * w, 0.5 * h)
        focal = 0.5 * h / math.tan(math.radians(camera.settings.fov_deg) / 2)
        cell = max(1.0, width * focal / max(float(distance[ahead].min()), 1e-3))
        buried[ahead] = buried_grains(pixels, distance[ahead], cell, self.settings.grain_cull_depth,
                                      self.settings.grain_cull_margin * width)
        return buried

    def _bake_grains(self, cells: int, texels: int):
        """The rice grains as a tileable texture (shaders.GRAIN_BAKE_FS), drawn once."""
        ctx = self.ctx
        size = cells * texels
        tex = ctx.texture((size, size), 4)
        fbo = ctx.framebuffer(color_attachments=[tex])
        prog = ctx.program(vertex_shader=shaders.GRAIN_BAKE_VS, fragment_shader=shaders.GRAIN_BAKE_FS)
        prog["cells"].value = float(cells)
        prog["texels"].value = float(texels)
        vao = ctx.vertex_array(prog, [])
        previous = ctx.fbo
        fbo.use()
        ctx.viewport = (0, 0, size, size)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3)
        if previous is not None:
            try:
                previous.use()
            except Exception:  # noqa: BLE001 - the caller's framebuffer was released: nothing to restore
                pass
        vao.release(); prog.release()
        self._grain_fbo = fbo  # kept: it may stay bound until the caller binds its own
        tex.repeat_x = tex.repeat_y = True
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)  # no mipmaps: see shaders.RICE_FS
        return tex

    def _background(self, camera, vp, vp_t, eye, size):
        """The sky and counter for this camera and size, as a texture (re-drawn when either changes)."""
        key = (size, tuple(np.round(vp.reshape(-1), 9)))
        cached = self._backgrounds.get(size)
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        ctx = self.ctx
        if cached is None:
            tex = ctx.texture(size, 4)
            # No depth attachment: a blit to the window's framebuffer fails when depth formats differ.
            fbo = ctx.framebuffer(color_attachments=[tex])
            if len(self._backgrounds) > 8:  # resizing windows: forget old sizes
                for _, t, f in self._backgrounds.values():
                    f.release(); t.release()
                self._backgrounds.clear()
        else:
            _, tex, fbo = cached
        fbo.use()
        ctx.viewport = (0, 0, *size)
        ctx.clear(0.0, 0.0, 0.0, 1.0)
        ctx.disable(moderngl.DEPTH_TEST)
        self.sky["inv_view_projection"].value = tuple(np.linalg.inv(vp).T.astype("f4").reshape(-1))
        self.sky_vao.render(moderngl.TRIANGLES, vertices=3)
        c = self.counter
        c["view_projection"].value = vp_t
        c["eye"].value = eye
        self.counter_tex.use(0)
        self.counter_vao.render(moderngl.TRIANGLE_STRIP)
        self._backgrounds[size] = (key, tex, fbo)
        self.background_renders += 1
        return tex, fbo

    def _draw_shadow(self, frame: FrameView, vp_t) -> None:
        """A soft blob under the pan, softer the higher the pan is."""
        ctx = self.ctx
        sh = self.shadow
        sh["view_projection"].value = vp_t
        height = max(0.0, float(frame.pan_origin[1]))
        radius = self.pan_radius if frame.pan_shape is None else frame.pan_shape.rim_radius + frame.pan_shape.thickness
        soft = radius * 0.35 + height * 0.4
        sh["centre"].value = (float(frame.pan_origin[0]), 0.0, float(frame.pan_origin[2]))
        sh["size"].value = radius + soft + 0.01
        sh["pan_radius"].value = radius
        sh["soft"].value = soft
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.shadow_vao.render(moderngl.TRIANGLE_FAN)
        ctx.disable(moderngl.BLEND)

    def _draw_lumps(self, centres, spilled, radius, vp_t, eye) -> int:
        count = min(len(centres), _MAX_INSTANCES)
        inst = np.zeros((count, 8), dtype="f4")
        inst[:, :3] = centres[:count]
        inst[:, 3] = radius
        cin, cout = np.array(self.settings.lump_color), np.array(self.settings.spilled_lump_color)
        inst[:, 4:7] = np.where(spilled[:count, None], cout, cin)
        inst[:, 7] = (np.arange(count) * 0.618034) % 1.0
        self.instance_vbo.write(inst.tobytes())
        s = self.sphere
        s["view_projection"].value = vp_t
        s["eye"].value = eye
        self.sphere_vao.render(moderngl.TRIANGLES, instances=count)
        return count * self.sphere_triangles

    def _draw_ingredients(self, centres, colours, gloss, radius, vp_t, eye) -> int:
        count = min(len(centres), _MAX_INSTANCES)
        inst = np.zeros((count, 8), dtype="f4")
        inst[:, :3] = centres[:count]
        inst[:, 3] = radius
        inst[:, 4:7] = colours[:count]
        inst[:, 7] = gloss[:count]
        self.ingredient_vbo.write(inst.tobytes())
        s = self.ingredient
        s["view_projection"].value = vp_t
        s["eye"].value = eye
        self.ingredient_vao.render(moderngl.TRIANGLES, instances=count)
        return count * self.sphere_triangles

    # How far each kind's bodies stray from its mesh: stretch, lumps [r], the lumps' waves [1/r].
    _IRREGULAR = {"egg": (0.09, 0.16, 1.4), "carrot": (0.05, 0.03, 1.0), "pea": (0.04, 0.03, 1.2),
                  "shrimp": (0.04, 0.0, 1.0), "onion": (0.05, 0.0, 1.0)}

    def _shape_mesh(self, kind: str, count: int):
        """The VAO and triangles of a kind's mesh, with an instance buffer for ``count`` bodies
        (its own: a kind's draw never waits for another's upload)."""
        cached = self._shape_meshes.get(kind)
        if cached is None or cached[4] < count:
            if cached is None:
                vertices, indices = indexed(ingredient_mesh(kind))
                vbo, ibo = self.ctx.buffer(vertices.tobytes()), self.ctx.buffer(indices.tobytes())
                capacity = max(count, 64)
            else:
                vao, _, vbo, ibo, capacity, inst = cached
                vao.release(); inst.release()
                capacity = max(count, 2 * capacity)
            inst = self.ctx.buffer(reserve=68 * capacity, dynamic=True)
            vao = self.ctx.vertex_array(self.shaped, [
                (vbo, "3f 3f 1f 1f", "in_position", "in_normal", "in_along", "in_side"),
                (inst, "3f 3f 3f 4f 4f/i", "in_rot_x", "in_rot_y", "in_rot_z", "in_place", "in_tone")], ibo)
            cached = self._shape_meshes[kind] = (vao, ibo.size // 12, vbo, ibo, capacity, inst)
        return cached[0], cached[1], cached[5]

    def _draw_shaped(self, shapes: dict, radius: float, vp_t, eye) -> int:
        """Each kind's bodies as its mesh, instanced with the poses fitted to their spheres."""
        p = self.shaped
        p["view_projection"].value = vp_t
        p["eye"].value = eye
        p["segments"].value = 6.0
        self.ctx.enable(moderngl.CULL_FACE)
        triangles = 0
        for kind, bodies in shapes.items():
            count = len(bodies.centres)
            inst = np.empty((count, 17), dtype="f4")
            inst[:, 0:9] = bodies.rotations.transpose(0, 2, 1).reshape(count, 9)  # columns
            inst[:, 9:12] = bodies.centres
            inst[:, 12] = radius if bodies.scales is None else bodies.scales
            inst[:, 13:16] = bodies.colours
            inst[:, 16] = bodies.seeds
            vao, tris, buffer = self._shape_mesh(kind, count)
            buffer.write(inst.tobytes())
            stretch, bumps, freq = self._IRREGULAR[kind]
            p["shape"].value = SHAPES[kind]
            p["gloss"].value = INGREDIENT_GLOSS.get(kind, INGREDIENT_GLOSS["default"])
            p["irregular"].value = stretch
            p["bumps"].value = bumps
            p["bump_freq"].value = freq
            vao.render(moderngl.TRIANGLES, instances=count)
            triangles += count * tris
        self.ctx.disable(moderngl.CULL_FACE)
        return triangles

    # --- the model overlay (thesis Figs. 1-2, 13, 14) ----------------------------------
    @staticmethod
    def _draw_points(program, vbo, vao, mode, rows: np.ndarray, most: int, vp_t) -> None:
        """Upload ``rows`` (at most ``most``) and draw them as ``mode`` primitives."""
        if not len(rows):
            return
        data = rows[:most].astype("f4")
        vbo.write(data.tobytes())
        program["view_projection"].value = vp_t
        vao.render(mode, vertices=len(data))

    def _draw_overlay(self, frame: FrameView, camera: OrbitCamera, vp_t, viewport_h: int) -> None:
        focal = viewport_h / (2 * math.tan(math.radians(camera.settings.fov_deg) / 2))
        px_per_m = focal / max(camera.distance, 1e-3)
        particles, lines, sprites = overlay_geometry(frame, self.grid, self.pan_radius,
                                                     self.settings.overlay_bump_scale, px_per_m)
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        # the surface particles first, depth-tested: the pan hides them where it is in front
        self._draw_points(self.sprite, self.sprite_vbo, self.sprite_vao, moderngl.POINTS, particles, _MAX_SPRITES, vp_t)
        ctx.disable(moderngl.DEPTH_TEST)
        self._draw_points(self.line, self.line_vbo, self.line_vao, moderngl.LINES, lines, _MAX_LINE_VERTICES, vp_t)
        self._draw_points(self.sprite, self.sprite_vbo, self.sprite_vao, moderngl.POINTS, sprites, _MAX_SPRITES, vp_t)
        ctx.disable(moderngl.BLEND)
        ctx.enable(moderngl.DEPTH_TEST)
