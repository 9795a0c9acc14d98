"""What keeps an object's panes from being its own: a mesh shared with other objects, modifiers that repeat it.

The add-on writes its facets and texture coordinates onto the glass's mesh,
and plans each pane where that mesh lies under its object. A mesh that
another object also uses (a linked duplicate, Alt+D) would carry the same
panes to a place they were not planned for, and clearing one object would
take the other's material with it; a modifier that repeats the mesh (Array,
Mirror) gives every copy the original's panes. Both are refused, by
Facetize before anything is written and by every update, with what to do.
"""

import bpy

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
    """The other objects that use obj's mesh, by name."""
    mesh = obj.data
    if mesh.users - int(mesh.use_fake_user) <= 1:  # the common case, told without looking at every object
        return []
    return sorted(other.name for other in bpy.data.objects if other.data == mesh and other != obj)


def check_own_mesh(obj):
    others = sharers(obj)
    if others:
        raise GlassError(f"'{obj.name}' shares its mesh with {quoted_names(others, 3)} (a linked duplicate): give it a mesh of its "
                         f"own first (Object > Relations > Make Single User > Object & Data)")


def check_glass_of_its_own(obj):
    """Raise GlassError where obj's panes could not be its own (a shared mesh, a repeating modifier)."""
    check_own_mesh(obj)
    check_no_copies(obj)
