"""The Exact search's shader: the GLSL of core.exact.search, one fragment per texel of the glass's image.

render/exact_pass.py draws it; the constants are core.exact's, written into
the source, so the GPU and numpy search the same way.
"""

import gpu

from ..core import exact
from . import sky_pass


# Texels around a ray's lookups that its result reads: the Catmull-Rom colour's 4 x 4 reach 2.5
# texels from the lookup, and one more for the floor of the depth's texelFetch.
REUSE_MARGIN = 3.0
# The alpha a texel whose last result stands is written with (kept_over puts that result back).
KEPT = -1.0

LIB = f"""
#define LINEAR_STEPS {exact.LINEAR_STEPS}
#define SECANT_STEPS {exact.SECANT_STEPS}
#define DEPTH_JUMP {exact.DEPTH_JUMP:.6f}
#define MEETS_DEPTH {exact.MEETS_DEPTH:.6f}
#define SAMPLE_COUNT {len(exact.sample_steps())}
const float SAMPLE_STEPS[SAMPLE_COUNT] = float[]({", ".join(f"{c:.9e}" for c in exact.sample_steps())});
#define MIN_SURFACE_WEIGHT {exact.MIN_SURFACE_WEIGHT:.6f}
#define OUTSIDE_TEXELS {exact.OUTSIDE_TEXELS:.6f}
#define FAR_T {exact.FAR_T:.6e}
#define SKY_DEPTH {exact.SKY_DEPTH:.6e}
#define REUSE_MARGIN {REUSE_MARGIN:.1f}
#define KEPT {KEPT:.1f}
"""

# The pane's data row (core.exact.ROW_TEXELS texels) reaches each quad corner as vertex
# attributes: Blender 5.3 bound the wrong texture to a sampler read in the vertex stage once the
# fragment stage had more than two.
ROW_ATTRIBUTES = ("row_u", "row_v", "row_w", "row_eye", "row_rect", "row_k", "row_size")

VERTEX = """
void main()
{
  world_pos = pos;
  world_nor = nor;
  /* The pane's data, flat across its quad. */
  pane_u = row_u;
  pane_v = row_v;
  pane_w = row_w;
  pane_eye = row_eye;
  pane_rect = row_rect;
  pane_k = row_k;
  pane_size = row_size;
  pane_changed = changed;
  gl_Position = vec4(uv * 2.0 - 1.0, 0.0, 1.0);
}
"""

FRAGMENT = """
vec2 uv_of(vec3 h, vec4 rect)
{
  vec2 uv = abs(h.z) > 1e-30 ? h.xy / h.z : vec2(0.0);
  if (any(isnan(uv)) || any(isinf(uv))) {
    uv = vec2(0.0);
  }
  return clamp(uv, rect.xy, rect.zw);
}

float stored_depth(vec2 uv)
{
  /* uv is clamped into the tile already: its texel lies inside the atlas. */
  return texelFetch(atlas, ivec2(uv * pane_size.xy), 0).a;
}

vec3 colour_at(vec2 uv)
{
  /* Catmull-Rom over 4 x 4 texels: the lookup falls anywhere between texels, and a bilinear one
     would blur the pane image once more before the renderer filters the glass's image. The taps
     stay inside the pane's tile. */
  ivec2 size = textureSize(atlas, 0);
  ivec2 first = ivec2(pane_rect.xy * pane_size.xy), last = ivec2(pane_rect.zw * pane_size.xy);
  /* On a surface, the taps that show the world are left out (core.exact.catmull_rom). */
  bool on_surface = stored_depth(uv) < SKY_DEPTH * 0.5;
  vec2 x = uv * vec2(size) - 0.5;
  ivec2 a = ivec2(floor(x));
  vec2 f = x - vec2(a);
  vec2 w[4] = vec2[4](f * (-0.5 + f * (1.0 - 0.5 * f)), 1.0 + f * f * (-2.5 + 1.5 * f),
                      f * (0.5 + f * (2.0 - 1.5 * f)), f * f * (-0.5 + 0.5 * f));
  vec3 sum = vec3(0.0);
  float weight = 0.0;
  for (int j = 0; j < 4; j++) {
    for (int i = 0; i < 4; i++) {
      vec4 tap = texelFetch(atlas, clamp(a + ivec2(i - 1, j - 1), first, last), 0);
      float k = (on_surface && tap.a >= SKY_DEPTH * 0.5) ? 0.0 : w[i].x * w[j].y;
      sum += tap.rgb * k;
      weight += k;
    }
  }
  return weight > MIN_SURFACE_WEIGHT ? max(sum / weight, vec3(0.0))
                                     : texelFetch(atlas, ivec2(uv * pane_size.xy), 0).rgb;
}

float next_sample(float lo, float tau)
{
  float c = lo / max(tau, 1e-30);
  float s = c / (1.0 + c) + 1.0 / (float(LINEAR_STEPS) + 1.0);
  return tau * s / (1.0 - s);
}

void main()
{
  vec3 cu = pane_u.xyz, cv = pane_v.xyz, cw = pane_w.xyz;
  float tau = pane_eye.w;
  vec4 rect = pane_rect;
  vec3 k = pane_k.xyz;
  vec4 size = pane_size;
  /* The smooth glass's point and normal at this texel; the pane's plane where no triangle lies. */
  ivec2 texel = ivec2(gl_FragCoord.xy);
  vec4 surface = texelFetch(surface_pos, texel, 0);
  vec3 world = surface.a > 0.5 ? surface.xyz : world_pos;
  /* Off the glass, the nearest glass texel's normal where the tile has glass (padded, alpha 1). */
  vec4 normal = texelFetch(surface_nor, texel, 0);
  vec3 n = normalize(normal.a > 0.5 ? normal.xyz : world_nor);
  vec3 i = world - eye.xyz;
  i = length(i) > 0.0 ? normalize(i) : vec3(0.0, 0.0, -1.0);
  vec3 d = i - 2.0 * dot(i, n) * n;
  vec3 h_start = vec3(dot(cu, world), dot(cv, world), dot(cw, world)) + k;
  vec3 h_dir = vec3(dot(cu, d), dot(cv, d), dot(cw, d));
  /* In front of the camera all along, the ray's image runs monotonically from its start to its
     vanishing point, and every lookup (clamped into the tile) lies in their box: where that box,
     with the lookups' reach, misses every texel of the pane image that changed since the last
     search, the last search's result stands (the same inputs give the same texel). */
  if (h_start.z > 0.0 && h_dir.z > 1e-6) {
    vec2 a = uv_of(h_start, rect) * size.xy, b = uv_of(h_dir, rect) * size.xy;
    vec2 lo = min(a, b) - REUSE_MARGIN, hi = max(a, b) + REUSE_MARGIN;
    if (hi.x < pane_changed.x || lo.x > pane_changed.z || hi.y < pane_changed.y || lo.y > pane_changed.w) {
      frag_color = vec4(0.0, 0.0, 0.0, KEPT);
      return;
    }
  }

  float prev_t = 0.0;
  vec2 uv_start = uv_of(h_start, rect);
  float d_start = stored_depth(uv_start);
  float prev_d = d_start;
  /* In front of the farthest of its texel's and the next four's surfaces (core.exact.search). */
  float farthest = d_start;
  const vec2 next_texels[4] = vec2[](vec2(1.0, 0.0), vec2(-1.0, 0.0), vec2(0.0, 1.0), vec2(0.0, -1.0));
  for (int k = 0; k < 4; k++) {
    farthest = max(farthest, stored_depth(clamp(uv_start + next_texels[k] * size.zw, rect.xy, rect.zw)));
  }
  float prev_behind = h_start.z - farthest > 0.0 ? 1.0 : 0.0;
  float smooth_lo = FAR_T, first_lo = FAR_T, smooth_hi = FAR_T, first_hi = FAR_T;
  /* core.exact.sample_steps: the near samples, then the linear ones; each bracket keeps its far end. */
  for (int step = 0; step < SAMPLE_COUNT; step++) {
    float t = tau * SAMPLE_STEPS[step];
    vec3 h = h_start + t * h_dir;
    float d_t = stored_depth(uv_of(h, rect));
    float behind = h.z - d_t > 0.0 ? 1.0 : 0.0;
    bool crossing = behind > prev_behind;
    if (crossing && prev_d < d_t * DEPTH_JUMP && smooth_lo >= FAR_T * 0.5) {
      smooth_lo = prev_t;
      smooth_hi = t;
    }
    if (crossing && first_lo >= FAR_T * 0.5) {
      first_lo = prev_t;
      first_hi = t;
    }
    prev_t = t;
    prev_behind = behind;
    prev_d = d_t;
  }
  bool smooth_found = smooth_lo < FAR_T * 0.5;
  float lo = smooth_found ? smooth_lo : first_lo;
  bool found = lo < FAR_T * 0.5;
  float hi = found ? (smooth_found ? smooth_hi : first_hi) : next_sample(lo, tau);
  vec3 h_lo = h_start + lo * h_dir;
  vec2 uv_hit = uv_of(h_lo, rect);
  float d_lo = stored_depth(uv_hit);
  float g_lo = h_lo.z - d_lo;
  vec3 h_hi = h_start + hi * h_dir;
  float g_hi = h_hi.z - stored_depth(uv_of(h_hi, rect));
  float t_hit = lo;
  for (int step = 0; step < SECANT_STEPS; step++) {
    float denominator = g_lo - g_hi;
    float fraction = clamp(g_lo / (abs(denominator) > 1e-12 ? denominator : -1e-12), 0.0, 1.0);
    float t = lo + (hi - lo) * fraction;
    t_hit = t;
    vec3 h = h_start + t * h_dir;
    uv_hit = uv_of(h, rect);
    float d_t = stored_depth(uv_hit);
    float g = h.z - d_t;
    if (g > 0.0) {
      hi = t;
      g_hi = g;
    }
    else {
      lo = t;
      g_lo = g;
      d_lo = d_t;
    }
  }
  bool hit = found && d_lo < SKY_DEPTH * 0.5;
  bool unseen = false;
  vec3 h_end = hit ? h_start + t_hit * h_dir : h_dir;
  vec2 uv = hit ? uv_hit : uv_of(h_dir, rect);
  if (hit && smooth_lo >= FAR_T * 0.5) {
    /* Only a crossing behind a silhouette: the ray taken to the occluder's depth meets it there
       (shown there) or passes in front of it, unseen by the pane's camera, and the background
       beside the silhouette is shown. */
    float d_occ = h_start.z + hi * h_dir.z - g_hi;
    float t_occ = h_dir.z > 1e-12 ? (d_occ - h_start.z) / h_dir.z : -1.0;
    vec3 h_occ = h_start + max(t_occ, 0.0) * h_dir;
    vec2 uv_occ = uv_of(h_occ, rect);
    float d_at = stored_depth(uv_occ);
    bool meets_occluder = t_occ > 0.0 && d_at < d_occ * MEETS_DEPTH && d_occ < d_at * MEETS_DEPTH;
    h_end = meets_occluder ? h_occ : h_start + lo * h_dir;
    uv = uv_of(h_end, rect);
    unseen = !meets_occluder;
  }
  /* A ray that met nothing, whose vanishing point shows a surface: seen from the pane's camera,
     which stands elsewhere, that surface covers the ray's direction. Taken to that surface's
     depth, the ray meets it there (a solid thing: shown where the ray meets it) or lies beside
     it (a tree's trunk before the sky: the ray sees the world beyond). Either is a guess, which
     the update checks with a cast (unseen): on the street façade at 8 facets the guesses cost
     3 dB (29.7 against 32.8 dB cast); in the closed rooms no ray takes this branch. */
  bool sees_world = false;
  float d_far = stored_depth(uv);
  float t_far = h_dir.z > 1e-12 ? (d_far - h_start.z) / h_dir.z : -1.0;
  if (!hit && d_far < SKY_DEPTH * 0.5 && t_far > 0.0) {
    vec3 h_meet = h_start + t_far * h_dir;
    vec2 uv_meet = uv_of(h_meet, rect);
    float d_meet = stored_depth(uv_meet);
    bool meets = d_meet < d_far * DEPTH_JUMP && d_far < d_meet * DEPTH_JUMP;
    sees_world = !meets;
    unseen = true;
    h_end = meets ? h_meet : h_end;
    uv = meets ? uv_meet : uv;
  }
  vec2 unclamped = abs(h_end.z) > 1e-30 ? h_end.xy / h_end.z : vec2(0.0);
  if (any(isnan(unclamped)) || any(isinf(unclamped))) {
    unclamped = vec2(0.0);
  }
  if (length(unclamped - uv) > OUTSIDE_TEXELS * size.z) {
    /* Beyond the pane's image: the flat mapping. */
    uv = uv_of(h_start, rect);
    sees_world = false;
    unseen = true;
  }
  /* Alpha 0: what the ray meets is in no texel of this pane's image (cast on the CPU). */
  /* The world: the sky along the ray where the world has one (world_colour.a), else its colour. */
  vec3 world_seen = world_colour.a > 0.5 ? sky_colour(d, 0.0) : world_colour.rgb;
  frag_color = vec4(sees_world ? world_seen : colour_at(uv), unseen && surface.a > 0.5 ? 0.0 : 1.0);
}
"""

_shader = None


def search_shader():
    """The search shader, built once per session."""
    global _shader
    if _shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "uv")
        info.vertex_in(1, "VEC3", "pos")
        info.vertex_in(2, "VEC3", "nor")
        for slot, name in enumerate(ROW_ATTRIBUTES, start=3):
            info.vertex_in(slot, "VEC4", name)
        info.vertex_in(3 + len(ROW_ATTRIBUTES), "VEC4", "changed")
        interface = gpu.types.GPUStageInterfaceInfo("cgr_exact_interface")
        interface.smooth("VEC3", "world_pos")
        interface.smooth("VEC3", "world_nor")
        for name in ROW_ATTRIBUTES:
            interface.flat("VEC4", name.replace("row_", "pane_"))
        interface.flat("VEC4", "pane_changed")
        info.vertex_out(interface)
        info.push_constant("VEC4", "eye")
        info.push_constant("VEC4", "world_colour")
        info.push_constant("MAT4", "sky_transform")
        info.sampler(0, "FLOAT_2D", "atlas")
        info.sampler(1, "FLOAT_2D", "surface_pos")
        info.sampler(2, "FLOAT_2D", "surface_nor")
        info.sampler(3, "FLOAT_2D", "sky")
        info.fragment_out(0, "VEC4", "frag_color")
        info.typedef_source(LIB)
        info.vertex_source(VERTEX)
        info.fragment_source(sky_pass.SKY_LIB + FRAGMENT)
        _shader = gpu.shader.create_from_info(info)
    return _shader


def release():
    global _shader
    _shader = None
