"""What the panes' image textures cost to draw, Flat Panes against Exact (issue 16's update cost).

Draws each pane of the orthographic convex panel (the bench's worst case for Exact's update) as the update
draws it, once with each object's own texture and once with a 1 x 1 white one in its place, and prints each
mode's sum over its panes (the fastest of 5 draws per pane) and the textured objects' nanoseconds per pixel.
Exact's wider frusta see the room's walls obliquely, where the GPU's anisotropic filtering takes many taps:
on Mesa llvmpipe that is most of Exact's pane drawing. On bpy 5.3, ANISO=off turns the filtering off on the
images' GPU textures (older versions cannot), to show its share.

Usage: [FACETS=4] [ANISO=off] LP_NUM_THREADS=0 python tools/pane_texture_cost.py (CGR_LINK: a folder with a
link named curved_glass_reflections to this checkout; LP_NUM_THREADS=0 has llvmpipe draw in the calling
thread, so the times are the drawing's own). Ends with compat.end_process (bpy can hang in its shutdown).
"""
import os
import sys
import time

sys.path.insert(0, os.environ.get("CGR_LINK", "/tmp/cgr/link"))
import bpy  # noqa: E402
import gpu  # noqa: E402
import numpy as np  # noqa: E402

import curved_glass_reflections as cgr  # noqa: E402
from curved_glass_reflections import compat  # noqa: E402

cgr.register()
from curved_glass_reflections.benchmark import cases, curvature_scenes  # noqa: E402
from curved_glass_reflections.core import planning  # noqa: E402
from curved_glass_reflections.render import atlas_renderer, shaders  # noqa: E402
from curved_glass_reflections.scene import renderers  # noqa: E402
from curved_glass_reflections.scene import update as scene_update  # noqa: E402

DRAWS = 5


class WhiteTextures(atlas_renderer.ImageTextures):
    """Every image drawn as the 1 x 1 white texture: what the panes cost without texture lookups."""

    def get(self, image):
        return atlas_renderer.ImageTextures.get(self, None)


def pane_times(width, height, views, items, lighting, textures, exact):
    """(ms per pane, textured pixels per pane): each pane's objects drawn as render_atlas draws them."""
    shader = shaders.surface_shader(False)
    boxes = np.array([item.bounds for item in items])
    offscreen = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
    times, covered = [], []
    with offscreen.bind():
        framebuffer = gpu.state.active_framebuffer_get()
        for view in views:
            camera, tile = view.camera, view.tile
            seen = np.flatnonzero(planning.boxes_in_frustum(planning.frustum_planes(camera), boxes))
            seen = seen[atlas_renderer.front_to_back(boxes.mean(axis=1)[seen], camera.location)]
            block = atlas_renderer.scene_block(camera.projection_matrix() @ camera.view_matrix(),
                                               camera.clip_plane, lighting, camera.location)
            best = float("inf")
            for _draw in range(DRAWS):
                framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
                gpu.state.viewport_set(tile.x, tile.y, tile.width, tile.height)
                gpu.state.scissor_test_set(True)
                gpu.state.scissor_set(tile.x, tile.y, tile.width, tile.height)
                gpu.state.depth_test_set("LESS_EQUAL")
                gpu.state.depth_mask_set(True)
                shader.bind()
                shader.uniform_block("scene", block)
                framebuffer.read_color(0, 0, 1, 1, 4, 0, "FLOAT")  # what came before is drawn
                start = time.perf_counter()
                atlas_renderer.draw_items(shader, [items[i] for i in seen], textures, exact)
                framebuffer.read_color(0, 0, 1, 1, 4, 0, "FLOAT")
                best = min(best, (time.perf_counter() - start) * 1000.0)
            times.append(best)
            textured = [items[i] for i in seen if any(look.image is not None for look in items[i].looks)]
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            atlas_renderer.draw_items(shader, textured, textures, exact)
            pixels = np.array(framebuffer.read_color(tile.x, tile.y, tile.width, tile.height, 4, 0, "FLOAT").to_list())
            covered.append(int((np.abs(pixels).reshape(-1, 4).sum(axis=1) > 0.0).sum()))
        gpu.state.scissor_test_set(False)
    offscreen.free()
    return times, covered


try:
    scene, glass = curvature_scenes.build_orthographic_panel(128, 16, (320, 240))
    cases.facetize(glass, int(os.environ.get("FACETS", "4")), 256)
    cases.set_update_options(scene, True)
    drawn = {}
    draw_atlas = renderers.atlas_renderer.render_atlas

    def kept_render_atlas(width, height, views, items, lighting, background, pool, **options):
        drawn["args"] = (width, height, views, items, lighting)
        return draw_atlas(width, height, views, items, lighting, background, pool, **options)

    renderers.atlas_renderer.render_atlas = kept_render_atlas
    anisotropic = os.environ.get("ANISO", "on") != "off"
    for mode in ("NONE", "PIXEL"):
        glass.curved_glass.correction = mode
        scene.frame_set(1)
        scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
        width, height, views, items, lighting = drawn["args"]
        own = atlas_renderer.ImageTextures(False)
        if not anisotropic:
            for image in bpy.data.images:
                if image.has_data and image.size[0] > 1:
                    own.get(image).anisotropic_filter(False)  # bpy 5.3 and later
        textured_ms, covered = pane_times(width, height, views, items, lighting, own, mode == "PIXEL")
        white_ms, _covered = pane_times(width, height, views, items, lighting, WhiteTextures(False), mode == "PIXEL")
        extra = sum(textured_ms) - sum(white_ms)
        print(f"{mode}: {len(views)} panes of {views[0].tile.width} x {views[0].tile.height}: textured "
              f"{sum(textured_ms):.2f} ms, white {sum(white_ms):.2f} ms; the textures' "
              f"{extra:.2f} ms over {sum(covered)} textured pixels ({1e6 * extra / max(sum(covered), 1):.0f} ns "
              f"each), anisotropic filtering {'on' if anisotropic else 'off'}", flush=True)
except Exception:
    import traceback
    traceback.print_exc()
    compat.end_process(1)
compat.end_process(0)
