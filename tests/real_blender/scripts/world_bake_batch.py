# SPDX-License-Identifier: GPL-3.0-or-later
"""`blender -b` with a Sky Texture world: the reflections show the sky, baked by this Blender's Cycles.

    blender -b --python world_bake_batch.py -- OUT_DIR

Run by tests/real_blender/test_world_bake_real.py. The startup scene is
replaced by a flat pane tilted up to reflect the sky and a Sky Texture
world, the pane is facetized, and results go to OUT_DIR/results.json: the
glass's note, its reflection image's colours, and the world's bake time.
The bake runs this Blender's binary in a process of its own (the bpy
module's tests run its Python instead).
"""

import json
import math
import os
import sys
import time
import traceback

import bpy
import numpy as np

OUT = sys.argv[sys.argv.index("--") + 1]
PACKAGE = "bl_ext.user_default.curved_glass_reflections"
results = {"errors": []}


def main():
    import importlib

    RUNTIME = importlib.import_module(PACKAGE + ".scene.runtime").RUNTIME
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, -3.0, 0.3)
    camera.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.camera = camera
    mesh = bpy.data.meshes.new("Glass")
    mesh.from_pydata([(-1.2, 0.0, -0.6), (1.2, 0.0, -0.6), (1.2, 0.6, 1.2), (-1.2, 0.6, 1.2)], [], [(0, 1, 2, 3)])
    glass = bpy.data.objects.new("Glass", mesh)
    scene.collection.objects.link(glass)
    world = bpy.data.worlds.new("Sky")
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    background.inputs["Strength"].default_value = 0.3
    sky = nodes.new("ShaderNodeTexSky")
    sky.sun_elevation = math.radians(20.0)
    links.new(sky.outputs["Color"], background.inputs["Color"])
    scene.world = world
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    view_layer = bpy.context.view_layer
    view_layer.update()
    for obj in scene.objects:
        obj.select_set(obj == glass)
    view_layer.objects.active = glass
    start = time.perf_counter()
    results["facetize"] = sorted(bpy.ops.curved_glass.facetize(facets=1, resolution=64))
    results["facetize_s"] = time.perf_counter() - start
    results["note"] = RUNTIME.stats_for(glass.name).note
    image = glass.curved_glass.image
    w, h = image.size
    pixels = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(h, w, 4)[..., :3]
    results["mean"] = [float(c) for c in rgb.reshape(-1, 3).mean(axis=0)]
    results["std"] = float(rgb.std())
    results["grey"] = [float(c) for c in background.inputs["Color"].default_value[:3]]
    results["objects"] = sorted(o.name for o in bpy.data.objects)


try:
    main()
except Exception:
    results["errors"].append(traceback.format_exc())
with open(os.path.join(OUT, "results.json"), "w") as f:
    json.dump(results, f, indent=2, default=str)
