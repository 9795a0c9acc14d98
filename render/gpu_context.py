"""One function that guarantees a GPU context, in the UI and in background mode."""

import bpy
import gpu

_ready = False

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


def ensure_gpu():
    """Make sure gpu drawing works, or raise GPUUnavailable with what to install."""
    global _ready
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
