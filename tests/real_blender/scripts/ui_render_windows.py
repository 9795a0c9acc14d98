# SPDX-License-Identifier: GPL-3.0-or-later
"""In the real Blender UI (under Xvfb): Live keeps drawing after render windows open and close.

Run by tests/real_blender/test_ui_render_windows.py through ``screenshot_under_xvfb``.
Results go to $CGR_SCREENSHOT_PNG + ".json". One step per timer tick:

1. a curved Exact glass before four emissive boxes, Live on, the viewport in
   camera view;
2. F12 (Cycles), Render Image with Reflections (Cycles), F12 (EEVEE), Render
   Image with Reflections (EEVEE): each waited for, its render window closed;
   Live draws between them;
3. a box moves: Live draws the glass again, and it must show the move.

Found by a newcomer's run (helper 30): after the fourth window closed, Live's
next drawing crashed Blender (segmentation fault in binding the offscreen
buffer the reflections are drawn into).
"""

import importlib
import math
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ui_script import emissive, run_steps  # noqa: E402

PNG = os.environ["CGR_SCREENSHOT_PNG"]
RESULTS = PNG + ".json"
TICK = 0.5
PACKAGE = "bl_ext.user_default.curved_glass_reflections"
compat = importlib.import_module(PACKAGE + ".compat")
results = {"errors": [], "steps": [], "windows": []}
state = {}


def _pixels():
    image = bpy.data.objects["Glass"].curved_glass.image
    w, h = image.size
    data = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(data)
    return data.reshape(h, w, 4)


def _window_override():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return bpy.context.temp_override(window=window, area=area, region=region)


def step_build():
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -4.0, 1.2), (math.radians(88.0), 0.0, 0.0)
    scene.camera = camera
    for i, (colour, location) in enumerate((((0.9, 0.2, 0.1), (-1.5, -5.5, 1.0)), ((0.1, 0.8, 0.2), (0.0, -6.0, 1.0)),
                                            ((0.1, 0.3, 0.9), (1.5, -5.5, 1.0)), ((0.9, 0.9, 0.1), (0.0, -5.5, 2.6)))):
        mesh = bpy.data.meshes.new(f"Box {i}")
        mesh.from_pydata([(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], [],
                         [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        mesh.materials.append(emissive(f"Box {i}", colour))
        box = bpy.data.objects.new(f"Box {i}", mesh)
        box.location = location
        scene.collection.objects.link(box)
    # A concave arc of 24 smooth columns, 1.6 m radius, 80 degrees, facing the camera.
    columns, rows, arc, radius = 24, 4, math.radians(80.0), 1.6
    verts = [(radius * math.sin(-arc / 2 + arc * c / columns), radius * (1.0 - math.cos(-arc / 2 + arc * c / columns)),
              2.0 * r / rows) for r in range(rows + 1) for c in range(columns + 1)]
    faces = [(r * (columns + 1) + c, r * (columns + 1) + c + 1, (r + 1) * (columns + 1) + c + 1, (r + 1) * (columns + 1) + c)
             for r in range(rows) for c in range(columns)]
    mesh = bpy.data.meshes.new("Glass")
    mesh.from_pydata(verts, [], faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    glass = bpy.data.objects.new("Glass", mesh)
    scene.collection.objects.link(glass)
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.05, 0.05, 0.3)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 160, 120, 100
    scene.cycles.samples = 4
    scene.cycles.use_denoising = False  # this Blender's Cycles has no OpenImageDenoise
    scene.eevee.taa_render_samples = 4
    settings = scene.curved_glass
    settings.use_culling = settings.use_lod = False
    bpy.context.view_layer.update()
    for obj in scene.objects:
        obj.select_set(obj == glass)
    bpy.context.view_layer.objects.active = glass
    with _window_override():
        bpy.context.space_data.region_3d.view_perspective = "CAMERA"
        results["facetize"] = sorted(bpy.ops.curved_glass.facetize(facets=8, resolution=64))
    glass.curved_glass.correction = "PIXEL"
    settings.live = True


def _render(kind, engine):
    """Steps: start the render (F12, or Render Image with Reflections), wait for it, close its window."""
    def start():
        scene = bpy.context.scene
        scene.render.engine = engine if engine == "CYCLES" else compat.eevee_engine_id()
        with _window_override():
            outcome = (bpy.ops.render.render("INVOKE_DEFAULT") if kind == "f12"
                       else bpy.ops.curved_glass.render_image())
        results[f"{kind}_{engine}"] = sorted(outcome)
        state["started"] = time.perf_counter()

    def wait():
        if bpy.app.is_job_running("RENDER") and time.perf_counter() - state["started"] < 120.0:
            return False  # not done: run_steps runs it again next tick
        manager = bpy.context.window_manager
        results["windows"].append(len(manager.windows))
        for window in list(manager.windows)[1:]:
            with bpy.context.temp_override(window=window):
                bpy.ops.wm.window_close()

    start.__name__, wait.__name__ = f"step_{kind}_{engine}", f"step_wait_{kind}_{engine}"
    return [start, wait, None]


def step_before_move():
    state["before"] = _pixels()


def step_move():
    bpy.data.objects["Box 1"].location.x += 0.8


def step_check():
    results["moved_max"] = float(np.abs(_pixels() - state.pop("before")).max())
    results["survived"] = True


STEPS = ([None, step_build, None] + _render("f12", "CYCLES") + _render("image", "CYCLES") + _render("f12", "EEVEE")
         + _render("image", "EEVEE") + [None, step_before_move, step_move, None, None, None, step_check])

assert sys.argv[sys.argv.index("--") + 1] == PNG
run_steps(STEPS, results, RESULTS, PNG, TICK)
