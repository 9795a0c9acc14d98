"""Scaling: coplanar sharing, culling, level of detail, dirty tracking, baking."""

import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
bmesh = pytest.importorskip("bmesh")

from blender_support import facetized_room, fresh_file, image_pixels, mesh_object, select_only  # noqa: E402


def camera_scene():
    fresh_file()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -6.0, 1.6)
    cam.rotation_euler = (math.radians(90), 0, 0)
    scene.camera = cam
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.3, 0.4, 0.5)
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    return scene


def panel(name, x, y=0.0, z=1.5, size=0.5, facing=-1.0):
    """A square flat panel in the plane y = const, facing -Y (the camera) by default."""
    h = size / 2
    pts = [(x - h, y, z - h), (x + h, y, z - h), (x + h, y, z + h), (x - h, y, z + h)]
    face = (0, 1, 2, 3) if facing < 0 else (3, 2, 1, 0)
    return mesh_object(name, pts, [face])


def facetize(objects, **props):
    select_only(*objects)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=32, **props) == {"FINISHED"}


def stats(obj):
    from curved_glass_reflections.scene.runtime import RUNTIME

    return RUNTIME.stats[obj.name]


def test_coplanar_panels_across_objects_share_one_camera(addon):
    scene = camera_scene()
    wall = [panel(f"Flat.{i:02d}", x=-2 + 0.5 * i) for i in range(9)]
    odd = panel("Tilted", x=3.0, y=0.5)
    odd.rotation_euler = (0, 0, math.radians(20))
    bpy.context.view_layer.update()
    facetize(wall + [odd])
    images = {o.curved_glass.image.name for o in wall + [odd]}
    assert len(images) == 1, "one atlas for the set"
    groups = {item.group for o in wall for item in o.curved_glass.facet_data}
    assert groups == {wall[0].curved_glass.facet_data[0].group}, "the flat wall is one group"
    assert odd.curved_glass.facet_data[0].group not in groups
    cams = [o for o in bpy.data.objects if o.type == "CAMERA" and o != scene.camera]
    assert len(cams) == 2
    assert stats(wall[0]).rendered == 2
    # UVs of the wall's panels index disjoint parts of the one shared tile.
    spans = []
    for o in wall:
        uv = np.empty(len(o.data.loops) * 2, dtype=np.float32)
        o.data.uv_layers["ReflectionUV"].data.foreach_get("uv", uv)
        spans.append((uv[0::2].min(), uv[0::2].max()))
    spans.sort()
    assert all(a[1] <= b[0] + 1e-4 for a, b in zip(spans, spans[1:]))
    # Clearing one member leaves the others working.
    select_only(wall[0])
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert wall[1].curved_glass.image is not None


def test_glass_read_once_while_unchanged_and_again_after_edits(addon):
    """The geometry of unchanged glass is reused between updates; an edit or a move is read anew."""
    from curved_glass_reflections.scene import views as scene_views
    from curved_glass_reflections.scene import mesh_io

    scene = camera_scene()
    wall = [panel(f"Flat.{i:02d}", x=-2 + 0.5 * i) for i in range(4)]
    facetize(wall)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    first = mesh_io.GlassMesh(wall[1], depsgraph)
    assert mesh_io.GlassMesh(wall[1], depsgraph).surface is first.surface
    before = scene_views.plan_views(wall[0], scene, depsgraph).group_facets[0]
    # A vertex moved in place (same topology): the wall's shared rectangle grows to hold it.
    wall[1].data.vertices[2].co.z += 0.4
    wall[1].data.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    edited = mesh_io.GlassMesh(wall[1], depsgraph)
    assert edited.surface is not first.surface
    assert edited.loop_positions[:, 2].max() == pytest.approx(first.loop_positions[:, 2].max() + 0.4)
    after = scene_views.plan_views(wall[0], scene, depsgraph).group_facets[0]
    assert after.half_size[1] > before.half_size[1] + 0.1
    # The object moved: read again, in world space.
    wall[1].location.x += 1.0
    bpy.context.view_layer.update()
    moved = mesh_io.GlassMesh(wall[1], bpy.context.evaluated_depsgraph_get())
    assert moved.loop_positions[:, 0] == pytest.approx(edited.loop_positions[:, 0] + 1.0)


def _planned_state(planned):
    """What a set's planning hands on, as comparable values: UVs, cameras, tiles."""
    cameras = [None if v is None else (v.tile, v.camera.matrix_world.tobytes(),
                                       (v.camera.left, v.camera.right, v.camera.bottom, v.camera.top))
               for v in planned.views]
    return {name: uv.tobytes() for name, uv in planned.loop_uv.items()}, cameras, list(planned.tiles)


def test_set_planning_is_reused_only_while_nothing_changed(addon):
    """A set's planning is reused while its glass is unchanged, and after each edit equals planning from scratch."""
    from curved_glass_reflections.scene import views as scene_views
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene = camera_scene()
    wall = [panel(f"Flat.{i:02d}", x=-2 + 0.5 * i) for i in range(4)]
    facetize(wall)

    def plan():
        return scene_views.plan_views(wall[0], scene, bpy.context.evaluated_depsgraph_get())

    def from_scratch():
        for cache in (RUNTIME.set_geometry, RUNTIME.meshes, RUNTIME.fits, RUNTIME.facet_indices, RUNTIME.reads):
            cache.clear()
        return plan()

    depsgraph = bpy.context.evaluated_depsgraph_get()
    geometry = scene_views.set_geometry(wall, depsgraph, False, RUNTIME)
    assert scene_views.set_geometry(wall, depsgraph, False, RUNTIME) is geometry, "unchanged glass is not planned again"

    def flip_first_face():
        mesh = wall[2].data
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
        bm.to_mesh(mesh)
        bm.free()
        mesh.update()

    def legacy_then_retile():
        # Glass from before plan_id: its facet data is read, so a changed tile is seen.
        for obj in wall:
            obj.curved_glass.plan_id = ""
        plan()
        wall[0].curved_glass.facet_data[0].tile = (0, 0, 8, 8)

    def displace():
        modifier = wall[0].modifiers.new("Bulge", "DISPLACE")
        modifier.strength = 0.3

    edits = {
        "a panel moved": lambda: setattr(wall[1], "location", (-1.0, -0.2, 0.0)),
        # -1.0 and -2.0 have the same float hash: a key of hashes would miss this move.
        "a panel moved from x = -1 to -2": lambda: setattr(wall[1], "location", (-2.0, -0.2, 0.0)),
        "a vertex moved in place": lambda: setattr(wall[3].data.vertices[0], "co", (-0.6, 0.0, 1.1)),
        "a face flipped (same vertices)": flip_first_face,
        "facetized again at another resolution": lambda: (select_only(*wall), bpy.ops.curved_glass.facetize(
            facets=1, resolution=48)),
        "facet data changed on glass without a plan id": legacy_then_retile,
        "a modifier moves the vertices": displace,
        "the eye moved": lambda: setattr(scene.camera, "location", (1.0, -5.0, 2.0)),
    }
    previous = _planned_state(plan())
    for label, edit in edits.items():
        edit()
        bpy.context.view_layer.update()
        reused = _planned_state(plan())
        assert reused != previous, f"{label}: the planning did not change"
        assert reused == _planned_state(from_scratch()), f"{label}: reused planning differs from planning anew"
        previous = reused


def test_glass_scaled_flat_loses_its_camera_and_leaves_the_other_tiles_alone(addon):
    """A member whose facet turns NaN (scaled to zero) draws nothing; the set's other tiles stay as they were."""
    from curved_glass_reflections.scene import views as scene_views

    scene = camera_scene()
    flat = panel("Flat", x=-0.6)
    tilted = panel("Tilted", x=0.6)
    tilted.rotation_euler = (0, 0, math.radians(25))
    facetize([flat, tilted])
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    tile = tilted.curved_glass.facet_data[0].tile
    before = image_pixels(tilted.curved_glass.image)[tile[1]:tile[1] + tile[3], tile[0]:tile[0] + tile[2]].copy()
    flat.scale = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    planned = scene_views.plan_views(tilted, scene, bpy.context.evaluated_depsgraph_get())
    assert planned.views[flat.curved_glass.facet_data[0].group] is None
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    after = image_pixels(tilted.curved_glass.image)[tile[1]:tile[1] + tile[3], tile[0]:tile[0] + tile[2]]
    assert np.isfinite(after).all() and np.array_equal(after, before)


def test_near_tolerance_panels_group_deterministically(addon):
    from curved_glass_reflections.core import planning
    from curved_glass_reflections.core.facets import Facet

    def facet(offset):
        return Facet(np.array((0.0, offset, 0.0)), np.array((0.0, -1.0, 0.0)), np.array((1.0, 0, 0)),
                     np.array((0, 0, 1.0)), np.array((0.5, 0.5)), np.array([0]))

    tolerance = 0.005
    row = [facet(0.0), facet(tolerance * (1 - 1e-9)), facet(tolerance * (1 + 1e-9)), facet(2 * tolerance * 0.99)]
    first = planning.coplanar_groups(row, 0.5, tolerance)
    assert list(first) == [0, 0, 1, 1]
    for _ in range(5):
        assert list(planning.coplanar_groups(row, 0.5, tolerance)) == list(first)


def test_unseen_facets_are_culled_and_keep_their_tile(addon):
    scene = camera_scene()
    front = panel("Front", x=0.0)
    behind = panel("Behind Camera", x=0.0, y=-8.0, facing=1.0)  # behind the eye
    away = panel("Facing Away", x=1.2, y=0.2, facing=1.0)
    facetize([front, behind, away])
    s = stats(front)
    # Glass is two-sided: the panel wound away from the eye reflects too; only the one behind the eye is culled.
    assert s.rendered == 2
    assert "off-screen" in s.status and "back-facing" not in s.status
    scene.curved_glass.use_culling = False
    bpy.ops.curved_glass.update()
    assert stats(front).rendered == 1  # the one behind the eye, culled before; the others had not changed


def test_far_facets_get_fewer_texels(addon):
    from curved_glass_reflections.scene import views as scene_views

    scene = camera_scene()
    near = panel("Near", x=0.0, y=-4.0, size=1.0)
    far = panel("Far", x=3.0, y=60.0, size=1.0)
    select_only(near, far)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=256) == {"FINISHED"}
    views = scene_views.plan_views(near, scene, bpy.context.evaluated_depsgraph_get())
    sizes = {}
    for member in views.members:
        group = int(member.groups[0])
        sizes[member.obj_name] = views.views[group].tile.width
    assert sizes["Far"] < sizes["Near"] <= 256 + 4
    assert sizes["Far"] <= 64


@pytest.mark.parametrize("correction, anti_aliasing", [("NONE", "1"), ("VERTEX", "1"), ("PIXEL", "1"), ("NONE", "2"),
                                                        ("PIXEL", "2")])
def test_dirty_tracking_equals_full_updates_over_the_falling_apple(addon, monkeypatch, correction, anti_aliasing):
    """Redrawn only where the apple was and is (scene/pane_changes.py), the image is the full update's, texel
    for texel; anti_aliasing 2: the panes supersampled (Flat Panes) or drawn at twice the scale (Exact)."""
    from curved_glass_reflections import sample_scenes
    from curved_glass_reflections.scene import pane_changes
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=48)
    scene = bpy.context.scene
    glass = built["glass"]
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=16, resolution=48) == {"FINISHED"}
    glass.curved_glass.correction = correction
    glass.curved_glass.viewport_anti_aliasing = anti_aliasing
    in_part = []  # (texels drawn, texels of their tiles) of each pane drawn in part

    def spied(planned, panes, keys, known, tracking):
        draw, regions = redraws(planned, panes, keys, known, tracking)
        in_part.extend((w * h, panes.views[g].tile.width * panes.views[g].tile.height)
                       for g, (_x, _y, w, h) in regions.items())
        return draw, regions

    redraws = pane_changes.redraws
    monkeypatch.setattr(pane_changes, "redraws", spied)
    runs = {}
    for dirty in (True, False):
        scene.curved_glass.use_dirty = dirty
        RUNTIME.previous.clear()
        RUNTIME.rays.clear()
        frames, rendered, uvs = [], [], []
        for frame in range(1, 19):
            scene.frame_set(frame)
            scene_update.update_all(scene, bpy.context.evaluated_depsgraph_get())
            frames.append(image_pixels(glass.curved_glass.image).copy())
            rendered.append(RUNTIME.stats[glass.name].rendered)
            assert RUNTIME.stats[glass.name].drawn_in_part <= rendered[-1]
            layer = glass.data.uv_layers["ReflectionUV"].data
            uv = np.empty(len(layer) * 2, dtype=np.float32)
            layer.foreach_get("uv", uv)
            uvs.append(uv)
        runs[dirty] = (frames, rendered, uvs)
    for a, b in zip(runs[True][0], runs[False][0]):
        assert np.array_equal(a, b)
    for a, b in zip(runs[True][2], runs[False][2]):
        assert np.array_equal(a, b)
    with_tracking = runs[True][1][1:]
    print(f"\n{correction}: facets re-rendered per frame with dirty tracking: {with_tracking} of 16 "
          f"(mean {np.mean(with_tracking):.1f}); without: {runs[False][1][1:]}")
    assert max(with_tracking) < 16 and min(runs[False][1]) == 16
    assert sum(with_tracking) > 0, "the apple's facets are redrawn"
    # Drawn where the apple was and is: a small part of each tile it crosses.
    drawn, tiles = np.array(in_part).sum(axis=0)
    print(f"drawn in part: {len(in_part)} panes, {drawn} of their {tiles} texels ({100.0 * drawn / tiles:.1f} %)")
    assert len(in_part) >= sum(with_tracking) // 2 and drawn < 0.3 * tiles


def baked_room(addon, name="Glass"):
    return facetized_room(name)


def load_pixels(path):
    image = bpy.data.images.load(path)
    try:
        return image_pixels(image).copy()
    finally:
        bpy.data.images.remove(image)


def test_bake_in_chunks_equals_one_go_and_switches_the_material(addon, tmp_path):
    from curved_glass_reflections.scene import bake, material

    scene, glass = baked_room(addon, name="Glas/..\\ß 🚀")
    whole, chunks = tmp_path / "whole", tmp_path / "chunks"
    whole.mkdir(), chunks.mkdir()
    bake.bake_sequence(scene, range(1, 5), str(whole))
    scene.curved_glass.live = True
    bake.bake_sequence(scene, range(1, 3), str(chunks))
    bake.bake_sequence(scene, range(3, 5), str(chunks))
    names = sorted(os.listdir(whole))
    assert names == sorted(os.listdir(chunks)) and len(names) == 4
    assert all(n.endswith(".exr") and "/" not in n and "\\" not in n and not n.startswith(".") for n in names)
    for name in names:
        assert np.array_equal(load_pixels(str(whole / name)), load_pixels(str(chunks / name)))
    assert not np.array_equal(load_pixels(str(whole / names[0])), load_pixels(str(whole / names[-1])))
    node = glass.curved_glass.material.node_tree.nodes[material.IMAGE_NODE]
    assert node.image.source == "SEQUENCE" and node.image_user.use_auto_refresh
    assert scene.curved_glass.live is False


def test_bake_refuses_bad_input_and_never_leaves_partial_frames(addon, tmp_path, monkeypatch):
    from curved_glass_reflections.scene import bake, material

    scene, glass = baked_room(addon)
    with pytest.raises(bake.BakeError, match="empty"):
        bake.bake_sequence(scene, range(5, 2), str(tmp_path))
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(bake.BakeError, match="cannot make the output folder"):
        bake.bake_sequence(scene, range(1, 3), str(blocker / "missing"))
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if not os.access(locked, os.W_OK):  # root may write anyway
            with pytest.raises(bake.BakeError, match="not writable"):
                bake.bake_sequence(scene, range(1, 3), str(locked))
    finally:
        os.chmod(locked, 0o700)
    # The disk fills up while the third frame is being written.
    real_replace = os.replace
    calls = {"n": 0}

    def replace_filling_up(src, dst):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(bake.os, "replace", replace_filling_up)
    out = tmp_path / "full"
    out.mkdir()
    with pytest.raises(bake.BakeError, match="No space left"):
        bake.bake_sequence(scene, range(1, 6), str(out))
    assert sorted(os.listdir(out)) == ["Glass_Reflection_0001.exr", "Glass_Reflection_0002.exr"]
    node = glass.curved_glass.material.node_tree.nodes[material.IMAGE_NODE]
    assert node.image == glass.curved_glass.image, "a failed bake leaves the material on the live atlas"


def test_objects_outside_a_view_are_skipped_without_changing_a_texel(addon):
    from curved_glass_reflections import sample_scenes
    from curved_glass_reflections.render import atlas_renderer, scene_batches, shaders
    from curved_glass_reflections.scene import views as scene_views
    from curved_glass_reflections.scene.runtime import RUNTIME

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=False, glass_segments=48)
    scene = bpy.context.scene
    glass = built["glass"]
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=16, resolution=48) == {"FINISHED"}
    depsgraph = bpy.context.evaluated_depsgraph_get()
    planned = scene_views.plan_views(glass, scene, depsgraph, culling=False, lod=False)
    cache, pool = RUNTIME.caches()
    items = scene_batches.collect_draw_items(depsgraph, cache, shaders.surface_shader(), {glass.name}, {})
    lighting = scene_batches.scene_lighting(scene, depsgraph)
    background = scene_batches.world_color(scene)
    views = [v for v in planned.views if v is not None]
    culled, culled_timings = atlas_renderer.render_atlas(planned.width, planned.height, views, items, lighting,
                                                         background, pool)
    every, every_timings = atlas_renderer.render_atlas(planned.width, planned.height, views, items, lighting,
                                                       background, pool, cull_objects=False)
    print(f"\nobjects drawn over {len(views)} views: {culled_timings.draw_calls} culled, "
          f"{every_timings.draw_calls} without culling")
    assert every_timings.draw_calls == len(items) * len(views)
    assert culled_timings.draw_calls < 0.8 * every_timings.draw_calls
    assert np.array_equal(culled, every)


def test_bake_turns_the_curvature_correction_off_and_says_so(addon, tmp_path):
    from curved_glass_reflections.scene import bake

    scene, glass = baked_room(addon)
    glass.curved_glass.correction = "VERTEX"
    (tmp_path / "cancelled").mkdir()
    (tmp_path / "done").mkdir()
    # Cancelled part way: the glass keeps its setting.
    steps = bake.iter_bake(scene, range(1, 4), str(tmp_path / "cancelled"))
    next(steps)
    steps.close()
    assert glass.curved_glass.correction == "VERTEX"
    assert bake.corrected_glass(scene) == [glass.name]
    assert bpy.ops.curved_glass.bake(directory=str(tmp_path / "done"), frame_start=1, frame_end=2) == {"FINISHED"}
    assert glass.curved_glass.correction == "NONE"
    assert bake.corrected_glass(scene) == []


def test_bake_makes_its_output_folder(addon, tmp_path):
    """Found by a newcomer run: Bake refused a folder that did not exist yet, where the CLI's bake, farm jobs
    and Render Animation with Reflections make theirs."""
    from curved_glass_reflections.scene import bake

    scene, _glass = baked_room(addon)
    made = tmp_path / "new" / "deep"
    assert len(bake.bake_sequence(scene, range(1, 2), str(made))) == 1 and len(os.listdir(made)) == 1
    # An unsaved file's // folder: refused, not made at the filesystem's root (a tester's reading of the change).
    assert not bpy.data.filepath
    with pytest.raises(RuntimeError, match="relative to the .blend, which is not saved yet"):
        bpy.ops.curved_glass.bake(directory="//cgr_never_made/", frame_start=1, frame_end=1)
    assert not os.path.exists("/cgr_never_made")
    with pytest.raises(RuntimeError, match="choose a folder for the image sequences"):
        bpy.ops.curved_glass.bake(directory="", frame_start=1, frame_end=1)
