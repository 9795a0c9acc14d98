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


def _runtime():
    from importlib import import_module

    package = next(name for name in sys.modules if name.endswith(".scene.runtime") and "curved_glass" in name)
    return import_module(package).RUNTIME


def _stats(name="Glass"):
    return _runtime().stats_for(name)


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


def _render_state():
    from importlib import import_module

    package = next(name for name in sys.modules if name.endswith(".scene.render_state") and "curved_glass" in name)
    return import_module(package).STATE


def step_ctrl_f12():
    """Blender's own Render Animation of three frames, as Ctrl+F12 starts it: it cannot follow the frames."""
    scene = bpy.context.scene
    state["frame_range"] = (scene.frame_start, scene.frame_end, scene.render.filepath)
    scene.frame_start, scene.frame_end = scene.frame_current, scene.frame_current + 2
    scene.render.filepath = os.path.join(OUT, "ctrl_f12_")
    results["stale_before_ctrl_f12"] = _render_state().stale_animation
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        results["ctrl_f12"] = sorted(bpy.ops.render.render("INVOKE_DEFAULT", animation=True))


def step_wait_ctrl_f12():
    if bpy.app.is_job_running("RENDER"):
        return False
    scene = bpy.context.scene
    results["ctrl_f12_frames"] = sorted(f for f in os.listdir(OUT) if f.startswith("ctrl_f12_"))
    results["stale_after_ctrl_f12"] = _render_state().stale_animation
    scene.frame_start, scene.frame_end, scene.render.filepath = state["frame_range"]
    return True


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


def _image_pixels(image):
    pixels = np.empty(len(image.pixels), dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


def step_two_scenes():
    """The first window shows a Full Copy of the scene (B, its glass its own); the second keeps the first (A)."""
    window, area, region = _view3d()
    state["scene_a"] = window.scene.name
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        results["facetize_again"] = sorted(bpy.ops.curved_glass.facetize(facets=16, resolution=128))  # after Clear
    _glass().curved_glass.correction = CORRECTION
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screen_full_area()  # back from the maximized view, where New Main Window is not offered
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.wm.window_new_main()  # a main window of its own: a child window (New Window) shows its parent's scene
        state["window_a"] = bpy.context.window_manager.windows[-1].as_pointer()
        bpy.ops.scene.new(type="FULL_COPY")
    scene_b = window.scene
    state["scene_b"] = scene_b.name
    state["glass_b"] = next(o.name for o in scene_b.objects if o.type == "MESH" and len(o.curved_glass.facet_data))
    area.spaces.active.region_3d.view_perspective = "CAMERA"
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        results["update_b"] = sorted(bpy.ops.curved_glass.update())  # B's glass gets an atlas of its own
    results["window_scenes"] = [w.scene.name for w in bpy.context.window_manager.windows]


def _window_a():
    return next(w for w in bpy.context.window_manager.windows if w.as_pointer() == state["window_a"])


def _atlas_b():
    return _image_pixels(bpy.data.objects[state["glass_b"]].curved_glass.image)


def step_two_scenes_orbit_a():
    """Navigate the second window's viewport, which shows A, while the first shows B in camera view."""
    state["a_before"], state["b_before"] = _atlas(), _atlas_b()
    results["atlases_apart"] = (_glass().curved_glass.image.name
                                != bpy.data.objects[state["glass_b"]].curved_glass.image.name)
    window_a = _window_a()
    results["window_a_scene"] = window_a.scene.name
    area = max((a for a in window_a.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    r3d = area.spaces.active.region_3d
    r3d.view_perspective = "PERSP"
    r3d.view_location, r3d.view_distance = (0.0, 1.5, 1.2), 3.2
    r3d.view_rotation = mathutils.Euler((math.radians(78), 0.0, math.radians(12))).to_quaternion()
    for each in window_a.screen.areas:
        each.tag_redraw()


def step_two_scenes_check():
    """Only A followed: its atlas is drawn for the second window's viewport, and B's stayed the camera's."""
    results["a_changed_by_its_orbit"] = float(np.abs(_atlas() - state["a_before"]).max())
    results["b_changed_by_a_orbit"] = float(np.abs(_atlas_b() - state["b_before"]).max())
    results["eye_a_after_orbit"] = _stats().eye
    results["eye_b_after_orbit"] = _stats(state["glass_b"]).eye
    results["viewers"] = [view.label for view in _runtime().viewers.values()]
    results["window_a_screen"] = _window_a().screen.name
    scene_a = bpy.data.scenes[state["scene_a"]]
    scene_a.frame_set(scene_a.frame_current + 2)  # Live: a frame change in A draws A for A's viewer
    results["eye_a_after_frame"] = _stats().eye
    results["b_changed_by_a_frame"] = float(np.abs(_atlas_b() - state["b_before"]).max())


def step_clear():
    window, area, region = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.curved_glass.clear()
    results["solid_color_after_clear"] = area.spaces.active.shading.color_type


def step_screenshot():
    shot = subprocess.run(["import", "-window", "root", PNG], capture_output=True, text=True)
    results["import_rc"] = shot.returncode


def _largest_view3d(window):
    return max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)


def step_solid_two_scenes():
    """Live and Clear in A switch only A's Solid viewports to Texture and back; B's window keeps its colour."""
    window_a, window_b = _window_a(), _window()
    shading_a = _largest_view3d(window_a).spaces.active.shading
    shading_b = _largest_view3d(window_b).spaces.active.shading
    shading_a.type = shading_b.type = "SOLID"
    shading_a.color_type, shading_b.color_type = "OBJECT", "MATERIAL"
    scene_a = bpy.data.scenes[state["scene_a"]]
    scene_a.curved_glass.live = False
    scene_a.curved_glass.live = True
    results["solid_a_after_live_a"], results["solid_b_after_live_a"] = shading_a.color_type, shading_b.color_type
    area = _largest_view3d(window_a)
    region = next(r for r in area.regions if r.type == "WINDOW")
    for obj in scene_a.objects:
        obj.select_set(obj.name == "Glass", view_layer=scene_a.view_layers[0])
    with bpy.context.temp_override(window=window_a, screen=window_a.screen, area=area, region=region,
                                   scene=scene_a):
        results["clear_a"] = sorted(bpy.ops.curved_glass.clear())
    results["solid_a_after_clear_a"], results["solid_b_after_clear_a"] = shading_a.color_type, shading_b.color_type


STEPS = [(step_setup, 1.5), (None, TICK), (step_camera_atlas, TICK), (step_orbit, 0.06), (None, 1.0),
         (step_settled, TICK), (step_wait_viewer_back, TICK), (None, TICK), (step_screenshot, TICK),
         (step_render_image, TICK), (step_wait_render, TICK),
         (step_camera_render, TICK), (step_ctrl_f12, TICK), (step_wait_ctrl_f12, TICK), (step_ortho, TICK), (None, 1.0), (step_ortho_check, TICK),
         (step_quad, TICK), (None, TICK), (step_quad_orbit, TICK), (None, 1.0), (step_quad_check, TICK),
         (step_new_window, 1.0), (step_second_window_orbit, TICK), (None, 1.0), (step_second_window_check, TICK),
         (step_clear, TICK), (step_two_scenes, 1.0), (None, 1.0), (step_two_scenes_orbit_a, TICK), (None, 1.5),
         (step_two_scenes_check, TICK), (step_solid_two_scenes, TICK)]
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
