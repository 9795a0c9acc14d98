"""The curvature section's scenes: smooth curved glass in the paper's room, a convex panel, the street façade.

Each builder takes the glass's columns and rows (a cylinder is straight along
its height, so one row of quads is the same surface as many rows) and the
render size, and returns (scene, glass).
"""

import math

import bpy
import numpy as np

from .. import sample_scenes
from ..sample_scenes import facade
from . import cases

CONVEX_RADIUS = 1.2
CONVEX_ARC = math.radians(90.0)
CONVEX_DISTANCE = 3.0
ORTHOGRAPHIC_WIDTH = 3.0  # metres the orthographic camera shows across


def build_convex_panel(columns, rows, size):
    """The paper room with its window glass replaced by a convex panel facing the camera."""
    scene, built = cases.build_room(None, emission_only=True, segments=1, size=size)
    old = built["glass"]
    glass_material = old.material_slots[0].material if old.material_slots else None
    bpy.data.objects.remove(old)
    cam = scene.camera
    cam.location.y -= 1.5  # room for 3 m of view inside the 4 m room
    bpy.context.view_layer.update()
    eye = np.array(cam.location)
    forward = np.array(cam.matrix_world.to_3x3().col[2]) * -1.0
    forward[2] = 0.0
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, (0.0, 0.0, 1.0))
    axis = eye + forward * (CONVEX_DISTANCE + CONVEX_RADIUS)
    angles = np.linspace(-CONVEX_ARC / 2, CONVEX_ARC / 2, columns + 1)
    height, base = 1.0, eye[2] - 0.5
    positions = [tuple(axis - forward * CONVEX_RADIUS * math.cos(a) + side * CONVEX_RADIUS * math.sin(a)
                       + (0.0, 0.0, base + height * r / rows - axis[2]))
                 for r in range(rows + 1) for a in angles]
    faces = [(r * (columns + 1) + i + 1, r * (columns + 1) + i, (r + 1) * (columns + 1) + i,
              (r + 1) * (columns + 1) + i + 1) for r in range(rows) for i in range(columns)]
    mesh = bpy.data.meshes.new("Convex Panel")
    mesh.from_pydata(positions, [], faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    if glass_material is not None:
        mesh.materials.append(glass_material)
    mesh.update()
    # Faces wound towards the camera, so the glass is seen from its front.
    normal = np.array(mesh.polygons[len(mesh.polygons) // 2].normal)
    if normal @ forward > 0:
        mesh.flip_normals()
    glass = bpy.data.objects.new("Convex Panel", mesh)
    scene.collection.objects.link(glass)
    return scene, glass


def build_orthographic_panel(columns, rows, size):
    """The convex panel seen by an orthographic camera along the same axis: an elevation of curved glass."""
    scene, glass = build_convex_panel(columns, rows, size)
    scene.camera.data.type = "ORTHO"
    scene.camera.data.ortho_scale = ORTHOGRAPHIC_WIDTH
    return scene, glass


def build_street_facade(columns, rows, size, floors=2):
    """The façade sample seen from the street, its curved curtain wall made one smooth glass.

    The cylinder is the sample's (radius 12 m, 60 degrees, bulging towards the
    street) over `floors` floors; the flat wall is left out.
    """
    cases.fresh_file()
    built = sample_scenes.build("facade", panels_x=4, floors=floors, flat_panels_x=0, emission_only=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    cases.set_update_options(scene, True)
    glass_material = built["glass"][0].material_slots[0].material
    for panel in built["glass"]:
        bpy.data.objects.remove(panel)
    bpy.context.view_layer.update()
    top = floors * facade.FLOOR_HEIGHT
    angles = np.linspace(-facade.CURTAIN_ARC / 2, facade.CURTAIN_ARC / 2, columns + 1)
    positions = [facade.curtain_point(a, top * r / rows) for r in range(rows + 1) for a in angles]
    faces = [(r * (columns + 1) + i, r * (columns + 1) + i + 1, (r + 1) * (columns + 1) + i + 1,
              (r + 1) * (columns + 1) + i) for r in range(rows) for i in range(columns)]
    mesh = bpy.data.meshes.new("Curtain Wall")
    mesh.from_pydata(positions, [], faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.materials.append(glass_material)
    mesh.update()
    if mesh.polygons[0].normal.y > 0:  # face the street (-Y)
        mesh.flip_normals()
    glass = bpy.data.objects.new("Curtain Wall", mesh)
    scene.collection.objects.link(glass)
    return scene, glass


def room_case(radius, columns, rows, size):
    """The paper's room with an R = radius cm window of smooth glass, columns x rows quads."""
    scene, built = cases.build_room(radius, emission_only=True, segments=columns, size=size, smooth=True,
                                    rows=rows)
    return scene, built["glass"]
