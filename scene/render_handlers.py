"""Blender's render handlers: batch renders draw their reflections for the camera, frame by frame.

`blender -b file -a` leaves no GPU context between frames: the frame range's
reflections are drawn ahead when the render starts (on_render_start), and
each is uploaded as its frame renders. Each frame of a
-f list is a render of its own, drawn as it starts (on_render_pre). In the UI
the render runs in a job thread, where nothing may be drawn: F12 and Ctrl+F12
show the reflections as they are, and Ctrl+F12 says so.
"""

import sys
import time
import traceback

import bpy
from bpy.app.handlers import persistent

from ..core.render_request import requested_frames
from ..render import engine_fallback, gpu_context
from . import live, material, persistent_data, renderers
from .errors import GlassError
from .glass_objects import glass_objects, instanced_glass_message
from .render_state import STATE
from .runtime import RUNTIME
from .update import prerender_frames, shows_viewer_eye, upload_prerendered


@persistent
def on_render_start(scene, *_args):
    """Batch renders: draw the frame range's reflections for the camera while a GPU context exists.

    In background mode the render runs on the main thread, and from its
    second frame on no GPU context is current in frame handlers. Frames are
    drawn ahead with Live on, and also with it off when the saved atlas shows
    a viewport's eye (a render shows the camera's). In the UI the render runs
    in a job thread, where nothing may be drawn. A command line that renders
    frames (-f) has each drawn as it renders (on_render_pre), not the whole range.
    """
    if engine_fallback.in_progress():
        return  # the add-on's own render of a reflection camera
    STATE.render_running = True
    STATE.started_frame = scene.frame_current
    STATE.stale_animation = ""
    if (not bpy.app.background or not live.on_main_thread() or STATE.prerendering
            or STATE.rendering_with_reflections):  # that path has drawn this frame for the camera already
        return
    glass = glass_objects(scene)
    if not glass:
        instanced = instanced_glass_message(scene)
        if instanced:
            print(f"curved_glass: the reflections keep their saved state in this render: {instanced}")
        return
    if not (scene.curved_glass.live or shows_viewer_eye(scene)):
        if any(material.shown_bake(obj.curved_glass.material) is None for obj in glass):
            # As in the viewport, Live off keeps the reflections as last drawn: said, as a render would not show it.
            print("curved_glass: Live is off: every frame of this render shows the reflections as last drawn "
                  "(turn Live on, render with `--command curved_glass render`, or bake)")
        return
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
    # Off for a single frame too: a script's stills are renders of one frame each, and each would show the
    # first one's reflection (a tester's run: 22 against 31 dB).
    STATE.updating = True  # the add-on's own change, no edit for Live
    try:
        if persistent_data.turn_off(scene):
            STATE.persistent_data_off = scene.name
            print(f"curved_glass: {persistent_data.NOTE}")
    finally:
        STATE.updating = False
    if requested_frames(sys.argv, scene.frame_start, scene.frame_end):
        # Each frame of a -f list is a render of its own, started with the scene still at the frame the file was
        # saved at: its frame is drawn at its render_pre, where the scene stands at it. Drawing the whole list
        # at each start cost the square of its length (19.3 s against 2.35 for -a at 40 frames).
        STATE.draw_at_render_pre = True
        return
    _draw_ahead(scene, glass, frames_to_draw_ahead(scene), "drawn ahead for")


def _draw_ahead(scene, glass, frames, drawn):
    """Draw frames' reflections for the render (RUNTIME.prerendered), saying how long it took; returns how
    many frames were drawn, and never raises."""
    STATE.prerendering = STATE.updating = True
    done = 0
    try:
        started = time.perf_counter()
        done = prerender_frames(scene, frames)
        on_disk = len(RUNTIME.prerendered.spilled)
        print(f"curved_glass: reflections {drawn} {done} frame{'s' if done != 1 else ''} of the render "
              f"in {time.perf_counter() - started:.1f} s"
              + (f" ({on_disk} kept on disk in {RUNTIME.prerendered.spill_folder} until it ends)" if on_disk else ""))
        for note in renderers.notes(obj.name for obj in glass):  # the last frame's: what a render should know
            print(f"curved_glass: {note}")
    except GlassError as error:
        # Something the user can fix: say what, without a traceback.
        print(f"curved_glass: reflections were not drawn for this render: {error}")
    except Exception:
        traceback.print_exc()
    finally:
        STATE.prerendering = STATE.updating = False
    return done


def frames_to_draw_ahead(scene):
    """The frames an animation's start (-a, or a render from a script) draws: the scene's range and the frame it
    stands at (a script's still may lie outside the range)."""
    current = scene.frame_current
    frames = range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))
    return list(frames) if current in frames else sorted([*frames, current])


def _draw_rendered_frame(scene):
    """A -f frame's render: its frame drawn now, where the scene stands at it (on_render_start); returns
    whether it was."""
    STATE.draw_at_render_pre = False
    if not gpu_context.is_ready():
        print("curved_glass: no GPU context as the frame renders; reflections keep their last state")
        return False
    glass = glass_objects(scene)
    return bool(glass) and _draw_ahead(scene, glass, [scene.frame_current], "drawn for") > 0


@persistent
def on_render_pre(scene, *_args):
    """Every frame of a batch render uploads the frame drawn ahead, Live on or off; in the UI, an animation
    render (Ctrl+F12), which runs in a job thread where nothing may be drawn, is said to show one frame's."""
    if engine_fallback.in_progress():
        return
    if bpy.app.background:
        drawn_now = live.on_main_thread() and STATE.draw_at_render_pre and _draw_rendered_frame(scene)
        if live.on_main_thread() and RUNTIME.prerendered:
            STATE.render_frame = scene.frame_current  # its motion blur's time steps show this frame's too
            if drawn_now or not scene.curved_glass.live:  # else Live uploaded it on the frame change
                upload_prerendered(scene)
        return
    if (STATE.rendering_with_reflections or STATE.stale_animation or STATE.started_frame is None
            or scene.frame_current == STATE.started_frame):
        return
    drawn = [obj for obj in glass_objects(scene) if material.shown_bake(obj.curved_glass.material) is None]
    if drawn:  # a bake's frames follow the render; drawn reflections cannot
        seen_from = RUNTIME.stats_for(drawn[0].name).eye or "the eye drawn last"
        STATE.stale_animation = (f"Render Animation (Ctrl+F12) cannot redraw reflections between frames: every "
                                 f"frame shows those of frame {STATE.started_frame}, seen from {seen_from}. Use "
                                 f"Render Animation with Reflections")
        print(f"curved_glass: {STATE.stale_animation}")


@persistent
def on_render_post(*_args):
    if not engine_fallback.in_progress():
        STATE.render_frame = None


@persistent
def on_render_end(*_args):
    if engine_fallback.in_progress():
        return
    STATE.render_running = False
    STATE.render_frame = None
    STATE.draw_at_render_pre = False
    RUNTIME.prerendered.clear()
    restore_persistent_data()


def restore_persistent_data():
    """Persistent Data back on in the scene a render turned it off in (persistent_data)."""
    scene = bpy.data.scenes.get(STATE.persistent_data_off) if STATE.persistent_data_off else None
    STATE.persistent_data_off = ""
    if scene is not None:
        scene.render.use_persistent_data = True
