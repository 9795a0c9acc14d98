# SPDX-License-Identifier: GPL-3.0-or-later
"""What `curved_glass sample paper_room --facetize` is meant to do, done from
a script on a sample written without --facetize (tests/real_blender/
test_batch.py falls back to this while the CLI flag fails).

    blender -b SAMPLE.blend --python facetize_sample.py -- OUT.blend FACETS RESOLUTION
"""

import sys

import bpy

out, facets, resolution = sys.argv[sys.argv.index("--") + 1:][:3]
scene = bpy.context.scene
glass = bpy.data.objects["Glass"]
for obj in bpy.context.view_layer.objects:
    obj.select_set(obj == glass)
bpy.context.view_layer.objects.active = glass
result = bpy.ops.curved_glass.facetize(facets=int(facets), resolution=int(resolution))
if result != {"FINISHED"}:
    raise SystemExit(f"facetize returned {result}")
scene.curved_glass.live = True
bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, copy=True)
print("CGR_FACETIZED", len(glass.curved_glass.facet_data))
