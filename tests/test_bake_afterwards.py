"""After a bake: the glass says it shows its bake, Facetize brings the live image back, Clear takes the bake's too."""

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import facetized_room, image_pixels, select_only  # noqa: E402


def _baked(tmp_path):
    from curved_glass_reflections.scene import bake

    scene, glass = facetized_room()
    bake.bake_sequence(scene, range(1, 3), str(tmp_path))
    return scene, glass


def test_update_after_a_bake_says_the_glass_shows_it(addon, tmp_path, capfd):
    from curved_glass_reflections.scene import material

    scene, glass = _baked(tmp_path)
    baked = material.shown_bake(glass.curved_glass.material)
    assert baked is not None and baked.source == "SEQUENCE"
    baked_name = baked.name
    select_only(glass)
    capfd.readouterr()
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    printed = capfd.readouterr().out
    assert "Warning: 'Glass' shows its baked frames" in printed and "facetize it again" in printed, printed
    # Facetize again: new panes, whose coordinates are not the baked frames', show the live image.
    assert bpy.ops.curved_glass.facetize(facets=6, resolution=32) == {"FINISHED"}
    assert material.shown_bake(glass.curved_glass.material) is None
    assert baked_name not in bpy.data.images, "the bake's image was left in the file without users"
    node = glass.curved_glass.material.node_tree.nodes[material.IMAGE_NODE]
    assert node.image == glass.curved_glass.image and image_pixels(node.image).std() > 0.01
    capfd.readouterr()
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    printed = capfd.readouterr().out
    assert "Updated 1 glass" in printed and "baked" not in printed, printed


def test_clear_after_a_bake_leaves_nothing_of_it(addon, tmp_path):
    scene, glass = _baked(tmp_path)
    files = sorted(p.name for p in tmp_path.iterdir())
    select_only(glass)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    left = [image.name for image in bpy.data.images if image.users == 0 or "Reflection" in image.name]
    assert not left, f"Clear left images behind: {left}"
    assert sorted(p.name for p in tmp_path.iterdir()) == files, "Clear removed the baked files themselves"
