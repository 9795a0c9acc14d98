"""The colours at ray hits, drawn by the pane images' own fragment shader (render/shaders.py).

Each hit is drawn at its own pixel of a small offscreen image, with its
world position, normal and texture coordinate as the fragment's inputs: the
fragment shades it as a pane's camera would have drawn that surface there,
with the same lights, textures and colour management. Exact uses it for the
rays it casts (scene/exact_image.py).
"""

import math

import mathutils
import numpy as np
from gpu_extras.batch import batch_for_shader

from .. import compat
from . import shaders, sky_pass
from .atlas_renderer import ImageTextures, flat_pass, look_model, look_uniforms, scene_block, sky_sampler

IDENTITY = mathutils.Matrix.Identity(4)  # hits are in world space already
# A clip plane no point lies behind: a hit is shaded wherever it lies.
NO_CLIP = (0.0, 0.0, 0.0, 1.0)
# A hit's triangle about its pixel's centre, in pixels: it covers that centre and no other.
CORNERS = np.array(((-0.4, -0.4), (0.8, -0.4), (-0.4, 0.8)))


def hit_colours(points, normals, uv, which, looks, lighting, pool, cycles_filtering=False, rays=None, sky=None):
    """(N, 3) colours of the surfaces at world points (N, 3) with normals and texture coordinates.

    which: (N,) index of each point's look in looks (render.surface_looks.SurfaceLook);
    lighting: the scene's render.scene_batches.Lighting; cycles_filtering: textures filtered as a Cycles
    render filters them (atlas_renderer.ImageTextures); rays: (N, 3) the directions the hits were met
    along (what a metal reflects turns with it; None: along -normal); sky: the world's core.sky.Sky or None.
    """
    count = len(points)
    if not count:
        return np.zeros((0, 3), dtype=np.float32)
    # A power of two: the pool keeps one offscreen per size, and the count changes every update.
    side = 1 << max(int(math.ceil(math.log2(math.sqrt(count)))), 0)
    index = np.arange(count)
    centre = np.column_stack(((index % side + 0.5) / side * 2.0 - 1.0, (index // side + 0.5) / side * 2.0 - 1.0))
    # One small triangle over each pixel's centre, its corners' attributes alike: it covers that pixel and no
    # other whatever the point-size state (the fragment reads textures by hand, FULL_RESOLUTION).
    pixel = (centre[:, None, :] + CORNERS[None] * (2.0 / side)).reshape(-1, 2)
    rays = -np.asarray(normals, dtype=np.float64) if rays is None else rays
    attributes = {"pos": np.repeat(points, 3, axis=0), "nor": np.repeat(normals, 3, axis=0),
                  "uv": np.repeat(uv, 3, axis=0), "pixel": pixel, "ray": np.repeat(rays, 3, axis=0)}
    which = np.repeat(which, 3)
    shader = shaders.point_shader()
    textures = ImageTextures(cycles_filtering)
    offscreen = pool.acquire(side, side)
    with flat_pass(offscreen, (0.0, 0.0, 0.0, 0.0)):
        shader.bind()
        sky_texture = sky_pass.sky_texture(sky) if sky is not None else None
        block = scene_block(np.identity(4), NO_CLIP, lighting, sky=sky, sky_texture=sky_texture)
        shader.uniform_block("scene", block)  # the block kept alive until drawn: the shader reads it then
        sky_sampler(shader, sky_texture)
        for look in np.unique(which):
            mine = which == look
            shader.uniform_float("model", look_model(IDENTITY, looks[look]))
            look_uniforms(shader, looks[look], textures)
            batch_for_shader(shader, "TRIS", {name: np.ascontiguousarray(values[mine], dtype=np.float32)
                                                for name, values in attributes.items()}).draw(shader)
    pixels = compat.buffer_to_array(offscreen.texture_color.read(), side * side * 4).reshape(side * side, 4)
    return pixels[:count, :3].copy()
