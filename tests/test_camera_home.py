"""Where the facet cameras live: under their glass, in its collection; no collection of the add-on's own.

Blender offers every collection of the file in Add > Collection Instance and
in each collection list: a camera collection of the add-on's own would be
offered there too.
"""

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import mesh_object, scene_with_camera, select_only  # noqa: E402
from surfaces import cylinder_panel, flat_panel  # noqa: E402

FACET_KEY = "curved_glass_facet"
OWNER_KEY = "curved_glass_owner"


def building(two_panes=False):
    """A camera, a box to reflect and curved glass in a collection 'Building' of the user's."""
    scene = scene_with_camera((0.3, -1.0, 1.6))
    house = bpy.data.collections.new("Building")
    scene.collection.children.link(house)
    positions, quads = cylinder_panel(1.0, segments=24)
    glass = [mesh_object("Glass", positions, quads, collection=house)]
    glass[0].location = (0.0, 2.0, 1.5)
    if two_panes:
        positions, quads = flat_panel(width=0.5, height=0.5, nx=1, ny=1, centre=(1.5, 1.0, 1.0))
        glass.append(mesh_object("Pane", positions, quads, collection=house))
    box = mesh_object("Box", [(x, y, z) for z in (0, 1) for y in (-3, -2) for x in (-1, 1)],
                      [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    box.location = (0, 0, 1)
    return scene, house, glass


def facet_cameras():
    return [o for o in bpy.data.objects if FACET_KEY in o.keys()]


def test_cameras_are_hidden_children_of_their_glass_and_no_collection_is_made(addon):
    scene, house, glass = building()
    collections = sorted(c.name for c in bpy.data.collections)
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=5, resolution=16) == {"FINISHED"}
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert sorted(c.name for c in bpy.data.collections) == collections, "nothing new in Collection Instance"
    cams = facet_cameras()
    assert len(cams) == 5
    for cam in cams:
        assert cam.parent == glass[0] and cam.users_collection == (house,)
        assert cam.hide_get() and cam.hide_render and not cam.visible_get()
    # Placed where the virtual cameras are: evaluated (not disabled), their matrices follow.
    bpy.context.view_layer.update()
    placed = {cam.name: cam.matrix_world.translation.copy() for cam in cams}
    assert len({tuple(round(v, 4) for v in t) for t in placed.values()}) == 5
    glass[0].location.y += 0.5  # along the facets' normals: every mirrored eye moves
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    bpy.context.view_layer.update()
    moved = [(cam.matrix_world.translation - placed[cam.name]).length for cam in cams]
    assert min(moved) > 0.1, "the cameras follow the glass"
    # Only user collections can be instanced.
    for name in collections:
        assert bpy.ops.object.collection_instance_add(collection=name) == {"FINISHED"}
    select_only(*glass)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert not facet_cameras()
    assert sorted(c.name for c in bpy.data.collections) == collections


def test_clearing_the_glass_that_holds_a_sets_cameras_hands_them_to_the_rest(addon):
    scene, house, glass = building(two_panes=True)
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=2, resolution=16) == {"FINISHED"}
    cams = {item.camera for obj in glass for item in obj.curved_glass.facet_data}
    holder = next(iter(cams)).parent
    rest = next(o for o in glass if o != holder)
    still = {item.camera for item in rest.curved_glass.facet_data}
    select_only(holder)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert set(facet_cameras()) == still
    assert all(cam.parent == rest for cam in still)
    select_only(rest)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert not facet_cameras()


def make_legacy(scene, glass):
    """The layout that files saved by earlier versions hold: a camera collection per set, under the scene."""
    legacy = bpy.data.collections.new(f"{glass.name} Reflection Cameras")
    legacy[OWNER_KEY] = glass.name
    scene.collection.children.link(legacy)
    for item in glass.curved_glass.facet_data:
        cam = item.camera
        if cam.name not in legacy.objects:
            legacy.objects.link(cam)
            for other in list(cam.users_collection):
                if other != legacy:
                    other.objects.unlink(cam)
            cam.parent = None
    glass.curved_glass.collection = legacy
    return legacy


def test_a_file_with_an_earlier_versions_camera_collection_is_folded_in(addon, tmp_path):
    scene, house, glass = building()
    collections = sorted(c.name for c in bpy.data.collections)
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=16) == {"FINISHED"}
    make_legacy(scene, glass[0])
    path = tmp_path / "earlier.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))  # the add-on's load handler folds the collection in
    glass = bpy.data.objects["Glass"]
    assert sorted(c.name for c in bpy.data.collections) == collections
    assert glass.curved_glass.collection is None
    cams = facet_cameras()
    assert len(cams) == 4 and all(c.parent == glass and c.hide_get() for c in cams)
    assert {item.camera for item in glass.curved_glass.facet_data} == set(cams)
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert not facet_cameras()


def test_an_earlier_versions_collection_is_folded_in_at_the_first_update_too(addon):
    # Enabling the add-on after the file was opened runs no load handler.
    scene, house, glass = building()
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=3, resolution=16) == {"FINISHED"}
    legacy_name = make_legacy(scene, glass[0]).name
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert legacy_name not in bpy.data.collections
    assert all(c.parent == glass[0] for c in facet_cameras()) and len(facet_cameras()) == 3


def test_clearing_glass_of_an_earlier_version_leaves_nothing(addon):
    scene, house, glass = building()
    collections = sorted(c.name for c in bpy.data.collections)
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=3, resolution=16) == {"FINISHED"}
    make_legacy(scene, glass[0])
    # Cleared before any update folded the earlier layout in.
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert not facet_cameras()
    assert sorted(c.name for c in bpy.data.collections) == collections


def test_deleting_glass_of_an_earlier_version_leaves_nothing(addon):
    from curved_glass_reflections.scene import leftovers

    scene, house, glass = building()
    collections = sorted(c.name for c in bpy.data.collections)
    select_only(*glass)
    assert bpy.ops.curved_glass.facetize(facets=3, resolution=16) == {"FINISHED"}
    make_legacy(scene, glass[0])
    bpy.data.objects.remove(glass[0])
    assert leftovers.remove_leftovers(scene) == (3, 1)
    assert not facet_cameras()
    assert sorted(c.name for c in bpy.data.collections) == collections
