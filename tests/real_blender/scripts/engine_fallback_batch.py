# SPDX-License-Identifier: GPL-3.0-or-later
"""`blender -b` with no OpenGL at all: reflections through the render engine.

    CGR_FORCE_ENGINE_FALLBACK=1 blender -b --python engine_fallback_batch.py -- OUT_DIR

Run by tests/real_blender/test_batch_engine_fallback.py with no X display and
glvnd pointed at no EGL vendor, where bringing the GPU up aborts Blender
(epoxy: "Couldn't find current GLX or EGL context"). The script replaces the
startup scene by the emission-only paper room, facetizes its glass, follows
two frames with Live on and renders a still with Cycles. The scene's engine
is EEVEE while the reflections update: Cycles must stand in for it.
Results go to OUT_DIR/results.json.
"""

import importlib
import json
import os
import sys
import time
import traceback

import bpy
import numpy as np

OUT = sys.argv[sys.argv.index("--") + 1]
PACKAGE = "bl_ext.user_default.curved_glass_reflections"
results = {"errors": []}


def pixels(image):
    w, h = image.size
    data = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(data)
    return data.reshape(h, w, 4)


def state(scene):
    r = scene.render
    return [scene.camera.name, r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.filepath,
            r.image_settings.file_format, scene.cycles.use_denoising, scene.frame_current,
            {o.name: o.hide_render for o in bpy.data.objects},
            sorted(o.name for o in bpy.data.objects), sorted(i.name for i in bpy.data.images)]


def main():
    sample_scenes = importlib.import_module(PACKAGE + ".sample_scenes")
    RUNTIME = importlib.import_module(PACKAGE + ".scene.runtime").RUNTIME
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    built = sample_scenes.build("paper_room", scene, radius_cm=80.0, emission_only=True, glass_segments=16)
    glass = built["glass"]
    engines = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"
    scene.cycles.samples = 4
    scene.cycles.use_denoising = True  # this build has no OpenImageDenoise: the fallback turns it off meanwhile
    scene.render.resolution_x, scene.render.resolution_y = 80, 60
    scene.render.filepath = "//user_output_"
    view_layer = bpy.context.view_layer
    for obj in view_layer.objects:
        obj.select_set(obj == glass)
    view_layer.objects.active = glass
    start = time.perf_counter()
    results["facetize"] = sorted(bpy.ops.curved_glass.facetize(facets=6, resolution=32))
    results["facetize_s"] = time.perf_counter() - start
    results["note"] = RUNTIME.stats_for(glass.name).note
    results["gpu_fallback_flag"] = RUNTIME.gpu_fallback
    before = state(scene)
    scene.curved_glass.live = True
    start = time.perf_counter()
    scene.frame_set(1)
    results["frame_update_s"] = time.perf_counter() - start
    high = pixels(glass.curved_glass.image).copy()
    scene.frame_set(9)
    low = pixels(glass.curved_glass.image).copy()
    scene.frame_set(before[8])
    results["scene_restored"] = state(scene) == before
    if not results["scene_restored"]:
        results["state_before"], results["state_after"] = before, state(scene)
    results["frames_differ"] = float(np.abs(high - low).max())
    results["atlas_finite"] = bool(np.isfinite(low).all())
    results["atlas_std"] = float(low[..., :3].std())
    results["stats_error"] = RUNTIME.stats_for(glass.name).error
    # The final render, with Cycles, shows the reflection; still no GPU.
    scene.curved_glass.live = False
    scene.render.engine = "CYCLES"
    scene.cycles.use_denoising = False
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = os.path.join(OUT, "still.png")
    bpy.ops.render.render(write_still=True)
    results["still_written"] = os.path.isfile(os.path.join(OUT, "still.png"))
    # An animation render (-a) with Live on: the engine cannot render from
    # inside it (Blender crashes on nested renders), so it refuses, clearly.
    scene.curved_glass.live = True
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.filepath = os.path.join(OUT, "anim_")
    errors = []
    # After each frame is written: what the frame's live update said. (When
    # the render ends, Blender sets the frame back and that update succeeds.)
    bpy.app.handlers.render_write.append(lambda *_args: errors.append(RUNTIME.stats_for(glass.name).error))
    bpy.ops.render.render(animation=True)
    results["animation_frames"] = sorted(f for f in os.listdir(OUT) if f.startswith("anim_"))
    results["errors_in_render"] = errors


try:
    main()
except Exception:
    results["errors"].append(traceback.format_exc())
with open(os.path.join(OUT, "results.json"), "w") as f:
    json.dump(results, f, indent=2, default=str)
