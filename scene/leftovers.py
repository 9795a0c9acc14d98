"""Nothing left behind: reflection cameras whose glass is gone.

Deleting facetized glass (Delete in the viewport, bpy.data.objects.remove)
runs no code of the add-on, so its cameras stay. After a deletion the
handlers schedule remove_leftovers, which removes every facet camera that no
glass of the scene uses any more (Blender keeps a deleted parent's children),
and an earlier version's camera collections left empty. Undo brings them
back with the glass; redo removes them again. The atlas and material that
lost their last user stay as ordinary orphans.
"""

import bpy

from . import cameras
from .glass_objects import FACET_CAMERA_KEY, glass_objects


def leftover_cameras(scene):
    """Facet cameras of the scene that no glass of the scene uses."""
    used = {item.camera.name for obj in glass_objects(scene) for item in obj.curved_glass.facet_data
            if item.camera is not None}
    return [o for o in scene.objects if o.type == "CAMERA" and FACET_CAMERA_KEY in o.keys() and o.name not in used]


def remove_leftovers(scene):
    """Remove the leftovers; returns (cameras, collections) removed."""
    removed_cameras = 0
    for cam in leftover_cameras(scene):
        cameras.remove_camera(cam)
        removed_cameras += 1
    removed_collections = 0
    for collection in list(scene.collection.children):
        # An earlier version's camera collection, emptied.
        if cameras.is_legacy_collection(collection) and not collection.objects and not collection.children:
            bpy.data.collections.remove(collection)
            removed_collections += 1
    return removed_cameras, removed_collections
