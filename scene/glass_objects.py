"""Finding the glass the add-on manages."""

import numpy as np

FACET_CAMERA_KEY = "curved_glass_facet"
GLASS_OWNER_KEY = "curved_glass_owner"
ATLAS_KEY = "curved_glass_atlas"  # on the atlas images
BAKE_KEY = "curved_glass_bake"  # on baked image sequences
EYE_KEY = "curved_glass_eye"  # on the atlas images: whose eye they were drawn for (core.eye.CAMERA / VIEWPORT)


def is_glass(obj):
    """Whether obj is facetized glass, without touching objects that are not.

    Reading obj.curved_glass creates its storage on the object, so objects
    the add-on never facetized are checked with is_property_set first.
    """
    return (
        obj is not None
        and obj.type == "MESH"
        and obj.is_property_set("curved_glass")
        and obj.curved_glass.is_facetized
    )


# scene session_uid -> (its objects' names and session ids, where its glass is among them, sorted by name)
_SCANS = {}


# scene session_uid -> (its objects' names and session ids, instanced_glass_message's answer)
_INSTANCED = {}


def forget_glass_scan():
    """Called wherever objects become glass or stop being it: facetize, clear, undo, redo, file loads."""
    _SCANS.clear()
    _INSTANCED.clear()


def _objects_key(scene):
    """What identifies the scene's objects: their names and session ids (a few us for thousands)."""
    objects = scene.objects
    names = objects.keys()
    uids = np.empty(len(names), dtype=np.int32)
    objects.foreach_get("session_uid", uids)
    return names, uids.tobytes()


def glass_objects(scene):
    """Objects of the scene that have been facetized, in a stable order.

    Finding them reads every object of the scene (about 3 us each): a façade
    has thousands, and every update, handler and panel asks. Which objects
    are glass changes only where forget_glass_scan is called (and when one
    is converted to another type), so the scan is kept while the scene holds
    the same objects (names and session ids).
    """
    key = _objects_key(scene)
    listed = list(scene.objects)
    cached = _SCANS.get(scene.session_uid)
    if cached is not None and cached[0] == key:
        glass = [listed[index] for index in cached[1]]
        if all(obj.type == "MESH" for obj in glass):  # an object converted to a curve in place stops being glass
            return glass
    # is_glass inlined: the type first, then whether the add-on ever stored anything on the object.
    found = sorted((obj.name, index) for index, obj in enumerate(listed)
                   if obj.type == "MESH" and obj.is_property_set("curved_glass") and len(obj.curved_glass.facet_data))
    _SCANS[scene.session_uid] = (key, [index for _name, index in found])
    return [listed[index] for _name, index in found]


def instanced_glass_message(scene):
    """What to do where the scene shows facetized glass only through a collection instance; "" where it does not.

    A collection instance (File > Link's default, Add > Collection Instance) shows its collection's objects
    without putting them in the scene: their reflections cannot be updated there. Kept while the scene holds
    the same objects (the Update button's poll asks on every redraw of a scene with no glass).
    """
    key = _objects_key(scene)
    cached = _INSTANCED.get(scene.session_uid)
    if cached is None or cached[0] != key:
        cached = _INSTANCED[scene.session_uid] = (key, _instanced_glass_message(scene))
    return cached[1]


def _instanced_glass_message(scene):
    for obj in scene.objects:
        collection = obj.instance_collection if obj.instance_type == "COLLECTION" else None
        glass = next((o for o in collection.all_objects if is_glass(o)), None) if collection is not None else None
        if glass is not None:
            return (f"'{glass.name}' is shown through the collection instance '{obj.name}', whose reflections "
                    f"cannot be updated: make it real (Object > Apply > Make Instances Real), or link the "
                    f"collection without instancing")
    return ""


def facet_camera_names(scene):
    """Names of the scene's reflection cameras, which no reflection shows."""
    # The type first: it is cheaper to read than the custom properties, on façades of thousands of objects.
    return {o.name for o in scene.objects if o.type == "CAMERA" and FACET_CAMERA_KEY in o.keys()}


def in_edit_mode(objects):
    """The name of the first object in Edit Mode, or None.

    Data written to a mesh in Edit Mode is lost when Edit Mode ends, so every
    operation that writes to glass asks this first.
    """
    return next((obj.name for obj in objects if obj.mode == "EDIT"), None)
