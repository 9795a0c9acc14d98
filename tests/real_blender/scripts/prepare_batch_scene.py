# SPDX-License-Identifier: GPL-3.0-or-later
"""Turn the facetized sample into the files test_batch.py renders.

    blender -b FACETIZED.blend --python prepare_batch_scene.py -- OUT_DIR

Writes, in OUT_DIR:

* scene.blend: Workbench, Solid shading with texture colour (the reflection
  atlas shows through the glass material's image node; EEVEE's first render
  takes most of a minute on software GL), live updates on, as in the file;
* static.blend: the same with live updates off, so renders show the atlas
  saved in the file (frame 1's, drawn with the Render anti-aliasing) whatever
  the frame;
* scene.json: the glass's bounding box on the rendered image, in pixels
  (x0, y0, x1, y1 inclusive, y from the top), the resolution and frame range.
"""

import json
import os
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view

out_dir = sys.argv[sys.argv.index("--") + 1]
scene = bpy.context.scene
scene.render.engine = "BLENDER_WORKBENCH"
shading = scene.display.shading
shading.light = "FLAT"
shading.color_type = "TEXTURE"
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGB"
# The viewport draws as a render does (the glass's Render anti-aliasing): the live frame change
# below leaves the atlas a render of frame 1 would draw, which static.blend keeps.
settings = bpy.data.objects["Glass"].curved_glass
settings.viewport_anti_aliasing = settings.render_anti_aliasing
scene.frame_set(1)

r = scene.render
width = int(r.resolution_x * r.resolution_percentage / 100)
height = int(r.resolution_y * r.resolution_percentage / 100)
glass = bpy.data.objects["Glass"]
depsgraph = bpy.context.evaluated_depsgraph_get()
evaluated = glass.evaluated_get(depsgraph)
mesh = evaluated.to_mesh()
xs, ys = [], []
for vertex in mesh.vertices:
    co = world_to_camera_view(scene, scene.camera, evaluated.matrix_world @ vertex.co)
    xs.append(co.x * width)
    ys.append((1.0 - co.y) * height)
evaluated.to_mesh_clear()
box = [max(0, int(min(xs))), max(0, int(min(ys))),
       min(width - 1, int(max(xs))), min(height - 1, int(max(ys)))]

info = {
    "resolution": [width, height],
    "glass_box": box,
    "frame_range": [scene.frame_start, scene.frame_end],
    "live": bool(scene.curved_glass.live),
    "facets": len(glass.curved_glass.facet_data),
    "uv_layers": [[layer.name, layer.active, layer.active_render] for layer in glass.data.uv_layers],
}


def save(name):
    """Save a copy; True when the reflection atlas went into it packed."""
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out_dir, name), check_existing=False, copy=True)
    image = glass.curved_glass.image
    return image is not None and image.packed_file is not None


# Each save right after a frame change: the add-on's save handler packs the
# atlas, and it keeps it packed only when the atlas was redrawn since the
# last save (see test_batch.py::test_resave_keeps_reflection_atlas).
scene.curved_glass.live = False
info["static_atlas_packed"] = save("static.blend")
scene.curved_glass.live = True
scene.frame_set(1)  # live: redraws the atlas
info["scene_atlas_packed"] = save("scene.blend")
with open(os.path.join(out_dir, "scene.json"), "w") as f:
    json.dump(info, f, indent=2)
print("CGR_PREPARED", json.dumps(info))
