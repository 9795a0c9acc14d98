"""Copied glass becomes glass of its own (scene/glass_copies.py): Duplicate (Shift+D) and a scene's Full Copy.

Found by a newcomer run: a Shift+D copy joined the original's set, took its tiles and cameras, and each
reflected worse (22.4 and 21.2 dB against 30.3 and 29.8 facetized apart); a Full Copy scene's updates
overwrote the original scene's atlas.
"""

import numpy as np
import pytest


def _setup():
    bpy = pytest.importorskip("bpy")
    from blender_support import facetized_room
    from curved_glass_reflections.scene.update import update_all

    scene, glass = facetized_room(facets=8, resolution=32)
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    return bpy, scene, glass, update_all


def _cameras(obj):
    return {item.camera.name for item in obj.curved_glass.facet_data if item.camera is not None}


def _atlas(obj):
    from blender_support import image_pixels

    return image_pixels(obj.curved_glass.image).copy()


def test_a_duplicate_reflects_as_glass_facetized_on_its_own_and_leaves_the_original_alone(addon):
    """Shift+D, the copy moved out of the room: after an update the copy has its own set, atlas, material and
    cameras, the original's atlas, cameras and material are as they were, and the copy's atlas is the one a
    Facetize of the copy alone then draws."""
    bpy, scene, glass, update_all = _setup()
    from blender_support import select_only

    before, cameras, mat = _atlas(glass), _cameras(glass), glass.curved_glass.material
    select_only(glass)
    assert bpy.ops.object.duplicate() == {"FINISHED"}
    copy = bpy.context.view_layer.objects.active
    assert copy != glass and copy.curved_glass.set_id == glass.curved_glass.set_id  # as Blender copies it
    copy.location.x += 40.0  # out of the room: it shows in none of the original's panes
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    own = copy.curved_glass
    assert own.set_id != glass.curved_glass.set_id and own.glass_id != glass.curved_glass.glass_id
    assert own.image is not None and own.image != glass.curved_glass.image
    assert own.material is not None and own.material != mat
    assert all(slot.material == own.material for slot in copy.material_slots)
    assert all(slot.material == mat for slot in glass.material_slots) and glass.curved_glass.material == mat
    assert _cameras(glass) == cameras and all(bpy.data.objects[n].parent == glass for n in cameras)
    assert len(_cameras(copy)) == len(cameras) and not _cameras(copy) & cameras
    assert np.array_equal(_atlas(glass), before)
    drawn = _atlas(copy)
    assert not np.array_equal(drawn, before)  # it sees other things: its own reflection
    select_only(copy)
    assert bpy.ops.curved_glass.facetize(facets=8, resolution=32) == {"FINISHED"}
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    assert np.abs(_atlas(copy) - drawn).max() <= 1e-6
    assert np.array_equal(_atlas(glass), before) and _cameras(glass) == cameras


def test_a_full_copy_scenes_updates_leave_the_original_scenes_atlas_alone(addon):
    """Scene > New > Full Copy, its camera moved: updating the copy scene gives its glass its own atlas and material
    and changes nothing of the original's; Clear on the copy leaves nothing of its own behind."""
    bpy, scene, glass, update_all = _setup()
    before, mat = _atlas(glass), glass.curved_glass.material
    images, materials = set(bpy.data.images.keys()), set(bpy.data.materials.keys())
    assert bpy.ops.scene.new(type="FULL_COPY") == {"FINISHED"}
    other = bpy.context.scene
    assert other != scene
    copy = next(o for o in other.objects if o.curved_glass.is_facetized)
    assert copy != glass and copy.curved_glass.image == glass.curved_glass.image  # as Blender copies it
    other.camera.location.x += 0.4
    update_all(other, bpy.context.evaluated_depsgraph_get())
    assert copy.curved_glass.image != glass.curved_glass.image and copy.curved_glass.material != mat
    assert np.array_equal(_atlas(glass), before)
    assert not np.array_equal(_atlas(copy), before)
    assert not _cameras(copy) & _cameras(glass) and all(bpy.data.objects[n].parent == glass for n in _cameras(glass))
    bpy.context.window.scene = scene  # its depsgraph is the one updated
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    assert np.array_equal(_atlas(glass), before)
    from curved_glass_reflections.scene.facetize import clear_glass

    own_image, own_material = copy.curved_glass.image.name, copy.curved_glass.material.name
    own_cameras, cameras = _cameras(copy), _cameras(glass)
    clear_glass(copy, other)
    assert own_image not in bpy.data.images and own_material not in bpy.data.materials
    assert not own_cameras & set(bpy.data.objects.keys()) and _cameras(glass) == cameras
    assert set(bpy.data.images.keys()) == images and glass.curved_glass.material == mat
    assert np.array_equal(_atlas(glass), before)


def test_a_linked_duplicate_is_refused_until_it_has_a_mesh_of_its_own_then_separated(addon):
    """Alt+D shares the mesh, and with it the panes: not separated (updates refuse it); given its own mesh (Make
    Single User), the next update gives it a set and atlas of its own, the original's atlas as it was."""
    bpy, scene, glass, update_all = _setup()
    from blender_support import select_only

    before = _atlas(glass)
    select_only(glass)
    assert bpy.ops.object.duplicate(linked=True) == {"FINISHED"}
    copy = bpy.context.view_layer.objects.active
    copy.location.x += 40.0
    errors = update_all(scene, bpy.context.evaluated_depsgraph_get())
    assert "shares its mesh" in (errors.get(copy.name) or ""), errors
    assert copy.curved_glass.set_id == glass.curved_glass.set_id and copy.curved_glass.image == glass.curved_glass.image
    copy.data = copy.data.copy()  # Object > Relations > Make Single User > Object & Data
    errors = update_all(scene, bpy.context.evaluated_depsgraph_get())
    assert not any(errors.values()), errors
    assert copy.curved_glass.set_id != glass.curved_glass.set_id and copy.curved_glass.image != glass.curved_glass.image
    assert np.array_equal(_atlas(glass), before)


def test_clear_of_a_linked_duplicate_or_its_original_is_refused_and_changes_nothing(addon):
    """Found by a newcomer run: Clear of an Alt+D copy took the shared mesh's UV map, facets and material, and
    the original showed no reflection (35.7 against 14.9 dB); Clear of the original moved its cameras to the
    copy. Either alone is refused, nothing changed (both together clear: tests/test_hostile_input.py); given its
    own mesh, the copy clears alone."""
    bpy, scene, glass, update_all = _setup()
    from blender_support import select_only
    from curved_glass_reflections.scene import mesh_io

    select_only(glass)
    assert bpy.ops.object.duplicate(linked=True) == {"FINISHED"}
    copy = bpy.context.view_layer.objects.active
    mesh, cameras, mat = glass.data, _cameras(glass), glass.curved_glass.material
    parents = {name: bpy.data.objects[name].parent for name in cameras}
    counts = (len(bpy.data.objects), len(bpy.data.images), len(bpy.data.materials))
    for target in (copy, glass):
        select_only(target)
        with pytest.raises(RuntimeError, match="shares its mesh"):
            bpy.ops.curved_glass.clear()
        assert (len(bpy.data.objects), len(bpy.data.images), len(bpy.data.materials)) == counts
        assert mesh.uv_layers.get(mesh_io.UV_MAP) is not None and mesh.attributes.get(mesh_io.FACET_ATTRIBUTE)
        assert all(slot.material == mat for slot in glass.material_slots)
        assert _cameras(glass) == cameras and {n: bpy.data.objects[n].parent for n in cameras} == parents
        assert len(copy.curved_glass.facet_data) and len(glass.curved_glass.facet_data)
    copy.data = copy.data.copy()  # Object > Relations > Make Single User > Object & Data
    select_only(copy)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert mesh.uv_layers.get(mesh_io.UV_MAP) is not None and _cameras(glass) == cameras
    assert not update_all(scene, bpy.context.evaluated_depsgraph_get()).get(glass.name)


def test_clear_of_glass_sharing_its_mesh_with_glass_in_another_scene_says_where_that_is(addon):
    """A second newcomer run: the copy linked into another scene only, Clear said to select both, which cannot be
    done there. It names that scene and says to give the glass a mesh of its own."""
    bpy, scene, glass, update_all = _setup()
    from blender_support import select_only

    other_scene = bpy.data.scenes.new("Site B")
    copy = glass.copy()  # a linked duplicate: the same mesh, its settings copied
    other_scene.collection.objects.link(copy)
    select_only(glass)
    with pytest.raises(RuntimeError, match="in the scene 'Site B', so give 'Glass' a mesh of its own"):
        bpy.ops.curved_glass.clear()
    assert len(glass.curved_glass.facet_data) and copy.data == glass.data
