"""Glass linked from another file (File > Link), and its library overrides.

A newcomer's run: Clear on linked glass deleted the linked file's reflection
cameras, then failed with a traceback (a linked object's material slots are
read-only), and every later Update made one more orphan camera; a library
override was refused as "a linked duplicate" of its own hidden original.
"""

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, select_only  # noqa: E402

from curved_glass_reflections.scene.glass_objects import FACET_CAMERA_KEY  # noqa: E402
from curved_glass_reflections.scene.runtime import RUNTIME  # noqa: E402

COLLECTION = "Site"


@pytest.fixture
def library(addon, tmp_path):
    """A file whose collection 'Site' holds facetized glass, its cameras and the room."""
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=24)
    scene = bpy.context.scene
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=6, resolution=32) == {"FINISHED"}
    site = bpy.data.collections.new(COLLECTION)
    for child in list(scene.collection.children):
        site.children.link(child)
        scene.collection.children.unlink(child)
    for obj in list(scene.collection.objects):
        site.objects.link(obj)
        scene.collection.objects.unlink(obj)
    scene.collection.children.link(site)
    built["glass"].curved_glass.image.pack()
    path = tmp_path / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path, built["glass"].name


def _open_linking(path, instance):
    """A new file linking the library's collection, its camera the scene's."""
    fresh_file()
    bpy.ops.wm.link(directory=str(path) + "/Collection/", filename=COLLECTION, instance_collections=instance)
    scene = bpy.context.scene
    scene.camera = next(o for o in bpy.data.objects if o.type == "CAMERA" and FACET_CAMERA_KEY not in o.keys())
    return scene


def _glass(scene):
    return [o for o in scene.objects if o.type == "MESH" and len(o.curved_glass.facet_data)]


def _facet_cameras(glass):
    return [item.camera.name if item.camera is not None else None for item in glass.curved_glass.facet_data]


def _counts():
    return {"objects": len(bpy.data.objects), "cameras": len(bpy.data.cameras), "images": len(bpy.data.images),
            "materials": len(bpy.data.materials)}


def test_clear_on_linked_glass_is_refused_and_changes_nothing(library):
    path, name = library
    scene = _open_linking(path, instance=False)
    glass = scene.objects[name]
    assert glass.library is not None
    cameras, before = _facet_cameras(glass), _counts()
    assert None not in cameras
    select_only(glass)
    with pytest.raises(RuntimeError, match="is linked from another file"):
        bpy.ops.curved_glass.clear()
    assert _counts() == before and _facet_cameras(glass) == cameras
    # Linked glass is still updated (its file's cameras are placed), and no camera is made for it.
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert _counts() == before and _facet_cameras(glass) == cameras


def test_a_library_override_of_glass_is_updated_and_its_clear_refused(library):
    path, name = library
    scene = _open_linking(path, instance=True)
    empty = next(o for o in scene.objects if o.instance_type == "COLLECTION")
    select_only(empty)
    assert bpy.ops.object.make_override_library() == {"FINISHED"}
    glass = next(o for o in scene.objects if o.name == name and o.override_library is not None)
    before = _counts()
    select_only(glass)
    # Its mesh is shared with the hidden linked original only: not a linked duplicate to refuse.
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert RUNTIME.stats_for(glass.name).error == ""
    with pytest.raises(RuntimeError, match="library override|linked from another file"):
        bpy.ops.curved_glass.clear()
    assert _counts() == before


def test_linked_glass_missing_a_camera_is_updated_without_making_one(library, tmp_path):
    """A camera the linked file lacks cannot be stored in that file's glass: none is made (each Update made an
    orphan camera, and failed on linking it into the linked collection)."""
    path, name = library
    bpy.ops.wm.open_mainfile(filepath=str(path))
    glass = bpy.data.objects[name]
    cam = glass.curved_glass.facet_data[0].camera
    bpy.data.objects.remove(cam)
    without = tmp_path / "lib_without_a_camera.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(without))
    scene = _open_linking(without, instance=False)
    glass = scene.objects[name]
    assert _facet_cameras(glass)[0] is None
    before = _counts()
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert _counts() == before and _facet_cameras(glass)[0] is None


def test_glass_shown_through_a_collection_instance_says_what_to_do_and_made_real_is_updated(library):
    """File > Link's default instances the collection: its glass is in no scene, and Update said "run Facetize
    first". Made real, the glass shares its mesh with the linked original, which is in no scene: no copy."""
    from curved_glass_reflections.scene.glass_objects import glass_objects, instanced_glass_message

    path, name = library
    scene = _open_linking(path, instance=True)
    empty = next(o for o in scene.objects if o.instance_type == "COLLECTION")
    assert not glass_objects(scene)
    message = instanced_glass_message(scene)
    assert f"'{name}' is shown through the collection instance '{empty.name}'" in message
    assert "Make Instances Real" in message
    assert not bpy.ops.curved_glass.update.poll()
    select_only(empty)
    assert bpy.ops.object.duplicates_make_real() == {"FINISHED"}
    assert instanced_glass_message(scene) == ""
    glass = next(o for o in glass_objects(scene))
    before = _counts()
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert RUNTIME.stats_for(glass.name).error == ""
    assert _counts() == before
