"""One function that guarantees a GPU context, in the UI and in background mode."""

import threading

import bpy
import gpu

_ready = False
_drawn_windows = None  # the open windows (their addresses) when a window's GPU context was last known active

INSTALL_HINT = (
    "No OpenGL could be initialised. Install Mesa's software renderer and EGL "
    "(Debian/Ubuntu: sudo apt-get install libegl1 libgl1-mesa-dri libegl-mesa0), "
    "or run Blender on a machine with a GPU driver."
)


class GPUUnavailable(RuntimeError):
    """The gpu module cannot draw here."""


def _can_draw():
    try:
        gpu.types.GPUOffScreen(1, 1)
    except Exception:  # SystemError in background mode, others from drivers
        return False
    return True


def _initialise_by_render():
    """Before 5.3 a tiny Workbench render is what brings up the GPU in background mode."""
    had_render_result = "Render Result" in bpy.data.images
    scene = bpy.data.scenes.new("CGR GPU init")
    cam_data = bpy.data.cameras.new("CGR GPU init")
    cam = bpy.data.objects.new("CGR GPU init", cam_data)
    try:
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.engine = "BLENDER_WORKBENCH"
        scene.render.resolution_x = scene.render.resolution_y = 8
        scene.render.resolution_percentage = 100
        bpy.ops.render.render(scene=scene.name)
    finally:
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        bpy.data.scenes.remove(scene)
        if not had_render_result and "Render Result" in bpy.data.images:
            bpy.data.images.remove(bpy.data.images["Render Result"])


def open_windows():
    """The open windows' addresses; none in background mode."""
    manager = bpy.context.window_manager
    return tuple(window.as_pointer() for window in manager.windows) if manager is not None else ()


def note_drawn():
    """From a draw callback: Blender has a window's GPU context active, with the windows open now."""
    global _drawn_windows
    _drawn_windows = open_windows()


def ensure_window_context():
    """In the UI, a window's GPU context active before a timer, handler or operator draws.

    Closing a window discards its GPU context, and Blender has none active
    until it draws a window again: drawing from a timer in between hung or
    crashed Blender (helper 30: Live after a render window was closed).
    Where the open windows are not those of the last draw, the first window
    is drawn first (Blender's redraw_timer operator), which makes its
    context the active one. Not in background mode (its one GPU context
    stays) or off the main thread (nothing is drawn there).
    """
    global _drawn_windows
    if bpy.app.background:  # the bpy module too, with a window of its own that is never drawn
        return
    windows = open_windows()
    if windows == _drawn_windows or not windows or threading.current_thread() is not threading.main_thread():
        return
    window = bpy.context.window_manager.windows[0]
    try:
        with bpy.context.temp_override(window=window, screen=window.screen):
            bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=1)
    except RuntimeError:  # refused in this state of the UI: the draw goes on as before
        return
    _drawn_windows = windows


def ensure_gpu():
    """Make sure gpu drawing works, or raise GPUUnavailable with what to install."""
    global _ready
    ensure_window_context()
    if _ready:
        return
    if _can_draw():
        _ready = True
        return
    try:
        if hasattr(gpu, "init"):
            gpu.init()
        else:
            _initialise_by_render()
    except Exception as error:
        raise GPUUnavailable(f"{INSTALL_HINT} ({error})") from error
    if not _can_draw():
        raise GPUUnavailable(INSTALL_HINT)
    _ready = True


def is_ready():
    """Whether drawing already works, without trying to bring the GPU up."""
    return _ready or _can_draw()


def gpu_available():
    try:
        ensure_gpu()
    except GPUUnavailable:
        return False
    return True


def renderer_name():
    ensure_gpu()
    return gpu.platform.renderer_get()
