"""Watching the 3D Viewports: which one a person navigates, and keeping its reflections current.

A draw handler runs for every 3D Viewport region each time it redraws. It
only compares the region's view matrix with the last one it saw (no GPU
work, no update): when a person navigates, that region becomes the viewer
(RUNTIME.viewer, a core.eye.ViewState of plain values) and a timer is
started. The timer updates at a steady rate while the view moves, one
update at a time (timers run on the main thread, one after another), and
once the view stops it draws the final view and stops. While the view
moves, Exact glass casts none of its rays (they cost about 5 us each, all
of them again for every new eye); once it stops, one more update casts
them for the view drawn last.

A region in camera view follows the camera when it moves; that is no
navigation, but entering or leaving camera view is.
"""

import time

import bpy

from ..core.eye import ViewState
from . import live
from .glass_objects import glass_objects
from .render_state import STATE, render_running
from .runtime import RUNTIME

PERIOD_SECONDS = 0.08  # at most 12.5 updates a second while the view moves
MIN_GAP_SECONDS = 0.01  # the UI gets at least this long between two updates

_seen = {}  # region pointer -> (view key, in camera view)
_viewer_region = None
_drawn_key = None
_casts_pending = False  # the view drawn last was drawn without Exact's casts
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
    global _viewer_region, _moved_at
    rv3d = context.region_data
    region = context.region
    if rv3d is None or region is None:
        return False
    pointer = region.as_pointer()
    view = _rows(rv3d.view_matrix)
    in_camera = rv3d.view_perspective == "CAMERA"
    last = _seen.get(pointer)
    _seen[pointer] = (view, in_camera)
    navigated = last is not None and (last[1] != in_camera or (last[0] != view and not in_camera))
    if not navigated and pointer != _viewer_region:
        return False
    state = ViewState(view_matrix=view, window_matrix=_rows(rv3d.window_matrix), width=region.width,
                      height=region.height, perspective=bool(rv3d.is_perspective), in_camera_view=in_camera,
                      label=_label(context, rv3d) if navigated or RUNTIME.viewer is None else RUNTIME.viewer.label)
    if RUNTIME.viewer is not None and pointer == _viewer_region and state.key == RUNTIME.viewer.key:
        return False
    RUNTIME.viewer = state
    _viewer_region = pointer
    _moved_at = time.perf_counter()
    start_watching()
    return navigated


def _draw_callback():
    try:
        observe(bpy.context)  # the timer it may start does nothing unless Live is on
    except Exception:  # a draw callback must never raise into Blender
        pass


def _tick():
    global _drawn_key, _casts_pending
    scene = bpy.context.scene
    if scene is None or not scene.curved_glass.live:
        return None
    viewer = RUNTIME.viewer
    settled = viewer is not None and viewer.key == _drawn_key
    if viewer is None or (settled and not _casts_pending):
        return None  # settled: the next navigation starts the timer again
    if render_running() or STATE.rendering_with_reflections or STATE.updating:
        return PERIOD_SECONDS  # the atlas is the render's now
    start = time.perf_counter()
    moved_at = _moved_at
    moving = not settled and _drawn_key is not None  # a view after a view: Exact casts once they stop
    if live.run_live_update(scene, bpy.context.evaluated_depsgraph_get(), allow_engine=False,
                            exact_casts=not moving):
        _casts_pending = moving and any(g.curved_glass.correction == "PIXEL" for g in glass_objects(scene))
        if not settled:
            _drawn_key = viewer.key
            _timings.append((moved_at, start, time.perf_counter()))
            del _timings[:-512]
    return max(MIN_GAP_SECONDS, PERIOD_SECONDS - (time.perf_counter() - start))


def start_watching():
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=MIN_GAP_SECONDS)


def redraw_for_viewer():
    """Draw the viewer's reflections again (after a render or a save drew the camera's)."""
    global _drawn_key, _casts_pending
    _drawn_key, _casts_pending = None, False
    if RUNTIME.viewer is not None:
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
    global _viewer_region, _drawn_key, _casts_pending
    _seen.clear()
    _viewer_region = _drawn_key = None
    _casts_pending = False
    RUNTIME.viewer = None
