"""The add-on's operators in Blender: facetize, clear, update, and bad input."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, image_pixels, mesh_object, select_only  # noqa: E402
from surfaces import cylinder_panel  # noqa: E402


def glass_scene(radius=1.0, segments=24, location=(0, 2, 1.5)):
    fresh_file()
    scene = bpy.context.scene
    cam_data = bpy.data.cameras.new("Camera")
    cam = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.3, -1.0, 1.6)
    cam.rotation_euler = (math.radians(90), 0, 0)
    scene.camera = cam
    positions, quads = cylinder_panel(radius, segments=segments)
    glass = mesh_object("Glass", positions, quads)
    glass.location = location
    glass.data.uv_layers.new(name="UVMap")
    glass.data.materials.append(bpy.data.materials.new("Original Glass"))
    # Something to reflect.
    box = mesh_object("Box", [(x, y, z) for z in (0, 1) for y in (-3, -2) for x in (-1, 1)],
                      [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    box.location = (0, 0, 1)
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.2, 0.3, 0.5)
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.data.energy = 500
    # In front of the box's face the glass sees, so that face is lit (a face lit from behind is dark).
    light.location = (0, -1.5, 2.5)
    scene.collection.objects.link(light)
    return scene, glass


def fingerprint(obj):
    from curved_glass_reflections.scene.mesh_io import mesh_fingerprint

    return {
        "mesh": mesh_fingerprint(obj.data),
        "slots": [(s.link, s.material.name if s.material else None) for s in obj.material_slots],
        "modifiers": [(m.name, m.type) for m in obj.modifiers],
        "matrix": [tuple(r) for r in obj.matrix_basis],
        "keys": sorted(obj.keys()),
    }


def datablock_counts():
    kinds = ("objects", "meshes", "materials", "images", "cameras", "collections")
    return {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in kinds}


def test_facetize_creates_the_public_data(addon):
    scene, glass = glass_scene()
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=6, resolution=64) == {"FINISHED"}
    mesh = glass.data
    attr = mesh.attributes["facet_index"]
    assert (attr.domain, attr.data_type) == ("FACE", "INT")
    values = np.empty(len(mesh.polygons), dtype=np.int32)
    attr.data.foreach_get("value", values)
    assert sorted(set(values)) == list(range(6))
    assert "ReflectionUV" in mesh.uv_layers
    assert mesh.uv_layers.active.name == "ReflectionUV", "Workbench shows the active UV map"
    assert [uv.active_render for uv in mesh.uv_layers] == [True, False], "the render UV map is untouched"
    settings = glass.curved_glass
    assert len(settings.facet_data) == 6
    cams = [o for o in glass.children if o.type == "CAMERA"]
    assert sorted(c["curved_glass_facet"] for c in cams) == list(range(6))
    assert all(c["curved_glass_owner"] == "Glass" for c in cams)
    assert all(c.users_collection == glass.users_collection[:1] for c in cams), "in the glass's collection"
    assert all(c.hide_get() and c.hide_render for c in cams)
    assert {item.camera for item in settings.facet_data} == set(cams)
    assert settings.collection is None
    uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    mesh.uv_layers["ReflectionUV"].data.foreach_get("uv", uv)
    assert 0.0 <= uv.min() and uv.max() <= 1.0 and uv.std() > 0.05
    pixels = image_pixels(settings.image)
    assert pixels[..., :3].std() > 0.01, "the atlas holds a rendered reflection"
    assert glass.material_slots[0].material == settings.material


def test_clear_restores_the_object_bit_for_bit(addon):
    scene, glass = glass_scene()
    modifier = glass.modifiers.new("Bevel", "BEVEL")
    modifier.width = 0.001
    before, counts = fingerprint(glass), datablock_counts()
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=32) == {"FINISHED"}
    assert datablock_counts() != counts
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert fingerprint(glass) == before
    assert datablock_counts() == counts


def test_refacetize_updates_cameras_in_place(addon):
    scene, glass = glass_scene()
    select_only(glass)
    bpy.ops.curved_glass.facetize(facets=5, resolution=32)
    names = sorted(o.name for o in bpy.data.objects)
    first = glass.curved_glass.facet_data[0].camera.matrix_world.copy()
    scene.camera.location.x += 0.5
    bpy.ops.curved_glass.facetize(facets=5, resolution=32)
    assert sorted(o.name for o in bpy.data.objects) == names
    assert (glass.curved_glass.facet_data[0].camera.matrix_world.translation - first.translation).length > 0.1
    bpy.ops.curved_glass.facetize(facets=3, resolution=32)
    assert len([o for o in bpy.data.objects if o.type == "CAMERA"]) == 1 + 3


def test_facet_cameras_match_blenders_own_projection(addon):
    from curved_glass_reflections.scene import views as scene_views

    scene, glass = glass_scene()
    select_only(glass)
    bpy.ops.curved_glass.facetize(facets=4, resolution=64)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    planned = scene_views.plan_views(glass, scene, depsgraph)
    for item in glass.curved_glass.facet_data:
        view = planned.views[item.group]
        cam = item.camera.evaluated_get(depsgraph)
        blender = np.array(cam.calc_matrix_camera(depsgraph, x=view.tile.width, y=view.tile.height))
        ours = view.camera.projection_matrix()
        assert np.allclose(blender, ours, rtol=1e-4, atol=1e-5)
        assert np.allclose(np.array(cam.matrix_world), view.camera.matrix_world, atol=1e-5)


def test_flat_glass_gets_one_facet_and_transforms_are_respected(addon):
    scene, glass = glass_scene(radius=1e6)
    glass.scale = (-1.0, 1.0, 2.0)  # a mirrored, stretched object
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=0, resolution=32) == {"FINISHED"}
    assert len(glass.curved_glass.facet_data) == 1
    normal = np.array(glass.curved_glass.facet_data[0].normal)
    assert abs(abs(normal[1]) - 1) < 1e-6


def report_of(capfd):
    return capfd.readouterr().out


def assert_cancelled_unchanged(capfd, expect, **props):
    before, counts = None, datablock_counts()
    obj = bpy.context.active_object
    if obj is not None and obj.type == "MESH":
        before = fingerprint(obj)
    # In background mode an operator that reports an error raises it.
    with pytest.raises(RuntimeError, match=expect):
        bpy.ops.curved_glass.facetize(**props)
    assert datablock_counts() == counts
    if before is not None:
        assert fingerprint(obj) == before


BAD_INPUT_LOG = []


def test_glass_with_fewer_faces_than_panes_asked_says_why(addon, capfd):
    """A curved panel modelled as one n-gon (as some CAD exports make it) gets one pane, whatever was asked
    (helper 23: 8 asked, 1 made, and the report said only "1 panes"); the warning says why and what to do."""
    scene, glass = glass_scene()
    positions = np.array([tuple(v.co) for v in glass.data.vertices])
    rim = [p for p in range(len(positions)) if positions[p][2] < 0.0]
    top = [p for p in range(len(positions)) if positions[p][2] >= 0.0]
    ngon = mesh_object("One Face", positions, [rim + top[::-1]])
    select_only(ngon)
    capfd.readouterr()
    assert bpy.ops.curved_glass.facetize(facets=8, resolution=32) == {"FINISHED"}
    out = report_of(capfd)
    assert "'One Face' has 1 of the 8 panes asked" in out and "Triangulate" in out, out
    # Glass of many faces gets what it asked for, and no such warning.
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=8, resolution=32) == {"FINISHED"}
    assert len(glass.curved_glass.facet_data) == 8
    assert "panes asked" not in report_of(capfd)


def test_bad_input_is_refused_clearly(addon, capfd, tmp_path):
    scene, glass = glass_scene()
    select_only()
    with pytest.raises(RuntimeError, match="Select a mesh"):
        bpy.ops.curved_glass.facetize()
    BAD_INPUT_LOG.append(("nothing selected", "poll refuses: Select a mesh object to use as glass"))

    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    select_only(empty)
    with pytest.raises(RuntimeError, match="Select a mesh"):
        bpy.ops.curved_glass.facetize()

    no_faces = mesh_object("Wire", [(0, 0, 0), (1, 0, 0)], [])
    select_only(no_faces)
    assert_cancelled_unchanged(capfd, "has no faces")
    degenerate = mesh_object("Sliver", [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    select_only(degenerate)
    assert_cancelled_unchanged(capfd, "no faces with area")
    nan = mesh_object("NaN", [(0, 0, 0), (1, 0, 0), (0, float("nan"), 1)], [(0, 1, 2)])
    select_only(nan)
    assert_cancelled_unchanged(capfd, "invalid")

    select_only(glass)
    assert_cancelled_unchanged(capfd, "At most 256", facets=300)
    assert_cancelled_unchanged(capfd, "Resolution must be", resolution=0)
    assert_cancelled_unchanged(capfd, "Resolution must be", resolution=100000)
    cam = scene.camera
    scene.camera = None
    assert_cancelled_unchanged(capfd, "no camera")
    scene.camera = cam
    cam.data.type = "PANO"
    assert_cancelled_unchanged(capfd, "panoramic")
    cam.data.type = "PERSP"
    BAD_INPUT_LOG.extend([
        ("mesh without faces", "CANCELLED: has no faces"),
        ("zero-area faces", "CANCELLED: no faces with area"),
        ("NaN coordinates", "CANCELLED: invalid coordinates"),
        ("300 facets", "CANCELLED: at most 256"),
        ("resolution 0 / 100000", "CANCELLED: resolution range"),
        ("no scene camera", "CANCELLED: no camera"),
        ("panoramic camera", "CANCELLED: needs a perspective or orthographic camera"),
    ])

    # Linked library data cannot be edited.
    library = str(tmp_path / "library.blend")
    bpy.data.libraries.write(library, {glass.data, glass})
    fresh_file()
    with bpy.data.libraries.load(library, link=True) as (src, dst):
        dst.objects = ["Glass"]
    linked = dst.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam
    select_only(linked)
    assert_cancelled_unchanged(capfd, "linked from another file")
    BAD_INPUT_LOG.append(("library-linked glass", "CANCELLED: linked from another file"))
    print("\nBad inputs tried:")
    for case, outcome in BAD_INPUT_LOG:
        print(f"  {case}: {outcome}")


def test_update_without_glass_is_refused(addon):
    glass_scene()
    with pytest.raises(RuntimeError, match="No facetized glass"):
        bpy.ops.curved_glass.update()


def test_save_reload_update_gives_the_same_reflection(addon, tmp_path):
    scene, glass = glass_scene()
    select_only(glass)
    bpy.ops.curved_glass.facetize(facets=4, resolution=32)
    before = image_pixels(glass.curved_glass.image).copy()
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    glass = bpy.data.objects["Glass"]
    settings = glass.curved_glass
    assert len(settings.facet_data) == 4 and settings.image is not None
    packed = image_pixels(settings.image)
    assert np.allclose(packed, before, atol=1e-3), "the packed atlas survives the save"
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert np.allclose(image_pixels(settings.image), before, atol=1e-5)


def test_register_unregister_leaves_nothing_behind(addon):
    from curved_glass_reflections.scene import handlers, live, viewer

    def ours(lst):
        return [f for f in lst if getattr(f, "__module__", "").startswith("curved_glass_reflections")]

    handler_lists = [getattr(bpy.app.handlers, name) for name in dir(bpy.app.handlers) if not name.startswith("_")]
    handler_lists = [h for h in handler_lists if isinstance(h, list)]
    assert any(ours(h) for h in handler_lists)
    for _ in range(2):
        addon.unregister()
        assert not any(ours(h) for h in handler_lists)
        assert not hasattr(bpy.types.Object, "curved_glass")
        assert not hasattr(bpy.types.Scene, "curved_glass")
        assert not hasattr(bpy.types, "CURVED_GLASS_OT_facetize")
        assert not hasattr(bpy.types, "CURVED_GLASS_PT_main")
        assert not bpy.app.timers.is_registered(live._timer_update)
        assert not bpy.app.timers.is_registered(viewer._tick)
        assert not bpy.app.timers.is_registered(handlers._remove_leftovers_soon)
        assert not bpy.app.timers.is_registered(handlers.redraw_after_undo)
        menu_funcs = bpy.types.VIEW3D_MT_object.draw._draw_funcs if hasattr(bpy.types.VIEW3D_MT_object.draw, "_draw_funcs") else []
        assert not [f for f in menu_funcs if f.__module__.startswith("curved_glass_reflections")]
        addon.register()
        assert hasattr(bpy.types.Object, "curved_glass")
        assert hasattr(bpy.types, "CURVED_GLASS_OT_facetize")
    assert any(ours(h) for h in handler_lists)


def test_undo_restores_the_glass_and_redo_brings_it_back(addon):
    scene, glass = glass_scene()
    select_only(glass)
    bpy.context.view_layer.update()
    bpy.ops.ed.undo_push(message="before facetize")
    before, counts = fingerprint(glass), datablock_counts()
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=32) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="facetized")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    glass = bpy.data.objects["Glass"]
    assert fingerprint(glass) == before
    assert datablock_counts() == counts
    # The live handler must not act on freed data after the undo.
    bpy.context.scene.curved_glass.live = True
    bpy.context.scene.frame_set(2)
    assert bpy.ops.ed.redo() == {"FINISHED"}
    glass = bpy.data.objects["Glass"]
    assert len(glass.curved_glass.facet_data) == 4
    bpy.context.scene.curved_glass.live = True
    bpy.context.scene.frame_set(3)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}


def test_undo_with_live_off_redraws_the_reflection_undo_emptied(addon):
    """Found by a newcomer run: with Live off, undo of Clear brought the glass back with an empty (black)
    reflection image, and a file saved then rendered so (14.1 against 27.4 dB). The redraw after undo gives
    the reflection an update draws."""
    import bpy
    from blender_support import facetized_room, image_pixels, select_only
    from curved_glass_reflections.scene import handlers
    from curved_glass_reflections.scene.update import update_all

    scene, glass = facetized_room(facets=8, resolution=32)
    scene.curved_glass.live = False
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    drawn = image_pixels(glass.curved_glass.image).copy()
    bpy.ops.ed.undo_push(message="updated")
    select_only(glass)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="cleared")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    scene, glass = bpy.context.scene, bpy.data.objects["Glass"]  # undo replaced them
    assert handlers.lost_reflections(scene) == [glass]
    assert bpy.app.timers.is_registered(handlers.redraw_after_undo)
    bpy.app.timers.unregister(handlers.redraw_after_undo)
    handlers.redraw_after_undo()  # as the timer does, once undo has finished
    assert handlers.lost_reflections(scene) == []
    assert np.abs(image_pixels(glass.curved_glass.image) - drawn).max() <= 1e-6


@pytest.mark.parametrize("saved_again", [False, True], ids=["saved before", "saved before and after"])
def test_undo_after_a_save_redraws_what_was_drawn_last(addon, tmp_path, saved_again):
    """Found by a second newcomer run: once saved (the reflection packed), Ctrl+Z of Clear brought back the
    reflection as saved, not as drawn since (a file saved then rendered 20.7 against 27.3 dB); and by a third,
    saved again before Clear, as the first save had it."""
    import bpy
    from blender_support import facetized_room, image_pixels, select_only
    from curved_glass_reflections.scene import handlers
    from curved_glass_reflections.scene.update import update_all

    scene, glass = facetized_room(facets=8, resolution=32)
    scene.curved_glass.live = False
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "saved.blend"))
    scene, glass = bpy.context.scene, bpy.data.objects["Glass"]
    saved = image_pixels(glass.curved_glass.image).copy()
    bpy.data.objects["Chair"].location.x += 0.3
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    drawn = image_pixels(glass.curved_glass.image).copy()
    assert np.abs(drawn - saved).max() > 0.05  # the chair moved in the reflection
    bpy.ops.ed.undo_push(message="updated")
    if saved_again:  # the undo step holds the first save's pixels (a third newcomer run)
        bpy.ops.wm.save_mainfile()
        scene, glass = bpy.context.scene, bpy.data.objects["Glass"]
    select_only(glass)
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="cleared")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    scene, glass = bpy.context.scene, bpy.data.objects["Glass"]
    assert handlers.lost_reflections(scene) == [glass]
    if bpy.app.timers.is_registered(handlers.redraw_after_undo):
        bpy.app.timers.unregister(handlers.redraw_after_undo)
    handlers.redraw_after_undo()
    assert handlers.lost_reflections(scene) == []
    assert np.abs(image_pixels(glass.curved_glass.image) - drawn).max() <= 1e-6


def test_folder_properties_take_blend_relative_paths(addon):
    """Bake's, Render Animation's and the farm job's folders may start with '//' (Blender 4.5 and later warn
    about such a value, as the suite's Bake test showed, unless the property says it supports it)."""
    if "is_path_supports_blend_relative" not in bpy.types.Property.bl_rna.properties:
        pytest.skip("this Blender has no such option (4.2), and no warning")
    folders = [bpy.ops.curved_glass.bake.get_rna_type().properties["directory"],
               bpy.ops.curved_glass.render_animation.get_rna_type().properties["directory"],
               bpy.context.scene.curved_glass_farm.bl_rna.properties["directory"]]
    assert all(folder.is_path_supports_blend_relative for folder in folders)
