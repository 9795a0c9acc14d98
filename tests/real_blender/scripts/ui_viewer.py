# SPDX-License-Identifier: GPL-3.0-or-later
"""Drive the real Blender UI (under Xvfb): orbit the viewport, check the glass follows the viewer.

Run by tests/real_blender/test_ui_viewer.py with the paper room. One step per
timer tick, so the window manager draws (and the add-on's draw handler
watches the view) in between. Culling and level of detail are off, so the
atlas depends on the eye's position alone. CGR_UI_CORRECTION picks the
Curvature (default NONE: Flat Panes), set once the glass is facetized, as
its dropdown would. Results go to $CGR_SCREENSHOT_PNG + ".json"; pixels are
compared here and only the figures are written.
"""

import json
import math
import os
import subprocess
import sys
import time
import traceback

import bpy
import mathutils
import numpy as np

PNG = os.environ["CGR_SCREENSHOT_PNG"]
RESULTS = PNG + ".json"
OUT = os.path.dirname(PNG)
TICK = 0.4
CORRECTION = os.environ.get("CGR_UI_CORRECTION", "NONE")
results = {"errors": [], "steps": []}
state = {}


def _window():
    return bpy.context.window_manager.windows[0]


def _view3d():
    window = _window()
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    return window, area, next(r for r in area.regions if r.type == "WINDOW")


def _glass():
    return bpy.data.objects["Glass"]


def _atlas():
    image = _glass().curved_glass.image
    pixels = np.empty(len(image.pixels), dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


def _psnr(a, b):
    mse = float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2))
    return float("inf") if mse == 0 else 10 * math.log10(1.0 / mse)


def _stats():
    from importlib import import_module

    package = next(name for name in sys.modules if name.endswith(".scene.runtime") and "curved_glass" in name)
    return import_module(package).RUNTIME.stats_for("Glass")


def step_setup():
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screen_full_area()
    scene = bpy.context.scene
    scene.frame_set(9)
    shared = scene.curved_glass
    shared.use_culling = shared.use_lod = False
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj.name == "Glass")
    bpy.context.view_layer.objects.active = _glass()
    window, area, region = _view3d()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "SOLID"
    space.shading.light = "FLAT"
    space.show_region_ui = True  # the sidebar, for the screenshot
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        result = bpy.ops.curved_glass.facetize(facets=16, resolution=128)
    results["facetize"] = sorted(result)
    _glass().curved_glass.correction = CORRECTION
    results["correction"] = _glass().curved_glass.correction
    shared.live = True
    results["solid_color_after_live"] = space.shading.color_type


def step_camera_atlas():
    window, area, region = _view3d()
    ui = next(r for r in area.regions if r.type == "UI")
    try:
        ui.active_panel_category = "Glass"  # settable once the sidebar has drawn its tabs
    except (AttributeError, TypeError, ValueError):
        pass
    state["camera_atlas"] = _atlas()
    results["eye_in_camera_view"] = _stats().eye


def step_orbit():
    """Leave camera view and turn the view about the glass, a little per tick, as a person orbits."""
    window, area, region = _view3d()
    r3d = area.spaces.active.region_3d
    step = state.get("orbit_step", 0)
    if step == 0:
        r3d.view_perspective = "PERSP"
        r3d.view_location = (0.0, 1.5, 1.2)
        r3d.view_distance = 3.2
        state["moves"] = []
    angle = math.radians(-8 + 6 * step)
    r3d.view_rotation = mathutils.Euler((math.radians(82), 0.0, angle)).to_quaternion()
    state["moves"].append(time.perf_counter())
    state["orbit_step"] = step + 1
    return state["orbit_step"] >= 6


def step_settled():
    """After the last move: the atlas equals the camera's from the viewport's eye."""
    window, area, region = _view3d()
    r3d = area.spaces.active.region_3d
    results["eye_after_orbit"] = _stats().eye
    viewer_atlas = _atlas()
    eye = r3d.view_matrix.inverted().translation.copy()
    results["viewport_eye"] = list(eye)
    scene = bpy.context.scene
    cam = scene.camera
    state["camera_matrix"] = cam.matrix_world.copy()
    scene.curved_glass.eye = "CAMERA"
    cam.location = eye
    bpy.context.view_layer.update()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.curved_glass.update()
    at_eye = _atlas()
    results["settled_vs_camera_at_eye_max"] = float(np.abs(viewer_atlas - at_eye).max())
    results["settled_vs_camera_at_eye_db"] = _psnr(viewer_atlas, at_eye)
    results["orbit_changed_atlas_max"] = float(np.abs(viewer_atlas - state["camera_atlas"]).max())
    cam.matrix_world = state["camera_matrix"]
    scene.curved_glass.eye = "AUTO"
    bpy.context.view_layer.update()
    state["viewer_atlas"] = viewer_atlas


def step_wait_viewer_back():
    return bool(np.array_equal(_atlas(), state["viewer_atlas"])) or state.setdefault("waits", 0) > 8 or \
        state.__setitem__("waits", state["waits"] + 1)


def _render_to(path):
    image = bpy.data.images["Render Result"]
    image.save_render(path, scene=bpy.context.scene)
    loaded = bpy.data.images.load(path)
    pixels = np.empty(len(loaded.pixels), dtype=np.float32)
    loaded.pixels.foreach_get(pixels)
    bpy.data.images.remove(loaded)
    return pixels


def step_render_image():
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.color_type = "TEXTURE"
    scene.display.shading.light = "FLAT"
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        results["render_image"] = sorted(bpy.ops.curved_glass.render_image())


def step_wait_render():
    if bpy.app.is_job_running("RENDER"):
        return False
    state["rendered"] = _render_to(os.path.join(OUT, "render_image.png"))
    return True


def step_camera_render():
    scene = bpy.context.scene
    scene.curved_glass.eye = "CAMERA"
    # The reference is drawn as Render Image with Reflections draws (its Render anti-aliasing), here by Update.
    settings = _glass().curved_glass
    viewport_anti_aliasing = settings.viewport_anti_aliasing
    settings.viewport_anti_aliasing = settings.render_anti_aliasing
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.curved_glass.update()
        bpy.ops.render.render()
    reference = _render_to(os.path.join(OUT, "render_camera.png"))
    results["render_vs_camera_atlas_db"] = _psnr(state["rendered"], reference)
    results["render_vs_camera_atlas_max"] = float(np.abs(state["rendered"] - reference).max())
    settings.viewport_anti_aliasing = viewport_anti_aliasing
    scene.curved_glass.eye = "AUTO"


def step_ortho():
    window, area, region = _view3d()
    r3d = area.spaces.active.region_3d
    r3d.view_perspective = "ORTHO"
    r3d.view_rotation = mathutils.Euler((math.radians(80), 0.0, math.radians(10))).to_quaternion()


def step_ortho_check():
    results["eye_ortho"] = _stats().eye
    return "orthographic" in results["eye_ortho"] or state.setdefault("ortho_waits", 0) > 8 or \
        state.__setitem__("ortho_waits", state["ortho_waits"] + 1)


def step_quad():
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.screen.region_quadview()


def step_quad_orbit():
    window, area, region = _view3d()
    quads = list(area.spaces.active.region_quadviews)
    results["quad_views"] = len(quads)
    if quads:
        free = quads[-1]  # the user view, which can turn
        free.view_perspective = "PERSP"
        free.view_rotation = mathutils.Euler((math.radians(75), 0.0, math.radians(20))).to_quaternion()


def step_quad_check():
    results["eye_quad"] = _stats().eye
    return "quad view" in results["eye_quad"] or state.setdefault("quad_waits", 0) > 8 or \
        state.__setitem__("quad_waits", state["quad_waits"] + 1)


def step_new_window():
    window, area, region = _view3d()
    before = len(bpy.context.window_manager.windows)  # the render window of Render Image may be one
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.wm.window_new()
    results["windows_added"] = len(bpy.context.window_manager.windows) - before


def step_second_window_orbit():
    """Navigate a 3D Viewport of the second window: it becomes the viewer."""
    wm = bpy.context.window_manager
    second = wm.windows[-1]  # the one window_new opened
    areas = [a for a in second.screen.areas if a.type == "VIEW_3D"]
    results["second_window_screen"] = second.screen.name
    if not areas:
        return None
    r3d = areas[0].spaces.active.region_3d
    r3d.view_perspective = "PERSP"
    r3d.view_rotation = mathutils.Euler((math.radians(70), 0.0, math.radians(-25))).to_quaternion()
    for area in second.screen.areas:
        area.tag_redraw()


def step_second_window_check():
    results["eye_second_window"] = _stats().eye
    name = results.get("second_window_screen", "?")
    return name in results["eye_second_window"] or state.setdefault("window_waits", 0) > 8 or \
        state.__setitem__("window_waits", state["window_waits"] + 1)


def step_clear():
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.curved_glass.clear()
    results["solid_color_after_clear"] = area.spaces.active.shading.color_type


def step_screenshot():
    shot = subprocess.run(["import", "-window", "root", PNG], capture_output=True, text=True)
    results["import_rc"] = shot.returncode


STEPS = [(step_setup, 1.5), (None, TICK), (step_camera_atlas, TICK), (step_orbit, 0.06), (None, 1.0),
         (step_settled, TICK), (step_wait_viewer_back, TICK), (None, TICK), (step_screenshot, TICK),
         (step_render_image, TICK), (step_wait_render, TICK),
         (step_camera_render, TICK), (step_ortho, TICK), (None, 1.0), (step_ortho_check, TICK),
         (step_quad, TICK), (None, TICK), (step_quad_orbit, TICK), (None, 1.0), (step_quad_check, TICK),
         (step_new_window, 1.0), (step_second_window_orbit, TICK), (None, 1.0), (step_second_window_check, TICK),
         (step_clear, TICK)]
_index = 0


def tick():
    global _index
    func, delay = STEPS[_index]
    if func is not None:
        try:
            if func() is False:
                return delay
            results["steps"].append(func.__name__)
        except Exception:
            results["errors"].append(f"{func.__name__}: {traceback.format_exc()}")
            _index = len(STEPS)
    _index += 1
    for area in _window().screen.areas:
        area.tag_redraw()
    if _index >= len(STEPS):
        with open(RESULTS, "w") as f:
            json.dump(results, f, indent=2, default=str)
        bpy.app.timers.register(lambda: bpy.ops.wm.quit_blender() and None, first_interval=0.1)
        return None
    return delay


bpy.app.timers.register(tick, first_interval=STEPS[0][1])
