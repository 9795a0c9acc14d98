"""Watching the 3D Viewports: which one a person navigates, and keeping its reflections current.

A draw handler runs for every 3D Viewport region each time it redraws. It
only compares the region's view matrix with the last one it saw (no GPU
work, no update): when a person navigates, that region becomes its scene's
viewer (RUNTIME.viewers, core.eye.ViewStates of plain values) and a timer is
started. The timer updates at a steady rate while the view moves, one
update at a time (timers run on the main thread, one after another), and
once the view stops it draws the final view and stops. While the view
moves, Exact glass casts none of its rays (they cost about 5 us each, all
of them again for every new eye); once it stops, one more update casts
them for the view drawn last.

A region in camera view follows the camera when it moves; that is no
navigation, but entering or leaving camera view is.

Each scene has its own viewer: with two windows showing two scenes, the
viewport navigated in one is that scene's eye alone, and the timer updates
that scene (in its window's context), not the one the active window shows.
"""

import time
import traceback

import bpy

from ..core.eye import ViewState
from ..render import gpu_context
from . import live
from .eye import set_viewer, viewer_of
from .glass_objects import glass_objects
from .render_state import STATE, render_running
from .runtime import RUNTIME
from .windows import scene_context, scene_of

PERIOD_SECONDS = 0.08  # at most 12.5 updates a second while the view moves
MIN_GAP_SECONDS = 0.01  # the UI gets at least this long between two updates

_seen = {}  # region pointer -> (view key, in camera view)
# Scenes are named by their session_uid, as RUNTIME.viewers names them (scene.eye.viewer_of).
_viewer_regions = {}  # scene -> the region pointer of its viewer
_drawn_keys = {}  # scene -> the key of the viewer's view drawn last
_casts_pending = set()  # the scenes whose view drawn last was drawn without Exact's casts
_draw_handle = None
_moved_at = 0.0
_timings = []  # (seconds from the view change to its atlas, for the bench)


def _rows(matrix):
    return tuple(tuple(row) for row in matrix)


def _label(context, region_data):
    screen, area = context.screen, context.area
    number = next((i for i, a in enumerate(screen.areas, start=1) if a == area), 0) if screen and area else 0
    label = f"3D Viewport {number}" + (f" of '{screen.name}'" if screen is not None else "")
    space = context.space_data
    quads = list(getattr(space, "region_quadviews", ()) or ())
    if quads:
        pane = next((i for i, q in enumerate(quads, start=1) if q == region_data), 0)
        label += f", quad view pane {pane}" if pane else ", quad view"
    return label


def observe(context):
    """Note the view of the region being drawn; returns whether it was navigated."""
    global _moved_at
    rv3d = context.region_data
    region = context.region
    scene = context.scene
    if rv3d is None or region is None or scene is None:
        return False
    pointer = region.as_pointer()
    view = _rows(rv3d.view_matrix)
    in_camera = rv3d.view_perspective == "CAMERA"
    last = _seen.get(pointer)
    _seen[pointer] = (view, in_camera)
    navigated = last is not None and (last[1] != in_camera or (last[0] != view and not in_camera))
    # A viewport navigated while showing another scene, whose window now shows this one, is its viewer too.
    switched = not navigated and viewer_of(scene) is None and pointer in _viewer_regions.values()
    if not (navigated or switched) and pointer != _viewer_regions.get(scene.session_uid):
        return False
    viewer = viewer_of(scene)
    state = ViewState(view_matrix=view, window_matrix=_rows(rv3d.window_matrix), width=region.width,
                      height=region.height, perspective=bool(rv3d.is_perspective), in_camera_view=in_camera,
                      label=_label(context, rv3d) if navigated or switched or viewer is None else viewer.label)
    if viewer is not None and pointer == _viewer_regions.get(scene.session_uid) and state.key == viewer.key:
        return False
    set_viewer(scene, state)
    _viewer_regions[scene.session_uid] = pointer
    _moved_at = time.perf_counter()
    start_watching()
    return navigated


def _draw_callback():
    gpu_context.note_drawn()
    try:
        observe(bpy.context)  # the timer it may start does nothing unless Live is on
    except Exception:  # a draw callback must never raise into Blender
        pass


def _update_scene(uid, viewer, busy):
    """One tick for the scene of session_uid uid, whose viewer is viewer; returns seconds to the next, or None:
    settled."""
    scene = scene_of(uid)
    if scene is None or not scene.curved_glass.live:
        return None
    settled = viewer.key == _drawn_keys.get(uid)
    if settled and uid not in _casts_pending:
        return None  # settled: the next navigation starts the timer again
    if busy:
        return PERIOD_SECONDS  # the atlas is the render's now
    context = scene_context(scene)
    if context is None:
        return None  # shown nowhere: nothing to keep current
    start = time.perf_counter()
    moved_at = _moved_at
    moving = not settled and uid in _drawn_keys  # a view after a view: Exact casts once they stop
    with context:
        updated = live.run_live_update(scene, bpy.context.evaluated_depsgraph_get(), allow_engine=False,
                                       exact_casts=not moving)
    if updated:
        if moving and any(g.curved_glass.correction == "PIXEL" for g in glass_objects(scene)):
            _casts_pending.add(uid)
        else:
            _casts_pending.discard(uid)
        if not settled:
            _drawn_keys[uid] = viewer.key
            _timings.append((moved_at, start, time.perf_counter()))
            del _timings[:-512]
    return max(MIN_GAP_SECONDS, PERIOD_SECONDS - (time.perf_counter() - start))


def _tick():
    busy = render_running() or STATE.rendering_with_reflections or STATE.updating
    waits = []
    for uid, viewer in list(RUNTIME.viewers.items()):
        try:
            waits.append(_update_scene(uid, viewer, busy))
        except Exception:  # one scene's failure must not stop the timer for the others (a timer that raises is dropped)
            traceback.print_exc()
    waits = [w for w in waits if w is not None]
    return min(waits) if waits else None


def start_watching():
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=MIN_GAP_SECONDS)


def redraw_for_viewer():
    """Draw the viewers' reflections again (after a render or a save drew the camera's)."""
    _drawn_keys.clear()
    _casts_pending.clear()
    if RUNTIME.viewers:
        start_watching()


def update_timings():
    """(view change, update start, update end) perf_counter times of the recent view updates (the bench)."""
    return list(_timings)


def register():
    global _draw_handle
    if _draw_handle is None and not bpy.app.background:
        _draw_handle = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_PIXEL")


def unregister():
    global _draw_handle
    if _draw_handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_draw_handle, "WINDOW")
        _draw_handle = None
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    forget()


def forget():
    """A new file: no viewport has been navigated in it yet."""
    _seen.clear()
    _viewer_regions.clear()
    _drawn_keys.clear()
    _casts_pending.clear()
    RUNTIME.viewers.clear()
