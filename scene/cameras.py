"""One Blender camera per facet, matching the virtual camera it stands for.

Rendering a facet camera with any engine, at its tile's resolution, shows
exactly that facet's reflection texture.
"""

import bpy

from ..core.matrices import to_matrix
from ..core.projection import blender_camera_settings
from .glass_objects import FACET_CAMERA_KEY, GLASS_OWNER_KEY


def collection_name(glass):
    return f"{glass.name} Reflection Cameras"


def ensure_collection(glass, scene):
    settings = glass.curved_glass
    collection = settings.collection
    if collection is None:
        collection = bpy.data.collections.new(collection_name(glass))
        collection[GLASS_OWNER_KEY] = glass.name  # the add-on's own: removed once no glass uses it
        settings.collection = collection
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
        # The cameras work hidden (nothing draws through them in the viewport): the
        # eye icon is off, so they do not clutter the glass. A user may show them.
        for view_layer in scene.view_layers:
            layer = view_layer.layer_collection.children.get(collection.name)
            if layer is not None:
                layer.hide_viewport = True
    return collection


def facet_camera_object(glass, index, collection):
    name = f"{glass.name} Facet {index:03d}"
    data = bpy.data.cameras.new(name)
    data.display_size = 0.1
    cam = bpy.data.objects.new(name, data)
    cam[FACET_CAMERA_KEY] = index
    cam[GLASS_OWNER_KEY] = glass.name
    cam.hide_render = True
    collection.objects.link(cam)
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


def remove_collection(collection):
    """Remove the add-on's camera collection and any facet cameras left in it."""
    for cam in list(collection.objects):
        if FACET_CAMERA_KEY in cam.keys():
            remove_camera(cam)
    if len(collection.objects) == 0 and len(collection.children) == 0:
        bpy.data.collections.remove(collection)
