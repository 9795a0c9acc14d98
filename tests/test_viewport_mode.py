"""The Viewport draw mode under the bpy module.

The bpy module has a window (from its startup file) with a 3D Viewport, and
GPUOffScreen.draw_view3d draws there even in background mode, so the mode is
tested here against Fast on an emission-only room drawn Solid, flat, with
texture colours. Where no 3D Viewport shows the scene it falls back to
Fast, says so (a warning from Update, the stats note) and gives exactly
Fast's atlas. The real Blender UI is tested in
tests/real_blender/test_ui_viewport_mode.py.
"""

import contextlib
from collections import Counter

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import emission_material, fresh_file, image_pixels, mesh_object, psnr, select_only  # noqa: E402

# Measured on bpy 4.5 (8 cameras, 32 px tiles): 27.8 dB without textures,
# 26.5 dB with the room's grid textures. Flat areas agree to 0.2 %; the
# edges differ (the viewport filters and anti-aliases, Fast does not).
MIN_PSNR_DB = 24.0


def room():
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=16)
    glass = built["glass"]
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=8, resolution=32) == {"FINISHED"}
    bpy.context.scene.frame_set(9)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    return bpy.context.scene, glass


def full_atlas(glass, scene):
    from curved_glass_reflections.scene import draw as scene_draw

    frame = scene_draw.render_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), dirty=False)
    mask = np.zeros(frame.pixels.shape[:2], dtype=bool)
    for _group, _camera, t in frame.cameras:
        mask[t.y:t.y + t.height, t.x:t.x + t.width] = True
    return frame.pixels.copy(), mask


def view_state(scene, space):
    return ({o.name: (o.select_get(), o.hide_get(), o.hide_viewport) for o in scene.objects},
            bpy.context.view_layer.objects.active.name, space.overlay.show_overlays, space.shading.type,
            sorted(o.name for o in bpy.data.objects))


def test_viewport_mode_draws_what_the_viewport_shows(addon):
    from curved_glass_reflections.render import viewport_renderer
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    target = viewport_renderer.find_view3d(scene)
    if target is None:
        pytest.skip("this bpy build has no 3D Viewport in its window")
    shading = target.space.shading
    shading.type = "WIREFRAME"  # the glass's Shading setting (Solid) is used while drawing
    shading.light, shading.color_type, shading.background_type = "FLAT", "TEXTURE", "WORLD"
    shading.show_cavity = shading.show_object_outline = shading.show_shadows = False
    shading.show_specular_highlight = False
    target.space.overlay.show_overlays = True
    fast, mask = full_atlas(glass, scene)
    before = view_state(scene, target.space)

    glass.curved_glass.draw_mode = "VIEWPORT"
    glass.curved_glass.viewport_shading = "SOLID"
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    ours = image_pixels(glass.curved_glass.image)
    stats = RUNTIME.stats_for(glass.name)
    assert view_state(scene, target.space) == before, "hide, selection, overlays or shading were not restored"
    assert stats.note == "" and stats.rendered > 0
    assert np.isfinite(ours).all() and ours[..., :3][mask].std() > 0.05
    value = psnr(ours, fast, mask)
    # Colour: the largest area of one colour (the world, linear (0.4, 0.5,
    # 0.75)) reads back the same; colour-managed (sRGB-encoded) values would
    # be (0.67, 0.74, 0.88).
    colours = Counter(tuple(np.round(fast[y, x, :3], 3)) for y, x in zip(*np.nonzero(mask)))
    colour = np.array(colours.most_common(1)[0][0])
    flat = mask & np.all(np.abs(fast[..., :3] - colour) < 1e-3, axis=2)
    median = np.median(ours[flat][:, :3], axis=0)
    print(f"\nViewport (Solid, flat) vs Fast: {value:.1f} dB over {mask.sum()} px; {colour} reads {median.round(4)}; "
          f"{stats.rendered} cameras drawn in {stats.draw_ms:.0f} ms, read back in {stats.readback_ms:.1f} ms")
    assert value >= MIN_PSNR_DB
    assert np.allclose(median, colour, atol=0.005), "the Viewport mode's atlas is not scene-linear"

    # Live: the glass is hidden and shown again while drawing; both are
    # evaluated inside the update, so the next evaluation (the event loop's)
    # brings no scene change that would ask for another update.
    from curved_glass_reflections.scene import live

    later = []

    def record(_scene, depsgraph):
        later.extend(type(u.id).__name__ for u in depsgraph.updates)

    scene.curved_glass.live = True
    try:
        scene.camera.location.x += 0.05  # every camera moves: all are redrawn
        depsgraph = bpy.context.evaluated_depsgraph_get()
        live.run_live_update(scene, depsgraph)
        assert RUNTIME.stats_for(glass.name).rendered > 0
        bpy.app.handlers.depsgraph_update_post.append(record)
        bpy.context.evaluated_depsgraph_get()  # as the event loop does next
    finally:
        if record in bpy.app.handlers.depsgraph_update_post:
            bpy.app.handlers.depsgraph_update_post.remove(record)
        scene.curved_glass.live = False
        live.reset()
    assert "Scene" not in later, f"hiding the glass while drawing left scene updates behind: {later}"


@contextlib.contextmanager
def no_3d_viewport():
    """Every 3D Viewport of the window turned into a text editor meanwhile."""
    areas = [a for w in bpy.context.window_manager.windows for a in w.screen.areas if a.type == "VIEW_3D"]
    for area in areas:
        area.type = "TEXT_EDITOR"
    try:
        yield
    finally:
        for area in areas:
            area.type = "VIEW_3D"


def test_viewport_mode_without_a_viewport_falls_back_to_fast(addon, capfd):
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    fast = image_pixels(glass.curved_glass.image).copy()
    assert RUNTIME.stats_for(glass.name).note == ""
    capfd.readouterr()
    with no_3d_viewport():
        glass.curved_glass.draw_mode = "VIEWPORT"
        assert bpy.ops.curved_glass.update() == {"FINISHED"}, "no viewport is no error"
        captured = capfd.readouterr()
        out = captured.out + captured.err
        assert "needs an open 3D Viewport" in out and "drawn with Fast" in out, out
        assert "drawn with Fast" in RUNTIME.stats_for(glass.name).note
        assert np.array_equal(image_pixels(glass.curved_glass.image), fast)
        # Nothing changed, yet Update redraws in the Viewport mode (its look is not tracked).
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        assert RUNTIME.stats_for(glass.name).rendered > 0
        assert np.array_equal(image_pixels(glass.curved_glass.image), fast)
    glass.curved_glass.draw_mode = "FAST"
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert RUNTIME.stats_for(glass.name).note == ""


def corner_of_glass():
    """Two panes in a corner, each in the other's reflection: A (first by name) across the view, B beside it.

    A is drawn in the Viewport mode, Solid with Texture colour: it shows B
    with B's atlas. B (Fast) reflects coloured walls, so its atlas changes
    when the camera moves.
    """
    fresh_file()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (-0.5, -2.0, 0.0)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)  # looking along +y
    cam.data.angle = np.radians(100.0)
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.1, 0.1, 0.1)
    a = mesh_object("A Glass", [(-1.5, 1, -1), (0.5, 1, -1), (0.5, 1, 1), (-1.5, 1, 1)], [(0, 1, 2, 3)])
    b = mesh_object("B Glass", [(1, -2, -1), (1, 1, -1), (1, 1, 1), (1, -2, 1)], [(0, 1, 2, 3)])
    for i, (x0, x1, y, colour) in enumerate([(-4, -2, -1, (1, 0, 0, 1)), (-2, 0, -1.2, (0, 1, 0, 1)),
                                            (-4, -1, -4, (0, 0, 1, 1))]):
        # Emissive: Blender 5's materials and worlds are node trees, whose default colours the
        # Fast renderer reads; glowing walls look the same in every version.
        wall = emission_material(f"Wall {i}", colour[:3])
        mesh_object(f"Wall {i}", [(x0, y, -2), (x1, y, -2), (x1, y, 2), (x0, y, 2)], [(0, 1, 2, 3)], material=wall)
    for glass in (a, b):
        select_only(glass)
        assert bpy.ops.curved_glass.facetize(facets=1, resolution=32) == {"FINISHED"}
    return scene, a, b


def test_viewport_mode_shows_other_glass_as_this_update_drew_it(addon):
    """A Viewport set is drawn after the Fast sets, whatever the order of their names.

    Drawn first, A showed B's atlas of the update before, so after the camera
    moved two updates in a row gave A two different atlases (soak seed
    20240607, step 3119: 0.008 apart, "redraw only changes vs redraw all").
    """
    from curved_glass_reflections.render import viewport_renderer

    scene, a, b = corner_of_glass()
    target = viewport_renderer.find_view3d(scene)
    if target is None:
        pytest.skip("this bpy build has no 3D Viewport in its window")
    shading = target.space.shading
    saved = (shading.type, shading.light, shading.color_type, shading.background_type)
    try:
        shading.type = "SOLID"
        shading.light, shading.color_type, shading.background_type = "FLAT", "TEXTURE", "WORLD"
        a.curved_glass.draw_mode = "VIEWPORT"
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        before = image_pixels(b.curved_glass.image).copy()
        scene.camera.location.x += 0.2
        scene.camera.location.z += 0.1
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        first = image_pixels(a.curved_glass.image).copy()
        assert np.abs(image_pixels(b.curved_glass.image) - before).max() > 0.05, "B's reflection did not change"
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        second = image_pixels(a.curved_glass.image)
    finally:
        shading.type, shading.light, shading.color_type, shading.background_type = saved
    # Within the viewport draw's own noise (one float16 step, see the README's limitations).
    assert np.abs(first - second).max() <= 5e-4, "the Viewport set showed the other glass's previous reflection"


def test_a_shading_the_viewport_does_not_offer_is_drawn_as_it_shades(addon, capfd):
    """Material shading with the Workbench engine, whose viewport offers no Material Preview: the update
    finishes, drawn with the viewport's own shading, and the note says so (the soak found a traceback)."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    scene.render.engine = "BLENDER_WORKBENCH"
    glass.curved_glass.draw_mode = "VIEWPORT"
    glass.curved_glass.viewport_shading = "MATERIAL"
    capfd.readouterr()
    try:
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        out = "".join(capfd.readouterr())
        assert "Traceback" not in out, out
        note = RUNTIME.stats_for(glass.name).note
        assert "offers no Material shading" in note and "drawn with its" in note, note
        assert np.isfinite(image_pixels(glass.curved_glass.image)).all()
    finally:
        glass.curved_glass.draw_mode = "FAST"


def test_exact_in_the_viewport_draw_mode_says_what_it_shows(addon):
    """Helper 31: Exact glass drawn by the viewport showed a copy of the surroundings per pane, and nothing said
    why: the viewport's drawing keeps no depth, so every ray reads its vanishing point. The note says so, and
    Flat Panes in the same mode get no such note."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    glass.curved_glass.draw_mode = "VIEWPORT"
    try:
        glass.curved_glass.correction = "PIXEL"
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        note = RUNTIME.stats_for(glass.name).note
        assert "Exact in the Viewport draw mode" in note and "keeps no depth" in note and "Fast" in note, note
        glass.curved_glass.correction = "NONE"
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
        assert "Exact" not in RUNTIME.stats_for(glass.name).note
    finally:
        glass.curved_glass.draw_mode = "FAST"
        glass.curved_glass.correction = "NONE"
