"""The eye follows the viewer; renders use the camera; glass is two-sided; Live never goes deaf (issue 14).

The 3D Viewport itself is driven in the real-Blender tier (tests/real_blender/
test_ui_viewer.py); here the viewport's eye is given as the ViewState its draw
handler records.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    emission_material,
    fresh_file,
    glass_mask,
    image_pixels,
    mesh_object,
    mirror_material,
    psnr,
    render_linear,
    select_only,
    set_materials,
)
from surfaces import cylinder_panel  # noqa: E402

from curved_glass_reflections.scene.eye import set_viewer  # noqa: E402


def apple_room(radius_cm=80.0, facets=16, resolution=64):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=radius_cm, emission_only=True, glass_segments=48)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 128, 96
    scene.curved_glass.use_culling = False
    scene.curved_glass.use_lod = False
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=facets, resolution=resolution) == {"FINISHED"}
    return scene, built


def view_state_of(matrix_world, scene, perspective=True, in_camera_view=False, label="3D Viewport 1"):
    """The ViewState a viewport looking from matrix_world, with the scene camera's lens, would record."""
    from curved_glass_reflections.core.eye import ViewState

    cam = scene.camera
    depsgraph = bpy.context.evaluated_depsgraph_get()
    r = scene.render
    window = np.array(cam.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=r.resolution_x,
                                                                       y=r.resolution_y))
    view = np.linalg.inv(np.array(matrix_world))
    return ViewState(tuple(map(tuple, view)), tuple(map(tuple, window)), r.resolution_x, r.resolution_y,
                     perspective, in_camera_view, label)


def atlas(glass):
    return image_pixels(glass.curved_glass.image).copy()


def orbited(scene, degrees=25.0):
    """The camera's matrix turned about the glass's vertical axis: somewhere a person orbits to."""
    import mathutils

    pivot = mathutils.Vector((0.0, 1.6, 1.2))
    turn = mathutils.Matrix.Translation(pivot) @ mathutils.Matrix.Rotation(math.radians(degrees), 4, "Z") \
        @ mathutils.Matrix.Translation(-pivot)
    return turn @ scene.camera.matrix_world


def update(scene, **options):
    from curved_glass_reflections.scene.update import update_all

    results = update_all(scene, bpy.context.evaluated_depsgraph_get(), **options)
    assert not any(results.values()), results


@pytest.mark.parametrize("correction", ["NONE", "PIXEL"], ids=["flat panes", "exact"])
def test_orthographic_views_on_one_axis_draw_one_reflection_wherever_they_stand(addon, correction):
    """Parallel rays show the same reflection from anywhere along their axis. Helper 30: an orthographic viewport
    and an orthographic camera on its axis 6 m from the glass differed (33.8 dB Flat Panes, 31.4 Exact), as each
    distant eye stood behind its own view's origin; it stands behind the glass now."""
    import mathutils

    scene, built = apple_room()
    glass = built["glass"]
    glass.curved_glass.correction = correction
    cam = scene.camera
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 3.0
    cam.data.clip_end = 5000.0
    placed = cam.matrix_world.copy()
    backwards = placed.to_3x3() @ mathutils.Vector((0.0, 0.0, 1.0))
    images = []
    for metres in (0.0, 40.0, 1000.0):  # the camera moved back along its own axis
        cam.matrix_world = mathutils.Matrix.Translation(backwards.normalized() * metres) @ placed
        update(scene)
        images.append(atlas(glass))
    assert np.abs(images[1] - images[0]).max() <= 1e-3 and np.abs(images[2] - images[0]).max() <= 1e-3, \
        [float(np.abs(image - images[0]).max()) for image in images[1:]]


@pytest.mark.parametrize("correction", ["NONE", "PIXEL"], ids=["flat panes", "exact"])
@pytest.mark.parametrize("perspective", [True, False], ids=["perspective", "orthographic"])
def test_the_viewports_eye_draws_what_the_camera_would_from_there(addon, correction, perspective):
    """An orbited viewport (perspective, or an orthographic view's distant eye) gives the glass's image
    a scene camera at that place gives it: Flat Panes' atlas, or Exact's search."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, built = apple_room()
    glass = built["glass"]
    glass.curved_glass.correction = correction
    if not perspective:
        scene.camera.data.type = "ORTHO"
        scene.camera.data.ortho_scale = 3.0
    update(scene)
    camera_image = atlas(glass)
    view = orbited(scene)
    set_viewer(scene, view_state_of(view, scene, perspective=perspective))
    try:
        update(scene)
        from_viewport = atlas(glass)
        stats = RUNTIME.stats_for(glass.name)
        assert "3D Viewport 1" in stats.eye and ("orthographic" in stats.eye) != perspective
        # The scene camera moved to the viewport's eye draws the same image.
        RUNTIME.viewers.clear()
        scene.camera.matrix_world = view
        update(scene)
        at_eye = atlas(glass)
    finally:
        RUNTIME.viewers.clear()
    # Equal but for float32 rounding of the camera's stored matrix (2e-5 in bpy 5.3; an 8-bit step is 4e-3),
    # which an orthographic view's distant eye magnifies (1.7e-4 measured).
    tolerance = 1e-4 if perspective else 1e-3
    difference = np.abs(from_viewport - at_eye)
    if correction == "PIXEL" and not perspective:
        # Exact's frusta are fitted to ray hits, and a hit the rounding moves across an object's edge moves
        # its pane's frustum a little: a few texels differ, by an 8-bit step (bpy 5.3: 0.24 % of texels, by at
        # most 2.6e-3) or, where such a texel lies on an edge, by more (bpy 4.2 and 4.5: 0.39 %, by up to 0.28;
        # 44.4 dB over the image). A wrong eye changes far more of them.
        everywhere = np.ones(at_eye.shape[:2], dtype=bool)
        assert (difference.max(axis=-1) > tolerance).mean() < 0.01 and psnr(from_viewport, at_eye, everywhere) > 40.0, \
            "the viewport's eye is not the camera's at that place"
    else:
        assert difference.max() <= tolerance, "the viewport's eye is not the camera's at that place"
    assert np.abs(from_viewport - camera_image).max() > 0.05, "orbiting must change the reflection"


def test_while_the_view_moves_exact_casts_nothing_then_casts_once_it_stops(addon, monkeypatch):
    """The viewer's timer, tick by tick: the first view is drawn with Exact's casts; a view after it, while the
    view moves, without them; the next tick, the view unchanged, casts them, and the glass shows what an update
    for that eye from scratch shows; then the timer stops."""
    from curved_glass_reflections.scene import exact_casts, live, viewer
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, built = apple_room()
    glass = built["glass"]
    glass.curved_glass.correction = "PIXEL"
    casts, real = [], exact_casts.cast_unseen

    def counted(*args):
        casts.append(int(args[0].sum()))
        return real(*args)

    monkeypatch.setattr(exact_casts, "cast_unseen", counted)
    live.reset()
    viewer.forget()
    scene.curved_glass.live = True
    try:
        set_viewer(scene, view_state_of(orbited(scene, 20.0), scene))
        assert viewer._tick() is not None and len(casts) == 1 and casts[0] > 0, "the first view casts"
        set_viewer(scene, view_state_of(orbited(scene, 30.0), scene))
        assert viewer._tick() is not None and len(casts) == 1, "a view after a view: nothing cast"
        moving = atlas(glass)
        assert viewer._tick() is not None and len(casts) == 2 and casts[1] > 0, "stopped: the casts come"
        settled = atlas(glass)
        assert viewer._tick() is None, "nothing left to draw: the timer stops"
        RUNTIME.previous.clear()
        update(scene)
        assert np.abs(atlas(glass) - settled).max() <= 1e-5, "the settled glass is a fresh update's"
        assert np.abs(moving - settled).max() > 0.01, "the casts change what the moving view showed"
    finally:
        scene.curved_glass.live = False
        RUNTIME.viewers.clear()
        viewer.forget()
        live.reset()
        if bpy.app.timers.is_registered(viewer._tick):
            bpy.app.timers.unregister(viewer._tick)


def test_auto_uses_the_camera_in_camera_view_and_every_render_uses_the_camera(addon):
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, built = apple_room()
    glass = built["glass"]
    # A render draws with the Render anti-aliasing: its camera atlas is its own.
    update(scene, for_render=True)
    camera_render_atlas = atlas(glass)
    update(scene)
    camera_atlas = atlas(glass)
    try:
        set_viewer(scene, view_state_of(orbited(scene), scene, in_camera_view=True))
        update(scene)
        assert np.array_equal(atlas(glass), camera_atlas), "AUTO: a viewport in camera view uses the camera"
        scene.curved_glass.eye = "VIEWPORT"
        update(scene)
        assert not np.array_equal(atlas(glass), camera_atlas), "VIEWPORT: the viewport's eye, even in camera view"
        update(scene, for_render=True)
        assert np.array_equal(atlas(glass), camera_render_atlas), "a render draws for the camera"
        assert glass.curved_glass.image.get("curved_glass_eye") == "CAMERA"
        scene.curved_glass.eye = "CAMERA"
        set_viewer(scene, view_state_of(orbited(scene), scene))
        update(scene)
        assert np.array_equal(atlas(glass), camera_atlas), "CAMERA: the viewport is ignored"
    finally:
        RUNTIME.viewers.clear()
        scene.curved_glass.eye = "AUTO"


def test_render_animation_draws_the_camera_once_per_frame_and_gives_the_view_back(addon, tmp_path, monkeypatch):
    from curved_glass_reflections.scene import animation_render, update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, built = apple_room(resolution=32)
    glass = built["glass"]
    scene.curved_glass.live = True
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(2)
    camera_at_2 = atlas(glass)
    set_viewer(scene, view_state_of(orbited(scene), scene))
    drawn = []
    real = scene_update.render_glass

    def counting(obj, scene_, depsgraph, eye=None, *args, **kwargs):
        drawn.append((scene_.frame_current, eye.source))
        return real(obj, scene_, depsgraph, eye, *args, **kwargs)

    monkeypatch.setattr(scene_update, "render_glass", counting)
    try:
        written = animation_render.render_frames(scene, range(1, 4), folder=str(tmp_path))
        assert [d for d in drawn if d[0] in (1, 2, 3)][:3] == [(1, "CAMERA"), (2, "CAMERA"), (3, "CAMERA")]
        assert len([d for d in drawn if d[1] == "CAMERA"]) == 3, f"one redraw per frame, not {drawn}"
        assert sorted(p.rsplit("/", 1)[-1] for p in written) == [f"{f:04d}.png" for f in (1, 2, 3)]
        # Back at frame 2, Live draws the viewer's eye again.
        assert scene.frame_current == 2 and drawn[-1] == (2, "VIEWPORT")
        assert not np.array_equal(atlas(glass), camera_at_2)
    finally:
        RUNTIME.viewers.clear()
        scene.curved_glass.live = False


def two_sided_scene(flip, side):
    """A curved panel between two differently lit rooms of boxes, seen from one side."""
    fresh_file()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 128, 96
    world = bpy.data.worlds.new("World")
    world.color = (0.05, 0.05, 0.08)
    scene.world = world
    colours = [(1, 0.2, 0.1), (0.1, 0.9, 0.2), (0.2, 0.3, 1), (1, 0.9, 0.1), (0.8, 0.2, 0.9), (0.1, 0.9, 0.9)]
    k = 0
    for y in (-2.6, 2.6):
        for x in (-1.2, 0.0, 1.2):
            box = [(x - 0.4 + 0.8 * i, y - 0.3 + 0.6 * j, 0.2 + 1.4 * h) for h in (0, 1) for j in (0, 1)
                   for i in (0, 1)]
            faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
            mesh_object(f"Box {k}", box, faces, material=emission_material(f"Box {k}", colours[k]))
            k += 1
    floor = [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)]
    mesh_object("Floor", floor, [(0, 1, 2, 3)], material=emission_material("Floor", (0.35, 0.3, 0.25)))
    positions, quads = cylinder_panel(1.5, chord=2.0, height=1.2, segments=16, centre=(0.0, 0.0, 0.3))
    quads = [tuple(reversed(q)) for q in quads] if flip else quads
    glass = mesh_object("Glass", positions, quads, material=emission_material("Glass base"))
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.35, -3.2 * side, 1.0)
    cam.rotation_euler = (math.radians(90), 0.0, 0.0 if side > 0 else math.pi)
    scene.camera = cam
    return scene, glass


@pytest.mark.parametrize("flip", [False, True], ids=["wound", "wound-back"])
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["front", "behind"])
def test_two_sided_glass_matches_cycles_mirror_wound_either_way_from_either_side(addon, flip, side):
    scene, glass = two_sided_scene(flip, side)
    select_only(glass)
    settings = glass.curved_glass
    settings.use_fresnel = False
    settings.tint = (0.0, 0.0, 0.0)
    assert bpy.ops.curved_glass.facetize(facets=16, resolution=256) == {"FINISHED"}
    ours = render_linear(scene)
    ours_material = glass.material_slots[0].material
    set_materials(glass, mirror_material())
    reference = render_linear(scene)
    set_materials(glass, ours_material)
    mask = glass_mask(scene, glass)
    assert mask.sum() > 1500
    value = psnr(ours, reference, mask)
    print(f"\ntwo-sided glass, {'wound back' if flip else 'wound'}, eye {'in front' if side > 0 else 'behind'}: "
          f"{value:.1f} dB over {mask.sum()} px")
    assert value >= 35.0
    assert psnr(np.roll(ours, 6, axis=1), reference, mask) < value - 6, "the comparison can fail"


def test_live_does_not_go_deaf_when_its_timer_evaluates_the_depsgraph(addon):
    """The timer's own depsgraph evaluation runs the depsgraph handler: that request must not be lost."""
    from curved_glass_reflections.scene import live

    scene, built = apple_room(resolution=16)
    apple = built["apple"]
    live.reset()
    scene.curved_glass.live = True
    try:
        bpy.context.view_layer.update()
        apple.location.x += 0.2  # an edit the depsgraph has not seen yet
        live.request_update()
        assert live.is_waiting()
        again = live._timer_update()  # as Blender runs it: the evaluation inside sees the edit
        if again is None and bpy.app.timers.is_registered(live._timer_update):
            bpy.app.timers.unregister(live._timer_update)  # what Blender does when a timer returns None
        assert again is not None or not live._requested, "a request is pending with no timer to run it"
        if again is not None:
            live._timer_update()
            if bpy.app.timers.is_registered(live._timer_update):
                bpy.app.timers.unregister(live._timer_update)
        # Later edits still ask for an update, and a timer will run it.
        live.reset()
        apple.location.x += 0.2
        bpy.context.view_layer.update()
        assert live.is_waiting(), "Live went deaf: an edit asked for nothing, or no timer will run it"
    finally:
        scene.curved_glass.live = False
        live.reset()


def test_cameras_hidden_solid_viewports_shown_and_nothing_left_when_glass_goes(addon):
    from curved_glass_reflections.scene import handlers, leftovers

    scene, built = apple_room(resolution=16)
    glass = built["glass"]
    cams = [o for o in glass.children if "curved_glass_facet" in o.keys()]
    assert cams and all(o.hide_get() for o in cams), "the reflection cameras are hidden in the viewport"
    bpy.context.view_layer.update()
    assert not any(o.visible_get() for o in cams)
    # The glass deleted as a user does: its cameras go, the glass's neighbours stay.
    names = {o.name for o in cams}
    bpy.context.view_layer.update()
    bpy.data.objects.remove(glass)
    bpy.context.view_layer.update()
    assert set(o.name for o in leftovers.leftover_cameras(scene)) == names
    # The depsgraph handler saw the deletion and asked for the clean-up, which runs from a timer.
    assert bpy.app.timers.is_registered(handlers._remove_leftovers_soon)
    bpy.app.timers.unregister(handlers._remove_leftovers_soon)
    assert handlers._remove_leftovers_soon() is None
    assert not any("curved_glass_facet" in o.keys() for o in bpy.data.objects)
    assert built["apple"].name in bpy.data.objects


def test_a_file_saved_by_a_background_script_keeps_no_camera_of_deleted_glass(addon, tmp_path):
    """Found by a newcomer run: glass deleted by a background script (where timers never run) left its hidden
    cameras in the saved file. The save removes them."""
    from curved_glass_reflections.scene import handlers

    scene, built = apple_room(resolution=16)
    bpy.data.objects.remove(built["glass"])
    bpy.context.view_layer.update()
    if bpy.app.timers.is_registered(handlers._remove_leftovers_soon):
        bpy.app.timers.unregister(handlers._remove_leftovers_soon)  # as in a script: the timer never runs
    assert any("curved_glass_facet" in o.keys() for o in bpy.data.objects)
    path = str(tmp_path / "deleted.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    assert not any("curved_glass_facet" in o.keys() for o in bpy.data.objects)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert not any("curved_glass_facet" in o.keys() for o in bpy.data.objects)
    assert "Apple" in bpy.data.objects


def test_a_scenes_viewer_stays_its_own_when_scenes_swap_names(addon):
    """The viewer is kept by the scene, not its name: swapping two scenes' names gave each the other's viewport
    eye (a newcomer's run: F12 10.9 dB against 32.2)."""
    from curved_glass_reflections.scene.eye import current_eye, viewer_of
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, _built = apple_room()
    other = bpy.data.scenes.new("Other")
    other.camera = scene.camera
    state = view_state_of(orbited(scene), scene)
    try:
        set_viewer(scene, state)
        first, second = scene.name, other.name
        scene.name, other.name = "swapping", first
        scene.name = second
        assert viewer_of(scene) is state and viewer_of(other) is None
        depsgraph = bpy.context.evaluated_depsgraph_get()
        assert current_eye(other, depsgraph).label == current_eye(other, depsgraph, for_render=True).label
        assert current_eye(scene, depsgraph).label != current_eye(scene, depsgraph, for_render=True).label
    finally:
        RUNTIME.viewers.clear()
        bpy.data.scenes.remove(other)


def test_a_viewport_whose_window_switches_scene_is_that_scenes_viewer(addon):
    """One window, orbited in scene A, then switched to scene B: B takes that viewport as its viewer, as it did
    when there was one viewer for all scenes; a viewport that was nobody's viewer does not become one unmoved."""
    from types import SimpleNamespace

    from mathutils import Matrix

    from curved_glass_reflections.scene import viewer
    from curved_glass_reflections.scene.eye import viewer_of
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, _built = apple_room()
    other = bpy.data.scenes.new("Other")

    def drawn(scene_shown, pointer, turned):
        view = Matrix.Rotation(math.radians(turned), 4, "Z") @ Matrix.Translation((0.0, 0.0, -5.0))
        rv3d = SimpleNamespace(view_matrix=view, window_matrix=Matrix.Identity(4), view_perspective="PERSP",
                               is_perspective=True)
        region = SimpleNamespace(as_pointer=lambda: pointer, width=200, height=150)
        context = SimpleNamespace(region_data=rv3d, region=region, scene=scene_shown, screen=None, area=None,
                                  space_data=None)
        return viewer.observe(context)

    viewer.forget()
    try:
        drawn(scene, 1, 0.0)  # first seen: no navigation yet
        assert viewer_of(scene) is None
        assert drawn(scene, 1, 20.0) and viewer_of(scene) is not None  # orbited
        drawn(other, 2, 0.0)
        drawn(other, 2, 0.0)
        assert viewer_of(other) is None  # another viewport, never navigated
        drawn(other, 1, 20.0)  # the orbited viewport's window now shows Other
        assert viewer_of(other) is not None and viewer_of(other).key == viewer_of(scene).key
    finally:
        viewer.forget()
        RUNTIME.viewers.clear()
        bpy.data.scenes.remove(other)
