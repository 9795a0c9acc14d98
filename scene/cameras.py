"""One Blender camera per facet, matching the virtual camera it stands for.

Rendering a facet camera with any engine, at its tile's resolution, shows
exactly that facet's reflection texture.

The cameras are children of their glass, in its collection: the Outliner
folds them under the glass, and the add-on makes no collection of its own,
which Blender would offer in Add > Collection Instance and every collection
list. They are hidden in viewports and renders (nothing is drawn through
them there); a user may show them with the Outliner's eye icon.
"""

import bpy

from ..core.matrices import to_matrix
from ..core.projection import blender_camera_settings
from .glass_objects import FACET_CAMERA_KEY, GLASS_OWNER_KEY


def is_local(id_block):
    """Whether the add-on may edit id_block: neither linked from a library nor a library override."""
    return id_block.library is None and id_block.override_library is None


def home_collection(glass, scene):
    """The collection a glass's cameras live in: the glass's first one in the scene that this file owns."""
    in_scene = set(scene.collection.children_recursive)
    for collection in glass.users_collection:
        if (collection == scene.collection or collection in in_scene) and is_local(collection):
            return collection
    return scene.collection


def adopt(cam, glass, collection, scene):
    """Make cam a hidden child of glass in collection, keeping where it is."""
    if cam.name not in collection.objects:
        collection.objects.link(cam)
    for other in list(cam.users_collection):
        if other != collection:
            other.objects.unlink(cam)
    if cam.parent != glass:
        placed = cam.matrix_world.copy()
        cam.parent = glass
        cam.matrix_parent_inverse.identity()
        cam.matrix_world = placed
    # Hidden (the eye icon), not disabled in viewports: a disabled object is
    # not evaluated, and its matrix_world would not follow its placement.
    for view_layer in scene.view_layers:
        try:
            if not cam.hide_get(view_layer=view_layer):
                cam.hide_set(True, view_layer=view_layer)
        except RuntimeError:
            pass  # its collection is excluded from that view layer: nothing to hide there
    cam.hide_render = True


def facet_camera_object(glass, index, collection, scene):
    """A new facet camera, a hidden child of glass in collection (home_collection)."""
    name = f"{glass.name} Facet {index:03d}"
    data = bpy.data.cameras.new(name)
    data.display_size = 0.1
    cam = bpy.data.objects.new(name, data)
    cam[FACET_CAMERA_KEY] = index
    cam[GLASS_OWNER_KEY] = glass.name
    adopt(cam, glass, collection, scene)
    return cam


def place_camera(cam, virtual_camera, tile_width, tile_height):
    cam.matrix_world = to_matrix(virtual_camera.matrix_world)
    values = blender_camera_settings(virtual_camera, tile_width, tile_height)
    data = cam.data
    for key, value in values.items():
        if getattr(data, key) != value:
            setattr(data, key, value)


def remove_camera(cam):
    """Remove a facet camera and its camera data, when nothing else uses that."""
    data = cam.data
    bpy.data.objects.remove(cam)
    if data is not None and data.users == 0:
        bpy.data.cameras.remove(data)


def _is_legacy_collection(collection):
    """A camera collection of the add-on's earlier versions, which files saved then still hold."""
    return GLASS_OWNER_KEY in collection.keys()


def _remove_legacy_collection(collection):
    """Remove an earlier version's camera collection and any facet cameras left in it."""
    for cam in list(collection.objects):
        if FACET_CAMERA_KEY in cam.keys():
            remove_camera(cam)
    if len(collection.objects) == 0 and len(collection.children) == 0:
        bpy.data.collections.remove(collection)


def adopt_legacy():
    """Files saved by earlier versions keep each set's cameras in a collection of their own: fold them in.

    Every scene's glass at once, so that no scene's cameras go with a
    collection another scene's glass still uses. Returns how many collections went.
    """
    adopted = set()
    for obj in bpy.data.objects:
        settings = getattr(obj, "curved_glass", None)
        collection = settings.collection if settings is not None else None
        if collection is None:
            continue
        settings.collection = None
        scene = next(iter(obj.users_scene), None)
        if scene is None:
            continue
        for item in settings.facet_data:
            cam = item.camera
            if cam is not None and cam.name not in adopted and cam.name in collection.objects:
                # A set's members share its cameras: the first member found keeps them.
                adopt(cam, obj, home_collection(obj, scene), scene)
                adopted.add(cam.name)
    removed = 0
    for collection in list(bpy.data.collections):
        if (_is_legacy_collection(collection) and not collection.children
                and all(FACET_CAMERA_KEY in o.keys() for o in collection.objects)):
            _remove_legacy_collection(collection)
            removed += 1
    return removed
