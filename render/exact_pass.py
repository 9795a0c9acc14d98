"""The Exact curvature's search, run on the GPU at update time into the glass's own image.

The pane images (colour, with each texel's view depth in alpha) are drawn
as for every curvature. The glass's own image has the same layout, and each
of its texels is a point S of the smooth glass with its smooth normal N:
the surface image (render/exact_surface.py). Each update then draws one
quad per tile: its fragment reads S and N there, reflects the eye's ray
about N and searches the pane image for where the reflected ray meets the
scene, as core.exact.search does in numpy (the same steps, the same
constants), and writes the colour found.

While the glass, the eye and a pane's camera stand still (the falling
apple), a texel's result depends only on the pane image's texels its ray
reads: where none of them changed since the last search, the last result
is kept, and only the rays across what moved are searched again.

The material then reads that image through the glass's texture coordinates,
as Flat Panes' does: a final render, EEVEE or any viewport shading pays one
texture lookup for the exact reflection.

A tile's texels outside every triangle (its gutter, and the corners of a
pane that is not a rectangle) take the quad's own point, on the pane's
plane, and the smooth normal of the tile's nearest glass texel (the surface
image's normals are padded, core.padding): the texture filter at a pane's
edge reads the curved reflection carried on, not the flat pane's, and
never the background.
"""

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from .. import compat
from . import sky_pass
from .atlas_renderer import bound_pass, flat_pass
from .exact_shader import KEPT, ROW_ATTRIBUTES, search_shader
from .exact_surface import texture_of

# A pane's changed rectangle (texels x0, y0, x1, y1, ends exclusive): nothing reusable, and nothing changed.
EVERYWHERE = (-1e30, -1e30, 1e30, 1e30)
NOWHERE = (1e30, 1e30, -1e30, -1e30)


def search_image(atlas_pixels, rows, quads, surface, eye_location, background, pool, changed=None, scissors=None,
                 sky=None):
    """The glass's image: per texel, the colour its smooth reflection meets (H, W, 4) float32.

    Alpha is 0 where core.exact.search's unseen holds (on the glass only), 1 elsewhere.

    atlas_pixels: the pane images, view depth in alpha (H, W, 4); rows: the
    (groups, DATA_WIDTH, 4) pane data, one row per group; quads: (uv, pos,
    nor, group, indices) of the tiles to search, their points on their
    panes' planes; surface: surface_image's Surface, of the same size.
    changed: {group: the rectangle of its pane image's texels that changed
    since the last search, for the same glass, eye and row (EVERYWHERE where
    none is known)}; a texel whose ray reads none of them gets alpha KEPT,
    its last result standing (kept_over). None: every texel is searched.
    scissors: {group: (x, y, width, height)}, the texels of its tile drawn
    (llvmpipe shades every fragment drawn whole, even one that returns at
    once); only they are read back, and the rest of the image returned is
    undefined. sky: the world's core.sky.Sky, what a ray that passes beside everything shows (None: the
    background colour).
    """
    height, width = atlas_pixels.shape[:2]
    atlas = texture_of(atlas_pixels)
    shader = search_shader()
    offscreen = pool.acquire(width, height)
    uv, pos, nor, group, indices = quads
    groups = np.asarray(group, dtype=np.int64)
    rects = changed or {}
    clear_colour = (*background[:3], 1.0)
    # Scissored, only the rectangles are cleared and read: a whole image's clear costs llvmpipe about a
    # millisecond, most of a small search.
    with (flat_pass(offscreen, clear_colour) if scissors is None else bound_pass(offscreen)):
        framebuffer = gpu.state.active_framebuffer_get()
        if len(indices):
            shader.bind()
            shader.uniform_float("eye", (*np.asarray(eye_location, dtype=np.float64).tolist(), 1.0))
            sky_texture = sky_pass.sky_texture(sky) if sky is not None else None
            shader.uniform_float("world_colour", (*[float(c) for c in background[:3]],
                                                  1.0 if sky_texture is not None else 0.0))
            shader.uniform_sampler("atlas", atlas)
            shader.uniform_sampler("surface_pos", surface[0])
            shader.uniform_sampler("surface_nor", surface[1])
            # Without a sky, any texture fills the sampler; world_colour.a says it is not read.
            shader.uniform_sampler("sky", sky_texture if sky_texture is not None else surface[1])
            shader.uniform_float("sky_transform", sky_pass.sky_uniform(sky, 1.0, sky_texture.width)
                                 if sky_texture is not None else [0.0] * 16)
            corner_rows = np.asarray(rows, dtype=np.float32)[groups]
            attributes = {"uv": uv, "pos": pos, "nor": nor}
            attributes.update({name: np.ascontiguousarray(corner_rows[:, k]) for k, name in enumerate(ROW_ATTRIBUTES)})
            attributes["changed"] = np.array([rects.get(int(g), EVERYWHERE) for g in groups], dtype=np.float32)
            batch = batch_for_shader(shader, "TRIS", attributes, indices=indices)
            if scissors is None:
                batch.draw(shader)
            else:
                _draw_scissored(shader, batch, framebuffer, clear_colour, indices, groups, scissors)
        if scissors is None:
            return compat.buffer_to_array(offscreen.texture_color.read(), width * height * 4).reshape(height, width, 4)
        out = np.empty((height, width, 4), dtype=np.float32)  # only the rectangles are the caller's to read
        for x, y, w, h in scissors.values():
            if w > 0 and h > 0:
                out[y:y + h, x:x + w] = compat.buffer_to_array(
                    framebuffer.read_color(int(x), int(y), int(w), int(h), 4, 0, "FLOAT"), w * h * 4).reshape(h, w, 4)
        return out


def kept_over(searched, previous):
    """search_image's texels with their last result (previous, the same shape) put back where it stands."""
    return np.where(searched[..., 3:] == KEPT, previous, searched)


def _draw_scissored(shader, batch, framebuffer, clear_colour, indices, groups, scissors):
    """Each group's quads cleared and drawn inside its scissor rectangle alone (its triangles one range of batch)."""
    corners = groups[np.asarray(indices, dtype=np.int64)[:, 0]]
    gpu.state.scissor_test_set(True)
    try:
        for g, (x, y, w, h) in scissors.items():
            if w <= 0 or h <= 0:
                continue
            gpu.state.scissor_set(int(x), int(y), int(w), int(h))
            framebuffer.clear(color=clear_colour)
            mine = np.nonzero(corners == g)[0]
            if len(mine):
                # tile_quads' triangles come group by group: each group's are one run of the index buffer.
                batch.draw_range(shader, elem_start=int(mine[0]) * 3, elem_count=len(mine) * 3)
    finally:
        gpu.state.scissor_test_set(False)
