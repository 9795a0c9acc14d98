"""Exact where curved glass meets another surface: the foot of glass standing on a floor.

The reflected rays of the glass's lowest texels meet the floor within a
centimetre. Beyond the foot each pane image shows the sky (its clip at the
pane's plane cuts the floor off, and seen at a grazing angle one texel of the
floor spans a hundredth of its depth): a line of the world's colour showed
along the foot (a newcomer's report, 2026-12-24).
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
bmesh = pytest.importorskip("bmesh")

from blender_support import fresh_file, select_only  # noqa: E402

FLOOR = (0.15, 0.1, 0.05)
WORLD = (0.35, 0.45, 0.6)


def _glass_on_a_floor(flipped):
    """A half cylinder (R = 1 m, 2 m tall, one row of 24 quads, smooth) standing on an emissive floor."""
    from curved_glass_reflections.benchmark.imaging import emission_material

    fresh_file()
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = WORLD
    bpy.ops.mesh.primitive_plane_add(size=14.0)
    bpy.context.object.data.materials.append(emission_material("Floor", FLOOR))
    for i in range(8):  # something to reflect above the floor
        a = 2.0 * math.pi * i / 8
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(4.5 * math.cos(a), 4.5 * math.sin(a), 1.2))
        bpy.context.object.scale = (0.5, 0.5, 2.4)
        bpy.context.object.data.materials.append(emission_material(f"Post {i}", (0.9, 0.2 + 0.1 * i, 0.1)))
    bpy.ops.mesh.primitive_cylinder_add(vertices=48, radius=1.0, depth=2.0, end_fill_type="NOTHING",
                                        location=(0.0, 0.0, 1.0))
    glass = bpy.context.object
    mesh = bmesh.new()
    mesh.from_mesh(glass.data)
    bmesh.ops.delete(mesh, geom=[f for f in mesh.faces if f.calc_center_median().y > 0], context="FACES")
    if flipped:
        bmesh.ops.reverse_faces(mesh, faces=mesh.faces[:])
    mesh.to_mesh(glass.data)
    mesh.free()
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.6, -3.6, 1.5)
    direction = glass.location - camera.location
    camera.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    camera.data.lens = 30.0
    scene.camera = camera
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    return scene, glass


@pytest.mark.parametrize("flipped", [False, True])
def test_the_foot_of_curved_glass_on_a_floor_reflects_the_floor(addon, flipped):
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.update import update_glass

    scene, glass = _glass_on_a_floor(flipped)
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=8, resolution=128) == {"FINISHED"}
    glass.curved_glass.correction = "PIXEL"
    # Drawn as for a render: the Render anti-aliasing draws Exact's panes at twice the scale.
    update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    state = RUNTIME.previous[glass.curved_glass.image.name][2]
    points, pixels = state.surface.points, state.pixels[..., :3]
    on_glass = points[..., 3] > 0.5
    # The lowest row: a pane's 256 rows (Resolution 128 at twice the scale) over 2 m, centred half a texel up.
    foot = on_glass & (points[..., 2] < 2.0 / 256)
    worldly = np.abs(pixels - np.array(WORLD)).max(axis=-1) < 0.1
    floor_far = np.abs(pixels[foot] - np.array(FLOOR)).max(axis=-1)
    print(f"\nthe foot's {foot.sum()} texels: {worldly[foot].sum()} show the world, a median "
          f"{np.median(floor_far):.3f} off the floor's colour; {worldly[on_glass & ~foot].mean():.4f} of the rest "
          f"of the glass shows it")
    assert foot.sum() >= 400
    # Before the near samples and the start read against its next texels, 35 of the 400 (9 %) showed the world.
    assert worldly[foot].mean() < 0.02
    assert np.median(floor_far) < 0.05
