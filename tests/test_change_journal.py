"""The change journal (scene/changes.py): glass no update named is not read again, and every edit is seen.

Planning after each edit is compared with planning from scratch (every
cache of the session emptied): a read reused after a change Blender did not
report would show as a difference.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
bmesh = pytest.importorskip("bmesh")

from blender_support import fresh_file, mesh_object, select_only  # noqa: E402


def _wall(count=6, correction="NONE"):
    fresh_file()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -6.0, 1.6)
    cam.rotation_euler = (math.radians(90), 0, 0)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    wall = []
    for i in range(count):
        x, h = -1.5 + 0.5 * i, 0.24
        wall.append(mesh_object(f"Pane.{i:02d}", [(x - h, 0, 1.5 - h), (x + h, 0, 1.5 - h), (x + h, 0, 1.5 + h),
                                                 (x - h, 0, 1.5 + h)], [(0, 1, 2, 3)]))
    select_only(*wall)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=32) == {"FINISHED"}
    for pane in wall:
        pane.curved_glass.correction = correction
    return scene, wall


def _plan(obj):
    from curved_glass_reflections.scene import views

    return views.plan_views(obj, bpy.context.scene, bpy.context.evaluated_depsgraph_get())


def _state(planned):
    cameras = [None if v is None else (v.tile, v.camera.matrix_world.tobytes()) for v in planned.views]
    # Follow Curve and Exact read the corners' normals as well.
    normals = [None if mv.glass.loop_normals is None else mv.glass.loop_normals.tobytes() for mv in planned.members]
    return {name: uv.tobytes() for name, uv in planned.loop_uv.items()}, cameras, normals


def _from_scratch(obj):
    from curved_glass_reflections.scene.runtime import RUNTIME

    for cache in (RUNTIME.set_geometry, RUNTIME.meshes, RUNTIME.fits, RUNTIME.facet_indices, RUNTIME.reads):
        cache.clear()
    return _state(_plan(obj))


@pytest.fixture
def counted_reads(monkeypatch):
    """How many members planning read from Blender (mesh_io.read_inputs calls)."""
    from curved_glass_reflections.scene import mesh_io

    calls = []
    original = mesh_io.read_inputs

    def counting(obj, *args, **kwargs):
        calls.append(obj.name)
        return original(obj, *args, **kwargs)

    monkeypatch.setattr(mesh_io, "read_inputs", counting)
    return calls


@pytest.mark.parametrize("correction", ["NONE", "PIXEL"], ids=["flat panes", "exact"])
def test_unchanged_glass_is_not_read_again(addon, counted_reads, correction):
    scene, wall = _wall(correction=correction)
    _plan(wall[0])
    counted_reads.clear()
    scene.camera.location.x += 0.3  # the eye moved: no glass changed
    _plan(wall[0])
    assert counted_reads == [], "glass that did not change was read again"
    wall[2].location.z += 0.1
    _plan(wall[0])
    assert counted_reads == [wall[2].name], "only the moved panel is read"
    counted_reads.clear()
    scene.frame_set(5)
    _plan(wall[0])
    assert counted_reads == []


def _flip(obj):
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
    bm.to_mesh(obj.data)
    bm.free()


def _foreach_edit(obj):
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    co[2] += 0.05
    obj.data.vertices.foreach_set("co", co)
    obj.data.update()


def _hook(obj):
    empty = bpy.data.objects.get("Hook") or bpy.data.objects.new("Hook", None)
    if empty.name not in bpy.context.scene.collection.objects:
        bpy.context.scene.collection.objects.link(empty)
        modifier = obj.modifiers.new("Hook", "HOOK")
        modifier.object = empty
        modifier.vertex_indices_set([0])
        bpy.context.view_layer.update()
    empty.location.z += 0.2


def _parent(obj):
    holder = bpy.data.objects.get("Holder")
    if holder is None:
        holder = bpy.data.objects.new("Holder", None)
        bpy.context.scene.collection.objects.link(holder)
        obj.parent = holder
        bpy.context.view_layer.update()
    holder.location.x += 0.1


def _edited_while_hidden(obj, hide):
    """Edited and planned while hidden (what Blender reports of hidden data is not enough), then shown."""
    hide(obj, True)
    bpy.context.view_layer.update()
    before = _state(_plan(obj))
    obj.data.vertices[1].co.z += 0.05
    bpy.context.view_layer.update()
    hidden = _state(_plan(obj))
    assert hidden != before and hidden == _from_scratch(obj), "an edit of hidden glass was missed"
    obj.data.vertices[1].co.z += 0.05
    hide(obj, False)


def _keyframed(obj, scene):
    obj.location.z = 0.0
    obj.keyframe_insert("location", frame=1)
    obj.location.z = 0.5
    obj.keyframe_insert("location", frame=20)
    scene.frame_set(10)


def _swap_mesh(obj):
    mesh = obj.data.copy()
    mesh.vertices[3].co.x -= 0.05
    obj.data = mesh


def _shape_key(obj):
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis")
        key = obj.shape_key_add(name="Bulge")
        key.data[2].co.y -= 0.2
        bpy.context.view_layer.update()
    obj.data.shape_keys.key_blocks["Bulge"].value += 0.5


def _legacy_retile(wall):
    for obj in wall:
        obj.curved_glass.plan_id = ""
    _plan(wall[0])
    wall[0].curved_glass.facet_data[0].tile = (0, 0, 8, 8)


@pytest.mark.parametrize("correction", ["NONE", "PIXEL"], ids=["flat panes", "exact"])
def test_every_edit_is_seen(addon, correction):
    scene, wall = _wall(correction=correction)
    edits = {
        "moved": lambda: setattr(wall[1], "location", (0.1, -0.2, 0.0)),
        "rotated": lambda: setattr(wall[2], "rotation_euler", (0.0, 0.0, 0.3)),
        "a vertex moved": lambda: setattr(wall[3].data.vertices[0], "co", (-0.1, 0.0, 1.2)),
        "vertices written with foreach_set": lambda: _foreach_edit(wall[4]),
        "faces flipped": lambda: _flip(wall[5]),
        "a hook's target moved": lambda: _hook(wall[0]),
        "a hook's target moved again": lambda: _hook(wall[0]),
        "parented": lambda: _parent(wall[1]),
        "its parent moved": lambda: _parent(wall[1]),
        "keyframed, another frame": lambda: _keyframed(wall[2], scene),
        "edited while hidden": lambda: _edited_while_hidden(wall[3], lambda o, h: setattr(o, "hide_viewport", h)),
        "edited while hidden with H": lambda: _edited_while_hidden(wall[4], lambda o, h: o.hide_set(h)),
        "another mesh": lambda: _swap_mesh(wall[5]),
        "a shape key": lambda: _shape_key(wall[3]),
        "renamed": lambda: setattr(wall[1], "name", "Pane Renamed"),
        "facetized again": lambda: (select_only(*wall), bpy.ops.curved_glass.facetize(facets=1, resolution=48)),
        "facet data changed on glass without a plan id": lambda: _legacy_retile(wall),
    }
    previous = _state(_plan(wall[0]))
    for label, edit in edits.items():
        edit()
        bpy.context.view_layer.update()
        reused = _state(_plan(wall[0]))
        assert reused != previous, f"{label}: the planning did not change"
        assert reused == _from_scratch(wall[0]), f"{label}: reused planning differs from planning anew"
        previous = reused
    # A deleted panel leaves the set.
    bpy.data.objects.remove(wall[5])
    bpy.context.view_layer.update()
    assert _state(_plan(wall[0])) == _from_scratch(wall[0])


def _other_addons_handler(scene, depsgraph=None):
    """Another add-on moving glass in a frame_change_post handler: Blender reports that move to nobody."""
    obj = scene.objects.get("Pane.01")
    if obj is not None:
        obj.location.z = 0.02 * scene.frame_current


def test_another_handler_stops_the_journal(addon, counted_reads):
    from curved_glass_reflections.scene import changes

    scene, wall = _wall()
    assert changes.trusted(bpy.context.evaluated_depsgraph_get()) is not None
    bpy.app.handlers.frame_change_post.append(_other_addons_handler)
    try:
        assert changes.trusted(bpy.context.evaluated_depsgraph_get()) is None
        for frame in (2, 3, 4):
            scene.frame_set(frame)
            counted_reads.clear()
            state = _state(_plan(wall[0]))
            assert len(counted_reads) == len(wall), "glass is read every update while the journal is not trusted"
            assert state == _from_scratch(wall[0]), f"frame {frame}: the handler's move was missed"
    finally:
        bpy.app.handlers.frame_change_post.remove(_other_addons_handler)
    assert changes.trusted(bpy.context.evaluated_depsgraph_get()) is not None


def test_undo_reads_glass_anew(addon):
    scene, wall = _wall()
    bpy.ops.ed.undo_push(message="start")
    before = _state(_plan(wall[0]))
    wall[2].location.z += 0.3
    bpy.ops.ed.undo_push(message="move")
    bpy.context.view_layer.update()
    moved = _state(_plan(wall[0]))
    assert moved != before
    assert bpy.ops.ed.undo() == {"FINISHED"}
    bpy.context.view_layer.update()
    obj = bpy.data.objects["Pane.00"]  # undo replaces the objects: wall holds stale references
    assert _state(_plan(obj)) == _from_scratch(obj) == before


def test_glass_scan_follows_facetize_clear_undo_and_new_objects(addon):
    """glass_objects keeps its scan of the scene between calls: it must follow every way glass comes and goes."""
    from curved_glass_reflections.scene.glass_objects import glass_objects, is_glass

    def check(label):
        scene = bpy.context.scene
        found = [o.name for o in glass_objects(scene)]
        assert found == sorted(o.name for o in scene.objects if is_glass(o)), label
        return found

    scene, wall = _wall(4)
    assert check("facetized") == [o.name for o in wall]
    bpy.ops.ed.undo_push(message="start")
    select_only(wall[1])
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert wall[1].name not in check("cleared")
    bpy.ops.ed.undo_push(message="clear")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert "Pane.01" in check("undone")
    wall = [bpy.data.objects[f"Pane.{i:02d}"] for i in range(4)]  # undo replaced the objects
    name = wall[2].name
    bpy.data.objects.remove(wall[2])
    plain = mesh_object(name, [(0, 1, 0), (1, 1, 0), (1, 1, 1)], [(0, 1, 2)])
    assert name not in check("a new object of a deleted glass's name")
    wall[0].name = "Zeta"
    assert check("renamed")[-1] == "Zeta"
    select_only(plain)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=16) == {"FINISHED"}
    assert name in check("facetized the new one")
    select_only(wall[3])
    bpy.ops.object.convert(target="CURVE")
    assert wall[3].type == "CURVE" and wall[3].name not in check("converted to a curve")
