"""The VIEWPORT draw mode: each virtual camera drawn by Blender's own 3D Viewport.

GPUOffScreen.draw_view3d draws the scene as an open 3D Viewport shows it
(its shading: Solid with its lighting and colour settings, Material
Preview, Rendered), with the virtual camera's view and projection matrices,
one offscreen buffer per tile. It needs a VIEW_3D area of a window showing
the scene; in background mode (and under the bpy module) there is none, and
the caller falls back to FAST (scene/renderers.py says so).

While drawing, the viewport's overlays are off (no grid, outlines, camera
frames), its shading type is the glass's *Shading* setting, and the glass set
and the facet cameras are hidden in the view layer (hide_set, selection and
active object kept); all of it is restored afterwards, and the view layer is
evaluated again so the next draw and the next update see the scene as it was.

Colour: draw_view3d(..., do_color_management=False) returns the viewport's
render buffer before the view transform, that is scene-linear values, the
same encoding as FAST's atlas; the final render applies the view transform
once. (Checked in tests/test_viewport_mode.py and, in Blender 4.3's UI,
tests/real_blender/test_ui_viewport_mode.py: Solid shading, flat lighting, the
world colour (0.4, 0.5, 0.75) as background reads back (0.3999, 0.4998,
0.749), where colour-managed sRGB values would be (0.67, 0.74, 0.88).)

Clipping: with the WINDOW projection the near plane of the projection matrix
lies on the facet plane, which clips what lies behind the glass. The PAPER
projection's clip plane cannot be given to draw_view3d: with PAPER, objects
behind the glass can appear in this mode.

Material Preview and Rendered with EEVEE compile shaders asynchronously: the
first draws after a change can show placeholder colours until they are done.
"""

import time
from dataclasses import dataclass

import bpy
import numpy as np

from .. import compat
from ..core.matrices import to_matrix
from .atlas_renderer import RenderTimings, zero_non_finite


@dataclass
class ViewTarget:
    window: object
    view_layer: object
    space: object  # SpaceView3D
    region: object  # its WINDOW region


def find_view3d(scene):
    """The largest 3D Viewport of a window showing scene, or None (background mode)."""
    best, best_area = None, -1
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return None
    for window in wm.windows:
        if window.scene != scene or window.screen is None:
            continue
        for area in window.screen.areas:
            if area.type != "VIEW_3D":
                continue
            region = next((r for r in area.regions if r.type == "WINDOW"), None)
            if region is None or area.width * area.height <= best_area:
                continue
            best_area = area.width * area.height
            best = ViewTarget(window, window.view_layer, area.spaces.active, region)
    return best


def render_atlas(width, height, views, scene, target, hide_names, shading_type, background, pool):
    """Draw each TileView with draw_view3d into its tile; returns (pixels (H, W, 4) float32, timings)."""
    timings = RenderTimings()
    timings.extra["draw_mode"] = "VIEWPORT"
    pixels = np.empty((height, width, 4), dtype=np.float32)
    pixels[...] = (*background[:3], 1.0)
    if not views:
        return pixels, timings
    view_layer, space, region = target.view_layer, target.space, target.region
    hidden = [obj for obj in (bpy.data.objects.get(name) for name in hide_names)
              if obj is not None and view_layer.objects.get(obj.name) is not None]
    states = [(obj, obj.hide_get(view_layer=view_layer), obj.select_get(view_layer=view_layer)) for obj in hidden]
    active = view_layer.objects.active
    overlays = space.overlay.show_overlays
    shading = space.shading.type
    start = time.perf_counter()
    try:
        space.overlay.show_overlays = False
        if shading_type and shading != shading_type:
            try:
                space.shading.type = shading_type
            except TypeError:
                # Not offered by this viewport (Material Preview is not, with the Workbench engine): drawn
                # as the viewport shades, and the note says so.
                timings.extra["shading_not_offered"] = shading_type
        for obj, was_hidden, _selected in states:
            if not was_hidden:
                obj.hide_set(True, view_layer=view_layer)
        view_layer.update()
        for view in views:
            t = view.tile
            cam = view.camera
            offscreen = pool.acquire(t.width, t.height)
            draw_start = time.perf_counter()
            offscreen.draw_view3d(scene, view_layer, space, region, to_matrix(cam.view_matrix()),
                                  to_matrix(cam.projection_matrix()), do_color_management=False,
                                  draw_background=True)
            read_start = time.perf_counter()
            timings.draw_ms += (read_start - draw_start) * 1000.0
            tile = compat.buffer_to_array(offscreen.texture_color.read(), t.width * t.height * 4)
            pixels[t.y:t.y + t.height, t.x:t.x + t.width] = tile.reshape(t.height, t.width, 4)
            timings.readback_ms += (time.perf_counter() - read_start) * 1000.0
    finally:
        for obj, was_hidden, selected in states:
            try:
                if obj.hide_get(view_layer=view_layer) != was_hidden:
                    obj.hide_set(was_hidden, view_layer=view_layer)
                if obj.select_get(view_layer=view_layer) != selected:
                    obj.select_set(selected, view_layer=view_layer)
            except (RuntimeError, ReferenceError):
                pass
        if view_layer.objects.active != active:
            view_layer.objects.active = active
        if space.shading.type != shading:
            space.shading.type = shading
        space.overlay.show_overlays = overlays
        view_layer.update()
    # Hiding and evaluating cost time too: count it as drawing.
    timings.draw_ms = (time.perf_counter() - start) * 1000.0 - timings.readback_ms
    pixels = zero_non_finite(pixels)
    pixels[..., 3] = 1.0
    timings.rendered = len(views)
    return pixels, timings
