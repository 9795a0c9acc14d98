"""A scene camera with a scale, as a model imported under a scaled root (FBX, IFC) has one.

Found by a look at CAD imports (helper 23): everything under an empty
scaled 0.01, the camera too. Blender renders from the camera's matrix
without its scale, but the reflections were planned with it: the view
put every pane past the clipping, all were culled as off-screen, and the
glass showed the world colour (Exact 21.3 dB against Cycles' mirror,
39.6 with the camera unscaled). With culling off the panes were drawn but
the status still said they were culled.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import emission_material, image_pixels, mesh_object, scene_with_camera, select_only  # noqa: E402
from surfaces import cylinder_panel, flat_panel  # noqa: E402


def _scene():
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    for k, (x, colour) in enumerate(((-1.5, (0.9, 0.2, 0.1)), (1.2, (0.1, 0.8, 0.3)))):
        box, quads = flat_panel(width=0.8, height=2.0, nx=1, ny=1, centre=(x, -4.0, 0.5), normal=(0, 1, 0))
        mesh_object(f"Board {k}", box, quads, material=emission_material(f"Board {k}", colour))
    positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=16, axis=(0, 0, 1),
                                      centre=(0.0, 0.0, 0.3), concave=False)
    glass = mesh_object("Glass", positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1])
    # Every update draws every pane: the scaled camera's is compared with the unscaled one's.
    scene.curved_glass.use_dirty = False
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=64) == {"FINISHED"}
    return scene, glass


def _update(scene, glass):
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.update import update_all

    update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    return image_pixels(glass.curved_glass.image), RUNTIME.stats_for(glass.name)


@pytest.mark.parametrize("scale", [0.01, 100.0, -1.0])
def test_a_scaled_camera_reflects_as_the_same_camera_unscaled(addon, scale):
    from curved_glass_reflections.scene.eye import camera_eye

    scene, glass = _scene()
    unscaled, stats = _update(scene, glass)
    unscaled_view = camera_eye(scene, bpy.context.evaluated_depsgraph_get()).view_projection
    assert stats.rendered == stats.groups and "culled" not in stats.status
    root = bpy.data.objects.new("Import Root", None)
    scene.collection.objects.link(root)
    root.location = scene.camera.location
    scene.camera.parent = root
    scene.camera.location = (0.0, 0.0, 0.0)
    root.scale = (scale, scale, scale) if scale > 0 else (1.0, 1.0, 1.0)
    if scale < 0:
        # Mirrored along its own x: Blender renders the mirrored view, its axes kept.
        scene.camera.scale = (-1.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    assert abs(np.linalg.norm(np.array(scene.camera.matrix_world)[:3, 0]) - abs(scale)) < 1e-6
    # Mirrored, the view is mirrored as Blender renders it; scaled, it is the same view.
    mirror = np.diag((-1.0, 1.0, 1.0, 1.0)) if scale < 0 else np.identity(4)
    view = camera_eye(scene, bpy.context.evaluated_depsgraph_get()).view_projection
    np.testing.assert_allclose(view, unscaled_view @ mirror, atol=1e-5)
    scaled, stats = _update(scene, glass)
    print(f"\ncamera scaled {scale}: {stats.status}")
    assert stats.rendered == stats.groups and "culled" not in stats.status, stats.status
    assert np.abs(scaled - unscaled).max() < 1e-4


def test_panes_drawn_with_culling_off_are_not_said_to_be_culled(addon):
    scene, glass = _scene()
    # The camera turned away: every pane lies off-screen.
    scene.camera.rotation_euler[2] = np.pi
    scene.curved_glass.use_culling = True
    _pixels, stats = _update(scene, glass)
    assert stats.rendered == 0 and "culled: 4 off-screen" in stats.status, stats.status
    scene.curved_glass.use_culling = False
    _pixels, stats = _update(scene, glass)
    assert stats.rendered == stats.groups and "culled" not in stats.status, stats.status
