"""Copies of glass become glass of their own: Duplicate (Shift+D), a scene's Full Copy, a pasted object.

Blender copies the add-on's data with the object: the copy keeps the set id,
the atlas, the material and the pointers to the original's cameras. In one
set with the original, the copy's panes took the original's tiles and
cameras, and each glass reflected worse (22.4 and 21.2 dB against 30.3 and
29.8 facetized apart); in another scene, the copy's updates overwrote the
original's atlas. Each facetized object carries its own glass id, new at
each Facetize: an object whose id an older object also carries is a copy.
Its set (the copies of one set, found together) takes a new set id, a copy
of the atlas and of the material, and cameras of its own; its panes stay as
they are (they are its mesh's own), and the original is not touched.
"""

import uuid

import bpy

from . import glass_checks, material
from .glass_objects import ATLAS_KEY, forget_glass_scan, glass_objects


# The glass of every scene, by session id, when no copy was among it: asked before every update, and a
# wall of a thousand panels needs no second look while its objects stay the same.
_checked = [None]


def copies_in(scene, glass=None):
    """The scene's glass that copies older glass (see the module's doc), by the set id they came with.

    glass: glass_objects(scene), where the caller has it. Glass facetized before glass ids (older files) gets
    one here: copies made from then on are found.
    """
    by_scene = {other.session_uid: glass_objects(other) for other in bpy.data.scenes if other != scene}
    by_scene[scene.session_uid] = glass_objects(scene) if glass is None else glass
    every = tuple((uid, tuple(obj.session_uid for obj in objects)) for uid, objects in sorted(by_scene.items()))
    if every == _checked[0]:
        return {}
    first = {}  # glass id: the glass of any scene that carries it with the lowest session id
    for objects in by_scene.values():
        for obj in objects:
            settings = obj.curved_glass
            if not settings.glass_id:
                settings.glass_id = uuid.uuid4().hex
            if settings.glass_id not in first or obj.session_uid < first[settings.glass_id].session_uid:
                first[settings.glass_id] = obj
    found, refused = {}, False
    for obj in by_scene[scene.session_uid]:
        if first[obj.curved_glass.glass_id] == obj:
            continue
        if glass_checks.sharers(obj):
            # A linked duplicate (Alt+D) shares the original's mesh, and with it its panes: updates refuse it until it
            # has a mesh of its own (Make Single User), which changes no object: it is looked at again until then.
            refused = True
        else:
            found.setdefault(obj.curved_glass.set_id, []).append(obj)
    if not found and not refused:
        _checked[0] = every
    return found


def _own_camera(item, copies):
    """The item's camera where it came along with the copies (a Full Copy copies it too), else None."""
    cam = item.camera
    return cam if cam is not None and cam.parent in copies else None


def separate(copies):
    """Give copies (glass copied from one set) a set of their own: its id, atlas, material and cameras."""
    set_id = uuid.uuid4().hex
    first = copies[0]
    old_image, old_material = first.curved_glass.image, first.curved_glass.material
    image = None
    if old_image is not None:
        image = old_image.copy()  # its pixels too: the copy shows a reflection until it is updated
        image.name = f"{first.name} Reflection"
        image[ATLAS_KEY] = first.name
    mat = None
    if old_material is not None:
        mat = old_material.copy()
        mat.name = f"{first.name} Reflective Glass"
        if image is not None:
            material.set_image(mat, image)
    for obj in copies:
        settings = obj.curved_glass
        settings.set_id = set_id
        settings.glass_id = uuid.uuid4().hex
        if settings.image == old_image:
            settings.image = image
        if mat is not None and settings.material == old_material:
            for slot in obj.material_slots:
                if slot.material == old_material:
                    slot.material = mat
            settings.material = mat
        for item in settings.facet_data:
            item.camera = _own_camera(item, copies)  # the next update makes the missing ones
        settings.plan_id = uuid.uuid4().hex  # its planning is read anew


def separate_copies(scene, glass=None):
    """Separate the scene's copied glass (copies_in) into sets of their own; returns the objects separated.

    glass: glass_objects(scene), where the caller has it (a wall of a thousand panels scans its scene in 1 ms).
    """
    separated = []
    for copies in copies_in(scene, glass).values():
        separate(copies)
        separated += copies
    if separated:
        forget_glass_scan()
    return separated
