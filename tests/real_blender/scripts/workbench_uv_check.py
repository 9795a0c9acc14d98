# SPDX-License-Identifier: GPL-3.0-or-later
"""Render frame 1 with Workbench (texture colour) twice: as the file is, and
with the add-on's UV map made the glass's active one.

Workbench maps images with the mesh's active UV map (it does not evaluate
the material's UV Map node), so the two renders match only if what
Workbench shows is the mapped reflection, as scene/material.py promises.

    blender -b scene.blend --python workbench_uv_check.py -- OUT_DIR
"""

import json
import os
import sys

import bpy

out_dir = sys.argv[sys.argv.index("--") + 1]
scene = bpy.context.scene
scene.frame_set(1)
mesh = bpy.data.objects["Glass"].data
info = {"uv_layers": [[layer.name, layer.active, layer.active_render] for layer in mesh.uv_layers]}


def render(name):
    scene.render.filepath = os.path.join(out_dir, name)
    bpy.ops.render.render(write_still=True)
    return scene.render.filepath


info["as_is"] = render("as_is.png")
own = mesh.uv_layers.get("ReflectionUV")  # scene/mesh_io.py UV_MAP
info["has_reflection_uv"] = own is not None
if own is not None:
    mesh.uv_layers.active = own
    mesh.update()  # without it the render reuses the GPU batches of the first
    info["reflection_uv"] = render("reflection_uv.png")
with open(os.path.join(out_dir, "uv_check.json"), "w") as f:
    json.dump(info, f, indent=2)
