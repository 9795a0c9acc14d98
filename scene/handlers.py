"""Keeping reflections current: frame changes, viewport edits, file loads.

Blender renders F12 and animations in a job thread, and GPU calls off the
main thread crash. Handlers therefore only draw on the main thread; renders
that need reflections per frame go through curved_glass.render_animation
(UI) or `blender -b`, where frames change on the main thread.
"""

import threading
import traceback

import bpy
from bpy.app.handlers import persistent

from ..render import engine_fallback
from .glass_objects import ATLAS_KEY, FACET_CAMERA_KEY, glass_objects
from .runtime import RUNTIME

THROTTLE_SECONDS = 0.1
_pending = False
_updating = False
_skipped_for_edit_mode = False


def _on_main_thread():
    return threading.current_thread() is threading.main_thread()


def run_live_update(scene, depsgraph, allow_engine=True):
    """Update all live glass; never raises (handlers must not throw).

    Without a GPU the reflections are rendered with the render engine, seconds
    per camera: only where allow_engine (frame changes), not on the throttled
    updates that follow viewport edits.
    """
    global _updating, _skipped_for_edit_mode
    if _updating or not _on_main_thread() or engine_fallback.in_progress():
        return
    glass = glass_objects(scene)
    if any(obj.mode == "EDIT" for obj in glass):
        # A mesh in Edit Mode cannot take its UVs; update once Edit Mode ends.
        _skipped_for_edit_mode = True
        return
    from .pipeline import update_all
    from ..render.gpu_context import GPUUnavailable
    from . import renderers

    if not allow_engine and renderers.engine_needed():
        note = (f"No GPU: reflections follow frame changes only (rendered with {renderers.engine_name(scene)}, "
                "slow); press Update after edits")
        renderers.set_note([obj.name for obj in glass], note)
        return
    _updating = True
    _skipped_for_edit_mode = False
    try:
        update_all(scene, depsgraph, glass)
    except GPUUnavailable as error:
        RUNTIME.gpu_fallback = True
        for obj in glass_objects(scene):
            RUNTIME.stats_for(obj.name).error = str(error)
    except Exception as error:  # a handler must never raise into Blender
        traceback.print_exc()
        for obj in glass_objects(scene):
            RUNTIME.stats_for(obj.name).error = f"Update failed: {error}"
    finally:
        _updating = False


@persistent
def on_frame_change(scene, depsgraph=None):
    if not scene.curved_glass.live:
        return
    if depsgraph is None:
        depsgraph = bpy.context.evaluated_depsgraph_get()
    run_live_update(scene, depsgraph)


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


def _is_own_update(update, glass_names, own_collections=()):
    idblock = update.id
    if _is_own_by_type(idblock):
        return True
    if isinstance(idblock, bpy.types.Collection) and idblock.name in own_collections:
        return True  # the facet cameras' collection, touched when they are placed
    # Our UV writes touch the glass's geometry; only its moves matter.
    return (isinstance(idblock, bpy.types.Object) and idblock.name in glass_names
            and not update.is_updated_transform)


@persistent
def on_depsgraph_update(scene, depsgraph=None):
    global _pending
    if _updating or _pending or not scene.curved_glass.live or depsgraph is None:
        return
    updates = list(depsgraph.updates)
    # Most updates during playback are the add-on's own (the atlas, the
    # material): decided without scanning the scene for glass.
    if not _skipped_for_edit_mode and all(_is_own_by_type(update.id) for update in updates):
        return
    glass = glass_objects(scene)
    names = {obj.name for obj in glass}
    if not names:
        return
    if _skipped_for_edit_mode:
        request_update()
        return
    collections = {obj.curved_glass.collection.name for obj in glass if obj.curved_glass.collection is not None}
    if all(_is_own_update(update, names, collections) for update in updates):
        return
    request_update()


def _timer_update():
    global _pending
    _pending = False
    try:
        context = bpy.context
        scene = context.scene
        if scene is not None and scene.curved_glass.live:
            run_live_update(scene, context.evaluated_depsgraph_get(), allow_engine=False)
    except Exception:
        traceback.print_exc()
    return None


def request_update():
    """Schedule one throttled live update (viewport edits, setting changes)."""
    global _pending
    if _pending:
        return
    _pending = True
    if bpy.app.timers.is_registered(_timer_update):
        return
    bpy.app.timers.register(_timer_update, first_interval=THROTTLE_SECONDS)


_prerendering = False
_render_running = False


def render_running():
    """Whether Blender is rendering (other than the engine fallback's own renders)."""
    return _render_running or bpy.app.is_job_running("RENDER")


@persistent
def on_render_start(scene, *_args):
    """Batch renders: draw the frame range's reflections while a GPU context exists.

    In background mode the render runs on the main thread, and from its
    second frame on no GPU context is current in frame handlers. In the UI the
    render runs in a job thread, where nothing may be drawn: there the
    'Render Animation with Reflections' operator is the way.
    """
    global _prerendering, _updating, _render_running
    if engine_fallback.in_progress():
        return  # the add-on's own render of a reflection camera
    _render_running = True
    if not bpy.app.background or not _on_main_thread() or _prerendering or not scene.curved_glass.live:
        return
    if not glass_objects(scene):
        return
    from ..render import gpu_context
    from .pipeline import GlassError, prerender_frames

    if engine_fallback.forced() or RUNTIME.force_engine_fallback or RUNTIME.gpu_fallback:
        # Probing the GPU can abort Blender on such machines; and the engine
        # cannot render reflections from inside this render.
        print("curved_glass: no GPU drawing here; reflections keep their last state in this render "
              "(render with `--command curved_glass render`, or bake)")
        return
    if not gpu_context.is_ready():
        # Bringing the GPU up needs a render of its own, which cannot run
        # inside this one.
        print("curved_glass: no GPU context at render start; reflections keep their last state")
        return

    _prerendering = _updating = True
    try:
        frames = range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))
        prerender_frames(scene, frames)
    except GlassError as error:
        # Something the user can fix: say what, without a traceback.
        print(f"curved_glass: reflections were not drawn ahead for this render: {error}")
    except Exception:
        traceback.print_exc()
    finally:
        _prerendering = _updating = False


@persistent
def on_render_end(*_args):
    global _render_running
    if engine_fallback.in_progress():
        return
    _render_running = False
    RUNTIME.prerendered.clear()


@persistent
def on_load(*_args):
    global _pending, _render_running
    # Caches name objects of the file that was open; a new file starts afresh.
    RUNTIME.reset()
    # Loading a file drops non-persistent timers: a pending update is gone,
    # and a stale flag would block every later request_update().
    _pending = False
    _render_running = False
    # A batch render of this file will need the GPU from inside its render,
    # where it cannot be brought up: bring it up now.
    scene = bpy.context.scene
    # Not when the engine fallback is forced: on a machine without OpenGL,
    # trying can abort Blender (it does where libEGL is missing).
    if (bpy.app.background and scene is not None and scene.curved_glass.live and glass_objects(scene)
            and not engine_fallback.forced() and not RUNTIME.force_engine_fallback):
        from ..render.gpu_context import gpu_available

        gpu_available()


@persistent
def on_undo(*_args):
    RUNTIME.last_uv.clear()
    if RUNTIME.batch_cache is not None:
        RUNTIME.batch_cache.clear()


@persistent
def on_save(*_args):
    """Pack reflection atlases so a saved file shows its last reflection anywhere."""
    for image in bpy.data.images:
        # Packing an already packed, unchanged image drops its data: only
        # pack what changed since it was last packed.
        if image.get(ATLAS_KEY) and image.has_data and (image.is_dirty or image.packed_file is None):
            try:
                image.pack()
            except RuntimeError:
                pass


_HANDLERS = (
    (bpy.app.handlers.frame_change_post, on_frame_change),
    (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
    (bpy.app.handlers.load_post, on_load),
    (bpy.app.handlers.undo_post, on_undo),
    (bpy.app.handlers.redo_post, on_undo),
    (bpy.app.handlers.save_pre, on_save),
    (bpy.app.handlers.render_init, on_render_start),
    (bpy.app.handlers.render_complete, on_render_end),
    (bpy.app.handlers.render_cancel, on_render_end),
)


def register():
    for handler_list, function in _HANDLERS:
        if function not in handler_list:
            handler_list.append(function)


def unregister():
    global _pending
    for handler_list, function in _HANDLERS:
        while function in handler_list:
            handler_list.remove(function)
    if bpy.app.timers.is_registered(_timer_update):
        bpy.app.timers.unregister(_timer_update)
    _pending = False
    from ..render import shaders

    RUNTIME.reset()
    shaders.release()
