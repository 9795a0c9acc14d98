"""What a render's reflections show: the view layer it renders, and what that render leaves out.

Updates read an evaluated depsgraph of the viewport's kind, which holds what
the viewport shows. A render shows what its own visibility says, so an update
for a render (SetSettings.in_render) reads the depsgraph of the view layer the
render renders, and leaves out what the render does not show: objects
disabled in renders (their camera icon, or that of every collection they are
in), emitters whose particle settings hide them in renders, and, in Cycles,
objects hidden from glossy rays. An object the render shows but the viewport
hides (its monitor or eye icon) is in no viewport depsgraph, so no reflection
can show it: the render says so.
"""

import dataclasses
from dataclasses import dataclass

import bpy

from ..core.listing import quoted_names
from ..render.scene_batches import DRAWABLE_TYPES


@dataclass(frozen=True)
class RenderVisibility:
    """Names of objects whose reflections a render's visibility changes (see render.scene_batches.reflected)."""

    hidden: frozenset = frozenset()  # their own geometry is not rendered, nor what they instance
    glossy_hidden: frozenset = frozenset()  # not seen by glossy rays: neither they nor their instances
    own_hidden: frozenset = frozenset()  # emitters and instancers whose own geometry renders hidden
    instanced_hidden: dict = dataclasses.field(default_factory=dict)  # {instancer: members it does not render}


def rendered_view_layer(scene, view_layer):
    """The view layer a render's reflections show: view_layer where it renders, else the first that does."""
    if view_layer.use:
        return view_layer
    return next((layer for layer in scene.view_layers if layer.use), view_layer)


def rendered_layer_note(scene, view_layer):
    """What to say where a render renders more view layers than its reflections can show (one atlas a frame)."""
    rendered = [layer.name for layer in scene.view_layers if layer.use]
    if len(rendered) < 2:
        return ""
    return (f"{len(rendered)} view layers render: the reflections of all show view layer '{view_layer.name}'; "
            "render the others in renders of their own to reflect each as it is")


def render_depsgraph(scene, depsgraph, members):
    """The evaluated depsgraph of the view layer a render shows (depsgraph's own where it renders).

    members: the glass set drawn; where that view layer does not hold them all, the render shows none of
    them there, and depsgraph is kept.
    """
    layer = rendered_view_layer(scene, depsgraph.view_layer)
    if layer == depsgraph.view_layer or any(m.name not in layer.objects for m in members):
        return depsgraph
    with bpy.context.temp_override(scene=scene, view_layer=layer):
        return bpy.context.evaluated_depsgraph_get()


def _collections_rendered(collection, out):
    """Every collection under collection (itself included) that no collection on its way disables in renders."""
    if collection.hide_render:
        return out
    out.add(collection.name)
    for child in collection.children:
        _collections_rendered(child, out)
    return out


def _instanced_members(collection, memo, visiting=frozenset()):
    """(every object a collection instance of collection holds, those it renders), as sets of names, with
    the members of the collection instances nested in it.

    A member disabled in renders, or in a collection of the instanced one that is, is not rendered where
    the collection is instanced (a newcomer run: Cycles left it out, reflections showed it), and neither
    is what a member so disabled instances. memo: {collection name: result}, shared across a scene.
    """
    if collection.name in memo:
        return memo[collection.name]
    if collection.name in visiting:  # Blender refuses such cycles; a damaged file is not followed round
        return set(), set()
    rendered = _collections_rendered(collection, set())
    held, shown = set(), set()
    for obj in collection.all_objects:
        nested = obj.instance_collection if obj.instance_type == "COLLECTION" else None
        nested_held, nested_shown = (_instanced_members(nested, memo, visiting | {collection.name})
                                     if nested is not None else (set(), set()))
        held |= {obj.name} | nested_held
        if not obj.hide_render and any(c.name in rendered for c in obj.users_collection):
            shown |= {obj.name} | nested_shown
    memo[collection.name] = held, shown
    return held, shown


def _instanced_hidden(scene):
    """{instancer: names of the members its collection instance holds but does not render}.

    An object held twice (in two collections of the instanced one, or nested twice) is hidden only where
    no way to it renders: a render's instances are told apart by their instancer, not their path.
    """
    out, memo = {}, {}
    for instancer in scene.objects:
        collection = instancer.instance_collection if instancer.instance_type == "COLLECTION" else None
        if collection is not None:
            held, shown = _instanced_members(collection, memo)
            out[instancer.name] = frozenset(held - shown)
    return out


def render_visibility(scene, engine):
    """The RenderVisibility of a render of scene with engine (its render.engine)."""
    rendered_collections = _collections_rendered(scene.collection, set())
    hidden, glossy_hidden, own_hidden = set(), set(), set()
    for obj in scene.objects:
        if obj.hide_render or not any(c.name in rendered_collections for c in obj.users_collection):
            hidden.add(obj.name)
        elif not obj.show_instancer_for_render:
            own_hidden.add(obj.name)
        if engine == "CYCLES" and not obj.visible_glossy:
            glossy_hidden.add(obj.name)
    return RenderVisibility(frozenset(hidden), frozenset(glossy_hidden), frozenset(own_hidden),
                            _instanced_hidden(scene))


def viewport_hidden_note(view_layer, visibility):
    """What to say about drawable objects the render shows that the viewport hides (none: "")."""
    missing = {obj.name for obj in view_layer.objects
               if (obj.type in DRAWABLE_TYPES or obj.type == "LIGHT") and obj.name not in visibility.hidden
               and obj.name not in visibility.glossy_hidden and not obj.visible_get(view_layer=view_layer)}
    memo = {}
    for instancer in view_layer.objects:  # a collection instance's members hidden by their monitor icon
        collection = instancer.instance_collection if instancer.instance_type == "COLLECTION" else None
        if collection is None or instancer.name in visibility.hidden or instancer.name in visibility.glossy_hidden:
            continue
        missing |= {name for name in _instanced_members(collection, memo)[1]
                    if (obj := bpy.data.objects.get(name)) is not None and obj.hide_viewport
                    and (obj.type in DRAWABLE_TYPES or obj.type == "LIGHT") and name not in visibility.glossy_hidden}
    missing = sorted(missing)
    if not missing:
        return ""
    return (f"{quoted_names(missing, 3)} render{'s' if len(missing) == 1 else ''} but {'is' if len(missing) == 1 else 'are'} hidden "
            "in the viewport: reflections cannot show what the viewport hides (show it there, and disable it in "
            "renders where it should not show)")
