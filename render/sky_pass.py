"""The world's sky drawn behind everything a pane's camera shows (core.sky's mapping, on the GPU).

One quad per pane view at the far plane, drawn after the scene with the
depth test: only the texels nothing covered are shaded. Each texel looks up
the sky along the direction its pixel's ray takes from the pane's camera
(unprojected through the camera's inverse view-projection, so off-centre and
orthographic panes are right too), at the mip level its angular size
asks for: an HDRI of thousands of texels drawn into a tile of hundreds
shimmered between frames otherwise.
"""

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

# Shared with the Exact pass: the texture's coordinates of a direction, and the colour there.
SKY_LIB = """
vec3 sky_colour(vec3 d, float lod)
{
  vec3 t = mat3(sky_transform) * d + sky_transform[3].xyz;
  float u = 0.5 - atan(t.y, t.x) / 6.28318530718;
  float v = 0.5 + atan(t.z, length(t.xy)) / 3.14159265359;
  vec4 params = vec4(sky_transform[0][3], sky_transform[1][3], sky_transform[2][3], sky_transform[3][3]);
  return textureLod(sky, vec2(u, v), max(lod, 0.0)).rgb * params.x;
}
"""

VERTEX = """
void main()
{
  ndc = corner;
  gl_Position = vec4(corner, 1.0, 1.0);
}
"""

FRAGMENT = """
void main()
{
  vec4 near = inverse_view_projection * vec4(ndc, -1.0, 1.0);
  vec4 far = inverse_view_projection * vec4(ndc, 1.0, 1.0);
  vec3 d = normalize(far.xyz / far.w - near.xyz / near.w);
  /* Texels per radian of the equirectangular image, times this pixel's angle. */
  float texels = sky_transform[2][3] / 6.28318530718;
  float lod = log2(max(length(dFdx(d)), length(dFdy(d))) * texels);
  frag_color = vec4(sky_colour(d, lod), sky_transform[1][3]);
}
"""

_shader = None
_quad = None
_baked = None  # (sky key, GPU texture) of the last baked sky drawn


def sky_shader():
    global _shader
    if _shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "corner")
        interface = gpu.types.GPUStageInterfaceInfo("cgr_sky_interface")
        interface.smooth("VEC2", "ndc")
        info.vertex_out(interface)
        info.push_constant("MAT4", "inverse_view_projection")
        info.push_constant("MAT4", "sky_transform")
        info.sampler(0, "FLOAT_2D", "sky")
        info.fragment_out(0, "VEC4", "frag_color")
        info.vertex_source(VERTEX)
        info.fragment_source(SKY_LIB + FRAGMENT)
        _shader = gpu.shader.create_from_info(info)
    return _shader


def sky_uniform(sky, alpha, width):
    """The (4, 4) sky_transform uniform: the transform's rotation and offset, with (strength, alpha, image
    width, 0) in its last row (one matrix keeps the push constants within 128 bytes)."""
    m = np.array(sky.transform, dtype=np.float64)
    m[3] = (sky.strength, alpha, width, 0.0)
    return [float(v) for v in m.T.ravel()]  # column-major


def _baked_texture(sky):
    """A GPU texture of a baked sky's texels, made once per bake (the last one kept)."""
    global _baked
    if _baked is None or _baked[0] != sky.key:
        height, width = sky.texels.shape[:2]
        data = gpu.types.Buffer("FLOAT", width * height * 4, np.ascontiguousarray(sky.texels).ravel())
        _baked = (sky.key, gpu.types.GPUTexture((width, height), format="RGBA32F", data=data))
    return _baked[1]


def sky_texture(sky):
    """The GPU texture of the sky's image (None where Blender cannot give one)."""
    if sky.texels is not None:
        return _baked_texture(sky)
    image = bpy.data.images.get(sky.image_name)
    if image is None:
        return None
    try:
        return gpu.texture.from_image(image)
    except Exception:
        return None


def draw_sky(sky, texture, view_projection, alpha):
    """Draw the sky behind what the bound framebuffer's depth holds, for one view (depth test on)."""
    global _quad
    shader = sky_shader()
    if _quad is None:
        _quad = batch_for_shader(shader, "TRI_STRIP", {"corner": [(-1, -1), (1, -1), (-1, 1), (1, 1)]})
    inverse = np.linalg.inv(np.array(view_projection, dtype=np.float64))
    gpu.state.depth_mask_set(False)
    shader.bind()
    shader.uniform_float("inverse_view_projection", [float(v) for v in inverse.T.ravel()])
    shader.uniform_float("sky_transform", sky_uniform(sky, alpha, texture.width))
    shader.uniform_sampler("sky", texture)
    _quad.draw(shader)
    gpu.state.depth_mask_set(True)


def release():
    global _shader, _quad, _baked
    _shader = _quad = _baked = None
