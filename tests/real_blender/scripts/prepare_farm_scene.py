# SPDX-License-Identifier: GPL-3.0-or-later
"""Make the facetized sample tiny for the farm test (test_farm_real.py).

    blender -b FACETIZED.blend --python prepare_farm_scene.py

64x48 pixels, Cycles on the CPU with 2 samples and no denoising, and live
updates at the bake's full quality (no culling, level of detail or dirty
tracking), so a live render and a baked one draw the same atlas. Saves in place.
"""

import bpy

scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 2
scene.cycles.use_denoising = False
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
settings = scene.curved_glass
settings.use_culling = settings.use_lod = settings.use_dirty = False
bpy.ops.wm.save_mainfile()
