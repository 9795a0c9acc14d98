"""Glass sets: which glass shares one atlas, material and cameras, and the set's shared data.

Glass facetized together forms a set, marked by one set id on every member.
The settings that make the reflection (how it is drawn and how it looks) are
the set's: they are kept equal on every member (scene/properties.py) and read
once per update into a SetSettings (read_settings).
"""

import uuid

import bpy

from .. import compat
from ..core.set_settings import SetSettings
from .glass_objects import ATLAS_KEY, glass_objects

# The settings every member of a set shares: changing one on a member changes it on all.
SHARED_SETTINGS = ("enabled", "projection", "resolution", "correction", "correction_margin", "draw_mode",
                   "viewport_shading", "render_anti_aliasing", "viewport_anti_aliasing", "reflectivity", "ior",
                   "tint", "use_fresnel")


def set_members(obj, scene, glass=None):
    """All glass of the scene in obj's set (obj included), in set order.

    Membership is the set id written by facetize, so it survives the atlas
    image being deleted; glass from files made before set ids is grouped by
    its shared atlas, as then. glass: glass_objects(scene), where the caller
    has it already.
    """
    settings = obj.curved_glass
    set_id = settings.set_id
    if set_id:
        glass = glass_objects(scene) if glass is None else glass
        return [o for o in glass if o.curved_glass.set_id == set_id] or [obj]
    image = settings.image
    if image is None:
        return [obj]
    glass = glass_objects(scene) if glass is None else glass
    return [o for o in glass if not o.curved_glass.set_id and o.curved_glass.image == image] or [obj]


def same_set(a, b):
    """Whether two glass objects belong to one set (see set_members)."""
    sa, sb = a.curved_glass, b.curved_glass
    if sa.set_id or sb.set_id:
        return sa.set_id == sb.set_id
    return sa.image is not None and sa.image == sb.image


def glass_sets(scene, glass=None):
    """The scene's enabled glass, one list per set. glass: glass_objects(scene), if known."""
    sets, seen = [], set()
    glass = glass_objects(scene) if glass is None else glass
    for obj in glass:
        if obj.name in seen or not obj.curved_glass.enabled:
            continue
        members = set_members(obj, scene, glass)
        seen.update(m.name for m in members)
        sets.append(members)
    return sets


def drawing_order(sets):
    """The glass sets in the order an update draws them: Viewport draw mode last (stable otherwise).

    The Viewport draw mode shows other glass as the 3D Viewport shows it,
    reflection atlas included (Solid with Texture colour, Material Preview,
    Rendered); Fast draws other glass from its base colour, without its atlas.
    Drawn after the Fast sets, a Viewport set shows their reflection as this
    update drew it, not the one before: else its atlas depended on where it
    came in the scene's order, and two updates in a row differed after any
    change (soak seed 20240607, step 3119). Viewport sets that see each other
    still show each other's atlas from when it was last drawn.
    """
    return sorted(sets, key=lambda members: members[0].curved_glass.draw_mode == "VIEWPORT")


def read_settings(members, scene, for_render=False):
    """The SetSettings of a set for this update: the set's look and the scene's update options.

    for_render: the update is for a render (the set's Render anti-aliasing, else its Viewport one; with
    Cycles, textures filtered as Cycles filters them; what the render's view layer and visibility show).
    """
    first = members[0].curved_glass
    shared = scene.curved_glass
    anti_aliasing = first.render_anti_aliasing if for_render else first.viewport_anti_aliasing
    return SetSettings(projection=first.projection, correction=first.correction,
                       correction_margin=float(first.correction_margin), draw_mode=first.draw_mode,
                       viewport_shading=first.viewport_shading, culling=bool(shared.use_culling),
                       lod=bool(shared.use_lod), dirty=bool(shared.use_dirty), supersampling=int(anti_aliasing),
                       cycles_filtering=bool(for_render and scene.render.engine == "CYCLES"),
                       in_render=bool(for_render))


def ensure_set_id(objects, settings=None):
    """One set id on all of objects: theirs when they already share one, else a new one.

    settings: the objects' curved_glass, where the caller has them.
    """
    settings = [obj.curved_glass for obj in objects] if settings is None else settings
    ids = {s.set_id for s in settings}
    if len(ids) == 1 and "" not in ids:
        return next(iter(ids))
    # Random, not derived from names: glass appended from another file keeps
    # its id and must not join a set of this file by chance.
    set_id = uuid.uuid4().hex
    for s in settings:
        s.set_id = set_id
    return set_id


def ensure_image(objects, width, height, members_of_set=False):
    """The set's atlas at this size, made anew when it was deleted; every member points at it.

    members_of_set: objects are set_members() of this update, which share the first's set id where it has one.
    """
    settings = [o.curved_glass for o in objects]  # read once: a wall has a thousand members
    if not (members_of_set and settings[0].set_id):
        ensure_set_id(objects, settings)
    images = [s.image for s in settings]
    image = next((i for i in images if i is not None), None)
    if image is not None and tuple(image.size) != (width, height):
        image.scale(width, height)
    if image is None:
        image = bpy.data.images.new(f"{objects[0].name} Reflection", width, height, alpha=True, float_buffer=True)
        image.colorspace_settings.name = compat.linear_colorspace()
        image.file_format = "OPEN_EXR"
        image[ATLAS_KEY] = objects[0].name
    for s, had in zip(settings, images):
        if had != image:
            s.image = image
    return image
