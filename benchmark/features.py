"""What the scaling features save (issue 6): coplanar sharing, culling, baking, dirty tracking.

- coplanar_wall: the façade sample's flat curtain wall (15 x 21 m in the
  plane y = 0) cut into 1, 10, 100 ... coplanar panels, as separate objects
  and as one object; a full update of each, and its cost against 1 panel.
  Everything else in the street is the same in every case, so only the panel
  count differs.
- street_culling: the façade sample's curved curtain wall facetized into
  about 200 facets, seen from the sample's camera on the far pavement and by
  a pedestrian looking along the street; what culling skips (by reason) and
  the update with culling on and off.
- bake: the paper room baked to PNG and to EXR for a few frames; seconds per
  frame and bytes written.
- dirty_tracking: the paper room over the falling apple with "redraw only
  changes" on and off (culling and level of detail off in both); cameras
  redrawn per frame and whether the atlases agree.

Each measure_* function builds its scene in a fresh file and returns plain
data for results.json (see bench/README.md, "features").
"""

import math
import os
import shutil
import statistics
import tempfile
import time

import bpy
import numpy as np

from .. import sample_scenes
from ..core import planning
from ..scene import bake
from ..scene.eye import camera_eye
from ..scene.views import plan_views
from ..scene.runtime import RUNTIME
from . import cases

# The façade sample's flat curtain wall: 10 panels of 1.5 m by 6 floors of 3.5 m, at x < 0.
WALL_X = (-15.0, 0.0)
WALL_Z = (0.0, 21.0)
PANEL_GAP = 0.02  # metres between neighbouring panels (mullions)


def wall_grid(panels):
    """(columns, rows) with columns x rows = panels and panels closest to square on the wall."""
    width, height = WALL_X[1] - WALL_X[0], WALL_Z[1] - WALL_Z[0]
    pairs = [(c, panels // c) for c in range(1, panels + 1) if panels % c == 0]
    return min(pairs, key=lambda p: (abs(math.log((width / p[0]) / (height / p[1]))), p[0]))


def _panel_quads(panels):
    """World corners (panels, 4, 3) of the wall's panels, facing the street (-Y)."""
    columns, rows = wall_grid(panels)
    width, height = (WALL_X[1] - WALL_X[0]) / columns, (WALL_Z[1] - WALL_Z[0]) / rows
    quads = []
    for row in range(rows):
        for column in range(columns):
            x0 = WALL_X[0] + column * width + PANEL_GAP / 2
            z0 = WALL_Z[0] + row * height + PANEL_GAP / 2
            x1, z1 = x0 + width - PANEL_GAP, z0 + height - PANEL_GAP
            # Counter-clockwise seen from -Y: the normal faces the street.
            quads.append(((x0, 0.0, z0), (x1, 0.0, z0), (x1, 0.0, z1), (x0, 0.0, z1)))
    return np.array(quads, dtype=np.float64)


def _mesh_object(name, corners, collection, material):
    """A mesh of disconnected quads (corners (Q, 4, 3), local), with a UV map as the sample's glass has."""
    mesh = bpy.data.meshes.new(name)
    verts = corners.reshape(-1, 3)
    faces = np.arange(len(verts)).reshape(-1, 4)
    mesh.from_pydata(verts.tolist(), [], faces.tolist())
    mesh.uv_layers.new(name="UVMap")
    if material is not None:
        mesh.materials.append(material)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def build_wall(panels, one_object, size):
    """The façade street with its flat wall as `panels` coplanar panels; returns (scene, wall objects)."""
    cases.fresh_file()
    built = sample_scenes.build("facade")
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    material = bpy.data.materials.get("Curtain Glass Base")
    for obj in built["flat_glass"]:
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
    quads = _panel_quads(panels)
    collection = built["collection"]
    if one_object:
        return scene, [_mesh_object("Wall", quads, collection, material)]
    wall = []
    for index, quad in enumerate(quads):
        centre = quad.mean(axis=0)
        obj = _mesh_object(f"Wall.{index:04d}", quad[None] - centre, collection, material)
        obj.location = centre
        wall.append(obj)
    return scene, wall


def facetize_objects(objects, facets, resolution):
    """Facetize several objects as one set with the operator; returns the seconds it took."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    start = time.perf_counter()
    result = bpy.ops.curved_glass.facetize(facets=int(facets), resolution=int(resolution))
    seconds = time.perf_counter() - start
    if result != {"FINISHED"}:
        raise RuntimeError(f"facetize of {len(objects)} objects did not finish: {result}")
    return seconds


def _planning_ms(scene, glass, repeats=3):
    """Median time of the update's planning alone (scene.views.facet_views: refit, cameras, UVs)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        plan_views(glass, scene, depsgraph)
        times.append((time.perf_counter() - start) * 1000.0)
    return round(statistics.median(times), 3)


def _ratio(value, base):
    return round(value / base, 3) if base else None


def measure_coplanar_wall(mode):
    """Full updates of the wall at each panel count, as separate objects and as one object."""
    out = {"params": {"wall_m": [WALL_X[1] - WALL_X[0], WALL_Z[1] - WALL_Z[0]], "panel_gap_m": PANEL_GAP,
                      "texture_resolution": mode.texture, "render_px": list(mode.size),
                      "timed_frames": mode.feature_frames, "warmup_frames": mode.warmup,
                      "update_options": "full (use_dirty, use_culling, use_lod off)"},
           "objects": [], "one_object": []}
    for layout, one_object, facets in (("objects", False, 1), ("one_object", True, 0)):
        for panels in mode.wall_panels:
            scene, wall = build_wall(panels, one_object, mode.size)
            cases.set_update_options(scene, full=True)
            facetize_s = facetize_objects(wall, facets, mode.texture)
            timing = cases.time_updates(scene, wall[0], mode.feature_frames, mode.warmup)
            out[layout].append({"panels": panels, "objects": len(wall), "grid": list(wall_grid(panels)),
                                "scene_polygons": cases.scene_polygons(scene),
                                "facetize_s": round(facetize_s, 3), "timings": timing,
                                "planning_ms": _planning_ms(scene, wall[0])})
        rows = out[layout]
        first = rows[0]["timings"]["update_ms"] if rows and rows[0]["panels"] == 1 else {}
        for row in rows:
            row["ratio_to_one_panel"] = _ratio(row["timings"]["update_ms"]["median"], first.get("median"))
            # The fastest frames, less disturbed by other work on a shared machine.
            row["ratio_of_minimums"] = _ratio(row["timings"]["update_ms"]["min"], first.get("min"))
    return out


def _curtain_layout(facets):
    """(panels_x, floors) of the façade's curved wall for about `facets` panels (one facet each)."""
    floors = 8
    return max(1, int(round(facets / floors))), floors


def _culled_facets(glass, scene):
    """Facets of the set that culling skips, by reason, and the culled groups (the update's count)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    views = plan_views(glass, scene, depsgraph, culling=True, lod=False)
    eye = camera_eye(scene, depsgraph)
    reasons = {}
    for member in views.members:
        for facet, group in zip(member.facets, member.groups):
            if views.visible[group]:
                continue
            reason = (planning.visible_on_screen_many([facet], eye.location, eye.view_projection, *eye.screen,
                                                      two_sided=True)[1][0]
                      if views.views[group] is not None else "degenerate")
            reasons[reason] = reasons.get(reason, 0) + 1
    return dict(sorted(reasons.items())), dict(sorted(views.culled.items())), int(sum(views.visible))


# Where the street is seen from: the sample's own camera on the far pavement,
# facing the wall, and a pedestrian on the near pavement looking along it, who
# sees the far side of the convex wall from behind.
VIEWPOINTS = (
    ("far pavement", None, None),
    ("along the street", (-10.0, -3.0, 1.7), (10.0, 0.0, 6.0)),
)


def _aim(camera, location, target):
    from mathutils import Vector

    camera.location = location
    camera.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()


def measure_street_culling(mode):
    """The curved curtain wall seen from the street: culled facets and the update, culling on and off.

    The floors of a column lie in one plane, so with the default sharing a
    column is one camera, culled only when all of it is unseen.
    """
    panels_x, floors = _curtain_layout(mode.street_facets)
    out = {"params": {"panels_x": panels_x, "floors": floors, "objects": panels_x * floors,
                      "texture_resolution": mode.texture, "render_px": list(mode.size),
                      "update_options": "use_dirty and use_lod off; use_culling as named"},
           "viewpoints": []}
    cases.fresh_file()
    built = sample_scenes.build("facade", panels_x=panels_x, floors=floors)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = mode.size
    glass = built["glass"]
    facetize_objects(glass, 1, mode.texture)
    for name, location, target in VIEWPOINTS:
        if location is not None:
            _aim(scene.camera, location, target)
        timings = {}
        for culling in (False, True):
            cases.set_update_options(scene, full=True)
            scene.curved_glass.use_culling = culling
            RUNTIME.previous.clear()
            timings[culling] = cases.time_updates(scene, glass[0], mode.feature_frames, mode.warmup)
        scene.frame_set(scene.frame_start)
        by_reason, groups_by_reason, visible = _culled_facets(glass[0], scene)
        off, on = timings[False]["update_ms"]["median"], timings[True]["update_ms"]["median"]
        cam = scene.camera
        out["viewpoints"].append({
            "viewpoint": name, "camera_location": [round(v, 3) for v in cam.location],
            "facets": timings[False]["facets"], "groups": timings[False]["groups"],
            "culled_facets": sum(by_reason.values()), "culled_facets_by_reason": by_reason,
            "culled_groups": sum(groups_by_reason.values()), "culled_groups_by_reason": groups_by_reason,
            "visible_groups": visible,
            "timings_culling_off": timings[False], "timings_culling_on": timings[True],
            "ratio_on_over_off": _ratio(on, off),
        })
    return out


def measure_bake(mode):
    """Bake the paper room for a few frames to PNG and to EXR in a temporary folder."""
    out = {"params": {"radius_cm": 80.0, "facets_requested": mode.bake_facets,
                      "texture_resolution": mode.texture, "frames": mode.bake_frames}}
    for file_format, key in (("PNG", "png"), ("OPEN_EXR", "exr")):
        scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=mode.size)
        count = cases.facetize(built["glass"], mode.bake_facets, mode.texture, bare=False)
        folder = tempfile.mkdtemp(prefix="cgr-bench-bake-")
        try:
            frames = range(scene.frame_start, scene.frame_start + mode.bake_frames)
            start = time.perf_counter()
            bake.bake_sequence(scene, frames, folder, file_format)
            seconds = time.perf_counter() - start
            sizes = [os.path.getsize(os.path.join(folder, n)) for n in sorted(os.listdir(folder))]
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if len(sizes) != mode.bake_frames:
            raise RuntimeError(f"the {key} bake wrote {len(sizes)} files for {mode.bake_frames} frames")
        width, height = built["glass"].curved_glass.atlas_size
        out["params"]["facets"] = count
        out[key] = {"seconds_per_frame": round(seconds / mode.bake_frames, 4), "seconds": round(seconds, 3),
                    "files": len(sizes), "bytes_per_frame": int(statistics.median(sizes)),
                    "bytes_total": int(sum(sizes)), "atlas_px": [int(width), int(height)]}
    return out


def measure_dirty_tracking(mode):
    """The falling apple with dirty tracking on and off; cameras redrawn per frame; atlases compared."""
    scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=mode.size)
    glass = built["glass"]
    count = cases.facetize(glass, mode.dirty_facets, mode.texture, bare=False)
    runs, atlases, per_frame = {}, {}, {}
    for dirty in (False, True):
        cases.set_update_options(scene, full=True)
        scene.curved_glass.use_dirty = dirty
        RUNTIME.previous.clear()
        frames, rendered = [], []
        timing = cases.time_updates(scene, glass, mode.feature_frames, mode.warmup,
                                    after=lambda stats: (frames.append(atlas_pixels(glass)),
                                                         rendered.append(int(stats.rendered))))
        runs[dirty], atlases[dirty], per_frame[dirty] = timing, frames, rendered
    difference = max(float(np.abs(a - b).max()) for a, b in zip(atlases[True], atlases[False]))
    timed = slice(mode.warmup, None)
    on, off = runs[True]["update_ms"]["median"], runs[False]["update_ms"]["median"]
    return {
        "params": {"radius_cm": 80.0, "facets_requested": mode.dirty_facets, "facets": count,
                   "texture_resolution": mode.texture, "render_px": list(mode.size),
                   "update_options": "use_culling and use_lod off; use_dirty as named"},
        "timings_full": runs[False],
        "timings_dirty": runs[True],
        "rendered_per_frame_full": per_frame[False][timed],
        "rendered_per_frame_dirty": per_frame[True][timed],
        "mean_rendered_dirty": round(float(np.mean(per_frame[True][timed])), 3),
        "ratio_dirty_over_full": _ratio(on, off),
        "max_atlas_difference": difference,
    }


def atlas_pixels(glass):
    """The glass's atlas as the last update left it."""
    image = glass.curved_glass.image
    pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


# Reporting ---------------------------------------------------------------------
