"""The Exact search's surface image: the smooth glass's point and normal at every texel of its image.

The glass's triangles are drawn at their texture coordinates, writing each
texel's world position, then its smooth normal: what render/exact_pass.py's
search starts from at that texel. It is kept while the glass and its tiles
stay as they are.
"""

from typing import NamedTuple

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from .. import compat
from .atlas_renderer import flat_pass

SURFACE_VERTEX = """
void main()
{
  value = which > 0.5 ? nor : pos;
  /* Drawn at its texture coordinate: the texel the material will read for this point. */
  gl_Position = vec4(uv * 2.0 - 1.0, 0.0, 1.0);
}
"""

SURFACE_FRAGMENT = """
void main()
{
  frag_color = vec4(value, 1.0);
}
"""

_shader = None


def surface_shader():
    """The shader that writes the glass's position or normal at its texture coordinates."""
    global _shader
    if _shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "uv")
        info.vertex_in(1, "VEC3", "pos")
        info.vertex_in(2, "VEC3", "nor")
        interface = gpu.types.GPUStageInterfaceInfo("cgr_exact_surface_interface")
        interface.smooth("VEC3", "value")
        info.vertex_out(interface)
        info.push_constant("FLOAT", "which")
        info.fragment_out(0, "VEC4", "frag_color")
        info.vertex_source(SURFACE_VERTEX)
        info.fragment_source(SURFACE_FRAGMENT)
        _shader = gpu.shader.create_from_info(info)
    return _shader

def release():
    global _shader
    _shader = None


def texture_of(pixels):
    """A float RGBA texture of (H, W, 4) pixels."""
    height, width = pixels.shape[:2]
    data = gpu.types.Buffer("FLOAT", width * height * 4, np.ascontiguousarray(pixels, dtype=np.float32).ravel())
    return gpu.types.GPUTexture((width, height), format="RGBA32F", data=data)


class Surface(NamedTuple):
    """The glass at every texel its triangles cover (alpha 1 there, else 0), as textures and as (H, W, 4) arrays."""

    position: object  # GPUTexture
    normal: object
    points: np.ndarray
    normals: np.ndarray


def surface_image(width, height, triangles, pool):
    """The glass's Surface: position and normal at every texel.

    triangles: (uv, pos, nor, indices) of the glass, uv its texture coordinates.
    """
    shader = surface_shader()
    uv, pos, nor, indices = triangles
    batch = (batch_for_shader(shader, "TRIS", {"uv": uv, "pos": pos, "nor": nor}, indices=indices)
             if len(indices) else None)
    offscreen = pool.acquire(width, height)
    out = []
    for which in (0.0, 1.0):
        with flat_pass(offscreen, (0.0, 0.0, 0.0, 0.0)):
            if batch is not None:
                shader.bind()
                shader.uniform_float("which", which)
                batch.draw(shader)
        # Read back and kept as a texture of its own: the pooled offscreen is drawn into next.
        out.append(offscreen.texture_color.read())
    textures = [gpu.types.GPUTexture((width, height), format="RGBA32F", data=data) for data in out]
    arrays = [compat.buffer_to_array(data, width * height * 4).reshape(height, width, 4) for data in out]
    return Surface(*textures, *arrays)


def with_normals(surface, normals):
    """The Surface with other normals (H, W, 4): alpha 1 where the search is to use them."""
    return surface._replace(normal=texture_of(normals), normals=normals)
