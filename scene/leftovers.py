"""Nothing left behind: reflection cameras whose glass is gone.

Deleting facetized glass (Delete in the viewport, bpy.data.objects.remove)
runs no code of the add-on, so its cameras stay. After a deletion the
handlers schedule remove_leftovers, which removes every facet camera that no
glass of the scene uses any more (Blender keeps a deleted parent's children),
and an earlier version's camera collections left empty. Undo brings them
back with the glass; redo removes them again. The atlas and material that
lost their last user stay as ordinary orphans.
"""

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
    # An earlier version's camera collections that this left empty go with them.
    return removed_cameras, cameras.adopt_legacy()
