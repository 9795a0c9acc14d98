"""Drawing every facet's virtual camera into its tile of one atlas, on the GPU.

One offscreen buffer holds the whole atlas, so an update is one readback and
one upload. Values are linear scene radiance: the reflection image is a float
image in the scene-linear colour space, and the view transform of the final
render (Filmic, AgX, Standard) is applied once, by the render, as for every
other texture in the scene.
"""

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import gpu
import numpy as np

from .. import compat
from ..core import atlas, exact, pane_regions, planning
from ..core import sky as core_sky
from . import downsample, shaders, sky_pass
from .gpu_context import ensure_gpu, open_windows


def zero_non_finite(pixels):
    """Put 0 where pixels (a writable array) hold NaN or infinities, in place; returns pixels.

    A read-back atlas almost never holds any: one test of the whole array
    costs a seventh of numpy.nan_to_num's copy.
    """
    bad = ~np.isfinite(pixels)
    if bad.any():
        pixels[bad] = 0.0
    return pixels


@dataclass
class RenderTimings:
    draw_ms: float = 0.0
    readback_ms: float = 0.0
    upload_ms: float = 0.0
    rendered: int = 0
    draw_calls: int = 0  # objects drawn, summed over views
    extra: dict = field(default_factory=dict)

    @property
    def total_ms(self):
        return self.draw_ms + self.readback_ms + self.upload_ms


class OffscreenPool:
    """Offscreen buffers by size, reused between updates while at most one window is open.

    Blender keeps an offscreen buffer's framebuffer per GPU context, found
    again by the context's address; each window has its own context, and an
    update draws in whichever window Blender drew last. A buffer drawn into
    while a render window was open kept a framebuffer of that window's
    context, and after the window closed a new render window's context, made
    at the same address, was handed it: binding it crashed Blender (helper
    30: F12 and Render Image with Reflections, their windows closed, Live on).
    So with more than one window open, an update's buffers are freed when it
    ends (settle), while every context they were bound in lives.
    """

    def __init__(self):
        self._buffers = {}
        self._windows = None  # the open windows the buffers were made under

    def acquire(self, width, height):
        windows = open_windows()
        if windows != self._windows:
            self.release()  # made under other windows: settle left them only where there was one
            self._windows = windows
        key = (width, height)
        buffer = self._buffers.pop(key, None)
        if buffer is None:
            if len(self._buffers) >= 8:
                # The least recently used goes: the ones a pass holds now (a supersampled atlas and the
                # atlas it is averaged into) are the latest.
                oldest = next(iter(self._buffers))
                self._buffers.pop(oldest).free()
            buffer = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
        self._buffers[key] = buffer  # last: the most recently used
        return buffer

    def settle(self):
        """An update's end: with more than one window open, its buffers go now (see the class)."""
        if len(open_windows()) > 1:
            self.release()

    def release(self):
        for buffer in self._buffers.values():
            buffer.free()
        self._buffers.clear()


@contextmanager
def bound_pass(offscreen):
    """Bind offscreen with no depth test, culling or blending: a pass that writes what it covers."""
    with offscreen.bind():
        gpu.state.depth_test_set("NONE")
        gpu.state.face_culling_set("NONE")
        gpu.state.blend_set("NONE")
        yield


@contextmanager
def flat_pass(offscreen, colour):
    """bound_pass with offscreen cleared to colour first."""
    with bound_pass(offscreen):
        gpu.state.active_framebuffer_get().clear(color=colour)
        yield


# render_atlas clears and reads back only the drawn rectangles while they cover less than this share of the atlas.
SPARSE_SHARE = 0.5

_white = None


def _white_texture():
    global _white
    if _white is None:
        _white = gpu.types.GPUTexture((1, 1), format="RGBA8", data=gpu.types.Buffer("FLOAT", 4, [1.0] * 4))
    return _white


def scene_block(view_projection, clip_plane, lighting, eye=(0.0, 0.0, 0.0), sky=None, sky_texture=None):
    """The surface shader's SceneParams: eye, the pane camera's (what metals reflect is seen from there);
    sky, the world's core.sky.Sky (None: a uniform world, lighting.ambient), its GPU texture sky_texture
    (None: metals show the sky's light, not its image)."""
    data = np.zeros(shaders.SCENE_FLOATS, dtype=np.float32)
    # std140 mat4 is column-major.
    data[0:16] = np.asarray(view_projection, dtype=np.float32).T.ravel()
    data[16:20] = clip_plane
    data[20:23] = lighting.ambient[:3]
    n = shaders.MAX_LIGHTS
    spots = lighting.spots or [shaders.NOT_A_SPOT] * len(lighting.positions)
    for i, (p, c, spot) in enumerate(zip(lighting.positions[:n], lighting.colors[:n], spots)):
        data[24 + 4 * i : 28 + 4 * i] = p
        data[24 + 4 * n + 4 * i : 28 + 4 * n + 4 * i] = c
        data[24 + 8 * n + 4 * i : 28 + 8 * n + 4 * i] = spot
    data[24 + 12 * n] = min(len(lighting.positions), n)
    if sky is not None and sky_texture is not None:
        data[shaders.SCENE_SKY:shaders.SCENE_SKY + 16] = sky_pass.sky_uniform(sky, 0.0, sky_texture.width)
    data[shaders.SCENE_EYE:shaders.SCENE_EYE + 3] = eye
    # The sky's sun, where it has one, is among the lighting's suns (draw.py): the coefficients hold the rest.
    light = sky.light()[0] if sky is not None else core_sky.uniform_coefficients(lighting.ambient)
    data[shaders.SCENE_WORLD_LIGHT:shaders.SCENE_WORLD_LIGHT + 36].reshape(9, 4)[:, :3] = light
    return gpu.types.GPUUniformBuf(data.tobytes())


def sky_sampler(shader, sky_texture):
    """Bind the world's sky for the surface shader's metals (a white texel, unread, where there is none)."""
    shader.uniform_sampler("sky", sky_texture if sky_texture is not None else _white_texture())


def look_model(matrix, look):
    """The model uniform for a look: matrix (a mathutils.Matrix, affine), its last row (metallic, roughness,
    0, 1) for a metal (render/shaders.py: AFFINE_MODEL)."""
    if look.metallic <= 0.0:
        return matrix
    model = matrix.copy()
    model[3][0], model[3][1] = look.metallic, look.roughness
    return model


class ImageTextures:
    """GPU textures for the images materials use, fetched once per update.

    cycles_filtering: 8-bit sRGB images are filtered as Cycles filters them (between their encoded values),
    for reflections a Cycles render shows; else as the GPU does (between their linear values), as EEVEE and
    the viewport show them.
    """

    def __init__(self, cycles_filtering=False):
        self._textures = {}
        self._encoded = {}
        self.cycles_filtering = cycles_filtering

    def encoded(self, image):
        """Whether the image is read between its encoded values (cycles_filtering, an 8-bit sRGB image).

        Asked for every item of every view: each image's answer is worked out once per update.
        """
        if not self.cycles_filtering or image is None:
            return False
        key = image.name_full
        if key not in self._encoded:
            self._encoded[key] = (not image.is_float
                                  and image.colorspace_settings.name.lower().startswith("srgb"))
        return self._encoded[key]

    def get(self, image):
        if image is None:
            return _white_texture()
        key = image.name_full
        texture = self._textures.get(key)
        if texture is None:
            try:
                texture = gpu.texture.from_image(image)
            except Exception:
                texture = _white_texture()
            self._textures[key] = texture
        return texture


def look_uniforms(shader, look, textures, alpha=1.0, depth_alpha=False):
    """Set the surface shader's uniforms for one render.surface_looks.SurfaceLook (alpha: the item's opacity)."""
    rgba = list(look.base_color)
    rgba[3] *= alpha
    shader.uniform_float("base_color", rgba)
    # The emission's fourth value carries the image's turn (render/shaders.py: MAPPED_UV).
    shader.uniform_float("emission", (*look.emission[:3], look.uv_rotation))
    shader.uniform_float("uv_transform", look.uv_transform)
    textured = 0.0 if look.image is None else 2.0 if look.cutout else 1.0
    shader.uniform_float("flags", (textured, 1.0 if look.unlit else 0.0,
                                   1.0 if depth_alpha else 0.0, 1.0 if textures.encoded(look.image) else 0.0))
    shader.uniform_sampler("image", textures.get(look.image))


def front_to_back(centres, origin):
    """Indices of centres (N, 3) by their distance from origin, nearest first.

    Opaque items drawn in this order hide more of what lies behind them before it is shaded: the pane
    drawing of the paper room at R = 80 cm, 4 panes, took 9.6 ms against 11.4 (Flat Panes) and 11.9 against
    14.4 (Exact), thread time with llvmpipe drawing in the calling thread, the orders interleaved per frame.
    """
    offset = centres - origin
    return np.argsort(np.einsum("ij,ij->i", offset, offset), kind="stable")


def draw_items(shader, items, textures, depth_alpha=False):
    """Draw the items, opaque ones first; depth_alpha: opaque ones write their view depth into alpha.

    Translucent items then blend their colour only, so the alpha keeps the depth of what lies behind them.
    Items come nearest first where the caller orders them (front_to_back): translucent ones blend farthest
    first, each over what lies behind it.
    """
    opaque = [item for item in items if item.alpha >= 1.0]
    glass = [item for item in reversed(items) if item.alpha < 1.0]
    for group, blended in ((opaque, False), (glass, True)):
        if blended:
            gpu.state.blend_set("ALPHA")
            gpu.state.depth_mask_set(False)
            if depth_alpha:
                gpu.state.color_mask_set(True, True, True, False)
        for item in group:
            metal = any(look.metallic > 0.0 for look in item.looks)
            shader.uniform_float("model", item.matrix)
            for slot, batch in item.batches:
                look = item.looks[min(slot, len(item.looks) - 1)]
                if metal:
                    shader.uniform_float("model", look_model(item.matrix, look))
                look_uniforms(shader, look, textures, item.alpha, depth_alpha and not blended)
                batch.draw(shader)
        if blended:
            gpu.state.blend_set("NONE")
            gpu.state.depth_mask_set(True)
            if depth_alpha:
                gpu.state.color_mask_set(True, True, True, True)


def render_atlas(width, height, views, items, lighting, background, pool, cull_objects=True, with_depth=False,
                 supersampling=1, cycles_filtering=False, regions=None, sky=None):
    """Draw each TileView into its tile; returns (pixels (H, W, 4) float32, timings).

    with_depth (the Exact curvature): each texel's alpha holds the view depth
    of what it shows (core.exact.SKY_DEPTH where nothing was drawn), and
    timings.extra["depth_in_alpha"] says so. supersampling: samples per
    texel along each axis (render/downsample.py), fewer where the GPU's
    largest texture or core.atlas's texel budget says so; the factor used is
    timings.extra["supersampling"].

    Tiles without a view are left at the background colour; the caller keeps
    their previous content where it wants to. cull_objects skips, per view,
    the objects whose bounds lie outside its frustum (they cannot show).
    cycles_filtering: textures filtered as a Cycles render filters them (ImageTextures). regions: per view,
    the (x, y, width, height) of its tile to draw (None: all of it); the rest of its tile is left at the
    background colour too (scene/pane_changes.py fills it from the last update). sky: the world's
    core.sky.Sky, drawn behind what each view shows (None: the background colour shows there).
    """
    ensure_gpu()
    timings = RenderTimings()
    start = time.perf_counter()
    factor = atlas.supersampling_factor(width, height, supersampling, gpu.capabilities.max_texture_size_get())
    timings.extra["supersampling"], timings.extra["supersampling_wanted"] = factor, supersampling
    clear_colour = (*background[:3], exact.SKY_DEPTH if with_depth else 1.0)
    # (view, the rectangle it draws, whether that is its whole tile)
    passes = [(view, _tile_rect(view) if region is None else region, region is None or region == _tile_rect(view))
              for view, region in zip(views, regions or [None] * len(views))
              if region is None or (region[2] > 0 and region[3] > 0)]  # else nothing that changed lands there
    # Where little is drawn (an animation's few changed regions), only it is cleared and read back: the whole
    # atlas's clear and read cost more than the drawing (R = 80 cm, 4 panes, the falling apple).
    sparse = factor == 1 and sum(w * h for _view, (_x, _y, w, h), _whole in passes) < SPARSE_SHARE * width * height
    if not passes:
        return _filled(width, height, clear_colour), _finished(timings, start, with_depth)
    offscreen = pool.acquire(width * factor, height * factor)
    metal = np.array([any(look.metallic > 0.0 for look in item.looks) for item in items], dtype=bool)
    textures = ImageTextures(cycles_filtering)
    sky_texture = sky_pass.sky_texture(sky) if sky is not None else None
    with offscreen.bind():
        framebuffer = gpu.state.active_framebuffer_get()
        gpu.state.scissor_test_set(sparse)
        for _view, rect, _whole in passes if sparse else [(None, None, True)]:
            if rect is not None:
                gpu.state.scissor_set(*rect)
            framebuffer.clear(color=clear_colour, depth=1.0)  # scissored: that rectangle alone
        gpu.state.depth_test_set("LESS_EQUAL")
        # Depth writes are off by default: without them the last face drawn wins.
        gpu.state.depth_mask_set(True)
        gpu.state.face_culling_set("NONE")
        boxes = np.array([item.bounds for item in items]) if items else np.zeros((0, 8, 3))
        centres = boxes.mean(axis=1)
        # Each view draws inside its own tile only, whatever its frustum holds.
        gpu.state.scissor_test_set(True)
        for view, rect, whole in passes:
            timings.rendered += 1
            x, y, w, h = (factor * v for v in (view.tile.x, view.tile.y, view.tile.width, view.tile.height))
            gpu.state.viewport_set(x, y, w, h)
            gpu.state.scissor_set(*(factor * v for v in rect))
            cam = view.camera
            view_projection = cam.projection_matrix() @ cam.view_matrix()
            # Only what the view can see: each draw call costs, even when nothing of it lands.
            seen = (planning.boxes_in_frustum(planning.frustum_planes(cam), boxes) if cull_objects
                    else np.ones(len(items), dtype=bool))
            if not whole and seen.any():
                seen[seen] = pane_regions.meeting(view_projection, view.tile, boxes[seen], rect)  # what lands there
            shown = np.flatnonzero(seen)
            shown = shown[front_to_back(centres[shown], cam.location)]
            # The metals' variant only where the view shows one: it costs every fragment.
            shader = shaders.surface_shader(cycles_filtering, bool(metal[shown].any()))
            shader.bind()  # again after the last view's sky
            block = scene_block(view_projection, cam.clip_plane, lighting, cam.location, sky,
                                sky_texture)  # held while the view draws
            shader.uniform_block("scene", block)
            sky_sampler(shader, sky_texture)
            draw_items(shader, [items[i] for i in shown], textures, with_depth)
            if sky_texture is not None:  # behind what was drawn, in the texels nothing covered
                sky_pass.draw_sky(sky, sky_texture, view_projection, exact.SKY_DEPTH if with_depth else 1.0)
            timings.draw_calls += int(seen.sum())
        gpu.state.scissor_test_set(False)
        gpu.state.viewport_set(0, 0, width * factor, height * factor)
        gpu.state.depth_test_set("NONE")
        gpu.state.depth_mask_set(False)
        gpu.state.blend_set("NONE")
        if sparse:
            # The draw calls are queued; the reads wait for them to finish.
            timings.draw_ms = (time.perf_counter() - start) * 1000.0
            start = time.perf_counter()
            pixels = _filled(width, height, clear_colour)
            for _view, (x, y, w, h), _whole in passes:
                pixels[y:y + h, x:x + w] = compat.buffer_to_array(
                    framebuffer.read_color(int(x), int(y), int(w), int(h), 4, 0, "FLOAT"), w * h * 4).reshape(h, w, 4)
            return zero_non_finite(pixels), _finished(timings, start, with_depth, pixels)
    if factor > 1:
        # Each tile's samples are whole blocks of its texels: no texel mixes two tiles.
        drawn = offscreen
        offscreen = pool.acquire(width, height)
        with flat_pass(offscreen, (0.0, 0.0, 0.0, 0.0)):
            downsample.draw_averaged(drawn.texture_color, factor)
    # The draw calls are queued; the readback waits for them to finish.
    timings.draw_ms = (time.perf_counter() - start) * 1000.0
    start = time.perf_counter()
    pixels = compat.buffer_to_array(offscreen.texture_color.read(), width * height * 4).reshape(height, width, 4)
    # Degenerate objects (zero scale) must not put NaN in a reflection.
    return zero_non_finite(pixels), _finished(timings, start, with_depth, pixels)


def _tile_rect(view):
    return (view.tile.x, view.tile.y, view.tile.width, view.tile.height)


def _filled(width, height, colour):
    """An atlas (height, width, 4) of float32 colour: what the GPU's clear leaves where nothing is drawn."""
    return np.tile(np.float32(colour), (height, width, 1))


def _finished(timings, start, with_depth, pixels=None):
    """timings with the read-back's time from start, and the alpha said (with_depth) or made opaque in pixels.

    A reflection is opaque: translucent surroundings blend over what lies behind them.
    """
    if with_depth:
        timings.extra["depth_in_alpha"] = True
    elif pixels is not None:
        pixels[..., 3] = 1.0
    timings.readback_ms = (time.perf_counter() - start) * 1000.0
    return timings
