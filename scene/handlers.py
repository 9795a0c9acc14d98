"""Blender's handlers: frame changes, edits, renders, file loads, undo and saves.

Renders always show the scene camera's reflection, whatever a viewport did:
batch renders draw their frames for the camera (render_handlers), and
a saved file's atlas is drawn for the camera before it is packed (on_save).
F12 in the UI renders in a job thread, where nothing may be drawn: while it
runs, the atlas is left alone, and Render Image / Render Animation with
Reflections (operators/) draw the camera's reflection first.
"""

import traceback

import bpy
from bpy.app.handlers import persistent

from ..render import downsample, engine_fallback, exact_shader, exact_surface, gpu_context, shaders, sky_pass
from . import cameras, changes, image_alpha, live, viewer, world_bake, world_sky
from .glass_objects import ATLAS_KEY, FACET_CAMERA_KEY, forget_glass_scan, glass_objects
from .leftovers import leftover_cameras, remove_leftovers
from .render_state import STATE
from .runtime import RUNTIME
from .render_handlers import on_render_end, on_render_post, on_render_pre, on_render_start
from .update import shows_viewer_eye, update_all
from .windows import scene_context, scene_of


@persistent
def on_frame_change(scene, depsgraph=None):
    if not scene.curved_glass.live:
        return
    if depsgraph is None:
        depsgraph = bpy.context.evaluated_depsgraph_get()
    live.run_live_update(scene, depsgraph)


def _is_own_by_type(idblock):
    """Updates that the add-on's own writes cause, told apart without scanning the scene for glass.

    A user's edit of a material or a camera also updates the objects that
    use it, so those updates can go by type.
    """
    # Material updates come with their (embedded) node tree's; our UV writes touch the glass's mesh.
    if isinstance(idblock, (bpy.types.Image, bpy.types.Material, bpy.types.Camera, bpy.types.NodeTree,
                            bpy.types.Mesh)):
        return True
    return isinstance(idblock, bpy.types.Object) and FACET_CAMERA_KEY in idblock.keys()


def _is_own_update(update, glass_names):
    idblock = update.id
    if _is_own_by_type(idblock):
        return True
    # Our UV writes touch the glass's geometry; only its moves matter.
    return (isinstance(idblock, bpy.types.Object) and idblock.name in glass_names
            and not update.is_updated_transform)


_object_counts = {}  # scene name -> objects at the last depsgraph update


def _remove_leftovers_soon():
    scene = bpy.context.scene
    if scene is not None:
        remove_leftovers(scene)
    return None


def _watch_deletions(scene):
    """Glass deleted: its cameras go, from a timer (data is not removed inside a depsgraph handler)."""
    count = len(scene.objects)  # walks the scene's objects: not for the add-on's own updates
    if count < _object_counts.get(scene.name, 0) and leftover_cameras(scene):
        if not bpy.app.timers.is_registered(_remove_leftovers_soon):
            bpy.app.timers.register(_remove_leftovers_soon, first_interval=0.0)
    _object_counts[scene.name] = count


@persistent
def on_depsgraph_update(scene, depsgraph=None):
    if depsgraph is None:
        return
    updates = list(depsgraph.updates)
    # Most updates during playback are the add-on's own (the atlas, the
    # material): decided without scanning the scene for glass.
    only_own = all(_is_own_by_type(update.id) for update in updates)
    if not only_own:
        _watch_deletions(scene)
    if STATE.updating or not scene.curved_glass.live:
        return
    skipped = live.skipped_for_edit_mode()
    if not skipped and only_own:
        return
    glass = glass_objects(scene)
    names = {obj.name for obj in glass}
    if not names:
        return
    if skipped:
        live.request_update(scene)
        return
    if all(_is_own_update(update, names) for update in updates):
        return
    live.request_update(scene)


@persistent
def on_load(*_args):
    # Caches name objects of the file that was open; a new file starts afresh.
    RUNTIME.reset()
    viewer.forget()
    world_sky.forget()
    image_alpha.forget()
    # Loading a file drops non-persistent timers: pending requests are gone.
    live.reset()
    _undone_scenes.clear()
    STATE.render_running = False
    STATE.started_frame, STATE.stale_animation = None, ""  # the last file's Ctrl+F12 note is not this one's
    cameras.adopt_legacy()  # a file saved by an earlier version
    # A batch render of this file will need the GPU from inside its render,
    # where it cannot be brought up: bring it up now.
    scene = bpy.context.scene
    # Not when the engine fallback is forced: on a machine without OpenGL,
    # trying can abort Blender (it does where libEGL is missing).
    if (bpy.app.background and scene is not None and glass_objects(scene)
            and (scene.curved_glass.live or shows_viewer_eye(scene))
            and not engine_fallback.forced() and not RUNTIME.force_engine_fallback):
        gpu_context.gpu_available()


@persistent
def on_undo(*_args):
    RUNTIME.last_uv.clear()
    # Undo puts back data the journal saw change and may report nothing of it: read all glass anew.
    RUNTIME.reads.clear()
    changes.JOURNAL.reset()
    forget_glass_scan()  # and find it anew: undo may have facetized or cleared some
    if RUNTIME.batch_cache is not None:
        RUNTIME.batch_cache.clear()
    # Live redraws what undo changed; with Live off, glass whose reflection undo emptied is redrawn once.
    _undone_scenes[:] = [scene.session_uid for scene in bpy.data.scenes
                         if not scene.curved_glass.live and lost_reflections(scene)]
    if _undone_scenes and not bpy.app.timers.is_registered(redraw_after_undo):
        bpy.app.timers.register(redraw_after_undo, first_interval=0.0)


_undone_scenes = []  # session_uids of the scenes redraw_after_undo redraws


def lost_reflections(scene):
    """The scene's glass whose reflection image undo or redo brought back empty.

    Undo and redo read back an image they restore: one the add-on draws (generated, not packed) comes back
    without its pixels, and the glass would show black (a file saved then would keep it so); one a save packed
    comes back as an undo step holds it, which may be from an earlier save than the last (a newcomer's run:
    20.7 against 27.3 dB). Such an image is not dirty (what the add-on draws into it makes it so), and has no
    data until something draws it (the viewport, as a blank image). After a save (packing makes it clean) the
    first undo redraws it once, whether or not undo read it back: nothing tells the two apart.
    """
    return [obj for obj in glass_objects(scene)
            if (image := obj.curved_glass.image) is not None and not (image.has_data and image.is_dirty)
            and ((image.source == "GENERATED" and image.packed_file is None) or image.name in RUNTIME.drawn_images)]


def redraw_after_undo():
    """Redraw the glass lost_reflections finds in the scenes on_undo noted (a timer: after undo finishes)."""
    asked, _undone_scenes[:] = list(_undone_scenes), []
    for scene in filter(None, map(scene_of, asked)):
        context = scene_context(scene)
        glass = lost_reflections(scene)
        if context is None or not glass or STATE.updating:
            continue
        STATE.updating = True
        try:
            with context:
                update_all(scene, bpy.context.evaluated_depsgraph_get(), glass)
        except Exception:  # a timer must never raise into Blender
            traceback.print_exc()
        finally:
            STATE.updating = False
    return None


@persistent
def on_save(*_args):
    """A saved file shows the camera's reflection, packed, so it renders the same anywhere, and keeps no camera
    of deleted glass (in a background script, where timers never run, _remove_leftovers_soon did not)."""
    for each in bpy.data.scenes:
        if leftover_cameras(each):
            remove_leftovers(each)
    scene = bpy.context.scene
    if (scene is not None and not bpy.app.background and live.on_main_thread() and not STATE.updating
            and shows_viewer_eye(scene)):
        STATE.updating = True
        try:
            update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        except Exception:
            traceback.print_exc()
        finally:
            STATE.updating = False
    for image in bpy.data.images:
        # Packing an already packed, unchanged image drops its data: only
        # pack what changed since it was last packed.
        if image.get(ATLAS_KEY) and image.has_data and (image.is_dirty or image.packed_file is None):
            try:
                image.pack()
            except RuntimeError:
                pass


@persistent
def on_save_post(*_args):
    viewer.redraw_for_viewer()


_HANDLERS = (
    (bpy.app.handlers.frame_change_post, on_frame_change),
    (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
    (bpy.app.handlers.load_post, on_load),
    (bpy.app.handlers.undo_post, on_undo),
    (bpy.app.handlers.redo_post, on_undo),
    (bpy.app.handlers.save_pre, on_save),
    (bpy.app.handlers.save_post, on_save_post),
    (bpy.app.handlers.render_init, on_render_start),
    (bpy.app.handlers.render_pre, on_render_pre),
    (bpy.app.handlers.render_post, on_render_post),
    (bpy.app.handlers.render_complete, on_render_end),
    (bpy.app.handlers.render_cancel, on_render_end),
)


def _after_world_bake():
    """A world baked in the background: Live redraws what reflects it."""
    for scene in bpy.data.scenes:
        if scene.curved_glass.live and glass_objects(scene):
            live.request_update(scene)


def register():
    for handler_list, function in _HANDLERS:
        if function not in handler_list:
            handler_list.append(function)
    if _after_world_bake not in world_bake.LISTENERS:
        world_bake.LISTENERS.append(_after_world_bake)
    changes.register()  # after the others: its handler goes first
    viewer.register()


def unregister():
    while _after_world_bake in world_bake.LISTENERS:
        world_bake.LISTENERS.remove(_after_world_bake)
    world_sky.forget()  # ends a bake still running
    viewer.unregister()
    changes.unregister()
    for handler_list, function in _HANDLERS:
        while function in handler_list:
            handler_list.remove(function)
    live.reset()
    for timer in (_remove_leftovers_soon, redraw_after_undo):
        if bpy.app.timers.is_registered(timer):
            bpy.app.timers.unregister(timer)
    _undone_scenes.clear()
    _object_counts.clear()
    RUNTIME.reset()
    shaders.release()
    exact_shader.release()
    exact_surface.release()
    downsample.release()
    sky_pass.release()
