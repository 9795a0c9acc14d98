"""Render a .blend with Cycles in a process without the add-on; writes the linear pixels to an .npy file.

Usage: python render_without_addon.py -- FILE.blend OUT SAMPLES [FRAME] (OUT.npy, OUT.exr). Seed 3, as the
tests' live renders.
"""
import os
import sys

import bpy
import numpy as np

args = sys.argv[sys.argv.index("--") + 1:]
blend, out, samples = args[0], args[1], int(args[2])
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
if len(args) > 3:
    scene.frame_set(int(args[3]))
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.cycles.use_denoising = False
scene.cycles.use_adaptive_sampling = False
scene.cycles.seed = 3
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.render.filepath = out + ".exr"
bpy.ops.render.render(write_still=True)
image = bpy.data.images.load(out + ".exr")
pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)
np.save(out, pixels)
print("addon loaded:", "curved_glass" in dir(bpy.ops))
sys.stdout.flush()
os._exit(0)
