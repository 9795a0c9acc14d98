"""Which glass changed since planning last read it: a journal of the depsgraph's reports.

Reading a panel only to learn that it did not change costs about 15 us (its
vertices, corners, faces and facet index, a foreach_get each): a wall of a
thousand panels paid that on every update. Every evaluation names the
data-blocks it changed to the depsgraph_update_post and frame_change_post
handlers (depsgraph.updates); the journal notes them, and planning
(scene/views.py) reuses its last read of glass that no report named since.

It is trusted only where those reports are complete (trusted, unchanged):
- for the context view layer's depsgraph, whose evaluations run the handlers;
- while every handler there is this add-on's and the journal's comes first:
  Blender evaluates what a post handler changes in a second pass that it
  reports to nobody, and Live updates (a frame_change_post handler) read;
- for glass visible in the view layer: data-blocks evaluated only for
  others (a hidden modifier target), and hidden ones, go unreported;
- for glass with a plan id: its add-on data (facet data, plan id) is no
  depsgraph data, so writing it forgets the read (scene/properties.py).
Undo, redo, file loads, registering and facetizing forget the reads. Writes
Blender does not report (foreach_set without mesh.update() in Blender 4.2)
are seen once reported, as in Blender's own viewport. Elsewhere glass is
read every update.
"""

import bpy
from bpy.app.handlers import persistent

PACKAGE = __name__.rsplit(".", 2)[0]
MAX_ENTRIES = 200000  # data-blocks remembered before the journal starts afresh


class Journal:
    """When each data-block (by session_uid) was last reported changed, in generations."""

    def __init__(self):
        self.generation = 1
        self.valid_from = 1  # reads stamped before this came before a reset
        self.changed = {}

    def note(self, depsgraph):
        generation, changed = self.generation, self.changed
        for update in depsgraph.updates:
            # Materials and the like update the objects they colour: only shape and place matter here.
            if not (update.is_updated_geometry or update.is_updated_transform):
                continue
            idblock = update.id
            original = idblock.original
            changed[(original if original is not None else idblock).session_uid] = generation
        self.generation = generation + 1
        if len(changed) > MAX_ENTRIES:
            self.reset()

    def reset(self):
        self.changed.clear()
        self.generation += 1
        self.valid_from = self.generation

    def stamp(self):
        """The generation a read made now is valid from: a report noted later names it changed."""
        return self.generation

    def unchanged(self, stamp, object_uid, mesh_uid):
        """Whether no report named the object or its mesh since a read stamped `stamp` (inlined in views)."""
        if stamp < self.valid_from:
            return False
        get = self.changed.get
        return get(object_uid, 0) < stamp and get(mesh_uid, 0) < stamp


JOURNAL = Journal()


@persistent
def note_updates(scene, depsgraph=None):
    if depsgraph is None:
        JOURNAL.reset()
    else:
        JOURNAL.note(depsgraph)


def _is_ours(function):
    return getattr(function, "__module__", "").startswith(PACKAGE + ".")


def _handlers():
    return (bpy.app.handlers.depsgraph_update_post, bpy.app.handlers.frame_change_post)


def trusted(depsgraph):
    """The depsgraph pointer whose reports the journal holds completely, or None."""
    if depsgraph is None:
        return None
    for handlers in _handlers():
        if not len(handlers) or handlers[0] is not note_updates or not all(map(_is_ours, handlers)):
            return None
    try:
        own = bpy.context.view_layer.depsgraph
    except AttributeError:  # no view layer in this context
        return None
    pointer = depsgraph.as_pointer()
    return pointer if own is not None and own.as_pointer() == pointer else None


def register():
    for handlers in _handlers():
        while note_updates in handlers:
            handlers.remove(note_updates)
        handlers.insert(0, note_updates)  # first: a Live update in the same call reads what it noted
    JOURNAL.reset()


def unregister():
    for handlers in _handlers():
        while note_updates in handlers:
            handlers.remove(note_updates)
    JOURNAL.reset()
