# SPDX-License-Identifier: GPL-3.0-or-later
"""In the real Blender UI (under Xvfb): the Viewport draw mode, and Esc on Render Animation.

Run by tests/real_blender/test_ui_viewport_mode.py through
``screenshot_under_xvfb`` (with --enable-event-simulate). Results go to
$CGR_SCREENSHOT_PNG + ".json". One step per timer tick, so the UI runs its
event loop in between:

1. replace the startup scene's objects by the paper room, emission only
   (built with the installed add-on's own sample_scenes), 16 glass segments;
2. set the largest 3D Viewport to Solid, flat lighting, texture colour, the
   world as background, overlays on; facetize 8 panes of 32 px; frame 9;
3. update with the Fast draw mode (every pane redrawn) and keep the atlas;
4. switch to the Viewport draw mode, update, keep that atlas, and record
   whether the viewport's overlays, shading, the objects' hide and selection
   states came back;
5. Render Animation with Reflections (INVOKE, modal) over 200 frames of a
   64 x 48 Workbench render into a temporary folder; a tick later press Esc
   (simulated); then record how many frames were written, partial files, the
   current frame and whether the operator still runs.
"""

import importlib
import json
import os
import sys
import tempfile
import time
import traceback
from collections import Counter

import bpy
import numpy as np

PNG = os.environ["CGR_SCREENSHOT_PNG"]
RESULTS = PNG + ".json"
TICK = 0.4
OUT = tempfile.mkdtemp(prefix="cgr-cancel-", dir=os.path.dirname(PNG))
results = {"errors": [], "steps": [], "frames_dir": OUT}
PACKAGE = "bl_ext.user_default.curved_glass_reflections"
sample_scenes = importlib.import_module(PACKAGE + ".sample_scenes")
RUNTIME = importlib.import_module(PACKAGE + ".scene.runtime").RUNTIME


def _window():
    return bpy.context.window_manager.windows[0]


def _view3d():
    window = _window()
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    return window, area, next(r for r in area.regions if r.type == "WINDOW")


def _override():
    window, area, region = _view3d()
    return bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region)


def _pixels(image):
    w, h = image.size
    data = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(data)
    return data.reshape(h, w, 4)


def _view_state():
    window, area, _region = _view3d()
    space = area.spaces.active
    scene = bpy.context.scene
    return [{o.name: [o.select_get(), o.hide_get(), o.hide_viewport] for o in scene.objects},
            bpy.context.view_layer.objects.active.name if bpy.context.view_layer.objects.active else None,
            space.overlay.show_overlays, space.shading.type, sorted(o.name for o in bpy.data.objects)]


def step_splash():
    window = _window()
    if bpy.app.use_event_simulate:
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=window.width // 2, y=window.height // 2)
        window.event_simulate(type="ESC", value="PRESS")
        window.event_simulate(type="ESC", value="RELEASE")


def step_build():
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    built = sample_scenes.build("paper_room", scene, radius_cm=80.0, emission_only=True, glass_segments=16)
    results["glass"] = built["glass"].name


def step_shading():
    window, area, _region = _view3d()
    space = area.spaces.active
    shading = space.shading
    shading.type = "SOLID"
    shading.light, shading.color_type, shading.background_type = "FLAT", "TEXTURE", "WORLD"
    shading.show_cavity = shading.show_object_outline = shading.show_shadows = False
    shading.show_specular_highlight = False
    space.overlay.show_overlays = True
    space.region_3d.view_perspective = "CAMERA"
    scene = bpy.context.scene
    scene.frame_set(9)
    scene.curved_glass.use_dirty = False  # every pane drawn on each update
    glass = bpy.data.objects[results["glass"]]
    view_layer = bpy.context.view_layer
    for obj in view_layer.objects:
        obj.select_set(obj == glass)
    view_layer.objects.active = glass
    with _override():
        results["facetize"] = sorted(bpy.ops.curved_glass.facetize(facets=8, resolution=32))


def step_fast():
    glass = bpy.data.objects[results["glass"]]
    glass.curved_glass.draw_mode = "FAST"
    with _override():
        results["update_fast"] = sorted(bpy.ops.curved_glass.update())
    np.save(os.path.join(OUT, "fast.npy"), _pixels(glass.curved_glass.image))


def step_viewport():
    glass = bpy.data.objects[results["glass"]]
    before = _view_state()
    glass.curved_glass.draw_mode = "VIEWPORT"
    glass.curved_glass.viewport_shading = "SOLID"
    start = time.perf_counter()
    with _override():
        results["update_viewport"] = sorted(bpy.ops.curved_glass.update())
    results["update_viewport_s"] = time.perf_counter() - start
    results["view_state_restored"] = _view_state() == before
    stats = RUNTIME.stats_for(glass.name)
    results["viewport_note"] = stats.note
    results["viewport_rendered"] = stats.rendered
    results["viewport_draw_ms"] = stats.draw_ms
    viewport = _pixels(glass.curved_glass.image)
    fast = np.load(os.path.join(OUT, "fast.npy"))
    results["viewport_finite"] = bool(np.isfinite(viewport).all())
    mask = np.zeros(fast.shape[:2], dtype=bool)
    for item in glass.curved_glass.facet_data:
        x, y, w, h = item.tile
        mask[y:y + h, x:x + w] = True
    results["viewport_std"] = float(viewport[..., :3][mask].std())

    def srgb(x):
        x = np.clip(x, 0.0, 1.0)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)

    diff = srgb(viewport[..., :3])[mask] - srgb(fast[..., :3])[mask]
    mse = float(np.mean(diff * diff))
    results["psnr_db"] = 99.0 if mse == 0 else float(10 * np.log10(1.0 / mse))
    colours = Counter(tuple(np.round(fast[y, x, :3], 3)) for y, x in zip(*np.nonzero(mask)))
    colour = np.array(colours.most_common(1)[0][0])
    flat = mask & np.all(np.abs(fast[..., :3] - colour) < 1e-3, axis=2)
    results["flat_colour"] = colour.tolist()
    results["flat_colour_read"] = np.median(viewport[flat][:, :3], axis=0).tolist()
    glass.curved_glass.draw_mode = "FAST"


def step_animation():
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = os.path.join(OUT, "frame_")
    scene.frame_start, scene.frame_end = 1, 200
    scene.frame_set(9)
    results["frame_before"] = scene.frame_current
    with _override():
        results["render_invoke"] = sorted(bpy.ops.curved_glass.render_animation(
            "INVOKE_DEFAULT", directory=os.path.dirname(bpy.context.scene.render.filepath)))
    window = _window()
    results["modal_running"] = [op.bl_idname for op in getattr(window, "modal_operators", [])]


def step_escape():
    window = _window()
    results["frames_before_esc"] = len([f for f in os.listdir(OUT) if f.startswith("frame_")])
    window.event_simulate(type="ESC", value="PRESS")
    window.event_simulate(type="ESC", value="RELEASE")


def step_after():
    window = _window()
    names = sorted(os.listdir(OUT))
    results["frames_written"] = len([f for f in names if f.startswith("frame_") and f.endswith(".png")
                                     and ".partial" not in f])
    results["partial_files"] = [f for f in names if ".partial" in f]
    results["frame_after"] = bpy.context.scene.frame_current
    results["modal_after"] = [op.bl_idname for op in getattr(window, "modal_operators", [])]


STEPS = [step_splash, step_build, step_shading, step_fast, step_viewport, None, step_animation,
         step_escape, None, None, step_after]
_index = 0


def _write():
    with open(RESULTS, "w") as f:
        json.dump(results, f, indent=2, default=str)


def tick():
    global _index
    func = STEPS[_index]
    failed = False
    if func is not None:
        try:
            func()
            results["steps"].append(func.__name__)
        except Exception:
            results["errors"].append(f"{func.__name__}: {traceback.format_exc()}")
            failed = True
    _index += 1
    if failed or _index >= len(STEPS):
        _write()
        bpy.app.timers.register(lambda: bpy.ops.wm.quit_blender() and None, first_interval=0.2)
        return None
    return TICK


assert sys.argv[sys.argv.index("--") + 1] == PNG
bpy.app.timers.register(tick, first_interval=1.0)
