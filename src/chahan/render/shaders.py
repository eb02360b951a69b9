"""GLSL 3.30 sources of the scene's programs. Lighting is shared: a warm key light, a cool
fill and a hemisphere ambient (kitchen ceiling above, counter below), no shadow maps (too
dear on llvmpipe); the pan casts a soft blob shadow on the counter instead."""

LIGHTING = """
uniform vec3 light_dir;     // toward the key light, world, unit
uniform vec3 eye;
vec3 hemisphere(vec3 n) {
    return mix(vec3(0.30, 0.25, 0.21), vec3(0.62, 0.64, 0.70), 0.5 + 0.5 * n.y);
}
vec3 shade(vec3 albedo, vec3 n, vec3 p, float shininess, float spec_strength, float ao) {
    vec3 v = normalize(eye - p);
    float wrap = max(0.0, (dot(n, light_dir) + 0.25) / 1.25);
    vec3 fill_dir = normalize(vec3(0.7, 0.35, -0.6));
    float fill = max(0.0, dot(n, fill_dir));
    vec3 h = normalize(light_dir + v);
    float spec = pow(max(dot(n, h), 0.0), shininess) * spec_strength;
    vec3 c = albedo * (vec3(1.05, 0.97, 0.86) * wrap + vec3(0.20, 0.24, 0.32) * fill + 0.55 * hemisphere(n) * ao);
    return c + vec3(1.0, 0.96, 0.9) * spec * mix(0.4, 1.0, ao);
}
float hash21(vec2 p) { p = fract(p * vec2(123.34, 456.21)); p += dot(p, p + 45.32); return fract(p.x * p.y); }
vec2 hash22(vec2 p) { float n = hash21(p); return vec2(n, hash21(p + n + 17.1)); }
float hash31(vec3 p) { p = fract(p * 0.1031); p += dot(p, p.zyx + 31.32); return fract((p.x + p.y) * p.z); }
"""

SKY_VS = """
#version 330
out vec2 ndc;
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2) * 2.0 - 1.0;
    ndc = p;
    gl_Position = vec4(p, 0.9999, 1.0);
}
"""

SKY_FS = """
#version 330
in vec2 ndc;
out vec4 color;
uniform mat4 inv_view_projection;
void main() {
    vec4 far = inv_view_projection * vec4(ndc, 1.0, 1.0);
    vec4 near = inv_view_projection * vec4(ndc, -1.0, 1.0);
    vec3 d = normalize(far.xyz / far.w - near.xyz / near.w);
    float up = d.y;
    // A warm kitchen: tiled wall toward the horizon, a soft bright ceiling above.
    vec3 wall = vec3(0.80, 0.74, 0.66);
    vec3 ceiling = vec3(0.93, 0.92, 0.90);
    vec3 c = mix(wall, ceiling, smoothstep(0.05, 0.8, up));
    float az = atan(d.x, d.z);
    vec2 tile = vec2(az * 12.0, up * 14.0);
    vec2 f = abs(fract(tile) - 0.5);
    float grout = smoothstep(0.47, 0.495, max(f.x, f.y)) * (1.0 - smoothstep(0.1, 0.45, up));
    c = mix(c, c * 0.82, grout);
    c *= 1.0 - 0.25 * smoothstep(0.0, -0.3, up);
    color = vec4(c, 1.0);
}
"""

COUNTER_VS = """
#version 330
in vec3 in_position;
uniform mat4 view_projection;
out vec3 world;
void main() { world = in_position; gl_Position = view_projection * vec4(in_position, 1.0); }
"""

COUNTER_FS = """
#version 330
in vec3 world;
out vec4 color;
uniform sampler2D albedo_map;   // counter_albedo(), COUNTER_EXTENT metres a side
uniform float extent;
""" + LIGHTING + """
void main() {
    vec2 uv = world.xz / extent + 0.5;
    vec3 albedo = texture(albedo_map, uv).rgb;
    float inside = step(0.0, uv.x) * step(uv.x, 1.0) * step(0.0, uv.y) * step(uv.y, 1.0);
    albedo = mix(vec3(0.60, 0.57, 0.52), albedo, inside);
    float flame = step(0.9, albedo.b) * step(albedo.r, 0.4);
    vec3 c = flame > 0.5 ? albedo * 1.6 : shade(albedo, vec3(0.0, 1.0, 0.0), world, 40.0, 0.2, 1.0);
    float fade = smoothstep(0.8, 2.5, length(world.xz));
    color = vec4(mix(c, vec3(0.70, 0.65, 0.58), fade), 1.0);
}
"""

PAN_VS = """
#version 330
in vec3 in_position;
in vec3 in_normal;
in float in_material;
uniform mat4 model;
uniform mat4 view_projection;
out vec3 world;
out vec3 normal;
out vec3 local;
flat out int material;
void main() {
    vec4 w = model * vec4(in_position, 1.0);
    world = w.xyz;
    local = in_position;
    normal = mat3(model) * in_normal;
    material = int(in_material + 0.5);
    gl_Position = view_projection * w;
}
"""

PAN_FS = """
#version 330
in vec3 world;
in vec3 normal;
in vec3 local;
flat in int material;
out vec4 color;
uniform float pan_radius;
uniform float opacity;  // 1, or less for a teacher's ghost pan
""" + LIGHTING + """
void main() {
    vec3 n = normalize(normal);
    if (!gl_FrontFacing) n = -n;
    vec3 v = normalize(eye - world);
    vec3 c;
    if (material == 2) {
        // Wood: rings along the handle.
        float grain = sin(local.z * 260.0 + 6.0 * sin(local.x * 90.0 + local.y * 40.0)) * 0.5 + 0.5;
        vec3 albedo = mix(vec3(0.30, 0.16, 0.07), vec3(0.45, 0.26, 0.12), grain);
        c = shade(albedo, n, world, 24.0, 0.18, 1.0);
    } else {
        // Carbon-steel pan: dark, brushed in circles inside, with a seasoned patina.
        float r = length(local.xz);
        float brushed = 0.5 + 0.5 * sin(r * 2400.0 + 3.0 * sin(r * 700.0));
        vec3 albedo = material == 1 ? vec3(0.16, 0.16, 0.17) : mix(vec3(0.17, 0.17, 0.18), vec3(0.22, 0.21, 0.20), brushed);
        if (material == 3) albedo = vec3(0.55);
        float fres = pow(1.0 - max(dot(n, v), 0.0), 4.0);
        vec3 env = hemisphere(reflect(-v, n)) * 1.2;
        c = shade(albedo, n, world, 70.0, 0.9, 1.0) + env * (0.10 + 0.55 * fres);
    }
    color = vec4(opacity < 1.0 ? mix(c, vec3(0.55, 0.75, 1.0), 0.35) : c, opacity);
}
"""

RICE_VS = """
#version 330
in vec2 in_xz;        // pan frame [m]
in float in_height;   // display height [m]
in vec3 in_normal;    // pan frame
uniform mat4 model;
uniform mat4 view_projection;
uniform float lift;   // [m] above the pan bottom, against z-fighting
out vec3 world;
out vec3 normal;
out vec3 local;
out float height;
void main() {
    local = vec3(in_xz.x, in_height, in_xz.y);
    vec4 w = model * vec4(in_xz.x, in_height + lift, in_xz.y, 1.0);
    world = w.xyz;
    normal = mat3(model) * in_normal;
    height = in_height;
    gl_Position = view_projection * w;
}
"""

# Rice grains: a Voronoi pattern of elongated cells in the pan plane, each cell one grain
# with its own brightness and, now and then, a fleck of egg, scallion or soy-browned rice.
# The cells are baked once into a tileable texture (GRAIN_BAKE_FS, channels as there) that
# the rice shader samples: computed per pixel they are too slow for llvmpipe.
# One bilinear sample, no mipmaps (trilinear costs llvmpipe more): at ~8 texels a grain and ~5
# pixels a grain on screen it is sampled about as finely as the per-pixel cells were.
GRAIN_BAKE_VS = """
#version 330
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2) * 2.0 - 1.0;
    gl_Position = vec4(p, 0.0, 1.0);
}
"""

GRAIN_BAKE_FS = """
#version 330
out vec4 color;
uniform float cells;     // grains a side of the tile (the cell ids wrap: it tiles seamlessly)
uniform float texels;    // texels a grain length
float hash21(vec2 p) { p = fract(p * vec2(123.34, 456.21)); p += dot(p, p + 45.32); return fract(p.x * p.y); }
vec2 hash22(vec2 p) { float n = hash21(p); return vec2(n, hash21(p + n + 17.1)); }
void main() {
    vec2 p = gl_FragCoord.xy / texels;
    vec2 cell = floor(p);
    float best = 9.0, second = 9.0;
    vec2 best_id = vec2(0.0), best_d = vec2(0.0);
    for (int j = -1; j <= 1; j++) for (int i = -1; i <= 1; i++) {
        vec2 id = cell + vec2(i, j);
        vec2 h = hash22(mod(id, cells));
        float ang = h.x * 6.2832;
        vec2 dir = vec2(cos(ang), sin(ang));
        vec2 d = id + 0.2 + 0.6 * h - p;
        vec2 e = vec2(dot(d, dir), dot(d, vec2(-dir.y, dir.x)) * 2.2);  // grains ~2:1
        float dist = dot(e, e);
        if (dist < best) { second = best; best = dist; best_id = mod(id, cells); best_d = -d; }
        else if (dist < second) { second = dist; }
    }
    float edge = sqrt(second) - sqrt(best);         // 0 between grains
    // r: the grain's own random value (its shade, flecks, and how thin the rice may get before
    // it is gone); g: the gap, 0 on the seam between grains, 1 inside one; b, a: the offset from
    // the grain's centre (pan frame, grain lengths) /4 + 0.5, for the dome's normal.
    color = vec4(hash21(best_id + 3.7), smoothstep(0.0, 0.45, edge), clamp(best_d / 4.0 + 0.5, 0.0, 1.0));
}
"""

RICE_FS = """
#version 330
in vec3 world;
in vec3 normal;
in vec3 local;
in float height;
out vec4 color;
uniform float min_height;  // [m] thinner than this is bare pan
uniform float sparse_height;  // [m] thinner than this, loose grains (about a grain's thickness)
uniform float grain_tile;  // [m] side of one tile of the grain texture
uniform float grain_length;  // [m]
uniform sampler2D grain_map;  // GRAIN_BAKE_FS's grains
uniform mat3 pan_rotation;
uniform vec3 tint;
""" + LIGHTING + """
void main() {
    if (height < min_height) discard;
    vec3 n_pan = normalize(normal) * pan_rotation;   // pan frame: the heightfield's slope
    // The grains are laid on the plane the surface faces most (triplanar, one plane a pixel):
    // on the bottom's plane alone a steep face stretched them into streaks (issue 21 point 9),
    // and on no plane sheared by the height (x + 0.7 y, as they once were: a face rising toward
    // -x at 40-60 deg was streaked 3-8 times; tests/render/test_texture_streaks.py).
    // offset: from the grain's centre [grain lengths], in the pan frame.
    vec3 a = abs(n_pan);
    vec4 g;
    vec3 offset;
    float centre_height;
    if (a.y >= a.x && a.y >= a.z) {
        g = texture(grain_map, local.xz / grain_tile);
        vec2 d = g.ba * 4.0 - 2.0;
        offset = vec3(d.x, 0.0, d.y);
        // Rice thinner than a grain is not a sheet but loose grains on the pan: each grain has its
        // own height below which it is gone (the height at its centre decides, so grains go whole),
        // and the seams go first: the edge breaks up grain by grain instead of following the grid.
        centre_height = height + dot(n_pan.xz / max(n_pan.y, 0.25), d) * grain_length;
    } else if (a.x >= a.z) {
        g = texture(grain_map, local.zy / grain_tile + vec2(0.37, 0.61));
        vec2 d = g.ba * 4.0 - 2.0;
        offset = vec3(0.0, d.y, d.x);
        centre_height = height + d.y * grain_length;   // on a steep face the centre is up or down it
    } else {
        g = texture(grain_map, local.xy / grain_tile + vec2(0.71, 0.13));
        vec2 d = g.ba * 4.0 - 2.0;
        offset = vec3(d.x, d.y, 0.0);
        centre_height = height + d.y * grain_length;
    }
    float k = g.r;
    float gap = g.g;
    if (centre_height < mix(min_height, sparse_height, fract(k * 13.7)) + (1.0 - gap) * 0.25 * sparse_height)
        discard;
    vec3 rice = vec3(0.95, 0.84, 0.60) * (0.90 + 0.16 * k);
    if (k > 0.965) rice = vec3(0.98, 0.76, 0.22);      // egg
    else if (k > 0.952) rice = vec3(0.36, 0.56, 0.20); // scallion
    else if (k < 0.035) rice = vec3(0.72, 0.50, 0.28); // soy-browned
    rice *= tint;
    // Each grain a little dome: bend the normal by the offset from the grain's centre.
    vec3 n = normalize(normal);
    vec3 bump = pan_rotation * offset;
    n = normalize(n - 0.55 * bump * (1.0 - gap * 0.4));
    // Thin rice and the foot of a pile get less sky (cheap ambient occlusion by height).
    float ao = mix(0.55, 1.0, smoothstep(min_height, 0.012, height));
    vec3 c = shade(rice * mix(0.70, 1.0, gap), n, world, 28.0, 0.28 * gap, ao);
    float edge_fade = smoothstep(min_height, sparse_height * 1.5, height);
    color = vec4(c * mix(0.75, 1.0, edge_fade), 1.0);
}
"""

# Lump and ingredient spheres as impostors: one camera-facing square per sphere, the sphere
# itself found per pixel by a ray cast (its exact silhouette, normal and depth): two triangles a
# particle spare llvmpipe the vertex work and triangle set-up of an 80-triangle icosphere.
SPHERE_VS = """
#version 330
in vec2 in_corner;      // -1..1
in vec4 in_centre;      // world centre [m], radius [m]
in vec4 in_color;       // rgb, seed (lumps) or gloss (ingredients)
uniform mat4 view_projection;
uniform vec3 eye;
out vec3 world;         // on the square through the centre, facing the eye
flat out vec4 sphere;
flat out vec4 tone;
void main() {
    vec3 c = in_centre.xyz;
    float r = in_centre.w;
    vec3 to_eye = eye - c;
    float d = max(length(to_eye), 1.001 * r);
    vec3 f = to_eye / d;
    vec3 up = abs(f.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 s = normalize(cross(up, f));
    vec3 u = cross(f, s);
    // The silhouette cone meets the plane through the centre in a circle of radius r d / sqrt(d^2 - r^2).
    float half_side = 1.04 * r * d / sqrt(d * d - r * r);
    world = c + (s * in_corner.x + u * in_corner.y) * half_side;
    sphere = in_centre;
    tone = in_color;
    gl_Position = view_projection * vec4(world, 1.0);
}
"""

IMPOSTOR = """
in vec3 world;
flat in vec4 sphere;
flat in vec4 tone;
uniform mat4 view_projection;
// The eye's ray through this pixel against the sphere: the hit point's normal n and the
// silhouette's coverage (alpha, for alpha-to-coverage under MSAA); discard where it misses.
vec3 hit_sphere(out vec3 p, out float alpha) {
    vec3 d = normalize(world - eye);
    vec3 oc = eye - sphere.xyz;
    float b = dot(oc, d);
    float miss2 = dot(oc, oc) - b * b;          // squared distance of the ray from the centre
    float r2 = sphere.w * sphere.w;
    float dist = sqrt(max(miss2, 0.0));
    alpha = clamp((sphere.w - dist) / max(fwidth(dist), 1e-9) + 0.5, 0.0, 1.0);
    if (alpha <= 0.0) discard;
    float t = -b - sqrt(max(r2 - miss2, 0.0));
    p = eye + t * d;
    vec4 clip = view_projection * vec4(p, 1.0);
    gl_FragDepth = 0.5 + 0.5 * clip.z / clip.w;
    return normalize(p - sphere.xyz);
}
"""

SPHERE_FS = """
#version 330
out vec4 color;
""" + LIGHTING + IMPOSTOR + """
void main() {
    vec3 p;
    float alpha;
    vec3 n = hit_sphere(p, alpha);
    // A clump of grains, cheaply: one hash per grain-sized cell on the sphere, darker creases.
    vec3 q = (n + tone.w * 13.0) * 4.0;
    vec3 f = fract(q) - 0.5;
    float k = hash31(floor(q));
    float crease = smoothstep(0.5, 0.38, max(abs(f.x), max(abs(f.y), abs(f.z))));
    vec3 albedo = tone.rgb * (0.85 + 0.25 * k) * mix(0.7, 1.0, crease);
    n = normalize(n - 0.25 * f);
    color = vec4(shade(albedo, n, p, 28.0, 0.25 * crease, 1.0), alpha);
}
"""

# Ingredients without a shape of their own (ingredient_meshes.SHAPES), as their spheres: smooth,
# glossy and in their own colour, so they stand out from the grainy rice; tone.w is the gloss.
INGREDIENT_FS = """
#version 330
out vec4 color;
""" + LIGHTING + IMPOSTOR + """
void main() {
    vec3 p;
    float alpha;
    vec3 n = hit_sphere(p, alpha);
    float gloss = tone.w;
    vec3 v = normalize(eye - p);
    float fres = pow(1.0 - max(dot(n, v), 0.0), 3.0);
    vec3 c = shade(tone.rgb, n, p, mix(20.0, 90.0, gloss), mix(0.25, 1.1, gloss), 1.0);
    c += hemisphere(reflect(-v, n)) * fres * 0.35 * gloss;
    color = vec4(c, alpha);
}
"""

SPRITE_VS = """
#version 330
in vec3 in_position;   // world
in vec4 in_color;
in float in_size;      // [px]
uniform mat4 view_projection;
out vec4 tone;
void main() { tone = in_color; gl_PointSize = in_size; gl_Position = view_projection * vec4(in_position, 1.0); }
"""

SPRITE_FS = """
#version 330
in vec4 tone;
out vec4 color;
void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    float r = dot(d, d);
    if (r > 1.0) discard;
    float rim = smoothstep(0.55, 1.0, r);
    color = vec4(mix(tone.rgb, tone.rgb * 0.35, rim), tone.a);
}
"""

LINE_VS = """
#version 330
in vec3 in_position;   // world
in vec4 in_color;
uniform mat4 view_projection;
out vec4 tone;
void main() { tone = in_color; gl_Position = view_projection * vec4(in_position, 1.0); }
"""

LINE_FS = """
#version 330
in vec4 tone;
out vec4 color;
void main() { color = tone; }
"""

HUD_VS = """
#version 330
in vec2 in_position;   // 0..1 quad
uniform vec4 rect;     // x, y, w, h in NDC
out vec2 uv;
void main() { uv = vec2(in_position.x, 1.0 - in_position.y); gl_Position = vec4(rect.xy + in_position * rect.zw, 0.0, 1.0); }
"""

HUD_FS = """
#version 330
in vec2 uv;
out vec4 color;
uniform sampler2D text;
// The text is drawn 1:1: fetch the texel (no filtering, no level of detail to work out).
void main() { color = texelFetch(text, ivec2(uv * vec2(textureSize(text, 0))), 0); }
"""

SHADOW_VS = """
#version 330
in vec2 in_position;     // -1..1 square
uniform mat4 view_projection;
uniform vec3 centre;     // world, on the counter
uniform float size;      // [m] half side
out vec2 q;
void main() { q = in_position * size; gl_Position = view_projection * vec4(centre + vec3(q.x, 0.0005, q.y), 1.0); }
"""

SHADOW_FS = """
#version 330
in vec2 q;
out vec4 color;
uniform float pan_radius;
uniform float soft;
void main() {
    float a = 0.55 * (1.0 - smoothstep(pan_radius - soft, pan_radius + soft, length(q)));
    color = vec4(0.0, 0.0, 0.0, a);
}
"""

BLIT_VS = """
#version 330
out vec2 uv;
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    uv = p;
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

BLIT_FS = """
#version 330
in vec2 uv;
out vec4 color;
uniform sampler2D image;
uniform ivec2 offset;   // the viewport's corner
void main() { color = texelFetch(image, ivec2(gl_FragCoord.xy) - offset, 0); }
"""

# Grains (the grains model): each grain an ellipsoid of semi-axes a (along its axis) and b.
# Cooked rice is ivory, matt with a soft sheen of starch, and lets light through: the
# terminator is soft (a wide wrap), the side away from the light glows warm instead of going
# grey, and the edges seen edge-on are a little greyer, as a translucent grain's thin rim is.
GRAIN_SHADE = """
vec3 shade_grain(vec3 albedo, vec3 n, vec3 p, float along) {
    vec3 v = normalize(eye - p);
    float ndl = dot(n, light_dir);
    float wrap = max(0.0, (ndl + 0.55) / 1.55);
    float back = max(0.0, -ndl) * 0.5 + 0.5 * (1.0 - abs(ndl));      // light through the grain
    vec3 fill_dir = normalize(vec3(0.7, 0.35, -0.6));
    float fill = max(0.0, dot(n, fill_dir) * 0.8 + 0.2);
    float nv = max(dot(n, v), 0.0);
    vec3 h = normalize(light_dir + v);
    float spec = pow(max(dot(n, h), 0.0), 18.0) * 0.10 + pow(max(dot(n, h), 0.0), 90.0) * 0.10;
    float ends = 1.0 - 0.10 * along * along;                          // the tips a touch darker
    vec3 c = albedo * ends * (vec3(1.00, 0.96, 0.89) * wrap * 1.05 + vec3(0.18, 0.21, 0.28) * fill
                              + 0.40 * hemisphere(n));
    c += albedo * vec3(0.95, 0.78, 0.55) * back * 0.16;
    c = mix(c, c * vec3(0.80, 0.82, 0.86), pow(1.0 - nv, 3.0) * 0.6);  // thin, translucent edge
    return c + vec3(1.0, 0.97, 0.92) * spec;
}
"""

# Ray-cast impostors: one quad a grain, the eye's ray intersected with the ellipsoid per pixel
# (its exact silhouette and normal). The shader writes no depth: llvmpipe then tests depth
# before shading, and drawn nearest first the grains under the top ones cost no shading (writing
# gl_FragDepth doubled the pass; llvmpipe ignores conservative depth). The quad lies instead in
# the plane that touches the grain's side facing the eye (parallel to its axis), spanning the
# grain's shadow cast onto it along the view: so its depth is never behind the grain's surface,
# is at most a grain width in front of it, and follows the grain's tilt (a grain tucked under
# another is behind it at their crossing). A grain seen nearly end-on gets a quad square to the
# view at its nearest point.
GRAIN_IMPOSTOR_VS = """
#version 330
in vec3 in_centre;      // world [m]
in vec3 in_axis;        // world, unit
in vec3 in_color;
uniform mat4 view_projection;
uniform vec3 eye;
uniform vec2 semi;      // a, b [m]
out vec3 world;         // on the quad
flat out vec3 centre;
flat out vec3 axis;
flat out vec3 tone;
void main() {
    vec3 c = in_centre;
    vec3 ax = in_axis;
    vec3 to_eye = eye - c;
    float d = length(to_eye);
    vec3 f = to_eye / d;
    float fa = dot(f, ax);
    vec3 g = f - fa * ax;              // toward the eye, square to the axis
    float lg = length(g);
    vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1)) * 2.0 - 1.0;
    float a = semi.x, b = semi.y;
    float grow = 1.01 * d / max(d - 2.0 * a, 1e-4);   // perspective: nearer parts look bigger
    if (lg > 0.25) {
        g /= lg;
        vec3 across = cross(ax, g);
        float k = fa / lg;             // a point dz behind the plane shows k dz further along the axis
        float half_along = sqrt(a * a + b * b * k * k);
        world = c + g * b + ax * (b * k + corner.x * half_along * grow) + across * (corner.y * b * grow);
    } else {
        vec3 e1 = normalize(abs(f.y) < 0.99 ? cross(vec3(0.0, 1.0, 0.0), f) : cross(vec3(1.0, 0.0, 0.0), f));
        vec3 e2 = cross(f, e1);
        float front = sqrt(a * a * fa * fa + b * b * lg * lg);
        float h = sqrt(a * a * lg * lg + b * b * fa * fa);   // at most a: the square holds the grain
        world = c + f * front + (e1 * corner.x + e2 * corner.y) * max(h, b) * grow;
    }
    centre = c;
    axis = ax;
    tone = in_color;
    gl_Position = view_projection * vec4(world, 1.0);
}
"""

GRAIN_IMPOSTOR_FS = """
#version 330
in vec3 world;
flat in vec3 centre;
flat in vec3 axis;
flat in vec3 tone;
out vec4 color;
uniform vec2 semi;
uniform vec2 inv_semi2;  // 1/a^2, 1/b^2
uniform bool smooth_edges;  // MSAA: the silhouette's coverage as alpha (alpha-to-coverage)
""" + LIGHTING + GRAIN_SHADE + """
// The ellipsoid's quadratic form: q(p, p) = 1 on its surface (p from its centre).
float q(vec3 v, vec3 w) { return dot(v, axis) * dot(w, axis) * (inv_semi2.x - inv_semi2.y) + dot(v, w) * inv_semi2.y; }
void main() {
    vec3 d = normalize(world - eye);
    vec3 o = world - centre;           // the ray from the quad's point: small numbers, float-safe
    float A = q(d, d), B = q(o, d), C = q(o, o);
    float m = C - B * B / A;           // the least q along the ray: < 1 where it hits
    float alpha = 1.0;
    if (smooth_edges) {       // without MSAA the derivatives cost ~10 % of the pass for nothing
        float edge = sqrt(max(m, 0.0));
        alpha = clamp((1.0 - edge) / max(fwidth(edge), 1e-6) + 0.5, 0.0, 1.0);
    }
    if (m >= 1.0 || alpha <= 0.0) discard;
    float t = (-B - sqrt(max(B * B - A * (C - 1.0), 0.0))) / A;
    vec3 p = o + t * d;
    vec3 n = normalize(dot(p, axis) * axis * (inv_semi2.x - inv_semi2.y) + p * inv_semi2.y);
    color = vec4(shade_grain(tone, n, centre + p, dot(p, axis) / semi.x), alpha);
}
"""

# The alternative: a low-poly ellipsoid instanced (meshes.grain_mesh), shaded with the exact
# ellipsoid's normal; no depth written by the shader, so llvmpipe's early depth test works.
GRAIN_MESH_VS = """
#version 330
uniform vec3 unit[MESH_VERTICES];   // meshes.grain_mesh's vertices: a unit sphere, x along the grain
uniform int mesh_vertices;
in vec3 in_centre;
in vec3 in_axis;
in vec3 in_color;
uniform mat4 view_projection;
uniform vec2 semi;
out vec3 world;
out vec3 normal;
out float along;
flat out vec3 tone;
void main() {
    vec3 ax = in_axis;
    vec3 s1 = normalize(cross(ax, abs(ax.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 s2 = cross(ax, s1);
    vec3 v = unit[gl_VertexID % mesh_vertices];
    world = in_centre + ax * (v.x * semi.x) + (s1 * v.y + s2 * v.z) * semi.y;
    normal = ax * (v.x / semi.x) + (s1 * v.y + s2 * v.z) / semi.y;
    along = v.x;
    tone = in_color;
    gl_Position = view_projection * vec4(world, 1.0);
}
"""

GRAIN_MESH_FS = """
#version 330
in vec3 world;
in vec3 normal;
in float along;
flat in vec3 tone;
out vec4 color;
""" + LIGHTING + GRAIN_SHADE + """
void main() { color = vec4(shade_grain(tone, normalize(normal), world, along), 1.0); }
"""

# Ingredients in their shape (ingredient_meshes): the kind's mesh in its body frame (units of
# r), posed by the rotation and centre fitted to the body's spheres. Each body strays a little
# from the mesh by its seed (a stretch per axis, a few low lumps), so no two dice are alike.
INGREDIENT_MESH_VS = """
#version 330
in vec3 in_position;    // body frame, units of r
in vec3 in_normal;
in float in_along;
in float in_side;
in vec3 in_rot_x;       // body -> world rotation, by columns
in vec3 in_rot_y;
in vec3 in_rot_z;
in vec4 in_place;       // world centre [m], r [m]
in vec4 in_tone;        // rgb, seed
uniform mat4 view_projection;
uniform float irregular;   // the largest stretch of an axis (fraction)
uniform float bumps;       // the lumps' height, units of r
uniform float bump_freq;   // their waves' number, per r
out vec3 world;
out vec3 normal;
out vec3 local;
out float along;
out float side;
flat out vec4 tone;
void main() {
    float seed = in_tone.w;
    vec3 h = fract(sin(vec3(seed * 91.7 + 0.3, seed * 47.3 + 1.7, seed * 23.1 + 3.1)) * 43758.5453) - 0.5;
    vec3 stretch = 1.0 + 2.0 * irregular * h;
    vec3 p = in_position * stretch;
    vec3 n = normalize(in_normal / stretch);
    vec3 k1 = vec3(0.83, 0.45, -0.58) * bump_freq, k2 = vec3(-0.38, 0.77, 0.51) * bump_freq;
    vec3 k3 = vec3(0.55, -0.62, 0.7) * bump_freq;
    vec3 ph = 6.2832 * fract(h * 7.13 + 0.5);
    float w1 = dot(p, k1) + ph.x, w2 = dot(p, k2) + ph.y, w3 = dot(p, k3) + ph.z;
    float d = (sin(w1) + sin(w2) + sin(w3)) / 3.0;
    vec3 g = (k1 * cos(w1) + k2 * cos(w2) + k3 * cos(w3)) / 3.0;
    p += bumps * d * n;
    n = normalize(n - bumps * (g - dot(g, n) * n));
    mat3 rot = mat3(in_rot_x, in_rot_y, in_rot_z);
    world = in_place.xyz + rot * (p * in_place.w);
    normal = rot * n;
    local = p;
    along = in_along;
    side = in_side;
    tone = in_tone;
    gl_Position = view_projection * vec4(world, 1.0);
}
"""

# What each kind looks like: diced scrambled egg (yolk yellow, paler where the white is, a
# little browned), carrot (a lighter core), a pea (smooth, glossy), a peeled cooked shrimp
# (orange-pink back, white belly, whiter bands between its shell segments, a red tail).
INGREDIENT_MESH_FS = """
#version 330
in vec3 world;
in vec3 normal;
in vec3 local;
in float along;
in float side;
flat in vec4 tone;
out vec4 color;
uniform int shape;        // ingredient_meshes.SHAPES
uniform float gloss;      // 0 matt .. 1 wet
uniform float segments;   // a shrimp's shell segments
""" + LIGHTING + """
float noise3(vec3 p) {
    vec3 i = floor(p), f = fract(p);
    f = f * f * (3.0 - 2.0 * f);
    return mix(mix(mix(hash31(i), hash31(i + vec3(1, 0, 0)), f.x),
                   mix(hash31(i + vec3(0, 1, 0)), hash31(i + vec3(1, 1, 0)), f.x), f.y),
               mix(mix(hash31(i + vec3(0, 0, 1)), hash31(i + vec3(1, 0, 1)), f.x),
                   mix(hash31(i + vec3(0, 1, 1)), hash31(i + vec3(1, 1, 1)), f.x), f.y), f.z);
}
void main() {
    vec3 n = normalize(normal);
    vec3 v = normalize(eye - world);
    if (dot(n, v) < 0.0) n = -n;
    vec3 q = local + tone.w * 37.0;
    vec3 albedo = tone.rgb;
    float sheen = gloss;
    if (shape == 0) {
        // yolk and white stirred together: soft paler clouds, a few browned spots, fine curds
        float m = noise3(q * 0.9);
        float curd = noise3(q * 4.5);
        albedo = mix(tone.rgb, vec3(0.99, 0.93, 0.74), 0.75 * smoothstep(0.52, 0.8, m + 0.15 * curd));
        albedo = mix(albedo, vec3(0.80, 0.55, 0.25), 0.45 * smoothstep(0.16, 0.04, m));
        albedo *= 0.88 + 0.16 * curd;
        n = normalize(n + 0.25 * (vec3(curd, m, 1.0 - curd) - 0.5));
        sheen *= 0.5 + 0.7 * curd;
    } else if (shape == 1) {
        float rr = length(local.xz - vec2(1.6, 1.6) * (fract(tone.w * 3.7) - 0.5) * 2.0);
        albedo = mix(tone.rgb, vec3(1.0, 0.62, 0.26), 0.3 * smoothstep(1.8, 0.7, rr));
        albedo *= 0.95 + 0.05 * noise3(q * 3.0) + 0.025 * sin(rr * 6.0 + noise3(q * 1.5) * 3.0);
    } else if (shape == 2) {
        albedo *= 0.9 + 0.16 * noise3(q * 1.5);
    } else if (shape == 3) {
        vec3 belly = vec3(0.99, 0.88, 0.80);
        vec3 back = tone.rgb * vec3(1.0, 0.92, 0.9);
        albedo = mix(belly, back, smoothstep(-0.7, 0.6, side));
        float phase = along;
        float band = smoothstep(0.16, 0.04, abs(phase - floor(phase + 0.5)));
        band *= step(0.6, phase) * step(phase, segments - 0.4);
        albedo = mix(albedo, vec3(1.0, 0.93, 0.88), 0.6 * band);
        albedo = mix(albedo, vec3(0.86, 0.26, 0.16), smoothstep(segments + 0.05, segments + 0.6, phase));
        albedo = mix(albedo, albedo * 0.78, smoothstep(0.93, 0.99, side) * step(0.3, phase));  // the groove
    } else if (shape == 4) {
        // a spring onion ring: green skin outside, paler layers inside and on the cut ends
        albedo = mix(vec3(0.86, 0.92, 0.66), tone.rgb, smoothstep(-0.2, 0.6, side));
        albedo *= 0.92 + 0.12 * noise3(q * 2.0);
    }
    float fres = pow(1.0 - max(dot(n, v), 0.0), 3.0);
    vec3 c = shade(albedo, n, world, mix(20.0, 90.0, sheen), mix(0.25, 1.1, sheen), 1.0);
    c += hemisphere(reflect(-v, n)) * fres * 0.35 * sheen;
    color = vec4(c, 1.0);
}
"""
