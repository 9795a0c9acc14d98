"""Supersampled pane images: the atlas drawn at k x k samples per texel, averaged down on the GPU.

A pane image drawn at one sample per texel is point-sampled: an edge or a
fine texture of the surroundings aliases, and the renderer's pixels, which
average the texels they cover, average those point samples (the bench's
flat glass at 256 px scores 31-36 dB against Cycles for that alone). Drawn
at k x k samples and box-filtered, each texel holds its area's mean colour.

The depth kept in alpha (the Exact search's) is the nearest of the texel's
samples, not their mean: a mean across a silhouette would be a depth that
nothing in the scene has.
"""

import gpu
from gpu_extras.batch import batch_for_shader

VERTEX = """
void main()
{
  gl_Position = vec4(pos, 0.0, 1.0);
}
"""

FRAGMENT = """
void main()
{
  int factor = int(samples + 0.5);
  ivec2 first = ivec2(gl_FragCoord.xy) * factor;
  vec3 sum = vec3(0.0);
  float nearest = 3.4e38;
  for (int j = 0; j < factor; j++) {
    for (int i = 0; i < factor; i++) {
      vec4 sample_value = texelFetch(image, first + ivec2(i, j), 0);
      sum += sample_value.rgb;
      nearest = min(nearest, sample_value.a);
    }
  }
  frag_color = vec4(sum / float(factor * factor), nearest);
}
"""

_shader = None
_quad = None


def _downsample_shader():
    global _shader, _quad
    if _shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "pos")
        # A float: bpy 5.3 left an INT push constant at 0 (every texel NaN).
        info.push_constant("FLOAT", "samples")
        info.sampler(0, "FLOAT_2D", "image")
        info.fragment_out(0, "VEC4", "frag_color")
        info.vertex_source(VERTEX)
        info.fragment_source(FRAGMENT)
        _shader = gpu.shader.create_from_info(info)
        _quad = batch_for_shader(_shader, "TRI_STRIP", {"pos": ((-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))})
    return _shader, _quad


def release():
    global _shader, _quad
    _shader = _quad = None


def draw_averaged(texture, factor):
    """Draw texture (factor times the bound framebuffer's size along each axis) into it: rgb the mean, alpha the least.

    The caller binds the target as a flat pass (render.atlas_renderer.flat_pass).
    """
    shader, quad = _downsample_shader()
    shader.bind()
    shader.uniform_float("samples", float(factor))
    shader.uniform_sampler("image", texture)
    quad.draw(shader)
