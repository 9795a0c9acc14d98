# SPDX-License-Identifier: GPL-3.0-or-later
"""Drive the real Blender UI (under Xvfb): open the Glass sidebar, facetize,
update, screenshot, quit.

Run by tests/real_blender/test_ui.py through ``screenshot_under_xvfb`` with
the sample scene as the file to open. The PNG path is in
$CGR_SCREENSHOT_PNG; the results go to the same path + ".json".

Everything happens in bpy.app.timers callbacks, one step per tick, so the
window manager draws the UI between the steps (operators run while the
sidebar is on screen, exactly as when the buttons are pressed).

Settings from the environment: CGR_UI_FACETS and CGR_UI_RESOLUTION (the
glass's Panes and Resolution before Facetize; 12 and 128), CGR_UI_FRAME (the
frame to show; 1), CGR_UI_SHADING (SOLID, with texture colour, or MATERIAL;
SOLID), CGR_UI_ACTIVE_REFLECTION_UV=1 (see step_display_uv), CGR_UI_CORRECTION (a
Curvature to switch to after the first update, as the panel's dropdown does, then
updated again; see step_curvature), CGR_UI_ANTI_ALIASING (a Viewport anti-aliasing
to switch to after that, then updated again; see step_anti_aliasing).
"""

import json
import os
import subprocess
import sys
import time
import traceback

import bpy

PNG = os.environ["CGR_SCREENSHOT_PNG"]
RESULTS = PNG + ".json"
GLASS = "Glass"
TICK = 0.4  # seconds between steps: enough for a redraw on software GL
FACETIZE = {"facets": int(os.environ.get("CGR_UI_FACETS", "12")),
            "resolution": int(os.environ.get("CGR_UI_RESOLUTION", "128"))}
REFLECTION_UV = "ReflectionUV"  # scene/mesh_io.py UV_MAP
FRAME = int(os.environ.get("CGR_UI_FRAME", "1"))
SHADING = os.environ.get("CGR_UI_SHADING", "SOLID")
CORRECTION = os.environ.get("CGR_UI_CORRECTION", "")
ANTI_ALIASING = os.environ.get("CGR_UI_ANTI_ALIASING", "")

results = {"errors": [], "steps": [], "panel_draw_calls": 0, "started": time.time()}
state = {}  # what one step leaves for a later one


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _window():
    return bpy.context.window_manager.windows[0]


def _view3d(window):
    """The largest 3D Viewport area of the window, its WINDOW and UI regions."""
    areas = [a for a in window.screen.areas if a.type == "VIEW_3D"]
    if not areas:
        raise RuntimeError("no 3D Viewport in the window")
    area = max(areas, key=lambda a: a.width * a.height)
    regions = {r.type: r for r in area.regions}
    return area, regions["WINDOW"], regions["UI"]


def _override(**extra):
    window = _window()
    area, region, _ui = _view3d(window)
    return bpy.context.temp_override(window=window, screen=window.screen, area=area,
                                     region=region, **extra)


def _redraw():
    window = _window()
    for area in window.screen.areas:
        area.tag_redraw()


def _count_panel_draws():
    """Wrap the panel's draw to count the times Blender really draws it."""
    cls = getattr(bpy.types, "CURVED_GLASS_PT_main", None)
    if cls is None:
        return
    original = cls.draw

    def draw(self, context):
        results["panel_draw_calls"] += 1
        results.setdefault("panel_drawn_in", []).append(
            [context.area.type if context.area else None,
             context.region.type if context.region else None])
        del results["panel_drawn_in"][:-3]
        return original(self, context)

    cls.draw = draw


class _RecordingLayout:
    """A UILayout that records the properties drawn into it (and into the layouts made from it)."""

    def __init__(self, layout, drawn):
        object.__setattr__(self, "_layout", layout)
        object.__setattr__(self, "_drawn", drawn)

    def __getattr__(self, name):
        value = getattr(self._layout, name)
        if name == "prop":
            def prop(data, prop_name, *args, **kwargs):
                self._drawn.add(prop_name)
                return value(data, prop_name, *args, **kwargs)
            return prop
        if name in ("row", "column", "box", "split", "column_flow", "grid_flow"):
            return lambda *args, **kwargs: _RecordingLayout(value(*args, **kwargs), self._drawn)
        return value

    def __setattr__(self, name, value):
        setattr(self._layout, name, value)


def _record_look_panel():
    """Wrap the Look sub-panel's draw: the properties Blender really draws in it, the last time it drew."""
    cls = getattr(bpy.types, "CURVED_GLASS_PT_look", None)
    if cls is None:
        return
    original = cls.draw

    class _Panel:
        def __init__(self, panel, drawn):
            self.layout = _RecordingLayout(panel.layout, drawn)

    def draw(self, context):
        drawn = set()
        try:
            return original(_Panel(self, drawn), context)
        finally:
            results["look_panel_props"] = sorted(drawn)

    cls.draw = draw


def _write_results():
    results["finished"] = time.time()
    with open(RESULTS, "w") as f:
        json.dump(results, f, indent=2, default=str)


# --------------------------------------------------------------------------
# steps (one per timer tick)
# --------------------------------------------------------------------------

def step_splash():
    # A file given on the command line skips the splash, but dismiss one if
    # it is up anyway: with --enable-event-simulate an ESC closes it.
    window = _window()
    results["event_simulate"] = bool(bpy.app.use_event_simulate)
    if bpy.app.use_event_simulate:
        window.event_simulate(type="MOUSEMOVE", value="NOTHING",
                              x=window.width // 2, y=window.height // 2)
        window.event_simulate(type="ESC", value="PRESS")
        window.event_simulate(type="ESC", value="RELEASE")
    results["window_size"] = [window.width, window.height]
    results["panel_registered"] = hasattr(bpy.types, "CURVED_GLASS_PT_main")
    if results["panel_registered"]:
        panel = bpy.types.CURVED_GLASS_PT_main
        results["panel_category"] = getattr(panel, "bl_category", None)
        results["panel_space"] = getattr(panel, "bl_space_type", None)
        results["panel_region"] = getattr(panel, "bl_region_type", None)
    _count_panel_draws()
    _record_look_panel()


def step_maximise():
    window = _window()
    area, _region, _ui = _view3d(window)
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screen_full_area()


def step_sidebar():
    window = _window()
    area, region, ui = _view3d(window)
    space = area.spaces.active
    space.show_region_ui = True
    space.show_region_toolbar = False
    # Solid shading with texture colour shows the reflection atlas without
    # compiling EEVEE shaders (which takes a minute on software GL).
    shading = space.shading
    results["shading"] = SHADING
    if SHADING == "MATERIAL":
        shading.type = "MATERIAL"
    else:
        shading.type = "SOLID"
        shading.light = "FLAT"
        shading.color_type = "TEXTURE"
    space.overlay.show_extras = False  # the facet cameras would clutter the view
    space.overlay.show_overlays = True
    r3d = space.region_3d
    r3d.view_perspective = "CAMERA"
    results["area_size"] = [area.width, area.height]


def step_glass_tab():
    """Make "Glass" the sidebar's active tab.

    Region.active_panel_category can only be set once the region has drawn
    its tabs (before that Blender 4.3 reports it read-only), so this step
    repeats (one try per tick, the UI redraws in between). Should setting it
    keep failing, Ctrl+Wheel over the sidebar, the UI's own way to switch
    tabs, is simulated instead.
    """
    window = _window()
    _area, _region, ui = _view3d(window)
    if ui.active_panel_category == "Glass":
        return True
    tries = results["tab_tries"] = results.get("tab_tries", 0) + 1
    results.setdefault("tabs_seen", []).append(ui.active_panel_category)
    if tries > 12:
        raise RuntimeError(f"the Glass tab never became active; tabs seen: {results['tabs_seen']}")
    if tries <= 3:
        try:
            ui.active_panel_category = "Glass"
            results["tab_set_by"] = "active_panel_category"
        except AttributeError as error:
            results.setdefault("tab_set_errors", []).append(str(error))
        return False
    if not bpy.app.use_event_simulate:
        raise RuntimeError("cannot switch the sidebar tab: run Blender with --enable-event-simulate")
    x, y = ui.x + ui.width // 2, ui.y + ui.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y, ctrl=True)
    results["tab_set_by"] = "ctrl+wheel"
    return False


def step_frame_camera():
    with _override():
        bpy.ops.view3d.view_center_camera()


def step_select():
    bpy.context.scene.frame_set(FRAME)
    view_layer = bpy.context.view_layer
    glass = bpy.data.objects[GLASS]
    for obj in view_layer.objects:
        obj.select_set(obj == glass)
    view_layer.objects.active = glass
    glass.curved_glass.facets = FACETIZE["facets"]
    glass.curved_glass.resolution = FACETIZE["resolution"]
    # Add > Collection Instance offers every collection of the file.
    results["collections_before"] = sorted(c.name for c in bpy.data.collections)


def step_facetize():
    start = time.perf_counter()
    with _override():
        # INVOKE as the panel's button does: it takes the object's settings.
        ret = bpy.ops.curved_glass.facetize("INVOKE_DEFAULT")
    results["facetize"] = sorted(ret)
    results["facetize_s"] = time.perf_counter() - start


def step_update():
    start = time.perf_counter()
    with _override():
        ret = bpy.ops.curved_glass.update()
    results["update"] = sorted(ret)
    results["update_s"] = time.perf_counter() - start
    results["collections_after"] = sorted(c.name for c in bpy.data.collections)
    glass = bpy.data.objects[GLASS]
    cams = [o for o in bpy.data.objects if "curved_glass_facet" in o.keys()]
    results["facet_cameras"] = {o.name: [o.parent == glass, o.users_collection == glass.users_collection[:1],
                                         o.visible_get()] for o in cams}


def _image_pixels(image):
    import numpy as np

    pixels = np.empty(image.size[0] * image.size[1] * image.channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(image.size[1], image.size[0], image.channels)


def _refusal(operator):
    """(status, message) of an operator run as the panel's button runs it; an error report raises here."""
    try:
        with _override():
            return sorted(operator("INVOKE_DEFAULT")), ""
    except RuntimeError as error:
        return ["CANCELLED"], str(error).strip()


def step_linked_duplicate():
    """Alt+D on the facetized glass: Update and Facetize refuse the shared mesh; deleting the duplicate mends it."""
    glass = bpy.data.objects[GLASS]
    with _override():
        bpy.ops.object.duplicate_move_linked()
    duplicate = bpy.context.view_layer.objects.active
    results["linked_shares_mesh"] = duplicate != glass and duplicate.data == glass.data
    results["linked_update"] = _refusal(bpy.ops.curved_glass.update)
    results["linked_facetize"] = _refusal(bpy.ops.curved_glass.facetize)
    results["linked_clear"] = _refusal(bpy.ops.curved_glass.clear)  # it would take the glass's panes too
    with _override():
        bpy.ops.object.delete()
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj == glass)
    bpy.context.view_layer.objects.active = glass
    results["linked_deleted_update"] = _refusal(bpy.ops.curved_glass.update)


def step_duplicate():
    """Shift+D on the facetized glass, the copy moved 40 m away: Update gives the copy a set, atlas, material and
    cameras of its own and leaves the glass's atlas and cameras as they were; Clear and Delete on the copy leave
    nothing of it."""
    import numpy as np

    glass = bpy.data.objects[GLASS]
    _select_only(glass)
    before = _image_pixels(glass.curved_glass.image).copy()
    cameras = sorted(item.camera.name for item in glass.curved_glass.facet_data if item.camera is not None)
    with _override():
        bpy.ops.object.duplicate_move(TRANSFORM_OT_translate={"value": (40.0, 0.0, 0.0)})
    copy = bpy.context.view_layer.objects.active
    results["duplicate_is_copy"] = copy != glass and copy.data != glass.data
    results["duplicate_update"] = _refusal(bpy.ops.curved_glass.update)
    own = copy.curved_glass
    own_cameras = sorted(item.camera.name for item in own.facet_data if item.camera is not None)
    results["duplicate_own"] = [own.set_id != glass.curved_glass.set_id, own.image != glass.curved_glass.image,
                                own.material != glass.curved_glass.material, len(own_cameras) == len(cameras),
                                not set(own_cameras) & set(cameras)]
    results["duplicate_glass_same"] = [bool(np.array_equal(_image_pixels(glass.curved_glass.image), before)),
                                       sorted(item.camera.name for item in glass.curved_glass.facet_data) == cameras]
    made = [own.image.name, own.material.name]
    results["duplicate_clear"] = _refusal(bpy.ops.curved_glass.clear)
    with _override():
        bpy.ops.object.delete()
    results["duplicate_left"] = ([n for n in made if n in bpy.data.images or n in bpy.data.materials]
                                 + [n for n in own_cameras if n in bpy.data.objects])
    _select_only(glass)


def step_undo_clear():
    """Live off: Clear, then Ctrl+Z. Undo brings the reflection image back empty; it is redrawn after the undo."""
    glass = bpy.data.objects[GLASS]
    _select_only(glass)
    state["before_clear"] = _image_pixels(glass.curved_glass.image).copy()
    results["undo_live"] = bpy.context.scene.curved_glass.live
    with _override():
        bpy.ops.ed.undo_push(message="before Clear")
        results["undo_clear"] = sorted(bpy.ops.curved_glass.clear("EXEC_DEFAULT", True))  # as a click: an undo step
        results["undo"] = sorted(bpy.ops.ed.undo())


def step_undo_check():
    import numpy as np

    glass = bpy.data.objects[GLASS]  # undo replaced it
    image = glass.curved_glass.image
    results["undo_image_back"] = image is not None
    results["undo_redrawn_max"] = (float(np.abs(_image_pixels(image) - state["before_clear"]).max())
                                   if image is not None else None)
    _select_only(glass)


def _select_only(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def step_part_of_wall():
    """Glass modelled with its wall (faces of two materials): Facetize refuses it; then a Subdivision Surface on the
    glass: Update says its panes follow the mesh without it, and says nothing once it is removed."""
    glass = bpy.data.objects[GLASS]
    mesh = bpy.data.meshes.new("cgr ui bay")
    mesh.from_pydata([(0, 3, 0), (1, 3, 0), (2, 3, 0), (0, 3, 1), (1, 3, 1), (2, 3, 1)], [],
                     [(0, 1, 4, 3), (1, 2, 5, 4)])
    for name in ("cgr ui bay glass", "cgr ui bay wall"):
        mesh.materials.append(bpy.data.materials.new(name))
    mesh.polygons[1].material_index = 1
    bay = bpy.data.objects.new("cgr ui bay", mesh)
    bpy.context.scene.collection.objects.link(bay)
    _select_only(bay)
    results["bay_facetize"] = _refusal(bpy.ops.curved_glass.facetize)
    results["bay_slots"] = [slot.material.name for slot in bay.material_slots]
    bpy.data.objects.remove(bay)
    _select_only(glass)
    modifier = glass.modifiers.new("Subdivision", "SUBSURF")
    results["subsurf_update"] = _refusal(bpy.ops.curved_glass.update)
    results["subsurf_note"] = _runtime().stats_for(glass.name).note
    glass.modifiers.remove(modifier)
    results["subsurf_removed_update"] = _refusal(bpy.ops.curved_glass.update)
    results["subsurf_removed_note"] = _runtime().stats_for(glass.name).note


def step_curvature():
    """With CGR_UI_CORRECTION: the Curvature dropdown set as a click sets it, then Update again."""
    if not CORRECTION:
        return
    import numpy as np

    glass = bpy.data.objects[GLASS]
    before = _image_pixels(glass.curved_glass.image).copy()
    glass.curved_glass.correction = CORRECTION
    start = time.perf_counter()
    with _override():
        ret = bpy.ops.curved_glass.update()
    results["curvature"] = CORRECTION
    results["curvature_update"] = sorted(ret)
    results["curvature_update_s"] = time.perf_counter() - start
    after = _image_pixels(glass.curved_glass.image)
    results["curvature_changed_max"] = float(np.abs(after[..., :3] - before[..., :3]).max()) \
        if after.shape == before.shape else None
    results["curvature_image_finite"] = bool(np.isfinite(after).all())


def _runtime():
    """The add-on's RUNTIME (its module's name depends on how Blender installed the extension)."""
    module = next(m for name, m in sys.modules.items() if name.endswith(".scene.runtime") and hasattr(m, "RUNTIME"))
    return module.RUNTIME


def step_anti_aliasing():
    """With CGR_UI_ANTI_ALIASING: the Viewport anti-aliasing set as the Look panel's dropdown sets it, then Update."""
    if not ANTI_ALIASING:
        return
    import numpy as np

    glass = bpy.data.objects[GLASS]
    results["look_panel_props_before"] = results.get("look_panel_props", [])
    before = _image_pixels(glass.curved_glass.image).copy()
    glass.curved_glass.viewport_anti_aliasing = ANTI_ALIASING
    with _override():
        ret = bpy.ops.curved_glass.update()
    results["anti_aliasing_update"] = sorted(ret)
    after = _image_pixels(glass.curved_glass.image)
    results["anti_aliasing_image_sizes"] = [list(before.shape[:2]), list(after.shape[:2])]
    # Exact keeps its image at the panes' finer scale: compared block for block with the image before.
    scale = after.shape[0] // before.shape[0]
    height, width = before.shape[:2]
    after = after[:height * scale, :width * scale].reshape(height, scale, width, scale, -1).mean(axis=(1, 3))
    results["anti_aliasing_changed_max"] = float(np.abs(after[..., :3] - before[..., :3]).max())
    stats = _runtime().stats_for(GLASS)
    results["anti_aliasing_stats"] = [stats.supersampling * stats.pane_scale, stats.rendered, stats.groups]


def step_display_uv():
    """Solid/Texture shading (Workbench) maps images with the mesh's *active*
    UV map and ignores the material's UV Map node; the add-on leaves the
    glass's own UV map active, so Workbench shows the raw atlas laid over the
    glass. With CGR_UI_ACTIVE_REFLECTION_UV=1 the add-on's map is made active
    for the screenshot so that it shows the mapped reflection."""
    mesh = bpy.data.objects[GLASS].data
    results["uv_layers_after_facetize"] = [[layer.name, layer.active, layer.active_render]
                                           for layer in mesh.uv_layers]
    if os.environ.get("CGR_UI_ACTIVE_REFLECTION_UV") != "1" or SHADING == "MATERIAL":
        return
    own = [layer for layer in mesh.uv_layers if layer.name == REFLECTION_UV]
    if own:
        mesh.uv_layers.active = own[0]
        results["display_uv_workaround"] = True


def step_wait_shaders():
    """Material preview: wait for EEVEE's shader compilation (a while on llvmpipe)."""
    if SHADING != "MATERIAL":
        return True
    results.setdefault("shader_wait_start", time.time())
    busy = bpy.app.is_job_running("SHADER_COMPILATION")
    results["shader_polls"] = results.get("shader_polls", 0) + 1
    waited = time.time() - results["shader_wait_start"]
    if busy and waited < 120:
        return False
    results["shader_wait_s"] = waited
    return True


def step_inspect():
    import numpy as np

    window = _window()
    area, _region, ui = _view3d(window)
    results["sidebar_visible"] = bool(area.spaces.active.show_region_ui)
    results["ui_region_width"] = ui.width
    # Blender falls back to another tab when a region has no panel of the
    # category, so 'Glass' read back after redraws means the tab is there.
    results["active_category"] = ui.active_panel_category
    results["view_perspective"] = area.spaces.active.region_3d.view_perspective
    glass = bpy.data.objects[GLASS]
    settings = glass.curved_glass
    results["is_facetized"] = bool(settings.is_facetized)
    results["facet_count"] = len(settings.facet_data)
    image = settings.image
    results["atlas_name"] = image.name if image is not None else None
    if image is not None:
        w, h = image.size
        pixels = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        rgb = pixels.reshape(-1, image.channels)[:, :3]
        results["atlas_size"] = [w, h]
        results["atlas_std"] = float(rgb.std())
        results["atlas_mean"] = float(rgb.mean())
    mesh = glass.data
    results["uv_layers"] = [[layer.name, layer.active, layer.active_render] for layer in mesh.uv_layers]
    import gpu

    results["gpu_renderer"] = gpu.platform.renderer_get()


def step_screenshot():
    shot = subprocess.run(["import", "-window", "root", PNG], capture_output=True, text=True)
    results["import_rc"] = shot.returncode
    results["import_stderr"] = shot.stderr.strip()


STEPS = [
    (step_splash, 1.0),
    (step_maximise, TICK),
    (step_sidebar, TICK),
    (step_glass_tab, TICK),
    (step_frame_camera, TICK),
    (step_select, TICK),
    (step_facetize, TICK),
    (step_update, TICK),
    (step_linked_duplicate, TICK),
    (step_part_of_wall, TICK),
    (step_duplicate, TICK),
    (step_undo_clear, TICK),
    (None, TICK),
    (step_undo_check, TICK),
    (step_curvature, TICK),
    (step_anti_aliasing, TICK),
    (step_display_uv, TICK),
    (step_wait_shaders, 1.0),
    (None, TICK),  # a few redraws with the reflections on screen
    (None, TICK),
    (None, TICK),
    (step_inspect, TICK),
    (step_screenshot, TICK),
]

_index = 0


def tick():
    """Run the current step; return the delay to the next tick, or None to stop.

    A step returning False is not done and runs again next tick. After an
    error the remaining steps are skipped, but the screenshot is still taken
    (it shows what went wrong) and the results are written.
    """
    global _index
    func, delay = STEPS[_index]
    failed = False
    if func is not None:
        try:
            if func() is False:
                return delay
            results["steps"].append(func.__name__)
        except Exception:
            results["errors"].append(f"{func.__name__}: {traceback.format_exc()}")
            failed = True
    _index += 1
    _redraw()
    if failed or _index >= len(STEPS):
        if failed and "import_rc" not in results:
            try:
                step_screenshot()
            except Exception:
                results["errors"].append(f"step_screenshot: {traceback.format_exc()}")
        _write_results()
        bpy.app.timers.register(_quit, first_interval=0.1)
        return None
    return delay


def _quit():
    bpy.ops.wm.quit_blender()
    return None


assert sys.argv[sys.argv.index("--") + 1] == PNG
bpy.app.timers.register(tick, first_interval=STEPS[0][1])
