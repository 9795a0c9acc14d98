# SPDX-License-Identifier: GPL-3.0-or-later
"""In the real Blender UI (under Xvfb): Live does not freeze while a changed sky is baked.

Run by tests/real_blender/test_ui_world_bake.py through ``screenshot_under_xvfb``.
Results go to $CGR_SCREENSHOT_PNG + ".json". One step per timer tick, so the
UI runs its event loop in between:

1. replace the startup scene by a flat pane tilted up to the sky and a Sky
   Texture world; facetize it (the first bake, waited for); Live on;
2. turn the sun three times, a tick apart (a dragged slider): each change is
   a new state of the world, the bake of the last one replaces the others';
3. until the bake lands (at most 60 s): a heartbeat timer every 50 ms
   records how long the UI went without running it, and each tick the
   glass's note;
4. compare the reflection Live drew with a waited-for Update of the same sky.
"""

import importlib
import math
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ui_script import run_steps  # noqa: E402

PNG = os.environ["CGR_SCREENSHOT_PNG"]
RESULTS = PNG + ".json"
TICK = 0.3
PACKAGE = "bl_ext.user_default.curved_glass_reflections"
RUNTIME = importlib.import_module(PACKAGE + ".scene.runtime").RUNTIME
world_bake = importlib.import_module(PACKAGE + ".scene.world_bake")
results = {"errors": [], "steps": [], "notes": []}
first = {}  # the reflection before the sun turned (kept out of the results written after each step)
beats = []


def _pixels():
    image = bpy.data.objects["Glass"].curved_glass.image
    w, h = image.size
    data = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(data)
    return data.reshape(h, w, 4)


def _note():
    return RUNTIME.stats_for("Glass").note


def heartbeat():
    beats.append(time.perf_counter())
    return 0.05 if len(beats) < 4000 else None


def step_build():
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -3.0, 0.3), (math.radians(90.0), 0.0, 0.0)
    scene.camera = camera
    mesh = bpy.data.meshes.new("Glass")
    mesh.from_pydata([(-1.2, 0.0, -0.6), (1.2, 0.0, -0.6), (1.2, 0.6, 1.2), (-1.2, 0.6, 1.2)], [], [(0, 1, 2, 3)])
    glass = bpy.data.objects.new("Glass", mesh)
    scene.collection.objects.link(glass)
    world = bpy.data.worlds.new("Sky")
    world.use_nodes = True
    nodes = world.node_tree.nodes
    nodes["Background"].inputs["Strength"].default_value = 0.3
    sky = nodes.new("ShaderNodeTexSky")
    sky.name = "Sky"
    sky.sun_elevation = math.radians(20.0)
    world.node_tree.links.new(sky.outputs["Color"], nodes["Background"].inputs["Color"])
    scene.world = world
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    bpy.context.view_layer.update()
    for obj in scene.objects:
        obj.select_set(obj == glass)
    bpy.context.view_layer.objects.active = glass
    results["facetize"] = sorted(bpy.ops.curved_glass.facetize(facets=1, resolution=64))
    results["note_after_facetize"] = _note()
    first["pixels"] = _pixels()
    results["bakes_before"] = len(world_bake._bakes)
    scene.curved_glass.live = True


def _turn(degrees, last=False):
    def step():
        if last:  # the bake of this last state is waited for, the UI watched meanwhile
            results["turned_at"] = time.perf_counter()
            bpy.app.timers.register(heartbeat, first_interval=0.0)
        sky = bpy.context.scene.world.node_tree.nodes["Sky"]
        sky.sun_rotation += math.radians(degrees)
        sky.sun_elevation = math.radians(10.0 + degrees / 10.0)
    step.__name__ = f"step_turn_{degrees}"
    return step


def step_wait():
    """Kept in STEPS until the bake lands; the heartbeat runs meanwhile."""
    note = _note()
    if not results["notes"] or results["notes"][-1] != note:
        results["notes"].append(note)
    if world_bake._job is None and "is reflected from" in note:
        results["landed_after_s"] = time.perf_counter() - results["turned_at"]
        return True
    return time.perf_counter() - results["turned_at"] > 60.0


def step_compare():
    live = _pixels()
    results["bakes_after"] = len(world_bake._bakes)
    results["live_vs_first_max"] = float(np.abs(live - first.pop("pixels")).max())
    scene = bpy.context.scene
    scene.curved_glass.live = False
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window, screen=window.screen):
        results["update"] = sorted(bpy.ops.curved_glass.update())
    results["live_vs_update_max"] = float(np.abs(_pixels() - live).max())
    gaps = np.diff(np.array(beats)) if len(beats) > 1 else np.zeros(1)
    results["heartbeats"] = len(beats)
    results["longest_gap_s"] = float(gaps.max())
    results["note_final"] = _note()


STEPS = [None, step_build, None, _turn(40), _turn(80), _turn(120, last=True), step_wait, step_compare]

assert sys.argv[sys.argv.index("--") + 1] == PNG
run_steps(STEPS, results, RESULTS, PNG, TICK)
