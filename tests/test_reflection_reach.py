"""How far reflections reach: the whole scene, whatever the camera's Clip End (core.eye.reflection_far).

A render clips only what its camera sees directly: Cycles' mirror shows a
tower 300 m away though the camera's Clip End is Blender's default 100 m.
"""

import numpy as np
import pytest

from curved_glass_reflections.core import eye as core_eye


def test_reflection_far_reaches_every_point_of_the_box_from_every_mirrored_eye():
    """Random eyes, boxes and pane planes: an eye's reach (Eye.reaching) holds the distance from each mirrored eye to
    every corner of the box, rounded up to a power of two (less than twice it), and never less than MIN_FAR."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        low = rng.uniform(-5000, 0, 3)
        high = low + rng.uniform(0.1, 8000, 3)
        location = rng.uniform(-9000, 9000, 3)
        planes = []
        for _plane in range(rng.integers(1, 5)):
            normal = rng.normal(size=3)
            planes.append((rng.uniform(low, high), normal / np.linalg.norm(normal)))
        eye = core_eye.Eye(location, np.eye(4), (10, 10), core_eye.MIN_FAR, core_eye.CAMERA, "test")
        far = eye.reaching(low, high, planes).far
        corners = np.array(np.meshgrid(*zip(low, high), indexing="ij")).reshape(3, -1).T
        mirrored = [location - 2.0 * ((location - point) @ normal) * normal for point, normal in planes]
        needed = max(np.linalg.norm(corners - m, axis=1).max() for m in mirrored)
        assert needed <= far
        assert far == core_eye.MIN_FAR or (far < 2.0 * needed and np.log2(far) == int(np.log2(far)))
    eye = core_eye.Eye(np.zeros(3), np.eye(4), (10, 10), core_eye.MIN_FAR, core_eye.CAMERA, "test")
    assert eye.reaching(None, None, [(np.zeros(3), np.array((0.0, 0.0, 1.0)))]) is eye
    assert eye.reaching(np.zeros(3), np.ones(3), []) is eye  # no pane: nothing to see
    assert core_eye.reflection_far([np.zeros(3)], np.zeros(3), np.full(3, np.inf)) == core_eye.MIN_FAR


def _tower_scene(bpy, clip_end, distance):
    """A 4 x 3 m flat window at y = 0, the camera 6 m before it looking at it (Clip End clip_end), a red tower distance
    behind the camera (300 m: 120 m wide, 200 m tall; further, as large in the view), a dark world; the glass
    facetized into 2 panes of 32 px. Returns (scene, glass, tower)."""
    from blender_support import emission_material, mesh_object, scene_with_camera, select_only

    scene = scene_with_camera((0.0, -6.0, 1.5))
    scene.camera.data.clip_end = clip_end
    world = bpy.data.worlds.new("Dark")
    world.color = (0.02, 0.02, 0.02)
    scene.world = world
    glass = mesh_object("Glass", [(-2, 0, 0), (2, 0, 0), (2, 0, 3), (-2, 0, 3)], [(0, 1, 2, 3)])
    red = emission_material("Tower", (1.0, 0.0, 0.0))
    k = distance / 300.0
    tower = mesh_object("Tower", [(x * k, y * k, z * k) for z in (0, 200) for y in (-320, -300) for x in (-60, 60)],
                        [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)],
                        material=red)
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=2, resolution=32) == {"FINISHED"}
    return scene, glass, tower


@pytest.mark.parametrize("clip_end, distance", [(100.0, 300.0), (10.0, 300.0), (100.0, 3000.0)])
def test_a_tower_beyond_the_cameras_clip_end_is_reflected(addon, clip_end, distance):
    """The tower, 300 m behind a camera that sees 100 m (Blender's default) or 10 m, or 3 km behind it (past the
    cameras' least reach, core.eye.MIN_FAR), fills a fifth or more of the glass's image, which it leaves once hidden;
    the camera's Clip End changes nothing."""
    bpy = pytest.importorskip("bpy")
    from blender_support import image_pixels
    from curved_glass_reflections.scene.update import update_glass

    scene, glass, tower = _tower_scene(bpy, clip_end, distance)
    update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    shown = image_pixels(glass.curved_glass.image).copy()
    far = scene.camera.data.clip_end
    scene.camera.data.clip_end = 50000.0
    update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    assert np.array_equal(image_pixels(glass.curved_glass.image), shown)
    scene.camera.data.clip_end = far
    tower.hide_render = tower.hide_viewport = True
    update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    hidden = image_pixels(glass.curved_glass.image).copy()
    red = (shown[..., 0] > 0.2) & (shown[..., 1] < 0.05)
    print(f"\nclip end {clip_end} m, the tower {distance} m away: {red.mean():.0%} of the glass's image shows the tower; hidden: "
          f"{((hidden[..., 0] > 0.2) & (hidden[..., 1] < 0.05)).mean():.0%}")
    assert red.mean() > 0.2
    assert not ((hidden[..., 0] > 0.2) & (hidden[..., 1] < 0.05)).any()
