"""The project's own shader for drawing the surroundings into reflections."""

import gpu

from ..core import cutout

# The lights drawn at most (render/scene_batches.py keeps the strongest): each costs every fragment a loop step.
MAX_LIGHTS = 16
# light_color.w: a spot's edge softness (Cycles' spot_smooth); light_spot: the way a spot points and the
# cosine of its half angle, or the way an area light faces and AREA_W (NOT_A_SPOT: neither).
SCENE_STRUCT = f"""
struct SceneParams {{
  mat4 view_projection;
  vec4 clip_plane;
  vec4 ambient;
  vec4 light_position[{MAX_LIGHTS}];
  vec4 light_color[{MAX_LIGHTS}];
  vec4 light_spot[{MAX_LIGHTS}];
  vec4 counts;
  mat4 sky_transform;
  vec4 eye;
  vec4 world_light[9];
}};
"""
NOT_A_SPOT = (0.0, 0.0, -1.0, -2.0)
AREA_W = -3.0  # light_spot.w of an area light, its xyz the way it faces
# Floats in one SceneParams block (std140: everything is vec4-aligned).
SCENE_FLOATS = 16 + 4 + 4 + 3 * 4 * MAX_LIGHTS + 4 + 16 + 4 + 9 * 4
# Where the sky's transform (render/sky_pass.py: sky_uniform), the pane camera's eye and the world's light
# (core.sky.irradiance_coefficients, one per vec4) start in the block.
SCENE_SKY = SCENE_FLOATS - 56
SCENE_EYE = SCENE_FLOATS - 40
SCENE_WORLD_LIGHT = SCENE_FLOATS - 36

# The image's Mapping node (render/surface_looks.py), per vertex as it is affine: uv_transform.xy scales,
# emission.w turns about the origin after, uv_transform.zw moves, as Blender's Point mapping does.
MAPPED_UV = """
vec2 mapped_uv(vec2 uv)
{
  vec2 p = uv * uv_transform.xy;
  float c = cos(emission.w), s = sin(emission.w);
  return vec2(c * p.x - s * p.y, s * p.x + c * p.y) + uv_transform.zw;
}
"""

# The model matrix is affine: its last row carries the surface's metallic and roughness instead
# (render/atlas_renderer.py: look_model), put back to (0, 0, 0, 1) for the transform.
AFFINE_MODEL = """
mat4 affine_model()
{
  mat4 m = model;
  m[0][3] = 0.0;
  m[1][3] = 0.0;
  m[2][3] = 0.0;
  m[3][3] = 1.0;
  return m;
}
"""

VERTEX = MAPPED_UV + AFFINE_MODEL + """
void main()
{
  mat4 affine = affine_model();
  vec4 world = affine * vec4(pos, 1.0);
  world_pos = world.xyz;
  world_nor = transpose(inverse(mat3(affine))) * nor;
  tex_uv = mapped_uv(uv);
  gl_Position = scene.view_projection * world;
}
"""

FRAGMENT = """
/* The world's light on a diffuse surface facing n: core.sky.irradiance_coefficients at n (a uniform
   world's colour in the first alone), never below nothing (a bright sun's coefficients ring). */
vec3 world_light(vec3 n)
{
  vec4 sh = vec4(0.282095, 0.488603, 1.092548, 0.315392);
  vec3 e = scene.world_light[0].rgb * sh.x;
  e += (scene.world_light[1].rgb * n.y + scene.world_light[2].rgb * n.z + scene.world_light[3].rgb * n.x) * sh.y;
  e += (scene.world_light[4].rgb * (n.x * n.y) + scene.world_light[5].rgb * (n.y * n.z) +
        scene.world_light[7].rgb * (n.x * n.z)) * sh.z;
  e += scene.world_light[6].rgb * ((3.0 * n.z * n.z - 1.0) * sh.w);
  e += scene.world_light[8].rgb * ((n.x * n.x - n.y * n.y) * 0.546274);
  return max(e, vec3(0.0));
}

/* What the world shows along r: the sky (scene.sky_transform as render/sky_pass.py's sky_transform: its
   last row (strength, 0, image width, 0), strength 0 where the world is one colour). A rough
   surface reads a coarser level of the sky, about its lobe's width (alpha = roughness squared), and
   towards the sky's light on the hemisphere about r as the lobe spreads over it. */
vec3 reflected_world(vec3 r, float roughness)
{
  float strength = scene.sky_transform[0][3];
  if (strength <= 0.0) {
    return world_light(r);
  }
  vec3 t = mat3(scene.sky_transform) * r + scene.sky_transform[3].xyz;
  float u = 0.5 - atan(t.y, t.x) / 6.28318530718;
  float v = 0.5 + atan(t.z, length(t.xy)) / 3.14159265359;
  float alpha = roughness * roughness;
  float lod = log2(max(alpha * scene.sky_transform[2][3] / 3.14159265359, 1.0));
  vec3 sharp = textureLod(sky, vec2(u, v), lod).rgb * strength;
  return mix(sharp, world_light(r), smoothstep(0.5, 1.0, roughness));
}

vec3 view_direction()
{
#ifdef HIT_RAYS
  return normalize(hit_ray);
#else
  return normalize(world_pos - scene.eye.xyz);
#endif
}

vec3 srgb_encoded(vec3 c)
{
  c = max(c, vec3(0.0));
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

vec3 srgb_decoded(vec3 c)
{
  return mix(c / 12.92, pow((max(c, vec3(0.0)) + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}

/* Bilinear at full resolution, repeating, by hand. encoded: between the texels' sRGB-encoded values,
   decoded after, as Cycles reads 8-bit sRGB images (it keeps them encoded and decodes each lookup). */
vec4 bilinear_texel(vec2 uv, bool encoded)
{
  ivec2 size = textureSize(image, 0);
  vec2 x = uv * vec2(size) - 0.5;
  ivec2 a = ivec2(floor(x));
  vec2 f = x - vec2(a);
  ivec2 a0 = ((a % size) + size) % size, a1 = ((a + 1) % size + size) % size;
  vec4 t00 = texelFetch(image, a0, 0), t10 = texelFetch(image, ivec2(a1.x, a0.y), 0);
  vec4 t01 = texelFetch(image, ivec2(a0.x, a1.y), 0), t11 = texelFetch(image, a1, 0);
  if (encoded) {
    t00.rgb = srgb_encoded(t00.rgb);
    t10.rgb = srgb_encoded(t10.rgb);
    t01.rgb = srgb_encoded(t01.rgb);
    t11.rgb = srgb_encoded(t11.rgb);
  }
  vec4 t = mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
  return encoded ? vec4(srgb_decoded(t.rgb), t.a) : t;
}

#ifdef CYCLES_FILTERING
#define FOOTPRINT_TAPS 4
/* What a Cycles render shows of an 8-bit sRGB image over this fragment. Cycles looks up between the
   encoded values (bilinear_texel) and its samples average what they find over the pixel: where the
   fragment covers more than half a texel, taps spread over its footprint average such lookups, half
   a texel apart (between two texels the encoded lookup is darker than either: taps on the texels'
   centres alone miss it), up to FOOTPRINT_TAPS along each axis. Where even they would lie more than
   two texels apart (a far texture, or one seen edge-on), the GPU's filtering over the footprint (its
   mipmaps, which average decoded values) serves instead, so that a fine pattern does not alias; taps
   of it cost twice the time on llvmpipe and scored no higher. On the bench's street façade at 64
   facets this scored 40.4 dB, the GPU's filtering alone 38.2 and one lookup at the centre 37.0. */
vec4 cycles_texel(vec2 uv)
{
  vec2 ddx = dFdx(uv), ddy = dFdy(uv);
  vec2 size = vec2(textureSize(image, 0));
  vec2 footprint = vec2(length(ddx * size), length(ddy * size));
  vec2 taps = clamp(ceil(2.0 * footprint), vec2(1.0), vec2(float(FOOTPRINT_TAPS)));
  if (any(greaterThan(footprint, 2.0 * taps))) {
    return textureGrad(image, uv, ddx, ddy);
  }
  vec2 tap_x = ddx / taps.x, tap_y = ddy / taps.y;
  vec4 sum = vec4(0.0);
  for (int j = 0; j < int(taps.y); j++) {
    for (int i = 0; i < int(taps.x); i++) {
      vec2 p = uv + tap_x * (float(i) + 0.5 - 0.5 * taps.x) + tap_y * (float(j) + 0.5 - 0.5 * taps.y);
      sum += bilinear_texel(p, true);
    }
  }
  return sum / (taps.x * taps.y);
}
#endif

void main()
{
  /* Everything on the far side of the facet plane is behind the glass. */
  if (dot(vec4(world_pos, 1.0), scene.clip_plane) < 0.0) {
    discard;
  }
  vec4 base = base_color;
  if (flags.x > 0.5) {
    /* flags.w: the image is filtered as Cycles filters it (see bilinear_texel), for a Cycles render. */
#ifdef FULL_RESOLUTION
    /* A hit has no footprint: bilinear at full resolution (llvmpipe's sampler blurred lookups near
       texel centres even with textureLod). */
    vec4 texel = bilinear_texel(tex_uv, flags.w > 0.5);
#elif defined(CYCLES_FILTERING)
    vec4 texel = flags.w > 0.5 ? cycles_texel(tex_uv) : texture(image, tex_uv);
#else
    vec4 texel = texture(image, tex_uv);
#endif
    /* flags.x 2: the image's alpha cuts the surface out (a cut-out tree or person), clipped as
       core.cutout clips Exact's cast rays (CUT_BELOW). */
    if (flags.x > 1.5 && texel.a < CUT_BELOW) {
      discard;
    }
    base *= texel;
  }
  vec3 color = emission.rgb;
  if (flags.y > 0.5) {
    color += base.rgb;
  }
  else {
    vec3 n = normalize(world_nor);
    /* The side seen: thin walls and leaves are two-sided, as in a renderer, and the world lights the
       side its light falls on. */
    vec3 d = view_direction();
    vec3 facing = dot(n, d) > 0.0 ? -n : n;
    vec3 irradiance = world_light(facing);
    for (int i = 0; i < int(scene.counts.x); i++) {
      vec4 light = scene.light_position[i];
      vec3 l;
      float falloff = 1.0;
      if (light.w > 0.5) {
        vec3 d = light.xyz - world_pos;
        float r2 = max(dot(d, d), 1e-8);
        l = d * inversesqrt(r2);
        falloff = 1.0 / r2;
        vec4 spot = scene.light_spot[i];
        if (spot.w > -1.5) {
          /* Cycles' spot: smoothstep((cos angle - cos half angle) * smooth), the power that of a point. */
          float t = clamp((dot(-l, spot.xyz) - spot.w) * scene.light_color[i].w, 0.0, 1.0);
          falloff *= t * t * (3.0 - 2.0 * t);
        }
        else if (spot.w < -2.5) {
          /* An area light: one side only, brightest along its axis (a Lambertian emitter). */
          falloff *= max(dot(-l, spot.xyz), 0.0);
        }
      }
      else {
        l = normalize(light.xyz);
      }
      /* On the side seen only (a plane lit from behind is dark in front, as in a renderer). */
      irradiance += scene.light_color[i].rgb * falloff * max(dot(facing, l), 0.0);
    }
    color += base.rgb * irradiance;
    /* A metal (model's last row: metallic, roughness) shows the world in its mirror direction, times its
       colour, instead of diffuse light: the sky a metal cladding reflects. Other objects, and the lights'
       highlights, are not reflected in it (no second bounce). */
#ifdef METALS
    float metallic = model[0][3];
    if (metallic > 0.0) {
      color = mix(color, emission.rgb + base.rgb * reflected_world(reflect(d, facing), model[1][3]), metallic);
    }
#endif
  }
  /* flags.z: the alpha holds the view depth instead (the Exact search's depth): 1 / w is the clip w. */
  frag_color = vec4(color, flags.z > 0.5 ? 1.0 / gl_FragCoord.w : base.a);
}
"""

_shaders = {}


def mesh_shader_info(interface_name, vertex_source, fragment_source, extra_inputs=(), extra_outputs=()):
    """Create-info of a shader over (pos, nor, uv) batches passing world_pos, world_nor and tex_uv on.

    extra_inputs: more (type, name) vertex inputs; extra_outputs: more (type, name) smooth vertex outputs.
    The caller adds its uniforms, then compiles it with gpu.shader.create_from_info.
    """
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "nor")
    info.vertex_in(2, "VEC2", "uv")
    for slot, (kind, name) in enumerate(extra_inputs, start=3):
        info.vertex_in(slot, kind, name)
    interface = gpu.types.GPUStageInterfaceInfo(interface_name)
    interface.smooth("VEC3", "world_pos")
    interface.smooth("VEC3", "world_nor")
    interface.smooth("VEC2", "tex_uv")
    for kind, name in extra_outputs:
        interface.smooth(kind, name)
    info.vertex_out(interface)
    info.fragment_out(0, "VEC4", "frag_color")
    info.vertex_source(vertex_source)
    info.fragment_source(fragment_source)
    return info


# Each hit drawn at its own pixel (pixel: clip-space corners about it), shaded as the surface at
# its world position, normal and texture coordinate: the colour a camera would draw there.
POINT_VERTEX = MAPPED_UV + """
void main()
{
  world_pos = pos;
  world_nor = nor;
  hit_ray = ray;
  tex_uv = mapped_uv(uv);
  gl_Position = vec4(pixel, 0.0, 1.0);
}
"""

_point_shader = None


def _surface_info(name, vertex_source, extra_inputs=(), extra_outputs=()):
    info = mesh_shader_info(name, vertex_source, FRAGMENT, extra_inputs, extra_outputs)
    info.define("CUT_BELOW", repr(float(cutout.CUT_BELOW)))
    info.typedef_source(SCENE_STRUCT)
    info.uniform_buf(0, "SceneParams", "scene")
    info.push_constant("MAT4", "model")
    info.push_constant("VEC4", "base_color")
    info.push_constant("VEC4", "emission")
    info.push_constant("VEC4", "flags")
    # With the above, the 128 bytes of push constants every GPU backend has.
    info.push_constant("VEC4", "uv_transform")
    info.sampler(0, "FLOAT_2D", "image")
    info.sampler(1, "FLOAT_2D", "sky")
    return info


def surface_shader(cycles_filtering=False, metals=False):
    """The lit/unlit, textured/plain surface shader, built once per session for each variant.

    cycles_filtering: 8-bit sRGB images filtered as a Cycles render filters them (flags.w says which); its
    own variant, as llvmpipe pays for a branch's code even where no fragment takes it: the falling apple's
    pane drawing (R = 80 cm, 16 panes) took 44 ms with the Cycles filtering in the one shader, 30 ms with the
    single lookup between encoded values it had before, and 19-25 ms with neither. metals: it draws metals
    as metals (the sky in their mirror direction), for views that show one; the paper room's four panes
    took 3.8 ms white without it and 6-7 with it in the one shader (tools/pane_texture_cost.py).
    """
    shader = _shaders.get((cycles_filtering, metals))
    if shader is None:
        info = _surface_info("cgr_surface_interface", VERTEX)
        if cycles_filtering:
            info.define("CYCLES_FILTERING")
        if metals:
            info.define("METALS")
        shader = _shaders[(cycles_filtering, metals)] = gpu.shader.create_from_info(info)
    return shader


def surface_shader_built():
    """Whether both filtering variants of the surface shader are built in this session."""
    return all((cycles_filtering, False) in _shaders for cycles_filtering in (False, True))


def point_shader():
    """The surface shader's fragment over hits placed at given pixels (render/hit_colours.py), built once."""
    global _point_shader
    if _point_shader is None:
        info = _surface_info("cgr_point_interface", POINT_VERTEX, (("VEC2", "pixel"), ("VEC3", "ray")),
                             (("VEC3", "hit_ray"),))
        info.define("FULL_RESOLUTION")
        info.define("HIT_RAYS")  # a hit's view direction is its ray's, not from a pane camera's eye
        info.define("METALS")  # hits are few: one variant serves them all
        _point_shader = gpu.shader.create_from_info(info)
    return _point_shader


def release():
    global _point_shader
    _shaders.clear()
    _point_shader = None
