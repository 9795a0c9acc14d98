"""Without a GPU: each group's virtual camera rendered by the scene's render engine.

This is the slow fallback for machines where the gpu module cannot draw
(a render node without OpenGL/EGL). For every TileView a temporary camera
is given the view's frustum (core.projection.blender_camera_settings), the
scene is rendered at the tile's size into an OpenEXR file in a temporary
folder, and the file is read back into the tile. Like the GPU path, the
result is scene-linear float RGBA with alpha 1: OpenEXR output is written
in the scene-linear space whatever the view transform, look or exposure
(checked: AgX with exposure 2 writes the same EXR as Standard), so the
atlas stays a linear image and the final render applies the view transform
once, as for the GPU atlas.

What it changes while it renders, and restores in a ``finally``, each
setting compared and written back only when it differs: the scene camera;
resolution, percentage and pixel aspect; the output path and file format
(media type, format, depth, colour mode, EXR codec, colour management);
render region, burnt-in stamp, compositing, sequencer, multiview and
transparent film (a reflection shows the world); Cycles' film exposure
(applied again by the final render otherwise), its sample count (the
scene's Engine Samples setting) and its denoising where this build cannot
denoise; the engine, when it needs switching (see engine_for);
and hide_render of the objects it is told to
hide (the glass set and the facet cameras). The temporary camera and its
data are removed, as is a "Render Result" image the renders created. A
Render Result that existed before holds the last tile afterwards.

Clipping: a WINDOW camera's near plane (clip_start) lies on the facet plane,
which clips what lies behind the glass as the GPU path does. A PAPER
camera's near plane lies before the glass and its clip plane cannot be given
to a render engine, so objects between the mirrored eye and the glass (behind
the real glass) can appear with PAPER.

Other glass is rendered with its own material (its current reflection
included), not with its base transparency as on the GPU.
"""

import math
import os
import shutil
import tempfile
import time

import bpy
import numpy as np

from .. import compat
from ..core.matrices import to_matrix
from ..core.projection import blender_camera_settings
from .atlas_renderer import RenderTimings, zero_non_finite

FORCE_ENV = "CGR_FORCE_ENGINE_FALLBACK"
# Engines that draw with OpenGL themselves: without a GPU they cannot render.
GPU_ENGINES = {"BLENDER_WORKBENCH", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"}
ENGINE_LABELS = {"CYCLES": "Cycles", "BLENDER_WORKBENCH": "Workbench", "BLENDER_EEVEE": "EEVEE",
                 "BLENDER_EEVEE_NEXT": "EEVEE"}
TEMP_CAMERA = "CGR Engine Fallback Camera"
# Blender's smallest render resolution; smaller tiles are rendered larger and reduced.
MIN_RESOLUTION = 4

_in_progress = False


class EngineRenderError(RuntimeError):
    """The render engine could not render a reflection camera."""


def forced():
    """Whether the environment asks for this path although a GPU may exist (tests)."""
    return os.environ.get(FORCE_ENV) == "1"


def in_progress():
    """Whether a fallback render is running: handlers must leave it alone."""
    return _in_progress


def engine_for(scene):
    """The scene's engine, or Cycles (CPU) for the engines that draw with OpenGL.

    EEVEE and Workbench cannot render without a GPU; forced (a machine where
    bringing the GPU up would abort Blender) is treated the same way.
    """
    engine = scene.render.engine
    return "CYCLES" if engine in GPU_ENGINES else engine


def engine_label(engine):
    return ENGINE_LABELS.get(engine, engine.replace("_", " ").title())


class _SavedSettings:
    """Values snapshotted before they are changed, written back in the same order."""

    def __init__(self):
        self._saved = []

    def remember(self, owner, *names):
        for name in names:
            if owner is not None and hasattr(owner, name):
                self._saved.append((owner, name, getattr(owner, name)))

    def restore(self):
        failed = []
        for owner, name, value in self._saved:
            try:
                if getattr(owner, name) != value:
                    setattr(owner, name, value)
            except (TypeError, AttributeError, ValueError, ReferenceError) as error:
                failed.append(f"{name}: {error}")
        self._saved.clear()
        return failed


def _set(owner, name, value):
    if owner is not None and hasattr(owner, name) and getattr(owner, name) != value:
        setattr(owner, name, value)


def _read_exr(path):
    image = bpy.data.images.load(path, check_existing=False)
    try:
        width, height = image.size
        channels = image.channels
        data = np.empty(width * height * channels, dtype=np.float32)
        image.pixels.foreach_get(data)
    finally:
        bpy.data.images.remove(image)
    data = data.reshape(height, width, channels)
    if channels == 4:
        return data
    out = np.ones((height, width, 4), dtype=np.float32)
    out[..., :min(channels, 3)] = data[..., :3]
    return out


def render_atlas(width, height, views, scene, view_layer_name, hide_names, background, engine):
    """Render each TileView into its tile with the engine; returns (pixels (H, W, 4) float32, timings).

    Tiles without a view are left at the background colour. hide_names are
    objects kept out of the renders (hide_render) meanwhile.
    """
    global _in_progress
    if _in_progress:
        raise EngineRenderError("a reflection render is already running")
    timings = RenderTimings()
    timings.extra["engine"] = engine
    pixels = np.empty((height, width, 4), dtype=np.float32)
    pixels[...] = (*background[:3], 1.0)
    if not views:
        return pixels, timings
    render = scene.render
    image_settings = render.image_settings
    cycles = getattr(scene, "cycles", None)
    saved = _SavedSettings()
    saved.remember(scene, "camera")
    saved.remember(render, "engine", "resolution_x", "resolution_y", "resolution_percentage", "pixel_aspect_x",
               "pixel_aspect_y", "filepath", "use_border", "use_stamp", "use_compositing", "use_sequencer",
               "use_multiview", "film_transparent")
    # The media type (5.0+) first: it decides which file formats are allowed.
    saved.remember(image_settings, "media_type", "file_format", "color_depth", "color_mode", "exr_codec",
               "color_management")
    saved.remember(cycles, "film_exposure", "use_denoising", "samples")
    hidden = [obj for obj in (bpy.data.objects.get(name) for name in hide_names) if obj is not None]
    for obj in hidden:
        saved.remember(obj, "hide_render")
    had_render_result = "Render Result" in bpy.data.images
    folder = tempfile.mkdtemp(prefix="cgr-engine-")
    cam_data = cam = None
    _in_progress = True
    try:
        cam_data = bpy.data.cameras.new(TEMP_CAMERA)
        cam = bpy.data.objects.new(TEMP_CAMERA, cam_data)
        scene.collection.objects.link(cam)
        if render.engine != engine:
            try:
                render.engine = engine
            except TypeError:
                raise EngineRenderError(f"the {engine_label(engine)} render engine is not available") from None
        scene.camera = cam
        for name in ("use_border", "use_stamp", "use_compositing", "use_sequencer", "use_multiview",
                     "film_transparent"):
            _set(render, name, False)
        _set(render, "resolution_percentage", 100)
        _set(render, "pixel_aspect_x", 1.0)
        _set(render, "pixel_aspect_y", 1.0)
        _set(image_settings, "media_type", "IMAGE")
        image_settings.file_format = "OPEN_EXR"
        image_settings.color_depth = "32"
        image_settings.color_mode = "RGBA"
        _set(image_settings, "exr_codec", "NONE")
        _set(image_settings, "color_management", "FOLLOW_SCENE")
        _set(cycles, "film_exposure", 1.0)
        # A final render's sample count would make each of many small cameras take as long as a frame.
        _set(cycles, "samples", scene.curved_glass.fallback_samples)
        if engine == "CYCLES" and not compat.cycles_can_denoise(scene):
            _set(cycles, "use_denoising", False)  # it would fail every render
        for obj in hidden:
            _set(obj, "hide_render", True)
        for index, view in enumerate(views):
            t = view.tile
            # Blender renders at least 4 x 4 pixels: render an integer multiple and reduce.
            scale = max(1, math.ceil(MIN_RESOLUTION / max(1, min(t.width, t.height))))
            cam.matrix_world = to_matrix(view.camera.matrix_world)
            for key, value in blender_camera_settings(view.camera, t.width, t.height).items():
                _set(cam_data, key, value)
            render.resolution_x, render.resolution_y = t.width * scale, t.height * scale
            path = os.path.join(folder, f"tile_{index:04d}.exr")
            render.filepath = path
            start = time.perf_counter()
            try:
                bpy.ops.render.render(write_still=True, scene=scene.name, layer=view_layer_name)
            except RuntimeError as error:
                raise EngineRenderError(f"{engine_label(engine)} could not render: {error}") from None
            timings.draw_ms += (time.perf_counter() - start) * 1000.0
            if not os.path.isfile(path):
                raise EngineRenderError(f"{engine_label(engine)} wrote no image for a reflection camera")
            start = time.perf_counter()
            tile = _read_exr(path)
            os.remove(path)
            if scale > 1:
                tile = tile.reshape(t.height, scale, t.width, scale, 4).mean(axis=(1, 3))
            pixels[t.y:t.y + t.height, t.x:t.x + t.width] = tile[:t.height, :t.width]
            timings.readback_ms += (time.perf_counter() - start) * 1000.0
    finally:
        _in_progress = False
        failed = saved.restore()
        if cam is not None:
            bpy.data.objects.remove(cam)
        if cam_data is not None and cam_data.users == 0:
            bpy.data.cameras.remove(cam_data)
        if not had_render_result and "Render Result" in bpy.data.images:
            bpy.data.images.remove(bpy.data.images["Render Result"])
        shutil.rmtree(folder, ignore_errors=True)
        if failed:
            print("curved_glass: could not restore after the engine render: " + "; ".join(failed))
    pixels = zero_non_finite(pixels)
    pixels[..., 3] = 1.0
    timings.rendered = len(views)
    return pixels, timings
