"""Live updates: one throttled update after edits, and the update every live path runs.

Blender renders F12 and animations in a job thread, and GPU calls off the
main thread crash: updates only ever draw on the main thread.

The throttle is a small state machine that can never go deaf: `_requested`
says an update is wanted, `_scheduled` that a timer will run. A request made
while the timer runs (its own depsgraph evaluation calls the depsgraph
handler) keeps the timer going for one more round instead of being lost.
"""

import threading
import traceback

import bpy

from ..render import engine_fallback, gpu_context
from ..render.gpu_context import GPUUnavailable
from . import renderers
from .glass_objects import glass_objects, in_edit_mode
from .render_state import STATE, render_running
from .runtime import RUNTIME
from .update import update_all, upload_prerendered
from .windows import scene_context, scene_of

THROTTLE_SECONDS = 0.1

_requested = False
_requested_scenes = []  # session_uids of the scenes asked for (None: the context's scene), in order
_scheduled = False
_skipped_for_edit_mode = False


def on_main_thread():
    return threading.current_thread() is threading.main_thread()


def skipped_for_edit_mode():
    return _skipped_for_edit_mode


def run_live_update(scene, depsgraph, allow_engine=True, **overrides):
    """Update all live glass for the current eye; never raises (handlers must not throw).

    Without a GPU the reflections are rendered with the render engine, seconds
    per camera: only where allow_engine (frame changes), not on the throttled
    updates that follow viewport edits. overrides: SetSettings fields for
    this update (the viewer's timer: exact_casts). Returns whether it updated.
    """
    global _skipped_for_edit_mode
    if STATE.updating or STATE.rendering_with_reflections or not on_main_thread() or engine_fallback.in_progress():
        return False
    if render_running() and not bpy.app.background:
        return False  # a render in the UI reads the atlas now: it is not redrawn under it
    if render_running() and RUNTIME.prerendered:
        # A batch render's frames were drawn ahead for the camera: they are uploaded.
        upload_prerendered(scene)
        return False
    if render_running() and not (renderers.engine_forced() or RUNTIME.gpu_fallback) and not gpu_context.is_ready():
        # Nothing can be drawn inside this render: bringing a GPU up takes a render of its own, which crashed
        # Blender here (the add-on enabled by a script after the file loaded, then -f 1). The engine's fallback,
        # where it is chosen already, refuses with what to do instead (renderers.check_engine_allowed).
        return False
    glass = glass_objects(scene)
    if in_edit_mode(glass):
        # A mesh in Edit Mode cannot take its UVs; update once Edit Mode ends.
        _skipped_for_edit_mode = True
        return False
    if not allow_engine and renderers.engine_needed():
        note = (f"No GPU: reflections follow frame changes only (rendered with {renderers.engine_name(scene)}, "
                "slow); press Update after edits")
        renderers.set_note([obj.name for obj in glass], note)
        return False
    STATE.updating = True
    _skipped_for_edit_mode = False
    try:
        update_all(scene, depsgraph, glass, **overrides)
    except GPUUnavailable as error:
        RUNTIME.gpu_fallback = True
        for obj in glass_objects(scene):
            RUNTIME.stats_for(obj.name).error = str(error)
    except Exception as error:  # a handler must never raise into Blender
        traceback.print_exc()
        for obj in glass_objects(scene):
            RUNTIME.stats_for(obj.name).error = f"Update failed: {error}"
    finally:
        STATE.updating = False
    return True


def _timer_update():
    global _requested, _scheduled
    _requested = False
    asked, _requested_scenes[:] = list(_requested_scenes), []
    for scene in _scenes_asked(asked):
        try:
            context = scene_context(scene)
            if context is None or not scene.curved_glass.live:
                continue
            with context:
                # Evaluating the depsgraph can run the depsgraph handler, which may
                # ask again: that request is kept (see the module's doc).
                run_live_update(scene, bpy.context.evaluated_depsgraph_get(), allow_engine=False)
        except Exception:
            traceback.print_exc()
    if _requested:
        return THROTTLE_SECONDS
    _scheduled = False
    return None


def _scenes_asked(asked):
    """The scenes of the requests' session_uids (None: the context's), each once, in order."""
    scenes = []
    for uid in asked:
        scene = bpy.context.scene if uid is None else scene_of(uid)
        if scene is not None and scene not in scenes:
            scenes.append(scene)
    return scenes


def request_update(scene=None):
    """Schedule one throttled live update of scene (viewport edits, setting changes; None: the context's)."""
    global _requested, _scheduled
    _requested = True
    uid = scene.session_uid if scene is not None else None  # kept by the scene, not its name (a rename)
    if uid not in _requested_scenes:
        _requested_scenes.append(uid)
    if _scheduled and bpy.app.timers.is_registered(_timer_update):
        return
    _scheduled = True
    if not bpy.app.timers.is_registered(_timer_update):
        bpy.app.timers.register(_timer_update, first_interval=THROTTLE_SECONDS)


def is_waiting():
    """Whether an update was asked for and a timer will run it (tests, the soak)."""
    return _requested and _scheduled and bpy.app.timers.is_registered(_timer_update)


def reset():
    """Forget pending requests: a loaded file drops timers, and unregister removes this one."""
    global _requested, _scheduled, _skipped_for_edit_mode
    if bpy.app.timers.is_registered(_timer_update):
        bpy.app.timers.unregister(_timer_update)
    _requested = _scheduled = _skipped_for_edit_mode = False
    _requested_scenes.clear()
