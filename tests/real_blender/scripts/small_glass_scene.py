# SPDX-License-Identifier: GPL-3.0-or-later
"""A small scene for EEVEE in the real UI: a smooth curved glass "Glass" and three coloured boxes.

    blender -b --factory-startup --python small_glass_scene.py -- OUT.blend

Few materials, so EEVEE's shaders (Material Preview) compile in seconds on
software GL, where the paper room's take minutes. The glass is a
60-degree arc of radius 2 m, 24 smooth columns by 2 rows, seen from 4 m;
the boxes stand behind the camera, so the glass shows them only in its
reflection.
"""

import math
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ui_script import emissive  # noqa: E402

out = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene


for index, (colour, location) in enumerate((((0.9, 0.2, 0.1), (-1.5, -5.5, 1.0)), ((0.1, 0.8, 0.2), (0.0, -6.0, 1.0)),
                                            ((0.1, 0.3, 0.9), (1.5, -5.5, 1.0)))):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=location)
    box = bpy.context.object
    box.name = f"Box {index}"
    box.data.materials.append(emissive(f"Box {index}", colour))

columns, rows, radius, arc, height = 24, 2, 2.0, math.radians(60.0), 2.0
verts = []
for row in range(rows + 1):
    for column in range(columns + 1):
        angle = -arc / 2 + arc * column / columns
        verts.append((radius * math.sin(angle), radius * (1.0 - math.cos(angle)), height * row / rows))
faces = [(r * (columns + 1) + c, r * (columns + 1) + c + 1, (r + 1) * (columns + 1) + c + 1,
          (r + 1) * (columns + 1) + c) for r in range(rows) for c in range(columns)]
mesh = bpy.data.meshes.new("Glass")
mesh.from_pydata(verts, [], faces)
mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
mesh.update()
glass = bpy.data.objects.new("Glass", mesh)
scene.collection.objects.link(glass)

camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
scene.collection.objects.link(camera)
camera.location = (0.0, -4.0, 1.2)
camera.rotation_euler = (math.radians(88.0), 0.0, 0.0)
scene.camera = camera
scene.world = bpy.data.worlds.new("World")
scene.world.color = (0.2, 0.2, 0.2)
scene.render.resolution_x, scene.render.resolution_y = 320, 240
bpy.ops.wm.save_as_mainfile(filepath=out)
