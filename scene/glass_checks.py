"""What keeps an object's panes from being its own: a mesh shared with other objects, modifiers that repeat it.

The add-on writes its facets and texture coordinates onto the glass's mesh,
and plans each pane where that mesh lies under its object. A mesh that
another object also uses (a linked duplicate, Alt+D) would carry the same
panes to a place they were not planned for, and clearing one object would
take the other's material with it; a modifier that repeats the mesh (Array,
Mirror) gives every copy the original's panes. Both are refused, by
Facetize before anything is written and by every update, with what to do.
Facetize also refuses an object whose faces show several materials (glass
modelled as part of a wall): it would make the wall a mirror.
"""

import bpy
import numpy as np

from ..core.listing import quoted_names
from .errors import GlassError

# Modifiers whose result holds copies of the mesh placed elsewhere, each carrying the original's panes.
# Geometry Nodes may do so too, but what a node tree makes cannot be told from its type.
COPYING_MODIFIERS = {"ARRAY": "Array", "MIRROR": "Mirror", "SCREW": "Screw", "PARTICLE_INSTANCE": "Particle Instance"}


def copying_modifier(obj):
    """The first modifier of obj, shown in the viewport or in renders, that repeats its mesh; None if none."""
    for modifier in obj.modifiers:
        if modifier.type in COPYING_MODIFIERS and (modifier.show_viewport or modifier.show_render):
            return modifier
    return None


def check_no_copies(obj):
    modifier = copying_modifier(obj)
    if modifier is not None:
        raise GlassError(f"'{obj.name}': its {COPYING_MODIFIERS[modifier.type]} modifier '{modifier.name}' repeats "
                         f"the glass, and every copy would show the original's reflection: apply the modifier "
                         f"first, or make the copies objects of their own")


def sharers(obj):
    """The other objects in a scene that use obj's mesh, by name.

    An object in no scene shows no reflection: a library override's linked original, or the linked objects
    whose collection instance was made real, share the mesh without being copies of the glass.
    """
    mesh = obj.data
    if mesh.users - int(mesh.use_fake_user) <= 1:  # the common case, told without looking at every object
        return []
    return sorted(other.name for other in bpy.data.objects
                  if other.data == mesh and other != obj and other.users_scene)


def check_own_mesh(obj):
    others = sharers(obj)
    if others:
        raise GlassError(f"'{obj.name}' shares its mesh with {quoted_names(others, 3)} (a linked duplicate): give it a mesh of its "
                         f"own first (Object > Relations > Make Single User > Object & Data)")


def face_materials(obj):
    """The distinct materials obj's faces show, in slot order (None for an empty slot)."""
    slots = obj.material_slots
    if len(slots) <= 1:
        return [slots[0].material] if len(slots) else []
    mesh = obj.data
    indices = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("material_index", indices)
    shown = []
    for index in np.unique(np.minimum(indices, len(slots) - 1)):  # Blender draws an index past the end as the last
        found = slots[int(index)].material
        if found not in shown:
            shown.append(found)
    return shown


def check_one_material(obj):
    """Refuse glass whose faces show more than one material: Facetize makes every face of it reflective."""
    shown = face_materials(obj)
    if len(shown) > 1:
        names = [m.name if m is not None else "(an empty slot)" for m in shown]
        raise GlassError(f"'{obj.name}' has faces of {len(shown)} materials ({quoted_names(names, 3)}): Facetize "
                         f"makes every face of an object reflective glass; put the glass faces in an object of their "
                         f"own first (Edit Mode: select them, Mesh > Separate > Selection, or By Material)")


# Modifiers that make new faces on a surface of another shape. Where a modifier changes the faces,
# scene/mesh_io.py reads the mesh without it (the panes are written on the mesh's own faces): after
# these the glass drawn is not the glass planned. Others that make faces (Solidify, Bevel, Triangulate)
# keep the surface nearly where the mesh has it, and are read as the mesh without them silently.
RESHAPING_MODIFIERS = {"SUBSURF": "Subdivision Surface", "MULTIRES": "Multiresolution", "REMESH": "Remesh",
                       "NODES": "Geometry Nodes"}


def unfollowed_note(obj):
    """What to say of glass whose faces are changed by a modifier that reshapes it (see above), or ""."""
    shown = [m.name for m in obj.modifiers
             if m.type in RESHAPING_MODIFIERS and (m.show_viewport or m.show_render)]
    if not shown:
        return ""
    one = len(shown) == 1
    return (f"'{obj.name}': its modifier{'' if one else 's'} {quoted_names(shown, 3)} change{'s' if one else ''} its "
            f"faces, so its panes follow its mesh without {'it' if one else 'them'}, not the shape drawn: apply "
            f"{'it' if one else 'them'} (Object > Apply) for reflections that follow that shape")


def no_faces_message(obj, depsgraph):
    """Why obj, a mesh without faces, cannot be glass: its modifiers may make the faces it shows."""
    evaluated = obj.evaluated_get(depsgraph) if depsgraph is not None else obj
    shown = [m.name for m in obj.modifiers if m.show_viewport or m.show_render]
    if shown and evaluated.type == "MESH" and len(evaluated.data.polygons):
        return (f"'{obj.name}' has no faces of its own: its modifier{'' if len(shown) == 1 else 's'} "
                f"{quoted_names(shown, 3)} make{'s' if len(shown) == 1 else ''} the faces it shows; apply "
                f"{'it' if len(shown) == 1 else 'them'} (Object > Apply) to facetize them")
    return f"'{obj.name}' has no faces"


def not_a_mesh_message(objects):
    """What to say when the selection holds no mesh: how the first object could become glass."""
    obj = next(iter(objects), None)
    kinds = {"CURVE": "a curve", "SURFACE": "a surface", "FONT": "a text", "META": "a metaball"}
    if obj is not None and obj.type in kinds:
        return f"'{obj.name}' is {kinds[obj.type]} object: glass must be a mesh (Object > Convert > Mesh)"
    if obj is not None and obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
        return (f"'{obj.name}' is an instance of the collection '{obj.instance_collection.name}': glass must be a "
                "mesh of its own (Object > Apply > Make Instances Real)")
    return "Select a mesh object to use as glass"


def check_glass_of_its_own(obj):
    """Raise GlassError where obj's panes could not be its own (a shared mesh, a repeating modifier)."""
    check_own_mesh(obj)
    check_no_copies(obj)
