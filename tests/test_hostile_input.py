"""Hostile input: broken meshes, odd transforms, instancing, libraries, names, scenes, cameras.

Every case asserts its outcome, a clear refusal or a correct result, and the
run prints one "case: outcome" line per case. The cases run in a child
process (this file, run as a script) so that a crash fails one case instead
of ending the test run; after a crash the child is restarted with the cases
that follow. The million-face mesh runs alone, with a time limit.

Cases marked with a known bug (see fuzz_actions.KNOWN_BUGS) are strict
xfails: they pass while the bug is there and fail once it is fixed, so its
entry can go.

    .venv/bpy-4.5/bin/python tests/test_hostile_input.py --case "NaN coordinates"   # one case by hand
"""

import json
import math
import os
import pathlib
import re
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent

CASES = {}  # name -> (function, known bug id or None)
BIG_FACES = int(os.environ.get("CGR_HOSTILE_BIG_FACES", str(1000 * 1000)))
BIG_LIMIT_S = int(os.environ.get("CGR_HOSTILE_BIG_LIMIT", "150"))


def case(name, known=None):
    def register(function):
        CASES[name] = (function, known)
        return function

    return register


class CaseFailed(AssertionError):
    pass


def check(condition, message):
    if not condition:
        raise CaseFailed(message)


# ---------------------------------------------------------------------------
# what the cases share (child process only: bpy and the add-on are loaded)
# ---------------------------------------------------------------------------

class Env:
    def __init__(self, bpy, tmp):
        import fuzz_actions

        self.bpy = bpy
        self.fa = fuzz_actions
        self.tmp = pathlib.Path(tmp)

    def fresh(self, camera=True):
        """An empty file with a perspective camera at (0.3, -1, 1.6) looking +Y, a box behind it and a lamp over it."""
        bpy = self.bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = 32, 24
        if camera:
            cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
            scene.collection.objects.link(cam)
            cam.location = (0.3, -1.0, 1.6)
            cam.rotation_euler = (math.radians(90), 0, 0)
            scene.camera = cam
        box = self.mesh("Box", [(x, y, z) for z in (0, 1) for y in (-3, -2) for x in (-1, 1)],
                        [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        box.location = (0, 0, 1)
        paint = bpy.data.materials.new("Box Paint")
        paint.diffuse_color = (0.9, 0.3, 0.1, 1.0)
        box.data.materials.append(paint)
        scene.world = bpy.data.worlds.new("World")
        scene.world.color = (0.2, 0.3, 0.5)
        lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
        lamp.data.energy = 500
        # In front of the box's face the glass sees, so that face is lit (a face lit from behind is dark).
        lamp.location = (0, -1.5, 2.5)
        scene.collection.objects.link(lamp)
        return scene

    def mesh(self, name, positions, faces, edges=(), collection=None):
        bpy = self.bpy
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([tuple(map(float, p)) for p in positions], list(edges), [tuple(map(int, f)) for f in faces])
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
        (collection or bpy.context.scene.collection).objects.link(obj)
        return obj

    def panel(self, name="Glass", radius=1.0, segments=8, location=(0, 2, 1.5), flat=False, collection=None):
        from surfaces import cylinder_panel, flat_panel

        if flat:
            positions, quads = flat_panel(nx=3, ny=2)
        else:
            positions, quads = cylinder_panel(radius, segments=segments)
        obj = self.mesh(name, positions, quads, collection=collection)
        obj.location = location
        obj.data.uv_layers.new(name="UVMap")
        obj.data.materials.append(self.bpy.data.materials.new(f"{name} Original"))
        return obj

    def runtime(self):
        return sys.modules[self.fa.PACKAGE + ".scene.runtime"].RUNTIME

    def select(self, *objects):
        view_layer = self.bpy.context.view_layer
        for obj in view_layer.objects:
            obj.select_set(False)
        for obj in objects:
            obj.select_set(True)
        view_layer.objects.active = objects[0] if objects else None

    def op(self, name, *args, **props):
        outcome = self.fa.run_operator(self.bpy, name, *args, **props)
        check(outcome.problem is None, outcome.problem)
        return outcome

    def datablocks(self):
        bpy = self.bpy
        return {kind: sorted(i.name for i in getattr(bpy.data, kind))
                for kind in ("objects", "meshes", "materials", "images", "cameras", "collections")}

    def fingerprint(self, obj):
        return self.fa.object_fingerprint(obj)

    def is_glass(self, obj):
        return obj.is_property_set("curved_glass") and len(obj.curved_glass.facet_data) > 0

    def refused(self, obj, pattern, **props):
        """Facetize must refuse with a message matching pattern, and change nothing."""
        before, counts = (self.fingerprint(obj) if obj is not None and obj.type == "MESH" else None), self.datablocks()
        outcome = self.op("facetize", **props)
        check(outcome.status == "CANCELLED", f"expected a refusal, got {outcome.status}: {outcome.message}")
        check(re.search(pattern, outcome.message, re.I), f"refusal {outcome.message!r} does not match {pattern!r}")
        check(self.datablocks() == counts, "a refused facetize created or removed datablocks")
        if before is not None:
            check(self.fingerprint(obj) == before, "a refused facetize changed the object")
        return f"refused: {outcome.message}"

    def give_material(self, obj):
        """A material slot, as glass nearly always has (the slotless case is a known bug, tested on its own)."""
        if obj.type == "MESH" and not obj.material_slots:
            obj.data.materials.append(self.bpy.data.materials.new(f"{obj.name} Paint"))

    def facetized_ok(self, obj, keep_slots=False, **props):
        """Facetize must finish with finite, in-range data; clear must then restore the object exactly."""
        bpy = self.bpy
        if not keep_slots:
            self.give_material(obj)
        props = {"facets": 4, "resolution": 16, **props}
        before, counts = self.fingerprint(obj), self.datablocks()
        self.select(obj)
        outcome = self.op("facetize", **props)
        check(outcome.status == "FINISHED", f"facetize was refused: {outcome.message}")
        check(self.is_glass(obj), "facetize finished but the object is not glass")
        self.validate(obj)
        panes = len(obj.curved_glass.facet_data)
        self.select(obj)
        check(self.op("clear").status == "FINISHED", "clear was refused")
        check(self.fingerprint(obj) == before,
              f"clear did not restore: {self.fa.diff_fingerprints(before, self.fingerprint(obj))}")
        check(self.datablocks() == counts, "clear left add-on datablocks behind")
        return f"facetized ({outcome.message.split('Info: ')[-1] or f'{panes} panes'}), cleared exactly"

    def validate(self, obj):
        """UVs finite and within the atlas; atlas pixels finite; facet planes fit the world-space glass."""
        import numpy as np

        mesh = obj.data
        uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        mesh.uv_layers["ReflectionUV"].data.foreach_get("uv", uv)
        check(np.isfinite(uv).all(), "non-finite reflection UVs")
        check(uv.min() >= -1e-4 and uv.max() <= 1 + 1e-4, f"reflection UVs outside the atlas: {uv.min()}..{uv.max()}")
        image = obj.curved_glass.image
        check(image is not None, "no atlas image")
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        check(np.isfinite(pixels).all(), "non-finite atlas pixels")
        return pixels

    def plane_residual(self, obj, skip_unassigned=False):
        """Largest distance of a world-space vertex from its facet's stored plane, over the glass's size.

        skip_unassigned: faces in no facet (index -1, zero-area faces) are left out.
        """
        import numpy as np

        mesh = obj.data
        m = np.array(obj.matrix_world)
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        index = np.empty(len(mesh.polygons), dtype=np.int32)
        mesh.attributes["facet_index"].data.foreach_get("value", index)
        size = float(np.ptp(co, axis=0).max())
        worst = 0.0
        for face, facet in zip(mesh.polygons, index):
            if skip_unassigned and facet < 0:
                continue
            item = obj.curved_glass.facet_data[int(facet)]
            centre, normal = np.array(item.centre), np.array(item.normal)
            for v in face.vertices:
                worst = max(worst, abs(float((co[v] - centre) @ normal)))
        return worst / size

    def atlas(self, obj):
        import numpy as np

        image = obj.curved_glass.image
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        return pixels


# ---------------------------------------------------------------------------
# the cases
# ---------------------------------------------------------------------------

@case("NaN coordinates")
def _(env):
    env.fresh()
    obj = env.mesh("NaN", [(0, 2, 1), (1, 2, 1), (1, 2, 2), (0, 2, float("nan"))], [(0, 1, 2, 3)])
    env.select(obj)
    return env.refused(obj, "invalid")


@case("infinite coordinates")
def _(env):
    env.fresh()
    obj = env.mesh("Inf", [(0, 2, 1), (1, 2, 1), (1, 2, 2), (0, 2, float("inf"))], [(0, 1, 2, 3)])
    env.select(obj)
    return env.refused(obj, "invalid")


def _either(env, obj, **props):
    """A clear refusal, or a correct result."""
    env.give_material(obj)
    env.select(obj)
    before, counts = env.fingerprint(obj), env.datablocks()
    outcome = env.op("facetize", **{"facets": 4, "resolution": 16, **props})
    if outcome.status == "CANCELLED":
        check(env.datablocks() == counts and env.fingerprint(obj) == before, "a refusal changed the file")
        return f"refused: {outcome.message}"
    env.validate(obj)
    update = env.op("update")
    env.select(obj)
    check(env.op("clear").status == "FINISHED", "clear refused")
    check(env.fingerprint(obj) == before,
          f"clear did not restore: {env.fa.diff_fingerprints(before, env.fingerprint(obj))}")
    check(env.datablocks() == counts, f"clear left datablocks: {env.datablocks()} vs {counts}")
    return f"facetized ({len(outcome.message) and outcome.message.split('Info: ')[-1]}); update {update.status}" \
           f"{': ' + update.message if update.status == 'CANCELLED' else ''}; cleared exactly"


@case("huge coordinates (1e30)")
def _(env):
    env.fresh()
    obj = env.panel("Huge")
    obj.data.transform(__import__("mathutils").Matrix.Scale(1e30, 4))
    return _either(env, obj)


@case("huge location (1e30 away)")
def _(env):
    env.fresh()
    obj = env.panel("Far")
    obj.location = (1e30, 2, 1.5)
    return _either(env, obj)


@case("huge object scale (1e30)")
def _(env):
    env.fresh()
    obj = env.panel("Scaled")
    obj.scale = (1e30, 1e30, 1e30)
    return _either(env, obj)


@case("tiny glass (1e-7 m)")
def _(env):
    env.fresh()
    obj = env.panel("Tiny")
    obj.scale = (1e-7, 1e-7, 1e-7)
    return _either(env, obj)


@case("zero scale")
def _(env):
    env.fresh()
    obj = env.panel("Flat Zero")
    obj.scale = (1.0, 0.0, 1.0)
    return _either(env, obj)


@case("degenerate faces only")
def _(env):
    env.fresh()
    obj = env.mesh("Slivers", [(0, 2, 1), (1, 2, 1), (2, 2, 1), (0, 2, 1)], [(0, 1, 2), (0, 3, 1)])
    env.select(obj)
    return env.refused(obj, "no faces with area")


@case("degenerate faces among good ones")
def _(env):
    from surfaces import cylinder_panel

    env.fresh()
    positions, quads = cylinder_panel(1.0, segments=6)
    positions = [tuple(p) for p in positions]
    n = len(positions)
    positions += [positions[0], positions[0], positions[1]]  # a zero-area triangle
    obj = env.mesh("Mixed", positions, [tuple(q) for q in quads] + [(n, n + 1, n + 2)])
    obj.location = (0, 2, 1.5)
    return env.facetized_ok(obj)


@case("degenerate faces among good ones: the updates after facetize")
def _(env):
    import numpy as np
    from surfaces import cylinder_panel

    bpy = env.bpy
    env.fresh()
    positions, quads = cylinder_panel(1.0, segments=6)
    positions = [tuple(p) for p in positions]
    n = len(positions)
    # Zero-area faces first, in the middle and last: a triangle on one point and a quad on a line.
    positions += [positions[0], positions[0], positions[1], positions[2], positions[3], positions[3], positions[2]]
    sliver, line = (n, n + 1, n + 2), (n + 3, n + 4, n + 5, n + 6)
    faces = [sliver] + [tuple(q) for q in quads[:3]] + [line] + [tuple(q) for q in quads[3:]] + [sliver]
    obj = env.mesh("Mixed", positions, faces)
    obj.location = (0, 2, 1.5)
    env.give_material(obj)
    env.select(obj)
    facetize = env.op("facetize", facets=6, resolution=16)  # one flat quad per pane
    check(facetize.status == "FINISHED", f"facetize was refused: {facetize.message}")
    check("failed" not in facetize.message and "edited" not in facetize.message,
          f"the first update failed: {facetize.message}")
    runtime = sys.modules[env.fa.PACKAGE + ".scene.runtime"].RUNTIME
    stats = runtime.stats[obj.name]
    check(stats.error == "" and stats.rendered == len(obj.curved_glass.facet_data),
          f"{stats.rendered} of {len(obj.curved_glass.facet_data)} panes drawn, error {stats.error!r}")
    update = env.op("update")
    check(update.status == "FINISHED" and "edited" not in update.message, f"update: {update.message}")
    index = np.empty(len(obj.data.polygons), dtype=np.int32)
    obj.data.attributes["facet_index"].data.foreach_get("value", index)
    good = np.ones(len(index), dtype=bool)
    good[[0, 4, len(index) - 1]] = False
    check((index[~good] == -1).all() and (index[good] >= 0).all(),
          f"facet_index {index.tolist()}: the zero-area faces should be in no pane, the others in one")
    check(sorted(set(index[good].tolist())) == list(range(len(obj.curved_glass.facet_data))),
          f"facet_index {index.tolist()} for {len(obj.curved_glass.facet_data)} panes")
    pixels = env.validate(obj)
    check(float(np.abs(pixels).max()) > 0.0, "the atlas is empty")
    residual = env.plane_residual(obj, skip_unassigned=True)
    check(residual < 1e-4, f"panes off the glass by {residual:.2g} of its size")
    # Moving the glass refits the panes from the good faces only.
    obj.location = (0.2, 2.1, 1.5)
    bpy.context.view_layer.update()
    update = env.op("update")
    check(update.status == "FINISHED" and "edited" not in update.message, f"update after a move: {update.message}")
    check(runtime.stats[obj.name].rendered == len(obj.curved_glass.facet_data), "not every pane was redrawn")
    env.validate(obj)
    return (f"{len(obj.curved_glass.facet_data)} panes, the 3 zero-area faces in none; facetize, update and "
            "a moved update all draw every pane")


@case("non-manifold fan, loose vertices and edges")
def _(env):
    env.fresh()
    positions = [(0, 0, 0), (0, 0, 1), (1, 0, 0), (-1, 0, 0), (0, 0.8, 0.5), (3, 0, 0), (4, 0, 0), (5, 0, 0)]
    faces = [(0, 1, 2), (1, 0, 3), (0, 1, 4)]  # three faces on one edge
    obj = env.mesh("Fan", positions, faces, edges=[(5, 6)])
    obj.location = (0, 2, 1.5)
    return _either(env, obj, facets=2)


@case("loose geometry only")
def _(env):
    env.fresh()
    obj = env.mesh("Wire", [(0, 2, 1), (1, 2, 1), (1, 2, 2)], [], edges=[(0, 1), (1, 2)])
    env.select(obj)
    return env.refused(obj, "no faces")


@case("one face")
def _(env):
    env.fresh()
    obj = env.mesh("Pane", [(-0.5, 2, 1), (0.5, 2, 1), (0.5, 2, 2), (-0.5, 2, 2)], [(0, 1, 2, 3)])
    result = env.facetized_ok(obj, facets=0)
    check("1 panes" in result, result)
    return result


@case("more panes asked than faces")
def _(env):
    env.fresh()
    obj = env.mesh("Two", [(-0.5, 2, 1), (0.5, 2, 1), (0.5, 2, 2), (-0.5, 2, 2), (1, 2.3, 1.5)],
                   [(0, 1, 2, 3), (1, 4, 2)])
    return _either(env, obj, facets=16)


@case("257 panes (over the limit) and 256")
def _(env):
    env.fresh()
    obj = env.panel("Many", segments=300)
    env.select(obj)
    refused = env.refused(obj, "256", facets=257)
    outcome = env.op("facetize", facets=256, resolution=8)
    check(outcome.status in ("FINISHED", "CANCELLED"), outcome.problem)
    if outcome.status == "FINISHED":
        check(len(obj.curved_glass.facet_data) == 256, "256 panes asked")
        env.validate(obj)
        env.select(obj)
        env.op("clear")
        return f"257 {refused}; 256 facetized"
    return f"257 {refused}; 256 refused: {outcome.message}"


@case("negative scale (-1, 1, 1)")
def _(env):
    env.fresh()
    obj = env.panel("Mirrored")
    obj.scale = (-1.0, 1.0, 1.0)
    return env.facetized_ok(obj)


@case("negative scale (-1, -1, -1)")
def _(env):
    env.fresh()
    obj = env.panel("Inverted")
    obj.scale = (-1.0, -1.0, -1.0)
    return env.facetized_ok(obj)


@case("parent with shear")
def _(env):
    bpy = env.bpy
    env.fresh()
    parent = bpy.data.objects.new("Shearing Parent", None)
    bpy.context.scene.collection.objects.link(parent)
    parent.scale = (1.0, 2.5, 0.7)
    parent.rotation_euler = (0.0, 0.0, math.radians(40))
    parent.location = (0, 2, 1.5)
    obj = env.panel("Sheared", flat=True, location=(0, 0, 0))
    obj.parent = parent
    obj.rotation_euler = (math.radians(30), 0, math.radians(20))
    bpy.context.view_layer.update()
    m = obj.matrix_world.to_3x3()
    shear = abs(m.col[0].normalized().dot(m.col[1].normalized()))
    check(shear > 0.05, f"the test's matrix has no shear ({shear})")
    env.select(obj)
    outcome = env.op("facetize", facets=1, resolution=16)
    check(outcome.status == "FINISHED", outcome.message)
    residual = env.plane_residual(obj)
    check(residual < 1e-4, f"the pane does not lie on the sheared glass (residual {residual:.2e} of its size)")
    env.validate(obj)
    env.select(obj)
    env.op("clear")
    return f"facetized; the pane fits the sheared world-space glass (residual {residual:.1e}); cleared"


@case("glass only in an instanced collection")
def _(env):
    bpy = env.bpy
    env.fresh()
    collection = bpy.data.collections.new("Glass Collection")
    obj = env.panel("Instanced Glass", collection=collection, location=(0, 0, 0))
    holder = bpy.data.objects.new("Instancer", None)
    holder.instance_type = "COLLECTION"
    holder.instance_collection = collection
    holder.location = (0, 2, 1.5)
    bpy.context.scene.collection.objects.link(holder)
    env.select(holder)
    refused = env.refused(holder, "'Instancer' is an instance of the collection 'Glass Collection': glass must be a "
                                  "mesh of its own .*Make Instances Real")
    check(bpy.context.view_layer.objects.get(obj.name) is None, "the instanced glass is not selectable")
    return f"the instancer {refused}; the glass itself is not in the view layer, so it cannot be selected"


@case("glass in the scene and also instanced")
def _(env):
    bpy = env.bpy
    env.fresh()
    collection = bpy.data.collections.new("Glass Collection")
    bpy.context.scene.collection.children.link(collection)
    obj = env.panel("Shared Glass", collection=collection)
    holder = bpy.data.objects.new("Instancer", None)
    holder.instance_type = "COLLECTION"
    holder.instance_collection = collection
    holder.location = (2.5, 0, 0)
    bpy.context.scene.collection.objects.link(holder)
    result = env.facetized_ok(obj)
    return result + " (the instance shows the original's atlas, drawn for the original's place)"


@case("reflected objects are collection instances")
def _(env):
    import numpy as np

    bpy = env.bpy
    scene = env.fresh()
    obj = env.panel()
    env.select(obj)
    check(env.op("facetize", facets=2, resolution=24).status == "FINISHED", "facetize refused")
    plain = env.atlas(obj)
    # The same box, now shown only through a collection instance, in the same place.
    box = bpy.data.objects["Box"]
    props = bpy.data.collections.new("Props")
    props.objects.link(box)
    scene.collection.objects.unlink(box)
    holder = bpy.data.objects.new("Props Instance", None)
    holder.instance_type = "COLLECTION"
    holder.instance_collection = props
    scene.collection.objects.link(holder)
    check(env.op("update").status == "FINISHED", "update refused")
    instanced = env.atlas(obj)
    holder.location.z += 20
    check(env.op("update").status == "FINISHED", "update refused")
    away = env.atlas(obj)
    same = float(np.abs(instanced - plain).max())
    moved = float(np.abs(away - instanced).max())
    check(moved > 0.05, "the instanced box does not show in the reflection")
    check(same < 1e-4, f"the instanced box reflects differently from the real one (by {same:.3g})")
    return f"an instanced box reflects exactly as the real one did (difference {same:.1g}); moving the instancer away changes the atlas by {moved:.2f}"


def _library(env, objects):
    bpy = env.bpy
    path = str(env.tmp / "library.blend")
    bpy.data.libraries.write(path, set(objects), fake_user=True)
    return path


@case("library-linked glass")
def _(env):
    bpy = env.bpy
    env.fresh()
    obj = env.panel("Library Glass")
    path = _library(env, [obj, obj.data])
    env.fresh()
    with bpy.data.libraries.load(path, link=True) as (src, dst):
        dst.objects = ["Library Glass"]
    linked = dst.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    env.select(linked)
    return env.refused(linked, "linked from another file")


def _override(env, make_mesh_local):
    bpy = env.bpy
    env.fresh()
    collection = bpy.data.collections.new("Library Collection")
    obj = env.panel("Override Glass", collection=collection)
    path = _library(env, [collection])
    env.fresh()
    with bpy.data.libraries.load(path, link=True) as (src, dst):
        dst.collections = ["Library Collection"]
    linked = dst.collections[0]
    bpy.context.scene.collection.children.link(linked)
    override = linked.override_hierarchy_create(bpy.context.scene, bpy.context.view_layer)
    glass = next(o for o in override.all_objects if o.name.startswith("Override Glass"))
    check(glass.override_library is not None, "no override was made")
    if make_mesh_local:
        glass.data = glass.data.copy()
    return glass


@case("library override, mesh still linked")
def _(env):
    glass = _override(env, make_mesh_local=False)
    env.select(glass)
    return env.refused(glass, "override|linked")


@case("library override, mesh made local")
def _(env):
    glass = _override(env, make_mesh_local=True)
    env.select(glass)
    before, counts = env.fingerprint(glass), env.datablocks()
    outcome = env.op("facetize", facets=2, resolution=16)
    check(env.fingerprint(glass) == before or outcome.status == "FINISHED", "a refusal changed the override")
    check(env.datablocks() == counts or outcome.status == "FINISHED", "a refusal changed the file")
    if outcome.status == "CANCELLED":
        check(re.search("override", outcome.message, re.I), f"unclear refusal: {outcome.message}")
        return f"refused: {outcome.message}"
    env.select(glass)
    env.op("clear")
    check(env.fingerprint(glass) == before, "clear did not restore the override")
    return "facetized and cleared exactly"


@case("names with unicode and path separators")
def _(env):
    bpy = env.bpy
    env.fresh()
    name = "Glas/..\\ß 🚀"
    obj = env.panel(name)
    check(obj.name == name, "Blender renamed the object")
    mine = env.datablocks()
    env.select(obj)
    check(env.op("facetize", facets=3, resolution=16).status == "FINISHED", "facetize refused")
    owned = [obj.curved_glass.image.name, obj.curved_glass.material.name, obj.children[0].name]
    folder = env.tmp / "unicode"
    folder.mkdir()
    path = folder / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects[name]
    check(env.is_glass(obj), "the glass did not survive save and reopen")
    check(env.op("update").status == "FINISHED", "update after reopen refused")
    written = sorted(p.name for p in folder.rglob("*"))
    check(written in (["saved.blend"], ["saved.blend", "saved.blend1"]), f"files written: {written}")
    check(not any(p.name.startswith("Glas") or ".." in p.name for p in env.tmp.rglob("*")), "a file named after the glass")
    env.select(obj)
    check(env.op("clear").status == "FINISHED", "clear refused")
    left = {k: sorted(set(v) - set(mine[k])) for k, v in env.datablocks().items() if set(v) - set(mine[k])}
    check(not left, f"left behind: {left}")
    return f"facetized as {owned}; saved, reopened, updated; no file named after it; cleared"


@case("two scenes share the glass")
def _(env):
    import numpy as np

    bpy = env.bpy
    scene = env.fresh()
    obj = env.panel("Shared")
    before, counts = env.fingerprint(obj), env.datablocks()
    env.select(obj)
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize refused")
    first = env.atlas(obj)
    other = bpy.data.scenes.new("Other Scene")
    other.collection.objects.link(obj)
    other.collection.objects.link(bpy.data.objects["Box"])
    cam = bpy.data.objects.new("Other Camera", bpy.data.cameras.new("Other Camera"))
    other.collection.objects.link(cam)
    cam.location = (-0.6, -1.2, 1.3)
    cam.rotation_euler = (math.radians(90), 0, 0)
    other.camera = cam
    view_layer = other.view_layers[0]
    with bpy.context.temp_override(scene=other, view_layer=view_layer):
        outcome = env.fa.run_operator(bpy, "update")
    check(outcome.problem is None, outcome.problem)
    check(outcome.status == "FINISHED", f"update in the second scene: {outcome.message}")
    second = env.atlas(obj)
    check(float(np.abs(second - first).max()) > 1e-3, "the second scene's camera does not change the reflection")
    with bpy.context.temp_override(scene=other, view_layer=view_layer, selected_objects=[obj], active_object=obj):
        outcome = env.fa.run_operator(bpy, "clear")
    check(outcome.problem is None and outcome.status == "FINISHED", f"clear from the second scene: {outcome}")
    bpy.data.scenes.remove(other)
    bpy.data.objects.remove(cam)
    bpy.data.cameras.remove(bpy.data.cameras["Other Camera"])
    check(env.fingerprint(obj) == before, "clear from the other scene did not restore the glass")
    check(env.datablocks() == counts, f"left behind: {env.datablocks()} vs {counts}")
    return "updated from the second scene's camera (different reflection); cleared from there exactly"


@case("scene without a camera")
def _(env):
    env.fresh(camera=False)
    obj = env.panel()
    env.select(obj)
    return env.refused(obj, "no camera")


@case("panoramic camera")
def _(env):
    scene = env.fresh()
    scene.camera.data.type = "PANO"
    obj = env.panel()
    env.select(obj)
    return env.refused(obj, "perspective")


@case("orthographic camera")
def _(env):
    scene = env.fresh()
    scene.camera.data.type = "ORTHO"
    obj = env.panel()
    env.select(obj)
    # Parallel rays: drawn for a distant eye on the camera's axis, said in the stats.
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize refused an orthographic camera")
    stats = env.runtime().stats_for(obj.name)
    check("orthographic" in stats.eye and stats.rendered > 0, f"not drawn for a distant eye: {stats.eye!r}")
    return f"drawn for {stats.eye}"


@case("camera turns orthographic after facetize")
def _(env):
    scene = env.fresh()
    obj = env.panel()
    env.select(obj)
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize refused")
    before = env.runtime().stats_for(obj.name).eye
    scene.camera.data.type = "ORTHO"
    outcome = env.op("update")
    stats = env.runtime().stats_for(obj.name)
    check(outcome.status == "FINISHED" and "orthographic" in stats.eye and "orthographic" not in before,
          f"{outcome.status}: {outcome.message}; eye {stats.eye!r}")
    return f"update drawn for {stats.eye}"


@case("an empty as the scene camera")
def _(env):
    bpy = env.bpy
    scene = env.fresh()
    eye = bpy.data.objects.new("Eye", None)
    scene.collection.objects.link(eye)
    eye.location = (0.3, -1.0, 1.6)
    scene.camera = eye
    obj = env.panel()
    return _either(env, obj)


@case("eye in the plane of the glass")
def _(env):
    scene = env.fresh()
    obj = env.mesh("Pane", [(-0.5, 2, 1), (0.5, 2, 1), (0.5, 2, 2), (-0.5, 2, 2)], [(0, 1, 2, 3)])
    scene.camera.location = (3.0, 2.0, 1.5)
    return _either(env, obj, facets=1)


@case("eye behind the glass")
def _(env):
    scene = env.fresh()
    obj = env.panel()
    scene.camera.location = (0.3, 5.0, 1.6)
    return _either(env, obj)


@case("shape keys")
def _(env):
    env.fresh()
    obj = env.panel("Keyed")
    basis = obj.shape_key_add(name="Basis")
    bulge = obj.shape_key_add(name="Bulge")
    for point in bulge.data:
        point.co.y += 0.1 * point.co.x ** 2
    bulge.value = 1.0
    keys = [(k.name, k.value, len(k.data)) for k in obj.data.shape_keys.key_blocks]
    result = env.facetized_ok(obj)
    check([(k.name, k.value, len(k.data)) for k in obj.data.shape_keys.key_blocks] == keys, "shape keys changed")
    return result + ", shape keys kept"


@case("modifiers that repeat the glass (array, mirror)")
def _(env):
    env.fresh()
    results = []
    for kind in ("ARRAY", "MIRROR"):
        obj = env.panel(kind.title() + "ed")
        modifier = obj.modifiers.new(kind.title(), kind)
        env.give_material(obj)
        env.select(obj)
        # Every copy would carry the original's panes, planned for where the original lies.
        results.append(env.refused(obj, f"{kind.title()} modifier .* repeats the glass"))
        modifier.show_viewport = modifier.show_render = False
        results.append(env.facetized_ok(obj))
        env.bpy.data.objects.remove(obj)
    return "; ".join(results)


@case("a repeating modifier added to facetized glass")
def _(env):
    env.fresh()
    obj = env.panel("Arrayed Later")
    env.give_material(obj)
    env.select(obj)
    check(env.op("facetize", facets=4, resolution=16).status == "FINISHED", "facetize was refused")
    obj.modifiers.new("Array", "ARRAY")
    env.select(obj)
    refused = env.op("update")
    check(refused.status == "CANCELLED" and "Array modifier" in refused.message,
          f"update with an Array modifier: {refused.status} {refused.message!r}")
    obj.modifiers.remove(obj.modifiers["Array"])
    check(env.op("update").status == "FINISHED", "update refused once the modifier was removed")
    return f"update refused: {refused.message}; it works again once the modifier is gone"


def _linked_duplicate(env, obj):
    """Alt+D: a new object sharing obj's mesh, a little to the side."""
    duplicate = obj.copy()
    duplicate.name = obj.name + " Linked"
    duplicate.location.x += 2.5
    env.bpy.context.scene.collection.objects.link(duplicate)
    check(duplicate.data == obj.data, "the duplicate has a mesh of its own")
    return duplicate


def _cleared_in_turn(env, order, mesh, original, counts):
    """Clear of the first glass of order alone is refused (it would take the others' reflection), then of all of
    them together: their shared mesh must get its own material back, nothing left."""
    names = [glass.name for glass in order]
    env.select(order[0])
    refused = env.op("clear")
    check(refused.status == "CANCELLED" and "select both" in refused.message,
          f"clear of {names[0]} alone: {refused.status} {refused.message!r}")
    env.select(*order)
    check(env.op("clear").status == "FINISHED", f"clear of {' and '.join(names)} was refused")
    check(list(mesh.materials) == [original],
          f"clearing {' then '.join(names)} left {[m.name for m in mesh.materials]}")
    check(env.datablocks() == counts, f"add-on data left after clearing: {env.datablocks()} vs {counts}")
    return f"{names[0]} alone refused, both cleared together: the original material is back, nothing left"


@case("linked duplicates (Alt+D) facetized alone or together")
def _(env):
    env.fresh()
    obj = env.panel("Shared")
    duplicate = _linked_duplicate(env, obj)
    results = []
    env.select(obj)
    results.append(env.refused(obj, "shares its mesh with 'Shared Linked'.*Make Single User"))
    env.select(obj, duplicate)
    results.append(env.refused(duplicate, "shares its mesh"))
    duplicate.data = obj.data.copy()  # Make Single User > Object & Data
    results.append(env.facetized_ok(obj))
    return "; ".join(results)


@case("linked duplicates facetized together by an earlier version, then cleared")
def _(env):
    env.fresh()
    obj = env.panel("Shared Then")
    duplicate = _linked_duplicate(env, obj)
    original = obj.data.materials[0]
    counts = env.datablocks()
    checks = sys.modules[env.fa.PACKAGE + ".scene.glass_checks"]
    refuse = checks.check_own_mesh
    checks.check_own_mesh = lambda glass: None  # as versions before the refusal facetized them
    try:
        env.select(obj, duplicate)
        check(env.op("facetize", facets=4, resolution=16).status == "FINISHED", "facetize was refused")
    finally:
        checks.check_own_mesh = refuse
    # The second object's backup holds the reflective material the first one had just put on their mesh.
    return _cleared_in_turn(env, (obj, duplicate), obj.data, original, counts)


@case("a linked duplicate (Alt+D) of facetized glass")
def _(env):
    bpy = env.bpy
    env.fresh()
    obj = env.panel("Before Sharing")
    original = obj.data.materials[0]
    counts = env.datablocks()
    env.select(obj)
    check(env.op("facetize", facets=4, resolution=16).status == "FINISHED", "facetize was refused")
    results = []
    for first in (0, 1):
        duplicate = _linked_duplicate(env, obj)
        env.select(duplicate)
        refused = env.op("update")
        check(refused.status == "CANCELLED" and "shares its mesh" in refused.message,
              f"update of a linked duplicate: {refused.status} {refused.message!r}")
        order = (obj, duplicate) if first == 0 else (duplicate, obj)
        mesh = obj.data
        with_duplicate = {**counts, "objects": sorted(counts["objects"] + [duplicate.name])}
        results.append(_cleared_in_turn(env, order, mesh, original, with_duplicate))
        bpy.data.objects.remove(duplicate)
        check(env.datablocks() == counts, f"the duplicate's removal left {env.datablocks()} vs {counts}")
        if first == 0:
            env.select(obj)
            check(env.op("facetize", facets=4, resolution=16).status == "FINISHED", "facetize again was refused")
    return f"update refused: {refused.message}; " + "; ".join(results)


@case("object-linked material slots")
def _(env):
    bpy = env.bpy
    env.fresh()
    obj = env.panel("Object Slots")
    obj.material_slots[0].link = "OBJECT"
    obj.material_slots[0].material = bpy.data.materials.new("Object Material")
    return env.facetized_ok(obj)


@case("glass modelled as part of a wall (faces of two materials)")
def _(env):
    bpy = env.bpy
    env.fresh()
    obj = env.panel("Bay")
    wall = bpy.data.materials.new("Bay Wall")
    obj.data.materials.append(wall)
    for polygon in list(obj.data.polygons)[:3]:
        polygon.material_index = 1
    env.select(obj)
    # Facetize makes every face reflective: the wall would have become a mirror.
    refused = env.refused(obj, "faces of 2 materials .*'Bay Original'.*'Bay Wall'.*Separate")
    check(list(obj.data.materials) == [obj.data.materials[0], wall], "the slots changed")
    for polygon in obj.data.polygons:
        polygon.material_index = 0  # the glass faces alone (as after Separate)
    return f"{refused}; {env.facetized_ok(obj, keep_slots=True)} once its faces show one material"


def facetized_with_note(env, obj, modifier):
    """Facetize obj, whose modifier (by name) changes its faces: it must say so, not stay silent; the outcome."""
    env.give_material(obj)
    env.select(obj)
    outcome = env.op("facetize", facets=4, resolution=16)
    check(outcome.status == "FINISHED", f"facetize was refused: {outcome.message}")
    # The panes are cut from the mesh without the modifier.
    check(re.search(rf"modifier '{modifier}' changes its faces.*apply it", outcome.message),
          f"no word of the modifier: {outcome.message!r}")
    return outcome


@case("a modifier that changes the glass's faces (Subdivision Surface)")
def _(env):
    env.fresh()
    obj = env.panel("Subdivided")
    modifier = obj.modifiers.new("Subdivision", "SUBSURF")
    facetized_with_note(env, obj, "Subdivision")
    stats = env.runtime().stats_for(obj.name)
    check("changes its faces" in stats.note, f"the panel's note: {stats.note!r}")
    update = re.search(r"in ([0-9.]+) ms of a ([0-9.]+) ms update", stats.status)
    check(update and float(update.group(2)) >= float(update.group(1)), f"the status line: {stats.status!r}")
    modifier.show_viewport = modifier.show_render = False
    env.select(obj)
    quiet = env.op("update")
    check(quiet.status == "FINISHED" and "changes its faces" not in quiet.message
          and not env.runtime().stats_for(obj.name).note, f"update with the modifier off: {quiet.message!r}")
    return f"facetized with the note; none once the modifier is off ({stats.status})"


@case("non-mesh objects (curve, text, empty)")
def _(env):
    bpy = env.bpy
    env.fresh()
    results = []
    curve = bpy.data.curves.new("Curve", "CURVE")
    curve.splines.new("POLY").points.add(2)
    text = bpy.data.curves.new("Text", "FONT")
    for data, said in ((curve, "'Curve' is a curve object: .*Convert > Mesh"),
                       (text, "'Text' is a text object: .*Convert > Mesh"), (None, "Select a mesh")):
        obj = bpy.data.objects.new(data.name if data else "Empty", data)
        bpy.context.scene.collection.objects.link(obj)
        env.select(obj)
        results.append(env.refused(obj, said))
    return "; ".join(sorted(set(results)))


@case("glass whose faces a Geometry Nodes modifier makes, or changes")
def _(env):
    bpy = env.bpy
    env.fresh()
    # An empty mesh and a tree that makes a grid: it shows faces, and has none of its own.
    tree = bpy.data.node_groups.new("Made Glass", "GeometryNodeTree")
    compat_interface_output(tree)
    grid = tree.nodes.new("GeometryNodeMeshGrid")
    output = tree.nodes.new("NodeGroupOutput")
    tree.links.new(grid.outputs["Mesh"], output.inputs[0])
    made = bpy.data.objects.new("Made", bpy.data.meshes.new("Made"))
    bpy.context.scene.collection.objects.link(made)
    made.modifiers.new("Grid", "NODES").node_group = tree
    env.select(made)
    refused = env.refused(made, "'Made' has no faces of its own: its modifier 'Grid' makes the faces it shows; "
                                "apply it")
    # A tree that subdivides a panel: its panes follow the mesh without it, which is said.
    tree = bpy.data.node_groups.new("Finer Glass", "GeometryNodeTree")
    compat_interface_output(tree, with_input=True)
    subdivide = tree.nodes.new("GeometryNodeSubdivideMesh")
    source, output = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    tree.links.new(source.outputs[0], subdivide.inputs["Mesh"])
    tree.links.new(subdivide.outputs["Mesh"], output.inputs[0])
    obj = env.panel("Finer")
    obj.modifiers.new("Subdivide", "NODES").node_group = tree
    facetized_with_note(env, obj, "Subdivide")
    return f"{refused}; a subdividing tree facetized with the note"


def compat_interface_output(tree, with_input=False):
    """A geometry output (and input) socket on a node tree, as Blender 4.0 and later make them."""
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    if with_input:
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")


@case("an attribute named facet_index of the user's own")
def _(env):
    env.fresh()
    obj = env.panel("Own Attribute")
    obj.data.attributes.new("facet_index", "INT", "FACE")
    env.select(obj)
    return env.refused(obj, "already has an attribute")


@case("a UV map named ReflectionUV of the user's own")
def _(env):
    import numpy as np

    env.fresh()
    obj = env.panel("Own UV")
    layer = obj.data.uv_layers.new(name="ReflectionUV")
    layer.data.foreach_set("uv", np.linspace(0, 1, len(obj.data.loops) * 2, dtype=np.float32))
    return _either(env, obj)


@case("glass in edit mode")
def _(env):
    bpy = env.bpy
    import fuzz_actions

    scene = env.fresh()
    obj = env.panel("Edited")

    def mode(name):
        with bpy.context.temp_override(active_object=obj, object=obj):
            bpy.ops.object.mode_set(mode=name)

    env.select(obj)
    mode("EDIT")
    refused = env.refused(obj, "Edit Mode", facets=2, resolution=16)
    mode("OBJECT")
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize in object mode refused")
    scene.curved_glass.live = True
    mode("EDIT")
    update = env.op("update")
    check(update.status == "CANCELLED" and "Edit Mode" in update.message, f"update in edit mode: {update.message}")
    from curved_glass_reflections.scene import live

    capture = fuzz_actions.Capture(None)
    with capture:
        bpy.context.view_layer.update()
        live.run_live_update(scene, bpy.context.evaluated_depsgraph_get())
        scene.frame_set(2)
    check("Traceback" not in capture.text, f"live updates in edit mode printed: {capture.text[-800:]}")
    mode("OBJECT")
    check(env.op("update").status == "FINISHED", "update after edit mode refused")
    env.select(obj)
    check(env.op("clear").status == "FINISHED", "clear refused")
    return f"facetize {refused}; update refused: {update.message}; live skips it quietly; fine again in object mode"


@case("clear one glass of a set")
def _(env):
    env.fresh()
    a = env.panel("Glass A", segments=6)
    b = env.panel("Glass B", segments=6, location=(1.5, 2, 1.5))
    env.select(a, b)
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize refused")
    env.select(a)
    env.op("clear")
    outcome = env.op("update")
    check(outcome.status == "FINISHED", f"the rest of the set stops updating: {outcome.message}")
    return "the other glass of the set still updates"


@case("facetize two sets together")
def _(env):
    env.fresh()
    a = env.panel("Glass A", segments=6)
    b = env.panel("Glass B", segments=6, location=(1.5, 2, 1.5))
    counts = env.datablocks()
    for obj in (a, b):
        env.select(obj)
        env.op("facetize", facets=2, resolution=16)
    env.select(a, b)
    env.op("facetize", facets=2, resolution=16)
    env.op("clear")
    check(env.datablocks() == counts, f"left behind after clear: "
          f"{ {k: sorted(set(v) - set(counts[k])) for k, v in env.datablocks().items() if v != counts[k]} }")
    return "clearing both leaves nothing"


@case("clear glass that had no material slot")
def _(env):
    env.fresh()
    obj = env.panel("No Slots")
    obj.data.materials.clear()
    return env.facetized_ok(obj, keep_slots=True)


@case("save a translucent reflection")
def _(env):
    import numpy as np

    bpy = env.bpy
    env.fresh()
    bpy.data.materials["Box Paint"].diffuse_color = (0.9, 0.4, 0.1, 0.5)
    obj = env.panel()
    env.select(obj)
    env.op("facetize", facets=2, resolution=16)
    before = env.atlas(obj)
    path = env.tmp / "translucent.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    after = env.atlas(bpy.data.objects["Glass"])
    changed = float(np.abs(after - before).max())
    check(changed < 2e-3, f"the packed atlas reads back different (by up to {changed:.2f})")
    return "the packed atlas reads back the same"


@case("delete the atlas of a set")
def _(env):
    bpy = env.bpy
    env.fresh()
    a = env.panel("Glass A", segments=6)
    b = env.panel("Glass B", segments=6, location=(1.5, 2, 1.5))
    for obj in (a, b):
        env.give_material(obj)
    counts = env.datablocks()
    env.select(a, b)
    env.op("facetize", facets=2, resolution=16)
    tiles = sorted(tuple(item.tile) for o in (a, b) for item in o.curved_glass.facet_data)
    bpy.data.images.remove(a.curved_glass.image)
    update = env.op("update")
    images = {getattr(o.curved_glass.image, "name", None) for o in (a, b)}
    check(update.status == "FINISHED", f"update after deleting the atlas: {update.message}")
    check(len(images) == 1 and None not in images,
          f"the set now has {len(images)} atlases for one material: {sorted(map(str, images))}")
    image = a.curved_glass.image
    node = a.curved_glass.material.node_tree.nodes["CGR Reflection"]
    check(node.image == image and b.curved_glass.material == a.curved_glass.material,
          "the set's material does not show its new atlas")
    check(sorted(tuple(item.tile) for o in (a, b) for item in o.curved_glass.facet_data) == tiles,
          "the set's tiles changed")
    check(tuple(image.size) == tuple(a.curved_glass.atlas_size), f"the new atlas is {tuple(image.size)} px")
    env.validate(a)
    env.validate(b)
    env.select(a)
    check(env.op("clear").status == "FINISHED", "clear of one member was refused")
    check(b.curved_glass.image == image and env.op("update").status == "FINISHED",
          "the other member lost its atlas when one was cleared")
    env.select(b)
    check(env.op("clear").status == "FINISHED", "clear of the last member was refused")
    check(env.datablocks() == counts, f"clear left data behind: {env.datablocks()} vs {counts}")
    return "the set gets one new atlas, its material shows it, and clear removes it"


@case("clear one glass of a set, then undo")
def _(env):
    import numpy as np

    bpy = env.bpy
    env.fresh()
    a = env.panel("Glass A", segments=6)
    b = env.panel("Glass B", segments=6, location=(1.3, 2.1, 1.5))
    b.rotation_euler = (0.0, 0.0, math.radians(3.0))  # not coplanar with A: cameras of its own
    env.select(a, b)
    env.op("facetize", facets=2, resolution=16)
    bpy.ops.ed.undo_push(message="facetize")
    check(env.op("update").status == "FINISHED", "update")
    env.select(b)
    env.op("clear")
    bpy.ops.ed.undo_push(message="clear")
    check(env.op("update").status == "FINISHED", "update without B")
    bpy.ops.ed.undo()
    a, b = bpy.data.objects["Glass A"], bpy.data.objects["Glass B"]
    check(env.is_glass(b) and b.curved_glass.set_id == a.curved_glass.set_id, "undo did not bring B back into the set")
    scene = bpy.context.scene
    check(scene.curved_glass.use_dirty, "redraw only changes is off")
    check(env.op("update").status == "FINISHED", "update after the undo")
    incremental = env.atlas(a).copy()
    scene.curved_glass.use_dirty = False
    check(env.op("update").status == "FINISHED", "full update after the undo")
    full = env.atlas(a)
    width, height = a.curved_glass.image.size
    texels = full.reshape(height, width, 4)
    b_tiles = [texels[y:y + h, x:x + w, :3] for x, y, w, h in (tuple(i.tile) for i in b.curved_glass.facet_data)]
    spread = [round(float(np.ptp(t)), 3) for t in b_tiles]
    check(max(spread) > 0.05, f"B's panes reflect only the background ({spread}): a weak test")
    worst = float(np.abs(incremental - full).max())
    # B's panes were not drawn while it was cleared; undo brings them back, and they must be redrawn.
    check(worst < 2e-3, f"after the undo, redrawing only changes differs from a full redraw by {worst:.3g}")
    return "B's panes are redrawn after the undo: the same atlas as a full redraw"


@case("a reflected object scaled to zero on one axis")
def _(env):
    import numpy as np

    bpy = env.bpy
    env.fresh()
    bpy.data.objects["Box"].scale = (1.0, 0.0, 1.0)
    obj = env.panel()
    env.select(obj)
    check(env.op("facetize", facets=2, resolution=16).status == "FINISHED", "facetize refused")
    pixels = env.atlas(obj)
    bad = int((~np.isfinite(pixels)).sum())
    check(bad == 0, f"{bad} non-finite values in the atlas")
    return "the atlas stays finite"


@case("change the Look settings")
def _(env):
    env.fresh()
    obj = env.panel()
    env.select(obj)
    env.op("facetize", facets=2, resolution=16)
    settings = obj.curved_glass
    settings.reflectivity = 0.25
    settings.ior = 2.4
    settings.tint = (0.2, 0.9, 0.3)
    env.op("update")
    nodes = settings.material.node_tree.nodes
    strength = nodes["CGR Reflectivity"].inputs[1].default_value
    tint = tuple(round(v, 3) for v in nodes["CGR Tint"].inputs["Vector"].default_value)
    check(abs(strength - 0.25) < 1e-6 and tint == (0.2, 0.9, 0.3),
          f"after an update the material still has reflectivity {strength:.2f} and tint {tint}")
    return "the material follows the settings"


# ---------------------------------------------------------------------------
# the child process
# ---------------------------------------------------------------------------

def child(names, out_path, tmp):
    sys.path.insert(0, str(HERE))
    import fuzz_actions

    addon = fuzz_actions.import_addon()
    import bpy

    addon.register()
    env = Env(bpy, tmp)
    with open(out_path, "a", encoding="utf-8") as out:
        for name in names:
            out.write(json.dumps({"start": name}) + "\n")
            out.flush()
            function, known = CASES[name]
            start = time.perf_counter()
            capture = fuzz_actions.Capture(None)
            try:
                with capture:
                    outcome = function(env)
                ok, text = True, outcome
            except CaseFailed as failure:
                ok, text = False, f"FAILED: {failure}"
            except Exception as error:  # the add-on or bpy raised into the case
                import traceback

                ok, text = False, f"EXCEPTION: {type(error).__name__}: {error}\n{traceback.format_exc()[-1500:]}"
            printed = fuzz_actions.failure_in(capture.text)
            if printed and ok:
                ok, text = False, f"FAILED: a Python error was printed:\n{printed}"
            out.write(json.dumps({"case": name, "ok": ok, "outcome": text, "known": known,
                                  "seconds": round(time.perf_counter() - start, 2)}) + "\n")
            out.flush()


def big_child(faces, out_path):
    """A curved panel of about `faces` quads: facetize, update and clear, timed."""
    sys.path.insert(0, str(HERE))
    import fuzz_actions

    addon = fuzz_actions.import_addon()
    import bpy
    import numpy as np

    addon.register()
    env = Env(bpy, os.path.dirname(out_path))
    env.fresh()
    n = int(round(math.sqrt(faces)))
    xs, zs = np.linspace(-0.6, 0.6, n + 1), np.linspace(-0.5, 0.5, n + 1)
    x, z = np.meshgrid(xs, zs)
    y = -(np.sqrt(1.0 - x * x) - math.sqrt(1.0 - 0.36))
    co = np.stack([x, y, z], -1).reshape(-1, 3).astype(np.float32)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    quads = np.stack([a, a + 1, a + n + 2, a + n + 1], -1).astype(np.int32)
    mesh = bpy.data.meshes.new("Million")
    mesh.vertices.add(len(co))
    mesh.vertices.foreach_set("co", co.ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.ravel())
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    mesh.update(calc_edges=True)
    obj = bpy.data.objects.new("Million", mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = (0, 2, 1.5)
    env.give_material(obj)
    times = {"faces": len(mesh.polygons)}
    before = env.fingerprint(obj)
    env.select(obj)
    for step, run in (("facetize", lambda: env.op("facetize", facets=8, resolution=16)),
                      ("update", lambda: env.op("update")),
                      ("clear", lambda: (env.select(obj), env.op("clear"))[1])):
        start = time.perf_counter()
        outcome = run()
        times[step] = round(time.perf_counter() - start, 2)
        times[step + "_status"] = outcome.status
        with open(out_path, "w") as out:
            json.dump(times, out)
    times["restored"] = env.fingerprint(obj) == before
    times["peak_rss_mb"] = fuzz_actions.peak_rss_kb() // 1024
    with open(out_path, "w") as out:
        json.dump(times, out)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("--case", action="append", default=[])
    parser.add_argument("--out", default=None)
    parser.add_argument("--tmp", default=None)
    parser.add_argument("--big", type=int, default=0)
    args = parser.parse_args()
    import tempfile

    tmp = args.tmp or tempfile.mkdtemp(prefix="cgr-hostile-")
    out = args.out or os.path.join(tmp, "results.jsonl")
    if args.big:
        big_child(args.big, out)
    else:
        child(args.case or list(CASES), out, tmp)
        if not args.out:
            print(open(out, encoding="utf-8").read())
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


# ---------------------------------------------------------------------------
# the tests
# ---------------------------------------------------------------------------

import pytest  # noqa: E402

pytest.importorskip("bpy")

LINES = []


class _Summary:
    def pytest_terminal_summary(self, terminalreporter):
        if LINES:
            terminalreporter.section("curved glass: hostile input (case: outcome)")
            for line in LINES:
                terminalreporter.write_line(line)


@pytest.fixture(scope="module", autouse=True)
def _summary_plugin(request, tmp_path_factory):
    manager = request.config.pluginmanager
    if not manager.has_plugin("cgr-hostile-summary"):
        manager.register(_Summary(), "cgr-hostile-summary")
    yield
    if LINES:
        (tmp_path_factory.getbasetemp() / "hostile-input.txt").write_text("\n".join(LINES) + "\n", encoding="utf-8")


def _run_children(names, tmp):
    """Run the cases in child processes; after a crash, go on from the case after it."""
    results, remaining = {}, list(names)
    out = tmp / "results.jsonl"
    while remaining:
        proc = subprocess.run([sys.executable, __file__, "--out", str(out), "--tmp", str(tmp)]
                              + [a for name in remaining for a in ("--case", name)],
                              capture_output=True, text=True, errors="replace", timeout=600, cwd=tmp)
        started = None
        for line in out.read_text(encoding="utf-8").splitlines() if out.exists() else []:
            record = json.loads(line)
            if "start" in record:
                started = record["start"]
            else:
                results[record["case"]] = record
                started = None
        if started is not None and started not in results:
            results[started] = {"case": started, "ok": False, "known": CASES[started][1], "seconds": None,
                                "outcome": f"CRASH (exit {proc.returncode}): {(proc.stdout + proc.stderr)[-1500:]}"}
        done = [n for n in remaining if n in results]
        if not done:
            for name in remaining:
                results[name] = {"case": name, "ok": False, "known": None, "seconds": None,
                                 "outcome": f"the child did not run (exit {proc.returncode}): "
                                            f"{(proc.stdout + proc.stderr)[-1500:]}"}
            break
        remaining = [n for n in remaining if n not in results]
    return results


@pytest.fixture(scope="module")
def hostile_results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hostile")
    start = time.perf_counter()
    results = _run_children(list(CASES), tmp)
    LINES.insert(0, f"{len(results)} hostile inputs in {time.perf_counter() - start:.0f} s:")
    for name in CASES:
        record = results[name]
        tag = ""
        if record.get("known"):
            tag = f" [known bug {record['known']}: {'still there' if not record['ok'] else 'FIXED?'}]"
        LINES.append(f"  {name}: {record['outcome'].splitlines()[0]}{tag}")
    return results


@pytest.mark.parametrize("name", list(CASES))
def test_hostile_input(hostile_results, name):
    import fuzz_actions

    record = hostile_results[name]
    known = record.get("known")
    if known:
        if record["ok"]:
            pytest.fail(f"known bug '{known}' no longer reproduces: remove it from fuzz_actions.KNOWN_BUGS "
                        f"and this case's known= ({record['outcome']})", pytrace=False)
        pytest.xfail(f"known bug {known}: {fuzz_actions.KNOWN_BUGS[known]} -- {record['outcome']}")
    assert record["ok"], f"{name}: {record['outcome']}"


def test_a_million_faces(tmp_path):
    """1,000,000 faces in a child process with a time limit: facetize, update, clear."""
    out = tmp_path / "big.json"
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, __file__, "--big", str(BIG_FACES), "--out", str(out)],
                              capture_output=True, text=True, errors="replace", timeout=BIG_LIMIT_S, cwd=tmp_path)
        code = proc.returncode
        log = proc.stdout + proc.stderr
    except subprocess.TimeoutExpired:
        code, log = "timeout", ""
    wall = time.perf_counter() - start
    times = json.loads(out.read_text()) if out.exists() else {}
    line = (f"  {times.get('faces', BIG_FACES):,} faces: facetize {times.get('facetize', '?')} s "
            f"({times.get('facetize_status', '-')}), update {times.get('update', '?')} s, clear {times.get('clear', '?')} s, "
            f"restored {times.get('restored', '?')}, peak RSS {times.get('peak_rss_mb', '?')} MiB, "
            f"{wall:.0f} s with start-up (limit {BIG_LIMIT_S} s)")
    LINES.append(line)
    assert code == 0, f"the million-face child failed ({code}; negative is a crash): {log[-2000:]}"
    assert times.get("facetize_status") == "FINISHED" and times.get("update_status") == "FINISHED", times
    assert times.get("clear_status") == "FINISHED" and times.get("restored"), times
