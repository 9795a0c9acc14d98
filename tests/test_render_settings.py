"""Renders under a production's settings (a newcomer run): the reflections show what the render renders.

Render visibility and view layers, particle emitters, Cycles' Persistent Data, motion blur's time steps,
subframes, stereo views and a camera no reflection can be drawn for.
"""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from mathutils import Vector  # noqa: E402

from blender_support import facetized_room, image_pixels  # noqa: E402


def atlas(glass):
    return image_pixels(glass.curved_glass.image).copy()


def _drawn(scene, for_render):
    from curved_glass_reflections.scene.update import update_all

    results = update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=for_render)
    assert not any(results.values()), results


def _assert_drawn(scene, glass, for_render, expected, why):
    """Draw for a render (for_render) or the viewport; the atlas must equal expected."""
    _drawn(scene, for_render)
    assert np.array_equal(atlas(glass), expected), why


def _assert_render_only_hides(scene, glass, obj, gone, why):
    """obj disabled in renders: the render's atlas is gone, the viewport's as it was; then enabled again."""
    _drawn(scene, False)
    viewport = atlas(glass)
    obj.hide_render = True
    _assert_drawn(scene, glass, True, gone, why)
    _assert_drawn(scene, glass, False, viewport, f"the viewport shows '{obj.name}', and so must its reflection")
    obj.hide_render = False


def _engines():
    return {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}


def _room(facets=4):
    scene, glass = facetized_room(facets=facets, resolution=32)
    scene.render.engine = "CYCLES"
    return scene, glass


def _shown_and_gone(scene, glass, obj):
    """(the render's atlas with obj, the render's atlas with obj moved out of every reflection)."""
    _drawn(scene, True)
    shown = atlas(glass)
    location = obj.location.copy()
    obj.location.z -= 1000.0
    _drawn(scene, True)
    gone = atlas(glass)
    obj.location = location
    assert np.abs(shown - gone).max() > 0.05, f"'{obj.name}' shows in no reflection: the test sees nothing"
    return shown, gone


def test_a_render_reflects_what_it_renders_not_what_the_viewport_shows(addon):
    """Found by a newcomer run: objects disabled in renders, or hidden from Cycles' glossy rays, showed in the
    rendered reflections (24.5 against 30.9 dB), and the viewport's reflection is the viewport's."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = _room()
    chair = bpy.data.objects["Chair"]
    shown, gone = _shown_and_gone(scene, glass, chair)
    _assert_render_only_hides(scene, glass, chair, gone, "the render reflects a chair it does not render")
    chair.visible_glossy = False
    _assert_drawn(scene, glass, True, gone, "Cycles' glossy rays do not see the chair")
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in _engines() else "BLENDER_EEVEE"
    _drawn(scene, True)
    unseen_by_glossy = atlas(glass)
    chair.visible_glossy = True
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), unseen_by_glossy), "only Cycles has glossy ray visibility"
    scene.render.engine = "CYCLES"
    hidden = bpy.data.collections.new("Not Rendered")
    scene.collection.children.link(hidden)
    for collection in list(chair.users_collection):
        collection.objects.unlink(chair)
    hidden.objects.link(chair)
    hidden.hide_render = True
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), gone), "the chair's collection is disabled in renders"
    hidden.hide_render = False
    chair.hide_viewport = True  # rendered, but in no viewport depsgraph: said
    _drawn(scene, True)
    note = RUNTIME.stats_for(glass.name).note
    assert "'Chair' renders but is hidden in the viewport" in note, note


def test_a_render_reflects_collection_instances_and_lights_as_it_renders_them(addon):
    """Found by a tester checking the first fix: a collection instance's member disabled in renders, an
    instancer hidden from glossy rays, and a light disabled in renders still showed in the render's
    reflections (24.5, 22.4 and 24.8 dB against 30.9, 31.0 and 28.8)."""
    scene, glass = _room()
    chair = bpy.data.objects["Chair"]
    shown, gone = _shown_and_gone(scene, glass, chair)
    props = bpy.data.collections.new("Props")  # instanced, not in the scene's own tree
    for collection in list(chair.users_collection):
        collection.objects.unlink(chair)
    props.objects.link(chair)
    instancer = bpy.data.objects.new("Props Instance", None)
    instancer.instance_type, instancer.instance_collection = "COLLECTION", props
    scene.collection.objects.link(instancer)
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), shown), "the instanced chair stands where the chair stood"
    chair.hide_render = True
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), gone), "a collection instance does not render a member disabled in renders"
    chair.hide_render = False
    instancer.visible_glossy = False
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), gone), "an instancer hidden from glossy rays hides its instances"
    instancer.visible_glossy = True
    other, sub = bpy.data.collections.new("Other Props"), bpy.data.collections.new("Not Rendered There")
    other.children.link(sub)
    sub.objects.link(chair)  # the chair in a second instanced collection, whose part holding it does not render
    sub.hide_render = True
    far = bpy.data.objects.new("Far Instance", None)
    far.instance_type, far.instance_collection, far.location = "COLLECTION", other, (0.0, 0.0, -1000.0)
    scene.collection.objects.link(far)
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), shown), "the first instance renders the chair (a tester's run: left out)"
    bpy.data.objects.remove(far)
    lit = bpy.data.materials.new("Lit")
    for slot in chair.material_slots:
        slot.material = lit
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.location = chair.matrix_world.translation + Vector((0.0, -0.5, 1.0))
    lamp.data.energy = 200.0
    scene.collection.objects.link(lamp)
    _drawn(scene, True)
    lamp_lit = atlas(glass)
    lamp.data.energy = 0.0
    _drawn(scene, True)
    unlit = atlas(glass)
    assert np.abs(lamp_lit - unlit).max() > 0.02, "the lamp lights the reflected chair"
    lamp.data.energy = 200.0
    lamp.hide_render = True
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), unlit), "a light disabled in renders lights nothing in them"
    _drawn(scene, False)
    viewport_lit = atlas(glass)
    lamp.data.energy = 0.0
    _drawn(scene, False)
    assert np.abs(viewport_lit - atlas(glass)).max() > 0.02, "the viewport shows the lamp, and so does its reflection"


def test_a_render_reflects_nested_collection_instances_as_it_renders_them(addon):
    """Found by a tester: a member disabled in renders inside a collection instance nested in another (an asset
    placed in a block that is placed in the street) still showed in the render's reflections."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = _room()
    chair = bpy.data.objects["Chair"]
    shown, gone = _shown_and_gone(scene, glass, chair)
    props, block = bpy.data.collections.new("Props"), bpy.data.collections.new("Block")
    for collection in list(chair.users_collection):
        collection.objects.unlink(chair)
    props.objects.link(chair)
    nested = bpy.data.objects.new("Props in Block", None)
    nested.instance_type, nested.instance_collection = "COLLECTION", props
    block.objects.link(nested)
    placed = bpy.data.objects.new("Block Instance", None)
    placed.instance_type, placed.instance_collection = "COLLECTION", block
    scene.collection.objects.link(placed)
    _assert_drawn(scene, glass, True, shown, "the chair, instanced twice over, stands where it stood")
    _assert_render_only_hides(scene, glass, chair, gone, "a nested instance renders no member disabled in renders")
    _assert_render_only_hides(scene, glass, nested, gone, "a nested instancer disabled in renders renders nothing")
    _assert_drawn(scene, glass, True, shown, "shown again")
    assert "hidden in the viewport" not in RUNTIME.stats_for(glass.name).note
    chair.hide_viewport = True  # rendered, but in no viewport instance: said
    _drawn(scene, True)
    note = RUNTIME.stats_for(glass.name).note
    assert "'Chair' renders but is hidden in the viewport" in note, note


def test_an_animation_render_draws_ahead_its_range_and_the_frame_it_stands_at(addon):
    """A tester's run: a script's still outside the scene's range was not drawn for the render."""
    from curved_glass_reflections.scene.render_handlers import frames_to_draw_ahead

    scene, _glass = _room()
    scene.frame_start, scene.frame_end, scene.frame_step = 1, 5, 1
    scene.frame_set(3)
    assert frames_to_draw_ahead(scene) == [1, 2, 3, 4, 5]
    scene.frame_set(9)
    assert frames_to_draw_ahead(scene) == [1, 2, 3, 4, 5, 9]
    scene.frame_step = 2
    assert frames_to_draw_ahead(scene) == [1, 3, 5, 9]


def test_a_render_reflects_the_view_layer_it_renders(addon):
    """Found by a newcomer run: with the window's view layer not rendered, the render reflected that layer's
    content, not the rendered layer's (24.5 against 30.9 dB both ways)."""
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = _room()
    chair = bpy.data.objects["Chair"]
    shown, gone = _shown_and_gone(scene, glass, chair)
    people = bpy.data.collections.new("Chair Only")
    scene.collection.children.link(people)
    for collection in list(chair.users_collection):
        collection.objects.unlink(chair)
    people.objects.link(chair)
    window_layer = bpy.context.view_layer
    rendered = scene.view_layers.new("Rendered")
    window_layer.layer_collection.children[people.name].exclude = True
    window_layer.use = False
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), shown), "the rendered layer holds the chair"
    _drawn(scene, False)
    assert not np.array_equal(atlas(glass), shown), "the window's layer leaves the chair out"
    rendered.layer_collection.children[people.name].exclude = True
    window_layer.layer_collection.children[people.name].exclude = False
    _drawn(scene, True)
    assert np.array_equal(atlas(glass), gone), "the rendered layer leaves the chair out"
    window_layer.use = True
    _drawn(scene, True)
    note = RUNTIME.stats_for(glass.name).note
    assert f"2 view layers render: the reflections of all show view layer '{window_layer.name}'" in note, note


def test_an_emitter_hidden_by_its_particle_settings_is_not_reflected(addon):
    """Found by a newcomer run: an emitter whose particle settings hide it (Show Emitter off) was drawn into
    the reflections, hiding what stood behind it (19.7 against 30.8 dB)."""
    from curved_glass_reflections.render import scene_batches, shaders
    from curved_glass_reflections.scene import visibility
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, _glass = _room()
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, -1.0, 1.0))
    emitter = bpy.context.object
    emitter.name = "Emitter"
    bpy.ops.mesh.primitive_cube_add(size=0.05, location=(0.0, 0.0, -50.0))
    bpy.context.object.name = "Leaf"
    emitter.modifiers.new("Leaves", "PARTICLE_SYSTEM")
    settings = emitter.particle_systems[0].settings
    settings.type, settings.count, settings.render_type = "HAIR", 6, "OBJECT"
    settings.instance_object = bpy.data.objects["Leaf"]

    def owners(shown, in_render):
        emitter.show_instancer_for_viewport = emitter.show_instancer_for_render = shown
        depsgraph = bpy.context.evaluated_depsgraph_get()
        cache, _pool = RUNTIME.caches()
        seen = visibility.render_visibility(scene, "CYCLES") if in_render else None
        items = scene_batches.collect_draw_items(depsgraph, cache, shaders.surface_shader(), set(), {}, None, seen)
        return [item.owner for item in items]

    for in_render in (False, True):
        assert "Emitter" in owners(True, in_render) and owners(True, in_render).count("Leaf") >= 6
        hidden = owners(False, in_render)
        assert "Emitter" not in hidden, ("render" if in_render else "viewport", hidden)
        assert hidden.count("Leaf") >= 6, "its particles still show"


def _apple_animation(tmp_path, engine="CYCLES"):
    from curved_glass_reflections import sample_scenes
    from blender_support import fresh_file, select_only

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=48)
    scene = bpy.context.scene
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=12, resolution=64) == {"FINISHED"}
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 40, 30, 100
    if engine == "CYCLES":
        scene.cycles.samples, scene.cycles.use_denoising = 1, False
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = str(tmp_path / "f")
    scene.curved_glass.live = True
    return scene, built["glass"]


def test_persistent_data_is_off_while_a_batch_render_draws_each_frame(addon, tmp_path, capsys):
    """Found by a newcomer run: with Cycles' Persistent Data, every frame of `blender -b -a` showed the first
    frame's reflection (22 against 31 dB from frame 2 on). The render's start turns it off where frames are
    drawn ahead, and its end back on (the frames themselves: tests/real_blender/test_batch.py); Render
    Animation with Reflections turns it off while it runs; glass showing a bake is read per frame anyway."""
    from curved_glass_reflections.scene import persistent_data, render_handlers
    from curved_glass_reflections.scene.animation_render import render_frames

    scene, glass = _apple_animation(tmp_path)
    scene.render.use_persistent_data = True
    scene.frame_start, scene.frame_end = 6, 7
    sys_argv = render_handlers.sys.argv
    try:
        render_handlers.sys.argv = ["blender", "-b", "file.blend", "-a"]
        render_handlers.on_render_start(scene)
        assert not scene.render.use_persistent_data
        assert persistent_data.NOTE in capsys.readouterr().out
        render_handlers.on_render_end()
        assert scene.render.use_persistent_data, "the render gave Persistent Data back"
        render_handlers.sys.argv = ["blender", "-b", "file.blend"]  # a script's still (a tester's run: 22 dB)
        scene.frame_end = 6
        render_handlers.on_render_start(scene)
        assert not scene.render.use_persistent_data, "each still is a render of its own"
        render_handlers.on_render_end()
        assert scene.render.use_persistent_data
    finally:
        render_handlers.sys.argv = sys_argv
    seen = []

    def rendering(rendered, *_args):
        seen.append(rendered.render.use_persistent_data)

    bpy.app.handlers.render_pre.append(rendering)
    try:
        render_frames(scene, [6, 7], folder=str(tmp_path / "frames"), note=seen.append)
    finally:
        bpy.app.handlers.render_pre.remove(rendering)
    assert seen == [persistent_data.NOTE, False, False] and scene.render.use_persistent_data, seen


def test_the_panel_warns_of_persistent_data_that_f12_would_keep(addon, tmp_path):
    """F12 and Ctrl+F12 in the UI render in a job the add-on cannot drive: the panel says what to use."""
    from types import SimpleNamespace

    from curved_glass_reflections.panels.glass_panel import CURVED_GLASS_PT_main
    from test_glass_sets import RecordingLayout

    scene, glass = _apple_animation(tmp_path)
    bpy.context.view_layer.objects.active = glass

    def labels():
        log = []
        CURVED_GLASS_PT_main.draw(SimpleNamespace(layout=RecordingLayout(log)), bpy.context)
        return " ".join(text for kind, text in log if kind == "label")

    assert "Persistent Data" not in labels()
    scene.render.use_persistent_data = True
    assert "Cycles' Persistent Data keeps the first render's reflections" in labels()
    scene.render.engine = "BLENDER_WORKBENCH"
    assert "Persistent Data" not in labels(), "only Cycles keeps them"


def test_motion_blur_steps_and_subframes_show_their_frames_reflections(addon, tmp_path):
    """Found by a newcomer run: EEVEE's motion blur steps change the frame within a frame's render, and half of
    them showed the previous frame's reflection (a double exposure, worse than no blur); a script's still at a
    subframe showed the whole frame's reflection."""
    from curved_glass_reflections.scene import render_handlers, update
    from curved_glass_reflections.scene.render_state import STATE
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = _apple_animation(tmp_path)
    expected = {}
    for frame in (6, 7):
        scene.frame_set(frame)
        _drawn(scene, True)
        expected[frame] = atlas(glass)
    assert np.abs(expected[6] - expected[7]).max() > 0.05, "the apple moves between the frames"
    try:
        assert update.prerender_frames(scene, [6, 7]) == 2
        STATE.render_running = True
        scene.frame_set(7)
        render_handlers.on_render_pre(scene)
        scene.frame_set(6, subframe=0.5)  # a motion blur step of frame 7's render
        assert np.array_equal(atlas(glass), expected[7]), "a time step of frame 7 showed frame 6's reflection"
        render_handlers.on_render_post(scene)
        scene.frame_set(6)
        assert np.array_equal(atlas(glass), expected[6]), "the next frame of the render shows its own"
    finally:
        STATE.render_running = False
        STATE.render_frame = None
        RUNTIME.prerendered.clear()
    scene.frame_set(6, subframe=0.5)
    _drawn(scene, True)
    between = atlas(glass)
    assert update.prerender_frames(scene, [6, 7]) == 2
    try:
        assert (scene.frame_current, scene.frame_subframe) == (6, 0.5), "the subframe came back"
        assert update.upload_prerendered(scene) == 1
        assert np.array_equal(atlas(glass), between), "a still at 6.5 shows frame 6's reflection"
    finally:
        RUNTIME.prerendered.clear()


def test_render_with_reflections_stops_where_a_frame_cannot_be_drawn(addon, tmp_path, capsys):
    """Found by a newcomer run: with a panoramic camera, Render Animation with Reflections and the CLI's render
    rendered every frame with the reflection last drawn, and said nothing."""
    from curved_glass_reflections import cli_commands

    scene, _glass = _apple_animation(tmp_path, engine="BLENDER_WORKBENCH")
    scene.camera.data.type = "PANO"
    scene.frame_start = scene.frame_end = 1
    with pytest.raises(RuntimeError, match="Render stopped: frame 1: The scene camera 'Camera' is panoramic"):
        bpy.ops.curved_glass.render_animation(directory=str(tmp_path / "op"))
    assert not os.path.exists(tmp_path / "op") or not os.listdir(tmp_path / "op")
    path = tmp_path / "pano.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    capsys.readouterr()
    assert cli_commands.main(["render", str(path), "--frames", "1", "--out", str(tmp_path / "cli")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rendering stopped: frame 1: The scene camera 'Camera' is panoramic" in err[0], err


def test_a_stereo_render_with_reflections_writes_each_view(addon, tmp_path, capsys):
    """Found by a newcomer run: Render Animation with Reflections of a stereo scene failed ("could not be saved")
    and left its views' temporary files behind; both eyes show the camera's reflection, which it now says."""
    scene, _glass = _apple_animation(tmp_path, engine="BLENDER_WORKBENCH")
    scene.render.use_multiview = True
    scene.render.views_format = "STEREO_3D"
    scene.render.image_settings.views_format = "INDIVIDUAL"
    scene.render.image_settings.file_format = "PNG"
    scene.frame_start = scene.frame_end = 2
    folder = tmp_path / "stereo"
    assert bpy.ops.curved_glass.render_animation(directory=str(folder)) == {"FINISHED"}
    assert sorted(os.listdir(folder)) == ["f0002_L.png", "f0002_R.png"], sorted(os.listdir(folder))
    assert "Stereo renders show the reflections drawn for the camera itself" in capsys.readouterr().out
    # A tester's run: one stereo file, and a single view on, failed (the latter with a traceback).
    for case, views_format, right in (("side_by_side", "STEREO_3D", True), ("one_view", "INDIVIDUAL", False)):
        scene.render.image_settings.views_format = views_format
        scene.render.views["right"].use = right
        folder = tmp_path / case
        assert bpy.ops.curved_glass.render_animation(directory=str(folder)) == {"FINISHED"}
        written = sorted(os.listdir(folder))
        assert len(written) == 1 and written[0].startswith("f0002") and written[0].endswith(".png"), written
